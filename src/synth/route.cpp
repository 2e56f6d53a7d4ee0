#include "uni_nav/synth/route.h"

#include <algorithm>
#include <cmath>

#include "uni_nav/synth/random.h"

namespace uni_nav {
namespace synth {

using json = nlohmann::ordered_json;

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kRampBlend = 0.25;  // m: the camera height is blended over this much beyond each ramp end

// 8-point Gauss-Legendre on [-1, 1].
const double kGlX[4] = {0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363};
const double kGlW[4] = {0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763};

inline double smootherstep(double u) { return u * u * u * (10.0 + u * (-15.0 + 6.0 * u)); }
inline double smootherstepDerivative(double u) { return 30.0 * u * u * (1.0 - u) * (1.0 - u); }

Eigen::Matrix3d rotZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d rotY(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rotX(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

json vec2(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }

}  // namespace

Eigen::Matrix3d bodyFromOptical() {
  Eigen::Matrix3d r;
  // Columns: the optical axes in body coordinates (x right = -y_body, y down = -z_body, z forward = x_body).
  r << 0, 0, 1,  //
      -1, 0, 0,  //
      0, -1, 0;
  return r;
}

// --- Path ------------------------------------------------------------------------------------------------------------

void Route::addStraight(double len, bool reverse) {
  if (len <= 1e-9) return;
  path_.push_back(PathSeg{cur_s_, len, cur_th_, 0.0, cur_p_, 1, reverse});
  cur_s_ += len;
  cur_p_ = path_.back().p0 + (reverse ? -len : len) * Eigen::Vector2d(std::cos(cur_th_), std::sin(cur_th_));
}

void Route::addTurn(double len, double dth, bool reverse) {
  if (len <= 1e-9) return;
  const int n_sub = std::max(2, static_cast<int>(std::ceil(len / 0.5)));
  path_.push_back(PathSeg{cur_s_, len, cur_th_, dth, cur_p_, n_sub, reverse});
  cur_s_ += len;
  cur_th_ += dth;
  cur_p_ = pathPoint(cur_s_);
}

double Route::heading(double s) const {
  if (path_.empty()) return 0.0;
  auto it = std::upper_bound(path_.begin(), path_.end(), s, [](double v, const PathSeg& p) { return v < p.s0; });
  const PathSeg& p = it == path_.begin() ? path_.front() : *(it - 1);
  const double u = std::clamp((s - p.s0) / p.len, 0.0, 1.0);
  return p.th0 + p.dth * smootherstep(u);
}

Eigen::Vector2d Route::pathPoint(double s) const {
  if (path_.empty()) return Eigen::Vector2d::Zero();
  auto it = std::upper_bound(path_.begin(), path_.end(), s, [](double v, const PathSeg& p) { return v < p.s0; });
  const PathSeg& p = it == path_.begin() ? path_.front() : *(it - 1);
  double sigma = std::max(0.0, s - p.s0);
  if (it != path_.end()) sigma = std::min(sigma, p.len);  // (only the last segment extends beyond its end)
  if (p.reverse) sigma = -sigma;  // walking backwards: along the heading's opposite (x -1 is exact)
  if (p.dth == 0.0) return p.p0 + sigma * Eigen::Vector2d(std::cos(p.th0), std::sin(p.th0));
  const double sign = p.reverse ? -1.0 : 1.0;
  sigma = std::abs(sigma);
  const double sig_in = std::min(sigma, p.len);
  // Composite Gauss-Legendre over [0, sig_in], a fixed number of sub-intervals: a smooth function of s.
  Eigen::Vector2d acc = Eigen::Vector2d::Zero();
  const double hsub = sig_in / p.n_sub;
  for (int i = 0; i < p.n_sub; ++i) {
    const double mid = hsub * (i + 0.5), half = 0.5 * hsub;
    for (int k = 0; k < 4; ++k) {
      for (int sgn = -1; sgn <= 1; sgn += 2) {
        const double u = (mid + sgn * half * kGlX[k]) / p.len;
        const double th = p.th0 + p.dth * smootherstep(u);
        acc += (kGlW[k] * half) * Eigen::Vector2d(std::cos(th), std::sin(th));
      }
    }
  }
  Eigen::Vector2d out = p.p0 + sign * acc;
  if (sigma > p.len) {
    const double th = p.th0 + p.dth;
    out += sign * (sigma - p.len) * Eigen::Vector2d(std::cos(th), std::sin(th));
  }
  return out;
}

void Route::zProfile(double s, double* z, double* dz) const {
  *z = 0.0;
  *dz = 0.0;
  for (const ZSeg& g : z_) {
    if (s < g.s_a) break;
    if (s <= g.s_b) {
      const double u = (s - g.s_a) / (g.s_b - g.s_a);
      *z = g.z_a + (g.z_b - g.z_a) * smootherstep(u);
      *dz = (g.z_b - g.z_a) * smootherstepDerivative(u) / (g.s_b - g.s_a) * g.pitch_gain;
      return;
    }
    *z = g.z_b;
  }
}

// --- Speed -----------------------------------------------------------------------------------------------------------

void Route::evalSpeed(double t, double* s, double* v) const {
  if (speed_.empty() || t <= 0.0) {
    *s = 0.0;
    *v = 0.0;
    return;
  }
  auto it = std::upper_bound(speed_.begin(), speed_.end(), t, [](double x, const SpeedSeg& g) { return x < g.t0; });
  const SpeedSeg& g = *(it - 1);
  const double tau = t - g.t0;
  if (tau >= g.T || g.v0 == g.v1) {
    if (tau >= g.T && it == speed_.end()) {  // beyond the profile: keep the last speed
      const double s_end = g.v0 == g.v1 ? g.s0 + g.v0 * g.T : g.s0 + 0.5 * (g.v0 + g.v1) * g.T;
      *s = s_end + g.v1 * (tau - g.T);
      *v = g.v1;
      return;
    }
    *s = g.s0 + g.v0 * std::min(tau, g.T);
    *v = g.v0;
    return;
  }
  const double w = M_PI / g.T;
  *s = g.s0 + g.v0 * tau + 0.5 * (g.v1 - g.v0) * (tau - std::sin(w * tau) / w);
  *v = g.v0 + 0.5 * (g.v1 - g.v0) * (1.0 - std::cos(w * tau));
}

double Route::timeAt(double s_target) const {
  double lo = 0.0, hi = 1.0;
  double s, v;
  for (int i = 0; i < 40; ++i) {
    evalSpeed(hi, &s, &v);
    if (s >= s_target) break;
    lo = hi;
    hi *= 2.0;
  }
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    evalSpeed(mid, &s, &v);
    if (s >= s_target) hi = mid; else lo = mid;
  }
  return hi;
}

void Route::buildSpeedProfile(const std::vector<SpeedEvent>& events, double t_end) {
  double t = 0.0, s = 0.0, v = 0.0;
  auto push = [&](double T, double v1) {
    if (T <= 0.0) return;
    speed_.push_back(SpeedSeg{t, T, s, v, v1});
    s += (v == v1) ? v * T : 0.5 * (v + v1) * T;
    t += T;
    v = v1;
  };
  for (const SpeedEvent& e : events) {
    double s_begin = e.s_begin, dist = e.dist;
    if (s_begin < s) {
      if (e.v_to == 0.0) dist = std::max(0.05, s_begin + dist - s);
      s_begin = s;
    }
    if (s_begin > s && v > 0.0) push((s_begin - s) / v, v);
    if (dist > 0.0 && (v + e.v_to) > 0.0) push(2.0 * dist / (v + e.v_to), e.v_to);
    if (e.hold > 0.0 && v == 0.0) {
      Stop st;
      st.t_start = t;
      st.t_end = t + e.hold;
      st.s = s;
      st.xy = pathPoint(s);
      st.reason = e.reason;
      st.block = e.block;
      stops_.push_back(st);
      push(e.hold, 0.0);
    }
  }
  if (t < t_end && v > 0.0) push(t_end - t, v);
}

// --- Construction ----------------------------------------------------------------------------------------------------

Route::Route(const StreetScene& scene, uint64_t seed, const RouteOptions& options)
    : camera_height_(options.camera_height_m), carries_(options.carries) {
  Rng rng(seed, Stream::kRoute);
  cruise_speed_ = rng.uniform(1.05, 1.25);
  pitch_deg_ = rng.uniform(6.0, 10.0);
  step_length_ = rng.uniform(0.55, 0.7);
  a_surge_ = 0.004 * rng.uniform(0.7, 1.3);
  a_lateral_ = 0.003 * rng.uniform(0.7, 1.3);
  a_bob_ = 0.002 * rng.uniform(0.7, 1.3);
  a_yaw_ = 0.6 * kDeg * rng.uniform(0.7, 1.3);
  a_pitch_ = 0.3 * kDeg * rng.uniform(0.7, 1.3);
  a_roll_ = 0.5 * kDeg * rng.uniform(0.7, 1.3);
  for (double& p : ph_) p = rng.uniform(0.0, 2.0 * M_PI);

  const StreetLayout& L = scene.layout();
  const double vc = cruise_speed_, v_cross = std::min(1.3, vc + 0.08);
  cur_p_ = Eigen::Vector2d(0.0, L.lane_y);
  std::vector<SpeedEvent> ev;
  ev.push_back(SpeedEvent{0.0, 0.0, 0.0, 1.0, "start", 0});  // standing at the start
  ev.push_back(SpeedEvent{0.0, vc, 2.0, 0.0, "", 0});
  struct Pending {
    std::string type;
    double s0, s1;
    int block;
    json details;
  };
  std::vector<Pending> pending;

  // Rough time estimate, to know when the script covers the duration.
  double t_est = 1.0;
  const std::vector<Block>& blocks = scene.blocks();
  for (size_t bi = 0; bi < blocks.size(); ++bi) {
    const Block& b = blocks[bi];
    if (b.index < 0) continue;
    if (bi + 1 >= blocks.size()) break;
    const Block& next = blocks[bi + 1];
    const double s_block = cur_s_;

    // Protocol violations (options, default off): block 0's staircase and uncut curb.
    const bool climb = options.violation_staircase && b.index == 0 && b.has_staircase;
    const bool mount = options.violation_curb && b.index == 0 && b.curb_approach;
    std::vector<ViolationPlan> plans;
    if (climb) plans.push_back(addStaircaseClimb(b, L, &ev));
    if (mount) plans.push_back(addCurbMount(b, L, &ev));
    for (const ViolationPlan& v : plans) {
      json d = v.details;
      json ph = json::array();
      for (const auto& p : v.phases)
        ph.push_back(json{{"name", p.first}, {"s_start_m", p.second.first}, {"s_end_m", p.second.second}});
      d["phases_s"] = ph;
      pending.push_back(Pending{v.type, v.s0, v.s1, b.index, d});
      t_est += 25.0;
    }

    if (!mount && b.curb_approach && b.approach_x > cur_p_.x() + 1.5 && b.approach_x < b.x_end - 16.0) {
      addStraight(b.approach_x - cur_p_.x());
      const double s_m0 = cur_s_;
      // Turn towards the curb, straight up to it, pause, pivot away (tight turn), straight, back to the lane heading.
      const double t1 = 1.5, d1 = -55.0 * kDeg, t2 = 0.7, d2 = 100.0 * kDeg, t3 = 1.8, d3 = -45.0 * kDeg;
      const size_t n0 = path_.size();
      const double save_s = cur_s_, save_th = cur_th_;
      const Eigen::Vector2d save_p = cur_p_;
      auto trial = [&](double a, double bb, double* y_min, double* s_min, double* y_fin) {
        addTurn(t1, d1);
        addStraight(a);
        addTurn(t2, d2);
        addStraight(bb);
        addTurn(t3, d3);
        *y_min = 1e9;
        for (double s = s_m0; s <= cur_s_; s += 0.005) {
          const double y = pathPoint(s).y();
          if (y < *y_min) {
            *y_min = y;
            *s_min = s;
          }
        }
        *y_fin = cur_p_.y();
        path_.resize(n0);
        cur_s_ = save_s;
        cur_th_ = save_th;
        cur_p_ = save_p;
      };
      double y_min, s_min, y_fin;
      trial(0.0, 0.0, &y_min, &s_min, &y_fin);
      const double target = L.curb_y + b.approach_clearance;
      const double a = std::max(0.15, (y_min - target) / std::sin(-d1));
      trial(a, 0.0, &y_min, &s_min, &y_fin);
      const double bb = std::max(0.0, (L.lane_y - y_fin) / std::sin(d1 + d2));
      addTurn(t1, d1);
      addStraight(a);
      const double s_pause = cur_s_;
      addTurn(t2, d2);
      addStraight(bb);
      addTurn(t3, d3);
      // Closest approach along the final path.
      double ym = 1e9, sm = s_m0;
      for (double s = s_m0; s <= cur_s_; s += 0.005) {
        const double y = pathPoint(s).y();
        if (y < ym) {
          ym = y;
          sm = s;
        }
      }
      ev.push_back(SpeedEvent{s_m0 - 1.5, 0.5, 1.5, 0.0, "", b.index});
      ev.push_back(SpeedEvent{s_pause - 0.35, 0.0, 0.35, b.approach_pause_s, "uncut_curb", b.index});
      ev.push_back(SpeedEvent{s_pause, 0.4, 0.3, 0.0, "", b.index});
      ev.push_back(SpeedEvent{s_pause + t2, vc, 1.5, 0.0, "", b.index});
      json d;
      d["closest_clearance_m"] = ym - L.curb_y;
      d["closest_point"] = vec2(pathPoint(sm));
      d["closest_s_m"] = sm;
      d["curb_edge_y_m"] = L.curb_y;
      d["curb_height_m"] = L.curb_height;
      d["pause_s"] = b.approach_pause_s;
      d["pause_point"] = vec2(pathPoint(s_pause));
      d["pause_clearance_m"] = pathPoint(s_pause).y() - L.curb_y;
      pending.push_back(Pending{"uncut_curb_approach", s_m0, cur_s_, b.index, d});
      t_est += (cur_s_ - s_m0) / 0.5 + b.approach_pause_s;
    }
    // Up to the top of the end ramp.
    const double x_wait = b.cut_end.x0 - 0.35;
    addStraight(x_wait - cur_p_.x());
    const double s_wait = cur_s_;
    if (b.crossing_wait) {
      ev.push_back(SpeedEvent{s_wait - 1.6, 0.0, 1.6, b.wait_s, "crossing_wait", b.index});
      ev.push_back(SpeedEvent{s_wait, v_cross, 1.5, 0.0, "", b.index});
      t_est += b.wait_s + 3.0;
    } else {
      ev.push_back(SpeedEvent{s_wait - 1.0, v_cross, 1.0, 0.0, "", b.index});
    }
    // Down the ramp, over the crosswalk, up the next ramp (straight, heading 0: s - x is constant here).
    const double sx = cur_s_ - cur_p_.x();
    const double h = L.curb_height;
    z_.push_back(ZSeg{sx + b.cut_end.x0 - kRampBlend, sx + b.cut_end.x1 + kRampBlend, 0.0, -h});
    z_.push_back(ZSeg{sx + next.cut_start.x0 - kRampBlend, sx + next.cut_start.x1 + kRampBlend, -h, 0.0});
    addStraight(next.cut_start.x1 + 0.6 - cur_p_.x());
    ev.push_back(SpeedEvent{cur_s_, vc, 1.5, 0.0, "", b.index});
    json cd;
    cd["crosswalk_x_m"] = json::array({b.x_end, b.x_end + b.cross_width});
    cd["ramp_down_x_m"] = json::array({b.cut_end.x0, b.cut_end.x1});
    cd["ramp_up_x_m"] = json::array({next.cut_start.x0, next.cut_start.x1});
    pending.push_back(Pending{"crossing", sx + b.cut_end.x0, sx + next.cut_start.x1, b.index, cd});
    if (b.has_staircase && !climb) {
      const Staircase& st = b.staircase;
      const double xc = 0.5 * (st.x0 + st.x1);
      // x(s) is monotonic (headings stay within +-90 deg): bisection.
      double lo = s_block, hi = cur_s_;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (pathPoint(mid).x() < xc) lo = mid; else hi = mid;
      }
      json sd;
      sd["staircase_x_m"] = json::array({st.x0, st.x1});
      sd["lateral_distance_m"] = st.y_front - pathPoint(hi).y();
      sd["steps"] = st.steps;
      pending.push_back(Pending{"staircase_pass", hi, hi, b.index, sd});
    }
    t_est += (cur_s_ - s_block) / (0.85 * vc);
    // (t_est is rough; stop well past the duration: the street is laid out long enough for 1.35 m/s.)
    if (t_est > 1.25 * options.duration_s + 30.0) break;
  }
  addStraight(60.0);
  std::stable_sort(ev.begin(), ev.end(), [](const SpeedEvent& a, const SpeedEvent& b) { return a.s_begin < b.s_begin; });
  buildSpeedProfile(ev, options.duration_s + 10.0);
  for (const Pending& p : pending) {
    RouteEvent e;
    e.type = p.type;
    e.t_start = timeAt(p.s0);
    e.t_end = p.s1 == p.s0 ? e.t_start : timeAt(p.s1);
    e.block = p.block;
    e.details = p.details;
    if (p.type == "uncut_curb_approach") e.details["closest_t"] = timeAt(e.details["closest_s_m"].get<double>());
    if (e.details.contains("phases_s")) {
      json ph = json::array();
      for (const json& q : e.details["phases_s"])
        ph.push_back(json{{"name", q["name"]},
                          {"t_start_rel", timeAt(q["s_start_m"].get<double>())},
                          {"t_end_rel", timeAt(q["s_end_m"].get<double>())}});
      e.details.erase("phases_s");
      e.details["phases"] = ph;
    }
    events_.push_back(e);
  }
  std::stable_sort(events_.begin(), events_.end(),
                   [](const RouteEvent& a, const RouteEvent& b) { return a.t_start < b.t_start; });
}

// --- Protocol violations (issue 16) -----------------------------------------------------------------------------------

namespace {
constexpr double kStairRiserBlend = 0.14;  // m of travel over which the camera rises one step (the rollator is lifted)
constexpr double kCurbBlend = 0.35;        // m of travel over which it goes down / up the curb (about a wheelbase)
constexpr double kCurbPitchGain = 0.4;     // the rollator tilts less than the smoothed height profile's slope
}  // namespace

bool Route::reversedAt(double s) const {
  if (path_.empty()) return false;
  auto it = std::upper_bound(path_.begin(), path_.end(), s, [](double v, const PathSeg& p) { return v < p.s0; });
  const PathSeg& p = it == path_.begin() ? path_.front() : *(it - 1);
  return p.reverse;
}

Eigen::Vector2d Route::turnDisplacement(double len, double dth) {
  const size_t n0 = path_.size();
  const double save_s = cur_s_, save_th = cur_th_;
  const Eigen::Vector2d save_p = cur_p_;
  addTurn(len, dth);
  const Eigen::Vector2d d = cur_p_ - save_p;
  path_.resize(n0);
  cur_s_ = save_s;
  cur_th_ = save_th;
  cur_p_ = save_p;
  const double c = std::cos(save_th), sn = std::sin(save_th);
  return Eigen::Vector2d(c * d.x() + sn * d.y(), -sn * d.x() + c * d.y());  // along / left of the heading
}

// Turn left off the lane towards the facade, walk straight up the steps (the height rises by one step over
// kStairRiserBlend at each riser, no pitch: the rollator is lifted level), stop on the top step facing the door, walk
// straight back down backwards, reverse-turn (backing out, like a car out of a parking bay) to face along the street
// on the lane, stop, and walk on. Expects heading 0 on the lane.
Route::ViolationPlan Route::addStaircaseClimb(const Block& b, const StreetLayout& L, std::vector<SpeedEvent>* ev) {
  const Staircase& st = b.staircase;
  const double lt = 1.6, w = kStairRiserBlend;
  const Eigen::Vector2d d1 = turnDisplacement(lt, M_PI / 2);
  const double xc = 0.5 * (st.x0 + st.x1);
  addStraight(std::max(0.5, xc - d1.x() - cur_p_.x()));
  const double s_turn = cur_s_;
  addTurn(lt, M_PI / 2);  // heading +90 deg: towards the facade
  const double s_foot = cur_s_, y_foot = cur_p_.y();
  const double y_top = st.y_back - 0.5 * st.tread;
  addStraight(y_top - y_foot);
  const double s_top = cur_s_;
  std::vector<double> s_up;
  for (int i = 0; i < st.steps; ++i) {
    const double y_riser = st.y_back - (st.steps - i) * st.tread;
    s_up.push_back(s_foot + (y_riser - y_foot));
    z_.push_back(ZSeg{s_up.back() - 0.5 * w, s_up.back() + 0.5 * w, st.z_base + i * st.rise,
                      st.z_base + (i + 1) * st.rise, 0.0});
  }
  // Back down, backwards; then a reversed turn of -90 deg ends facing +x on the lane.
  const size_t n0 = path_.size();
  const double save_s = cur_s_, save_th = cur_th_;
  const Eigen::Vector2d save_p = cur_p_;
  addTurn(lt, -M_PI / 2, true);
  const Eigen::Vector2d d2 = cur_p_ - save_p;
  path_.resize(n0);
  cur_s_ = save_s;
  cur_th_ = save_th;
  cur_p_ = save_p;
  const double y_back_to = L.lane_y - d2.y();
  addStraight(y_top - y_back_to, true);
  std::vector<double> s_down;
  for (int i = st.steps - 1; i >= 0; --i) {
    const double y_riser = st.y_back - (st.steps - i) * st.tread;
    s_down.push_back(s_top + (y_top - y_riser));
    z_.push_back(ZSeg{s_down.back() - 0.5 * w, s_down.back() + 0.5 * w, st.z_base + (i + 1) * st.rise,
                      st.z_base + i * st.rise, 0.0});
  }
  addTurn(lt, -M_PI / 2, true);
  const double s_end = cur_s_;
  ev->push_back(SpeedEvent{s_turn - 1.5, 0.5, 1.5, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_up.front() - 0.5 * w - 0.6, 0.3, 0.5, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_top - 0.25, 0.0, 0.25, 1.5, "staircase_top", b.index});
  ev->push_back(SpeedEvent{s_top, 0.3, 0.3, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_down.back() + 0.5 * w + 0.05, 0.4, 0.3, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_end - 0.4, 0.0, 0.4, 0.8, "direction_change", b.index});
  ev->push_back(SpeedEvent{s_end, cruise_speed_, 2.0, 0.0, "", b.index});
  ViolationPlan v;
  v.type = "violation_staircase";
  v.s0 = s_turn;
  v.s1 = s_end;
  v.phases.push_back({"ascent", {s_up.front() - 0.5 * w, s_up.back() + 0.5 * w}});
  v.phases.push_back({"descent", {s_down.front() - 0.5 * w, s_down.back() + 0.5 * w}});
  v.details["violation"] = "staircase: walks up the steps to the door, stops, walks back down backwards";
  v.details["staircase_x_m"] = json::array({st.x0, st.x1});
  v.details["climb_x_m"] = pathPoint(s_foot).x();
  v.details["steps"] = st.steps;
  v.details["rise_m"] = st.rise;
  v.details["tread_m"] = st.tread;
  v.details["height_m"] = st.steps * st.rise;
  v.details["riser_blend_m"] = w;
  return v;
}

// Instead of the uncut-curb approach: turn right off the lane, walk down the curb into the road, U-turn in the road,
// walk up the curb (the mount) and back to the lane. The height steps by the curb height over kCurbBlend at the edge.
Route::ViolationPlan Route::addCurbMount(const Block& b, const StreetLayout& L, std::vector<SpeedEvent>* ev) {
  const double lt = 1.6, lu = 3.0, w = kCurbBlend, h = L.curb_height, into_road = 1.0;
  addStraight(std::max(0.5, b.approach_x - cur_p_.x()));
  const double s_m0 = cur_s_;
  addTurn(lt, -M_PI / 2);  // heading -90 deg: towards the road
  const double s_a = cur_s_, y_a = cur_p_.y();
  addStraight(y_a - (L.curb_y - into_road));
  const double s_down = s_a + (y_a - L.curb_y);
  z_.push_back(ZSeg{s_down - 0.5 * w, s_down + 0.5 * w, 0.0, -h, kCurbPitchGain});
  addTurn(lu, M_PI);  // U-turn in the road: heading +90 deg
  const Eigen::Vector2d d3 = turnDisplacement(lt, -M_PI / 2);  // along = +y here
  const double s_b = cur_s_, y_b = cur_p_.y();
  addStraight(L.lane_y - d3.x() - y_b);
  const double s_up = s_b + (L.curb_y - y_b);
  z_.push_back(ZSeg{s_up - 0.5 * w, s_up + 0.5 * w, -h, 0.0, kCurbPitchGain});
  addTurn(lt, -M_PI / 2);  // back to heading 0 on the lane
  const double s_end = cur_s_;
  ev->push_back(SpeedEvent{s_m0 - 1.5, 0.5, 1.5, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_down - 0.5 * w - 0.5, 0.4, 0.3, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_down + 0.5 * w + 0.1, 0.5, 0.3, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_up - 0.5 * w - 0.5, 0.4, 0.3, 0.0, "", b.index});
  ev->push_back(SpeedEvent{s_up + 0.5 * w + 0.1, cruise_speed_, 1.5, 0.0, "", b.index});
  ViolationPlan v;
  v.type = "violation_curb";
  v.s0 = s_m0;
  v.s1 = s_end;
  v.phases.push_back({"descent", {s_down - 0.5 * w, s_down + 0.5 * w}});
  v.phases.push_back({"mount", {s_up - 0.5 * w, s_up + 0.5 * w}});
  v.details["violation"] = "uncut curb: walks down it into the road, turns, mounts it again";
  v.details["curb_edge_y_m"] = L.curb_y;
  v.details["curb_height_m"] = h;
  v.details["descent_point"] = vec2(pathPoint(s_down));
  v.details["mount_point"] = vec2(pathPoint(s_up));
  v.details["blend_m"] = w;
  return v;
}

// --- Evaluation ------------------------------------------------------------------------------------------------------

double Route::length() const { return cur_s_; }

double Route::distance(double t) const {
  double s, v;
  evalSpeed(t, &s, &v);
  return s;
}

double Route::speed(double t) const {
  double s, v;
  evalSpeed(t, &s, &v);
  return v;
}

bool Route::isStopped(double t) const {
  for (const Stop& s : stops_) {
    if (t >= s.t_start && t <= s.t_end) return true;
  }
  return false;
}

double Route::carried(double t) const {
  double b = 0.0;
  for (const TimeSpan& c : carries_) {
    if (t <= c.start_s || t >= c.end_s()) continue;
    const double ramp = std::min(1.0, 0.5 * c.duration_s);
    const double u = std::min({1.0, (t - c.start_s) / ramp, (c.end_s() - t) / ramp});
    b = std::max(b, smootherstep(u));
  }
  return b;
}

Eigen::Isometry3d Route::pose(double t) const {
  double s, v;
  evalSpeed(t, &s, &v);
  const double g = v / cruise_speed_;  // sway scale: exactly 0 while stopped
  const double th = heading(s);
  const Eigen::Vector2d p = pathPoint(s);
  const Eigen::Vector2d tangent(std::cos(th), std::sin(th)), normal(-std::sin(th), std::cos(th));
  const double ph1 = 2.0 * M_PI * s / step_length_, ph2 = M_PI * s / step_length_;
  double z, dz;
  zProfile(s, &z, &dz);
  const Eigen::Vector2d xy = p + tangent * (a_surge_ * g * std::sin(ph1 + ph_[0])) +
                             normal * (a_lateral_ * g * std::sin(ph2 + ph_[1]));
  const double height = z + camera_height_ + a_bob_ * g * std::cos(ph1 + ph_[2]);
  const double yaw = th + a_yaw_ * g * std::sin(ph2 + ph_[3]);
  // (Walking backwards, the camera faces against the travel: the slope it sees has the other sign.)
  const double pitch = pitch_deg_ * kDeg - (reversedAt(s) ? -1.0 : 1.0) * std::atan(dz) +
                       a_pitch_ * g * std::sin(ph1 + ph_[4]);
  const double roll = a_roll_ * g * std::sin(ph2 + ph_[5]);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (!carries_.empty()) {
    // Carried: lifted, tilted to look up, swinging and bobbing with the carrier's steps (no wheel contact).
    const double b = carried(t);
    if (b > 0.0) {
      const double h = height + b * (0.35 + 0.03 * std::sin(2.0 * M_PI * 1.8 * t));
      const double p = pitch - b * 70.0 * kDeg + b * 4.0 * kDeg * std::sin(2.0 * M_PI * 0.9 * t);
      const double r = roll + b * 8.0 * kDeg * std::sin(2.0 * M_PI * 0.7 * t);
      const double y = yaw + b * 8.0 * kDeg * std::sin(2.0 * M_PI * 0.4 * t + 1.0);
      T.linear() = rotZ(y) * rotY(p) * rotX(r) * bodyFromOptical();
      T.translation() = Eigen::Vector3d(xy.x(), xy.y(), h);
      return T;
    }
  }
  T.linear() = rotZ(yaw) * rotY(pitch) * rotX(roll) * bodyFromOptical();
  T.translation() = Eigen::Vector3d(xy.x(), xy.y(), height);
  return T;
}

Eigen::Vector3d Route::acceleration(double t) const {
  const double h = 1e-3;
  return (position(t + h) - 2.0 * position(t) + position(t - h)) / (h * h);
}

Eigen::Vector3d Route::angularVelocity(double t) const {
  const double h = 1e-3;
  const Eigen::Matrix3d dR = pose(t + h).linear() * pose(t - h).linear().transpose();
  const Eigen::AngleAxisd aa(dR);
  return aa.axis() * (aa.angle() / (2.0 * h));
}

json Route::describe(double clock_start_s, double duration_s) const {
  json r;
  r["cruise_speed_mps"] = cruise_speed_;
  r["camera_height_m"] = camera_height_;
  r["camera_pitch_down_deg"] = pitch_deg_;
  r["scripted_length_m"] = cur_s_;
  json sway;
  sway["step_length_m"] = step_length_;
  sway["surge_m"] = a_surge_;
  sway["lateral_m"] = a_lateral_;
  sway["bob_m"] = a_bob_;
  sway["yaw_deg"] = a_yaw_ / kDeg;
  sway["pitch_deg"] = a_pitch_ / kDeg;
  sway["roll_deg"] = a_roll_ / kDeg;
  sway["note"] = "amplitudes at cruise speed, scaled by speed / cruise speed (0 while stopped)";
  r["sway"] = sway;
  // A stop or an event: what, in which block, when (recording clock and since its start).
  auto interval = [clock_start_s](const char* key, const std::string& what, int block, double t0, double t1) {
    json j;
    j[key] = what;
    j["block"] = block;
    j["t_start"] = t0 + clock_start_s;
    j["t_end"] = t1 + clock_start_s;
    j["t_start_rel"] = t0;
    j["t_end_rel"] = t1;
    return j;
  };
  json stops = json::array();
  for (const Stop& s : stops_) {
    if (s.t_start >= duration_s) continue;
    json js = interval("reason", s.reason, s.block, s.t_start, s.t_end);
    js["duration_s"] = s.t_end - s.t_start;
    js["xy_m"] = vec2(s.xy);
    stops.push_back(js);
  }
  r["stops"] = stops;
  json events = json::array();
  for (const RouteEvent& e : events_) {
    if (e.t_start >= duration_s) continue;
    json je = interval("type", e.type, e.block, e.t_start, e.t_end);
    json d = e.details;
    if (d.contains("closest_t")) {
      const double ct = d["closest_t"].get<double>();
      d["closest_t"] = ct + clock_start_s;
      d["closest_t_rel"] = ct;
    }
    if (d.contains("phases")) {
      for (json& q : d["phases"]) {
        q["t_start"] = q["t_start_rel"].get<double>() + clock_start_s;
        q["t_end"] = q["t_end_rel"].get<double>() + clock_start_s;
      }
    }
    je["details"] = d;
    events.push_back(je);
  }
  r["events"] = events;
  if (!carries_.empty()) {
    json c = json::array();
    for (const TimeSpan& k : carries_) {
      json j = interval("type", "carried", 0, k.start_s, k.end_s());
      j.erase("block");
      j["model"] = "lifted 0.35 m (+ 3 cm bob at 1.8 Hz), tilted 70 deg up (+-4 deg at 0.9 Hz), roll +-8 deg at "
                   "0.7 Hz, yaw +-8 deg at 0.4 Hz, ramped in and out over 1 s; the walk goes on beneath";
      c.push_back(j);
    }
    r["carries"] = c;
  }
  return r;
}

// --- Pedestrians -----------------------------------------------------------------------------------------------------

Pedestrians::Pedestrians(uint64_t seed, const StreetScene& scene, const Route& route, double duration_s) {
  const StreetLayout& L = scene.layout();
  road_z_ = L.road_z();
  Rng rng(seed, Stream::kPedestrians);
  const double far_mid = 0.5 * (L.far_curb_y() + L.far_facade_y());
  for (int j = 0;; ++j) {
    const double t_spawn = j * 6.0 + rng.uniform(0.0, 4.0) - 30.0;
    if (t_spawn > duration_s) break;
    Walker w;
    w.t_spawn = t_spawn;
    const double xw = route.position(std::max(0.0, t_spawn)).x();
    if (rng.bernoulli(0.6)) {  // oncoming, on the walker's sidewalk, to his left
      w.x_spawn = xw + rng.uniform(45.0, 65.0);
      w.y = rng.uniform(0.85, 1.0);
      w.vx = -rng.uniform(1.1, 1.5);
    } else {
      w.x_spawn = xw + rng.uniform(-30.0, 70.0);
      w.y = far_mid + rng.uniform(-0.8, 0.8);
      w.vx = (rng.bernoulli(0.5) ? 1.0 : -1.0) * rng.uniform(1.0, 1.5);
    }
    w.height = rng.uniform(1.55, 1.9);
    w.width = rng.uniform(0.38, 0.46);
    w.depth = rng.uniform(0.24, 0.3);
    for (int c = 0; c < 3; ++c) {
      w.style.shirt[c] = rng.uniform(0.1, 0.85);
      w.style.trousers[c] = rng.uniform(0.08, 0.4);
    }
    const double skin = rng.uniform(0.35, 0.85);
    w.style.skin[0] = skin;
    w.style.skin[1] = skin * 0.78;
    w.style.skin[2] = skin * 0.65;
    w.style.height = w.height;
    w.style.ground_z = 0.0;
    walkers_.push_back(w);
  }
}

void Pedestrians::addTo(double t, const Eigen::Vector3d& camera, double radius, FrameScene* out) const {
  for (const Walker& w : walkers_) {
    if (t < w.t_spawn || t > w.t_spawn + 150.0) continue;
    const double x = w.x_spawn + w.vx * (t - w.t_spawn);
    if (std::abs(x - camera.x()) > radius) continue;
    out->pedestrians.push_back(w.style);
    const int32_t style = static_cast<int32_t>(out->pedestrians.size() - 1);
    const double body_top = w.height - 0.24;
    Primitive body;
    body.lo = Eigen::Vector3d(x - 0.5 * w.depth, w.y - 0.5 * w.width, road_z_);
    body.hi = Eigen::Vector3d(x + 0.5 * w.depth, w.y + 0.5 * w.width, body_top);
    body.material = Material::kPedestrian;
    body.style = style;
    out->primitives.push_back(body);
    Primitive head = body;
    head.lo = Eigen::Vector3d(x - 0.1, w.y - 0.09, body_top);
    head.hi = Eigen::Vector3d(x + 0.1, w.y + 0.09, w.height);
    out->primitives.push_back(head);
  }
}

json Pedestrians::describe(double clock_start_s) const {
  json a = json::array();
  for (const Walker& w : walkers_) {
    json j;
    j["t_spawn"] = w.t_spawn + clock_start_s;
    j["x_at_spawn_m"] = w.x_spawn;
    j["y_m"] = w.y;
    j["vx_mps"] = w.vx;
    j["height_m"] = w.height;
    j["size_xy_m"] = json::array({w.depth, w.width});
    a.push_back(j);
  }
  json p;
  p["model"] = "box body + box head; x(t) = x_at_spawn + vx (t - t_spawn) for t in [t_spawn, t_spawn + 150 s]";
  p["walkers"] = a;
  return p;
}

}  // namespace synth
}  // namespace uni_nav
