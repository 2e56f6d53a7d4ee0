#include "uni_nav/synth/sensors.h"

#include <algorithm>
#include <cmath>

namespace uni_nav {
namespace synth {

using json = nlohmann::ordered_json;

namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Matrix3d rotZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

json vec3(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// Smooth value noise in [-0.5, 0.5] over an image: random lattice values every `cell` pixels, interpolated with a
// smoothstep (the spatially correlated part of the depth noise).
class NoiseField {
 public:
  NoiseField(int width, int height, int cell, uint64_t seed) : cell_(cell) {
    nx_ = width / cell + 2;
    const int ny = height / cell + 2;
    lattice_.resize(static_cast<size_t>(nx_) * ny);
    for (size_t i = 0; i < lattice_.size(); ++i) lattice_[i] = unitFromBits(hashCombine(seed, i)) - 0.5;
  }
  double at(int u, int v) const {
    const int iu = u / cell_, iv = v / cell_;
    double fu = static_cast<double>(u - iu * cell_) / cell_, fv = static_cast<double>(v - iv * cell_) / cell_;
    fu = fu * fu * (3.0 - 2.0 * fu);
    fv = fv * fv * (3.0 - 2.0 * fv);
    const double* r0 = &lattice_[static_cast<size_t>(iv) * nx_ + iu];
    const double* r1 = r0 + nx_;
    const double top = r0[0] + (r0[1] - r0[0]) * fu, bottom = r1[0] + (r1[1] - r1[0]) * fu;
    return top + (bottom - top) * fv;
  }

 private:
  int cell_, nx_;
  std::vector<double> lattice_;
};

// The first and last camera frame (at fps) inside a failure's [t_start, t_end).
void setFailureFrames(VioFailure* f, double fps) {
  for (int64_t k = 0;; ++k) {
    const double t = static_cast<double>(std::llround(k * 1e9 / fps)) * 1e-9;
    if (t >= f->t_end) break;
    if (t >= f->t_start) {
      if (f->frame_start < 0) f->frame_start = k;
      f->frame_end = k;
    }
  }
}

}  // namespace

Eigen::Matrix3d opticalFromArkitCamera() { return Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal(); }

Eigen::Isometry3d arkitWorldFromWorld(const Eigen::Vector3d& start) {
  // ARKit world axes in world coordinates: x = right = -y_w, y = up = z_w, z = backward = -x_w.
  Eigen::Matrix3d r;
  r << 0, -1, 0,  //
      0, 0, 1,    //
      -1, 0, 0;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = r;
  t.translation() = -r * start;
  return t;
}

// --- Depth -------------------------------------------------------------------------------------------------------------

void applyDepthModel(const DepthModel& m, uint64_t seed, uint64_t frame, const cv::Mat& clean,
                     const cv::Mat& incidence, cv::Mat* depth, cv::Mat* confidence) {
  const int W = clean.cols, H = clean.rows;
  depth->create(H, W, CV_32FC1);
  confidence->create(H, W, CV_8UC1);
  std::vector<uint8_t> edge(static_cast<size_t>(W) * H, 0);
  auto z = [&](int u, int v) { return static_cast<double>(clean.at<float>(v, u)); };
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const double d = z(u, v);
      if (d <= 0.0) continue;
      // A plane has an inverse depth affine in (u, v): its second difference is 0. A depth step (or a crease) is
      // where it is not; a neighbour without depth makes an edge too.
      const double w = 1.0 / d;
      bool e = false;
      for (int axis = 0; axis < 2 && !e; ++axis) {
        const int u0 = axis == 0 ? u - 1 : u, v0 = axis == 0 ? v : v - 1;
        const int u1 = axis == 0 ? u + 1 : u, v1 = axis == 0 ? v : v + 1;
        const bool has0 = u0 >= 0 && v0 >= 0, has1 = u1 < W && v1 < H;
        const double z0 = has0 ? z(u0, v0) : -1.0, z1 = has1 ? z(u1, v1) : -1.0;
        if ((has0 && z0 <= 0.0) || (has1 && z1 <= 0.0)) {
          e = true;
        } else if (has0 && has1) {
          e = std::abs(1.0 / z0 + 1.0 / z1 - 2.0 * w) > m.edge_curvature * w;
        }
      }
      edge[static_cast<size_t>(v) * W + u] = e;
    }
  }
  const uint64_t fseed = hashCombine(seed, static_cast<uint64_t>(Stream::kDepth), frame);
  const NoiseField smooth_noise(W, H, 24, fseed ^ 0x5851F42D4C957F2Dull);
  for (int v = 0; v < H; ++v) {
    float* drow = depth->ptr<float>(v);
    uint8_t* crow = confidence->ptr<uint8_t>(v);
    const float* inc = incidence.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const double d = z(u, v);
      const size_t i = static_cast<size_t>(v) * W + u;
      if (d <= 0.0 || d > m.max_range_m || edge[i]) {
        drow[u] = 0.0f;
        crow[u] = 0;
        continue;
      }
      bool ring = false;
      for (int dv = -1; dv <= 1 && !ring; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu >= 0 && uu < W && vv >= 0 && vv < H && edge[static_cast<size_t>(vv) * W + uu]) {
            ring = true;
            break;
          }
        }
      }
      const uint64_t h = hashCombine(fseed, i);
      const double drop = unitFromBits(mix64(h ^ 0xD1B54A32D192ED03ull));
      if (drop < m.speckle_dropout || (ring && drop < m.ring_dropout + m.speckle_dropout)) {
        drow[u] = 0.0f;
        crow[u] = 0;
        continue;
      }
      // Noise: Irwin-Hall (4 uniforms, unit variance) white part + a smooth part on 24-pixel cells.
      const double white = ((h & 0xFFFF) + ((h >> 16) & 0xFFFF) + ((h >> 32) & 0xFFFF) + (h >> 48)) / 65536.0 - 2.0;
      const double smooth = smooth_noise.at(u, v);
      const double sigma = m.noise * (d > m.far_range_m ? 1.5 : 1.0);
      double dn = d * (1.0 + sigma * (0.8 * white * std::sqrt(3.0) + 1.2 * smooth * 2.0));
      dn = std::floor(dn / m.quantum_m + 0.5) * m.quantum_m;
      drow[u] = static_cast<float>(dn);
      crow[u] = (ring || d > m.far_range_m || inc[u] < m.grazing_cos) ? 1 : 2;
    }
  }
}

// --- VIO ---------------------------------------------------------------------------------------------------------------

VioSimulator::VioSimulator(uint64_t seed, const Route& route, double duration_s, double fps,
                           double extra_failures_per_minute)
    : rng_(seed, Stream::kVio) {
  scale_error_ = rng_.normal(0.0, 0.004);
  yaw_per_m_ = rng_.normal(0.0, 0.008) * kDeg;
  yaw_walk_ = 0.05 * kDeg;  // rad / sqrt(m)
  pos_walk_ = 0.01;         // m / sqrt(m)
  jitter_ = 0.0005;         // m
  a_from_w_ = synth::arkitWorldFromWorld(route.position(0.0));
  // The failure segment (drawn even when the recording is too short for one, so the stream stays aligned).
  double t0 = rng_.uniform(0.25, 0.4) * duration_s;
  const double len = rng_.uniform(2.0, 4.0);
  const bool jump = rng_.bernoulli(0.5);
  const double dir = rng_.uniform(0.0, 2.0 * M_PI), mag = rng_.uniform(0.4, 1.2), dz = rng_.normal(0.0, 0.05);
  const double yaw = (rng_.bernoulli(0.5) ? 1.0 : -1.0) * rng_.uniform(4.0, 12.0);
  if (duration_s >= 8.0) {
    while (route.speed(t0) < 0.5 && t0 < duration_s - 5.0) t0 += 0.25;  // fail while walking
    failure_.kind = jump ? "jump" : "frozen";
    failure_.t_start = t0;
    failure_.t_end = std::min(t0 + len, duration_s - 1.0);
    setFailureFrames(&failure_, fps);
    if (jump) {
      failure_.jump = Eigen::Vector3d(mag * std::cos(dir), mag * std::sin(dir), dz);
      failure_.jump_yaw_deg = yaw;
    }
  }
  if (extra_failures_per_minute > 0.0 && duration_s >= 8.0) {
    // More failures, from their own stream (the first one and the drift draws stay as they are).
    Rng extra(seed, Stream::kVio, 1);
    const double rate = extra_failures_per_minute / 60.0;
    double t = 1.0;
    for (;;) {
      t += -std::log(1.0 - extra.uniform()) / rate;
      const double l = extra.uniform(2.0, 4.0);
      const bool j = extra.bernoulli(0.5);
      const double a = extra.uniform(0.0, 2.0 * M_PI), m = extra.uniform(0.4, 1.2), z = extra.normal(0.0, 0.05);
      const double y = (extra.bernoulli(0.5) ? 1.0 : -1.0) * extra.uniform(4.0, 12.0);
      if (t >= duration_s - 5.0) break;
      double t0 = t;
      while (route.speed(t0) < 0.5 && t0 < duration_s - 5.0) t0 += 0.25;
      VioFailure f;
      f.kind = j ? "jump" : "frozen";
      f.t_start = t0;
      f.t_end = std::min(t0 + l, duration_s - 1.0);
      // Apart from every other failure by at least 1 s.
      bool clash = f.t_end <= f.t_start;
      for (const VioFailure* o : {&failure_}) {
        if (o->kind != "none" && f.t_start < o->t_end + 1.0 && o->t_start < f.t_end + 1.0) clash = true;
      }
      for (const VioFailure& o : extra_) {
        if (f.t_start < o.t_end + 1.0 && o.t_start < f.t_end + 1.0) clash = true;
      }
      if (clash) continue;
      setFailureFrames(&f, fps);
      if (f.frame_start < 0) continue;
      if (j) {
        f.jump = Eigen::Vector3d(m * std::cos(a), m * std::sin(a), z);
        f.jump_yaw_deg = y;
      }
      extra_.push_back(f);
      t = f.t_end;
    }
  }
}

Eigen::Isometry3d VioSimulator::step(int64_t frame, double /*t*/, const Eigen::Isometry3d& w_from_o) {
  const Eigen::Vector3d p = w_from_o.translation();
  if (!started_) {
    started_ = true;
    est_p_ = p;
    prev_true_ = p;
    est_yaw_ = 0.0;
  }
  double n[11];
  for (double& x : n) x = rng_.normal();  // a fixed number of draws per frame
  const Eigen::Vector3d dp = p - prev_true_;
  prev_true_ = p;
  const double ds = dp.norm(), sq = std::sqrt(ds);
  est_yaw_ += yaw_per_m_ * ds + yaw_walk_ * sq * n[0];
  est_p_ += rotZ(est_yaw_) * dp * (1.0 + scale_error_) + pos_walk_ * sq * Eigen::Vector3d(n[1], n[2], 0.3 * n[3]);
  const VioFailure* active = &failure_;
  for (const VioFailure& f : extra_) {
    if (frame >= f.frame_start && frame <= f.frame_end) active = &f;
  }
  const VioFailure& fl = *active;
  const bool in_fail = fl.frame_start >= 0 && frame >= fl.frame_start && frame <= fl.frame_end;
  if (fl.kind == "jump" && frame == fl.frame_start) {
    est_p_ += fl.jump;
    est_yaw_ += fl.jump_yaw_deg * kDeg;
  }
  Eigen::Isometry3d est = Eigen::Isometry3d::Identity();
  est.linear() = rotZ(est_yaw_) * w_from_o.linear();
  est.translation() = est_p_ + jitter_ * Eigen::Vector3d(n[4], n[5], n[6]);
  if (in_fail && fl.kind == "jump") {  // relocalising: noisy
    est.translation() += 0.05 * Eigen::Vector3d(n[7], n[8], 0.3 * n[9]);
    est.linear() = rotZ(0.01 * n[10]) * est.linear();
  }
  if (in_fail && fl.kind == "frozen") {
    est = held_;
  } else {
    held_ = est;
  }
  Eigen::Isometry3d o_from_a = Eigen::Isometry3d::Identity();
  o_from_a.linear() = opticalFromArkitCamera();
  return a_from_w_ * est * o_from_a;
}

json VioSimulator::describe(double clock_start_s) const {
  json v;
  v["topic"] = "/arkit/pose";
  v["frame_id"] = "arkit_world";
  v["convention"] =
      "pose of the ARKit camera (x right, y up, z backward) in the ARKit world (y up, -z = initial heading, origin = "
      "camera at t = 0); arkit_camera = optical frame with y and z negated";
  const Eigen::Isometry3d w_from_a = a_from_w_.inverse();
  json t;
  t["translation"] = vec3(w_from_a.translation());
  const Eigen::Quaterniond q(w_from_a.linear());
  t["rotation_xyzw"] = json::array({q.x(), q.y(), q.z(), q.w()});
  v["world_from_arkit_world"] = t;
  json d;
  d["model"] =
      "estimate integrates the true frame-to-frame motion: p += Rz(yaw) dp (1 + scale_error) + pos_walk sqrt(ds) N, "
      "yaw += yaw_per_m ds + yaw_walk sqrt(ds) N; orientation = Rz(yaw) R_true; plus jitter";
  d["scale_error"] = scale_error_;
  d["yaw_drift_deg_per_m"] = yaw_per_m_ / kDeg;
  d["yaw_random_walk_deg_per_sqrt_m"] = yaw_walk_ / kDeg;
  d["position_random_walk_m_per_sqrt_m"] = pos_walk_;
  d["jitter_m"] = jitter_;
  v["drift"] = d;
  auto describeFailure = [clock_start_s](const VioFailure& fl) {
    json f;
    f["kind"] = fl.kind;
    if (fl.kind != "none") {
      f["t_start"] = fl.t_start + clock_start_s;
      f["t_end"] = fl.t_end + clock_start_s;
      f["t_start_rel"] = fl.t_start;
      f["t_end_rel"] = fl.t_end;
      f["frame_start"] = fl.frame_start;
      f["frame_end"] = fl.frame_end;
      if (fl.kind == "jump") {
        f["jump_world_m"] = vec3(fl.jump);
        f["jump_yaw_deg"] = fl.jump_yaw_deg;
        f["note"] = "at frame_start the estimate steps by jump (world) and yaw; noisy (5 cm, 0.6 deg) until frame_end; "
                    "the offset stays";
      } else {
        f["note"] = "frames frame_start..frame_end repeat the pose of frame_start - 1; frame_end + 1 jumps back to "
                    "the estimate";
      }
    }
    return f;
  };
  v["failure"] = describeFailure(failure_);
  if (!extra_.empty()) {
    json a = json::array();
    for (const VioFailure& f : extra_) a.push_back(describeFailure(f));
    v["failures"] = a;  // the extra ones (SynthOptions::vio_failures_per_minute), after "failure"
  }
  return v;
}

// --- IMU ---------------------------------------------------------------------------------------------------------------

ImuSimulator::ImuSimulator(uint64_t seed) : rng_(seed, Stream::kImu) {
  accel_bias_ = Eigen::Vector3d(rng_.normal(0, 0.03), rng_.normal(0, 0.03), rng_.normal(0, 0.03));
  gyro_bias_ = Eigen::Vector3d(rng_.normal(0, 0.001), rng_.normal(0, 0.001), rng_.normal(0, 0.001));
}

ImuSample ImuSimulator::truth(const Route& route, double t) const {
  const Eigen::Matrix3d r_w_ca = route.pose(t).linear() * opticalFromArkitCamera();
  ImuSample s;
  s.accel = r_w_ca.transpose() * (route.acceleration(t) + Eigen::Vector3d(0, 0, kGravity));
  s.gyro = r_w_ca.transpose() * route.angularVelocity(t);
  return s;
}

ImuSample ImuSimulator::measure(const Route& route, double t) {
  ImuSample s = truth(route, t);
  double n[6];
  for (double& x : n) x = rng_.normal();
  s.accel += accel_bias_ + accel_noise_ * Eigen::Vector3d(n[0], n[1], n[2]);
  s.gyro += gyro_bias_ + gyro_noise_ * Eigen::Vector3d(n[3], n[4], n[5]);
  return s;
}

json ImuSimulator::describe() const {
  json j;
  j["topic"] = "/imu";
  j["frame_id"] = "imu";
  j["axes"] = "ARKit camera / device axes: x right, y up, z backward (optical frame with y and z negated)";
  j["linear_acceleration"] = "specific force R^T (a + g z_world), m/s^2: at rest +g along the device's up";
  j["gravity_mps2"] = kGravity;
  j["accel_bias_mps2"] = vec3(accel_bias_);
  j["gyro_bias_radps"] = vec3(gyro_bias_);
  j["accel_noise_std_mps2"] = accel_noise_;
  j["gyro_noise_std_radps"] = gyro_noise_;
  j["orientation"] = "not provided (orientation_covariance[0] = -1)";
  return j;
}

// --- GPS ---------------------------------------------------------------------------------------------------------------

namespace {
constexpr double kWgsA = 6378137.0, kWgsE2 = 6.69437999014e-3;
constexpr double kGpsSigmaH = 2.8, kGpsSigmaV = 4.5, kGpsWhiteH = 0.8, kGpsWhiteV = 1.0, kGpsTau = 20.0;
}  // namespace

GpsSimulator::GpsSimulator(uint64_t seed) : rng_(seed, Stream::kGps) { bearing_deg_ = rng_.uniform(0.0, 360.0); }

GeoFix GpsSimulator::toGeodetic(const Eigen::Vector3d& p) const {
  const double b = bearing_deg_ * kDeg;
  const double east = p.x() * std::sin(b) - p.y() * std::cos(b);
  const double north = p.x() * std::cos(b) + p.y() * std::sin(b);
  const double phi = lat0_ * kDeg, s2 = std::sin(phi) * std::sin(phi);
  const double rm = kWgsA * (1.0 - kWgsE2) / std::pow(1.0 - kWgsE2 * s2, 1.5);
  const double rn = kWgsA / std::sqrt(1.0 - kWgsE2 * s2);
  GeoFix f;
  f.latitude = lat0_ + north / rm / kDeg;
  f.longitude = lon0_ + east / (rn * std::cos(phi)) / kDeg;
  f.altitude = alt0_ + p.z();
  return f;
}

GeoFix GpsSimulator::fix(double t, const Eigen::Vector3d& p) {
  double n[6];
  for (double& x : n) x = rng_.normal();
  if (last_t_ < 0.0) {
    gm_e_ = kGpsSigmaH * n[0];
    gm_n_ = kGpsSigmaH * n[1];
    gm_u_ = kGpsSigmaV * n[2];
  } else {
    const double phi = std::exp(-(t - last_t_) / kGpsTau), k = std::sqrt(1.0 - phi * phi);
    gm_e_ = phi * gm_e_ + kGpsSigmaH * k * n[0];
    gm_n_ = phi * gm_n_ + kGpsSigmaH * k * n[1];
    gm_u_ = phi * gm_u_ + kGpsSigmaV * k * n[2];
  }
  last_t_ = t;
  const double e = gm_e_ + kGpsWhiteH * n[3], no = gm_n_ + kGpsWhiteH * n[4], u = gm_u_ + kGpsWhiteV * n[5];
  // The error is in east/north; express it in world axes for toGeodetic.
  const double b = bearing_deg_ * kDeg;
  const Eigen::Vector3d err(e * std::sin(b) + no * std::cos(b), -e * std::cos(b) + no * std::sin(b), u);
  GeoFix f = toGeodetic(p + err);
  f.cov_east = f.cov_north = kGpsSigmaH * kGpsSigmaH + kGpsWhiteH * kGpsWhiteH;
  f.cov_up = kGpsSigmaV * kGpsSigmaV + kGpsWhiteV * kGpsWhiteV;
  return f;
}

json GpsSimulator::describe() const {
  json j;
  j["topic"] = "/gps";
  j["frame_id"] = "gps";
  j["origin"] = {{"latitude_deg", lat0_}, {"longitude_deg", lon0_}, {"altitude_m", alt0_}};
  j["world_x_bearing_deg"] = bearing_deg_;
  j["projection"] =
      "east = x sin(b) - y cos(b), north = x cos(b) + y sin(b) (b = bearing, clockwise from north); lat = lat0 + "
      "north / M, lon = lon0 + east / (N cos lat0) with the WGS84 radii M, N at lat0; alt = alt0 + z";
  j["error"] = {{"model", "first-order Gauss-Markov per axis + white"},
                {"horizontal_sigma_m", kGpsSigmaH},
                {"vertical_sigma_m", kGpsSigmaV},
                {"time_constant_s", kGpsTau},
                {"horizontal_white_m", kGpsWhiteH},
                {"vertical_white_m", kGpsWhiteV}};
  j["position_covariance_type"] = 2;
  return j;
}

// --- Audio -------------------------------------------------------------------------------------------------------------

AudioSynth::AudioSynth(uint64_t seed, int sample_rate) : rng_(seed, Stream::kAudio), rate_(sample_rate) {}

void AudioSynth::generate(const Route& route, double t0, int n, std::vector<int16_t>* out) {
  const double t1 = t0 + static_cast<double>(n) / rate_;
  while (car_times_.empty() || car_times_.back() < t1 + 10.0) {
    car_times_.push_back((car_times_.empty() ? -5.0 : car_times_.back()) + rng_.uniform(3.0, 9.0));
  }
  while (car_times_.size() > 2 && car_times_[1] < t0 - 10.0) car_times_.erase(car_times_.begin());
  // Waiting at a crossing during this packet?
  const Stop* wait = nullptr;
  for (const Stop& s : route.stops()) {
    if (s.reason == "crossing_wait" && s.t_end > t0 && s.t_start < t1) wait = &s;
  }
  const double step_len = 0.62;
  for (int i = 0; i < n; ++i) {
    const double t = t0 + static_cast<double>(i) / rate_;
    const double w = rng_.normal(), w2 = rng_.uniform() - 0.5;
    lp1_ += 0.02 * (w - lp1_);
    lp2_ += 0.02 * (lp1_ - lp2_);
    double env = 0.3;
    for (double tc : car_times_) {
      const double x = (t - tc) / 1.5;
      if (std::abs(x) < 4.0) env += 1.2 * std::exp(-x * x);
    }
    const double traffic = 0.5 * lp2_ * env;
    hp_ = 0.95 * (hp_ + w2 - hp_prev_in_);
    hp_prev_in_ = w2;
    const double v = route.speed(t);
    const double roll = 0.05 * v * hp_;
    double foot = 0.0;
    if (v > 0.05) {
      const double k = std::floor(route.distance(t) / step_len);
      if (k != last_step_) {
        last_step_ = k;
        step_start_ = t;
      }
    }
    const double ds = t - step_start_;
    if (ds >= 0.0 && ds < 0.12) foot = 0.18 * std::exp(-ds / 0.025) * std::sin(2.0 * M_PI * 85.0 * ds);
    double tick = 0.0;
    if (wait && t >= wait->t_start && t < wait->t_end) {
      const double ph = std::fmod(t - wait->t_start, 1.0);
      if (ph < 0.03) tick = 0.12 * std::sin(2.0 * M_PI * 880.0 * ph) * (1.0 - ph / 0.03);
    }
    const double x = std::clamp((traffic + roll + foot + tick) * 32767.0, -32768.0, 32767.0);
    out->push_back(static_cast<int16_t>(std::lround(x)));
  }
}

}  // namespace synth
}  // namespace uni_nav
