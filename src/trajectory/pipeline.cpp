#include "uni_nav/trajectory/pipeline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <sstream>

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;

namespace {

constexpr double kDeg = M_PI / 180.0;

double seconds(uint64_t ns) { return static_cast<double>(ns) * 1e-9; }

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), f, a, b, c);
  return buf;
}

void append(std::vector<std::string>* to, const std::vector<std::string>& from) {
  to->insert(to->end(), from.begin(), from.end());
}

// --- The option table: one place for names, values, parsing and the report. ----------------------------------------

struct OptionRef {
  std::string name;
  double* d = nullptr;
  int* i = nullptr;
  bool* b = nullptr;
  std::string* s = nullptr;
};

std::vector<OptionRef> optionTable(RecoveryOptions* o) {
  std::vector<OptionRef> t;
  auto D = [&](const char* n, double* p) { t.push_back(OptionRef{n, p, nullptr, nullptr, nullptr}); };
  auto I = [&](const char* n, int* p) { t.push_back(OptionRef{n, nullptr, p, nullptr, nullptr}); };
  auto B = [&](const char* n, bool* p) { t.push_back(OptionRef{n, nullptr, nullptr, p, nullptr}); };
  auto S = [&](const char* n, std::string* p) { t.push_back(OptionRef{n, nullptr, nullptr, nullptr, p}); };
  D("selection.rate_hz", &o->selection.rate_hz);
  D("selection.pair_tolerance_s", &o->selection.pair_tolerance_s);
  D("selection.max_frame_gap_s", &o->selection.max_frame_gap_s);
  I("windows.window_frames", &o->windows.window_frames);
  I("windows.overlap_frames", &o->windows.overlap_frames);
  I("windows.min_window_frames", &o->windows.min_window_frames);
  D("chain.max_join_rms_relative", &o->chain.max_join_rms_relative);
  D("chain.max_join_rotation_deg", &o->chain.max_join_rotation_deg);
  D("chain.motion_floor_depth", &o->chain.motion_floor_depth);
  D("chain.motion_floor_m", &o->chain.motion_floor_m);
  D("chain.stationary_depth", &o->chain.stationary_depth);
  D("chain.stationary_m", &o->chain.stationary_m);
  D("chain.collinear_ratio", &o->chain.collinear_ratio);
  B("chain.fix_metric_scale", &o->chain.fix_metric_scale);
  I("chain.min_join_frames", &o->chain.min_join_frames);
  D("anchor.near_range_m", &o->anchor.near_range_m);
  D("anchor.saturation_m", &o->anchor.saturation_m);
  I("anchor.min_confidence", &o->anchor.min_confidence);
  D("anchor.min_prediction_confidence", &o->anchor.min_prediction_confidence);
  I("anchor.min_valid_pixels", &o->anchor.min_valid_pixels);
  D("anchor.min_valid_fraction", &o->anchor.min_valid_fraction);
  I("anchor.min_supported_frames", &o->anchor.min_supported_frames);
  D("anchor.min_supported_fraction", &o->anchor.min_supported_fraction);
  I("anchor.support_gap_frames", &o->anchor.support_gap_frames);
  D("anchor.metric_tolerance", &o->anchor.metric_tolerance);
  I("segments.min_frames", &o->segments.min_frames);
  S("gauge.gravity", &o->gauge.gravity);
  I("gauge.min_gravity_frames", &o->gauge.min_gravity_frames);
  D("gauge.gravity_outlier_deg", &o->gauge.gravity_outlier_deg);
  D("vio_check.max_speed_mps", &o->vio_check.max_speed_mps);
  D("vio_check.max_vertical_speed_mps", &o->vio_check.max_vertical_speed_mps);
  D("vio_check.max_accel_mps2", &o->vio_check.max_accel_mps2);
  D("vio_check.max_jump_m", &o->vio_check.max_jump_m);
  D("vio_check.jump_factor", &o->vio_check.jump_factor);
  D("vio_check.max_rotation_rate_dps", &o->vio_check.max_rotation_rate_dps);
  I("vio_check.frozen_frames", &o->vio_check.frozen_frames);
  D("vio_check.frozen_epsilon_m", &o->vio_check.frozen_epsilon_m);
  return t;
}

}  // namespace

// --- Options --------------------------------------------------------------------------------------------------------

std::vector<std::string> ChainOptions::validate() const {
  std::vector<std::string> p;
  if (!(max_join_rms_relative >= 0.0 && max_join_rms_relative <= 10.0))
    p.push_back("chain.max_join_rms_relative must be in [0, 10]");
  if (!(max_join_rotation_deg > 0.0 && max_join_rotation_deg <= 180.0))
    p.push_back("chain.max_join_rotation_deg must be in (0, 180]");
  if (!(motion_floor_depth >= 0.0) || !std::isfinite(motion_floor_depth)) p.push_back("chain.motion_floor_depth must be >= 0");
  if (!(motion_floor_m >= 0.0) || !std::isfinite(motion_floor_m)) p.push_back("chain.motion_floor_m must be >= 0");
  if (!(stationary_depth >= 0.0) || !std::isfinite(stationary_depth)) p.push_back("chain.stationary_depth must be >= 0");
  if (!(stationary_m >= 0.0) || !std::isfinite(stationary_m)) p.push_back("chain.stationary_m must be >= 0");
  if (!(collinear_ratio >= 0.0 && collinear_ratio <= 1.0)) p.push_back("chain.collinear_ratio must be in [0, 1]");
  if (min_join_frames < 2) p.push_back("chain.min_join_frames must be >= 2");
  return p;
}

std::vector<std::string> SegmentOptions::validate() const {
  std::vector<std::string> p;
  if (min_frames < 1) p.push_back("segments.min_frames must be >= 1");
  return p;
}

std::vector<std::string> GaugeOptions::validate() const {
  std::vector<std::string> p;
  if (gravity != "auto" && gravity != "vio" && gravity != "imu" && gravity != "camera")
    p.push_back("gauge.gravity must be auto, vio, imu or camera (not '" + gravity + "')");
  if (min_gravity_frames < 1) p.push_back("gauge.min_gravity_frames must be >= 1");
  if (!(gravity_outlier_deg > 0.0 && gravity_outlier_deg <= 180.0)) p.push_back("gauge.gravity_outlier_deg must be in (0, 180]");
  return p;
}

std::vector<std::string> RecoveryOptions::validate() const {
  std::vector<std::string> p;
  append(&p, selection.validate());
  append(&p, windows.validate());
  append(&p, chain.validate());
  append(&p, anchor.validate());
  append(&p, segments.validate());
  append(&p, gauge.validate());
  append(&p, vio_check.validate());
  if (chain.min_join_frames > windows.overlap_frames)
    p.push_back("chain.min_join_frames must not exceed windows.overlap_frames");
  return p;
}

json RecoveryOptions::toJson() const {
  json j = json::object();
  for (const OptionRef& r : optionTable(const_cast<RecoveryOptions*>(this))) {
    if (r.d) j[r.name] = *r.d;
    if (r.i) j[r.name] = *r.i;
    if (r.b) j[r.name] = *r.b;
    if (r.s) j[r.name] = *r.s;
  }
  return j;
}

std::vector<std::string> RecoveryOptions::names() {
  RecoveryOptions o;
  std::vector<std::string> n;
  for (const OptionRef& r : optionTable(&o)) n.push_back(r.name);
  return n;
}

bool RecoveryOptions::set(const std::string& name, const std::string& value, std::string* error) {
  for (const OptionRef& r : optionTable(this)) {
    if (r.name != name) continue;
    char* end = nullptr;
    if (r.d) {
      const double v = std::strtod(value.c_str(), &end);
      if (value.empty() || *end != '\0') {
        *error = name + " needs a number, not '" + value + "'";
        return false;
      }
      *r.d = v;
    } else if (r.i) {
      const long v = std::strtol(value.c_str(), &end, 10);
      if (value.empty() || *end != '\0' || v < -1000000000L || v > 1000000000L) {
        *error = name + " needs an integer, not '" + value + "'";
        return false;
      }
      *r.i = static_cast<int>(v);
    } else if (r.b) {
      if (value == "true" || value == "1") {
        *r.b = true;
      } else if (value == "false" || value == "0") {
        *r.b = false;
      } else {
        *error = name + " needs true or false, not '" + value + "'";
        return false;
      }
    } else {
      *r.s = value;
    }
    return true;
  }
  *error = "unknown option '" + name + "' (known: selection.*, windows.*, chain.*, anchor.*, segments.*, gauge.*, "
           "vio_check.*; see docs/trajectory-recovery.md)";
  return false;
}

json Segment::toJson() const {
  json j;
  j["index"] = index;
  j["accepted"] = accepted;
  j["reason"] = reason;
  j["t_start"] = seconds(t_start_ns);
  j["t_end"] = seconds(t_end_ns);
  j["first_frame"] = first_frame;
  j["last_frame"] = last_frame;
  j["frames"] = frames;
  j["posed_frames"] = posed_frames;
  j["windows"] = windows;
  if (scale > 0.0) {
    j["scale"] = scale;
  } else {
    j["scale"] = nullptr;
  }
  j["supported_frames"] = supported_frames;
  j["support_fraction"] = frames > 0 ? static_cast<double>(supported_frames) / frames : 0.0;
  j["end"] = end;
  if (accepted) {
    j["gravity"] = {{"source", gravity_source}, {"frames", gravity_frames}, {"spread_deg", gravity_spread_deg}};
  }
  return j;
}

// --- The pipeline ---------------------------------------------------------------------------------------------------

namespace {

// One frame of the open segment, in the chain's gauge and unit.
struct ChainFrame {
  int64_t index = 0;
  uint64_t stamp_ns = 0;
  int64_t window = 0;
  bool valid = false;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // chain_from_camera rotation
  Eigen::Vector3d C = Eigen::Vector3d::Zero();      // camera centre in the chain
  FrameSupport support;                             // ratio in the chain's unit
  bool has_vio = false;
  Eigen::Matrix3d vio_R = Eigen::Matrix3d::Identity();
  bool imu_at_rest = false;
  Eigen::Vector3d imu_up = Eigen::Vector3d::Zero();
};

// What the next join needs of the previous window: its frames shared with the next window, in the chain.
struct TailFrame {
  bool valid = false;
  Eigen::Matrix3d R;
  Eigen::Vector3d C;
  cv::Mat depth;       // the window's own unit
  double median_depth = 0;  // chain unit (0: none)
};
struct Tail {
  int64_t window = -1;
  double scale = 1.0;  // chain units per window unit (depth * scale = chain depth)
  bool metric = false;
  std::map<int64_t, TailFrame> frames;
};

struct JoinResult {
  bool accepted = false;
  std::string method, reason;
  Sim3 T;
  int frames = 0;
  double rms = 0, rms_relative = 0, rotation_rms_deg = 0, motion = 0, floor = 0, median_depth = 0;
};

double medianDepth(const cv::Mat& d) {
  if (d.empty() || d.type() != CV_32FC1) return 0.0;
  std::vector<float> v;
  v.reserve(static_cast<size_t>(d.total() / 4 + 1));
  const int step = d.total() > 20000 ? 2 : 1;
  for (int r = 0; r < d.rows; r += step) {
    const float* p = d.ptr<float>(r);
    for (int c = 0; c < d.cols; c += step)
      if (p[c] > 0.0f && std::isfinite(p[c])) v.push_back(p[c]);
  }
  const double m = median(std::move(v));
  return std::isfinite(m) ? m : 0.0;
}

// Median over pixels valid in both of a / b (same size), or NaN.
double depthRatio(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty() || a.size() != b.size() || a.type() != CV_32FC1 || b.type() != CV_32FC1)
    return std::numeric_limits<double>::quiet_NaN();
  std::vector<float> r;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    for (int x = 0; x < a.cols; ++x)
      if (pa[x] > 0.0f && pb[x] > 0.0f && std::isfinite(pa[x]) && std::isfinite(pb[x])) r.push_back(pa[x] / pb[x]);
  }
  if (r.size() < 10) return std::numeric_limits<double>::quiet_NaN();
  return median(std::move(r));
}

Eigen::Matrix3d slerp(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b, double w) {
  const Eigen::Quaterniond qa(a), qb(b);
  return qa.slerp(w, qb).normalized().toRotationMatrix();
}

}  // namespace

struct Recovery::Impl {
  RecoveryOptions o;
  WindowEstimator* estimator;
  SegmentSink sink;
  Recovery* self = nullptr;

  // The open segment.
  bool open = false;
  bool open_metric = false;
  std::vector<ChainFrame> frames;
  std::vector<int64_t> seg_windows;
  int64_t last_assigned = -1;  // the last frame index given to a candidate segment
  std::unique_ptr<Tail> tail;
  // Frames of failed windows not yet in a candidate segment.
  std::vector<std::pair<int64_t, uint64_t>> failed_frames;
  std::set<int64_t> failed_windows;
  std::vector<std::string> failed_reasons;

  int next_candidate = 0;
  int windows_ok = 0, windows_failed = 0, joins_accepted = 0, joins_rejected = 0;
  std::map<std::string, int> join_methods;
  int vio_chunks = 0, vio_implausible = 0;
  std::map<std::string, int> vio_failures;

  Status emit(Segment* s, json* entry) {
    s->index = next_candidate++;
    *entry = s->toJson();
    return sink ? sink(*s) : Status::ok();
  }

  // The frames of failed windows before `before_index` as one rejected candidate; later ones are covered by the
  // window that starts there.
  Status emitFailed(int64_t before_index) {
    if (failed_frames.empty()) return Status::ok();
    Segment s;
    for (const auto& f : failed_frames) {
      if (f.first >= before_index) break;
      if (s.frames == 0) {
        s.first_frame = f.first;
        s.t_start_ns = f.second;
      }
      s.last_frame = f.first;
      s.t_end_ns = f.second;
      ++s.frames;
      last_assigned = std::max(last_assigned, f.first);
    }
    failed_frames.clear();
    std::string reasons;
    for (const auto& r : failed_reasons) reasons += (reasons.empty() ? "" : "; ") + r;
    failed_reasons.clear();
    s.windows.assign(failed_windows.begin(), failed_windows.end());
    failed_windows.clear();
    if (s.frames == 0) return Status::ok();
    s.accepted = false;
    s.reason = "estimator_failed: " + reasons;
    s.end = "estimator_failed";
    json e;
    Status st = emit(&s, &e);
    self->segments_.push_back(e);
    return st;
  }

  // Up vector (against gravity) in the chain from frames [a, b], or false.
  bool gravity(size_t a, size_t b, Segment* s, Eigen::Vector3d* up) {
    std::vector<std::string> order;
    if (o.gauge.gravity == "auto") {
      order = {"vio", "imu", "camera"};
    } else {
      order = {o.gauge.gravity};
    }
    for (const std::string& src : order) {
      std::vector<Eigen::Vector3d> u;
      for (size_t i = a; i <= b; ++i) {
        const ChainFrame& f = frames[i];
        if (!f.valid) continue;
        if (src == "vio" && f.has_vio) u.push_back(f.R * (f.vio_R.transpose() * Eigen::Vector3d::UnitZ()));
        if (src == "imu" && f.imu_at_rest) u.push_back(f.R * f.imu_up);
        if (src == "camera" && u.empty()) u.push_back(f.R * Eigen::Vector3d(0.0, -1.0, 0.0));
      }
      const size_t need = src == "camera" ? 1 : static_cast<size_t>(o.gauge.min_gravity_frames);
      if (u.size() < need) continue;
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (const auto& v : u) m += v;
      if (!(m.norm() > 0.0)) continue;
      m.normalize();
      // Drop outliers once and average again.
      Eigen::Vector3d m2 = Eigen::Vector3d::Zero();
      int n2 = 0;
      for (const auto& v : u) {
        if (std::acos(std::clamp(v.normalized().dot(m), -1.0, 1.0)) <= o.gauge.gravity_outlier_deg * kDeg) {
          m2 += v;
          ++n2;
        }
      }
      if (n2 >= static_cast<int>(need) && m2.norm() > 0.0) m = m2.normalized();
      double sq = 0.0;
      for (const auto& v : u) {
        const double ang = std::acos(std::clamp(v.normalized().dot(m), -1.0, 1.0));
        sq += ang * ang;
      }
      s->gravity_source = src;
      s->gravity_frames = static_cast<int>(u.size());
      s->gravity_spread_deg = std::sqrt(sq / static_cast<double>(u.size())) / kDeg;
      *up = m;
      return true;
    }
    return false;
  }

  Status candidate(size_t a, size_t b, bool gap, const std::string& end) {
    Segment s;
    s.first_frame = frames[a].index;
    s.last_frame = frames[b].index;
    s.t_start_ns = frames[a].stamp_ns;
    s.t_end_ns = frames[b].stamp_ns;
    s.frames = static_cast<int>(b - a + 1);
    s.end = end;
    std::set<int64_t> wins;
    std::vector<double> ratios;
    int near = 0, saturated = 0, invalid = 0, lowconf = 0, nolidar = 0, predicted = 0;
    for (size_t i = a; i <= b; ++i) {
      const ChainFrame& f = frames[i];
      wins.insert(f.window);
      if (f.valid) ++s.posed_frames;
      if (f.valid && f.support.supported) {
        ++s.supported_frames;
        ratios.push_back(f.support.ratio);
      }
      near += f.support.near;
      saturated += f.support.saturated;
      invalid += f.support.invalid;
      lowconf += f.support.low_confidence;
      predicted += f.support.predicted_pixels;
      if (f.support.predicted_pixels == 0) ++nolidar;
    }
    s.windows.assign(wins.begin(), wins.end());
    auto why = [&]() {
      // The dominant exclusion among the predicted pixels of these frames.
      std::vector<std::pair<int, std::string>> k = {{near, "near-range (occluded lens?)"},
                                                    {saturated, "saturated / far (sky, open space)"},
                                                    {invalid, "invalid LiDAR"},
                                                    {lowconf, "low confidence"}};
      std::sort(k.begin(), k.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
      std::string t;
      if (predicted > 0 && k[0].first > 0) {
        t = fmt("; %.0f%% of the pixels ", 100.0 * k[0].first / predicted) + k[0].second;
      }
      if (nolidar > 0) t += "; " + std::to_string(nolidar) + " frames without LiDAR or depth";
      return t;
    };
    const double dur = seconds(s.t_end_ns) - seconds(s.t_start_ns);
    if (gap) {
      s.reason = "no_metric_support: " + std::to_string(s.frames) + fmt(" frames (%.1f s) in a row", dur) +
                 " without LiDAR support" + (a == 0 || b + 1 == frames.size() ? " at an end of a chain" : "") + why();
    } else if (s.posed_frames < o.segments.min_frames) {
      s.reason = "too_short: " + std::to_string(s.posed_frames) + " frames with poses (minimum " +
                 std::to_string(o.segments.min_frames) + ")";
    } else if (s.supported_frames < o.anchor.min_supported_frames ||
               s.supported_frames < o.anchor.min_supported_fraction * s.frames) {
      s.reason = "no_metric_support: " + std::to_string(s.supported_frames) + " of " + std::to_string(s.frames) +
                 " frames supported (minimum " + std::to_string(o.anchor.min_supported_frames) +
                 fmt(" and %.0f%%)", 100.0 * o.anchor.min_supported_fraction) + why();
    } else {
      s.scale = median(ratios);
      if (open_metric && std::fabs(s.scale - 1.0) > o.anchor.metric_tolerance) {
        s.reason = fmt("metric_mismatch: the anchor scale %.4f of a metric backend differs from 1 by more than %.0f%%",
                       s.scale, 100.0 * o.anchor.metric_tolerance);
      } else {
        Eigen::Vector3d up;
        if (!gravity(a, b, &s, &up)) {
          s.reason = "no_gravity: no " + o.gauge.gravity + " gravity estimate (gauge.gravity)";
        } else {
          s.accepted = true;
        }
        if (s.accepted) {
          size_t first = a;
          while (!frames[first].valid) ++first;
          const ChainFrame& f0 = frames[first];
          Eigen::Vector3d d = f0.R * Eigen::Vector3d::UnitZ();
          Eigen::Vector3d dh = d - d.dot(up) * up;
          if (dh.norm() < 0.1) {  // looking up or down: the camera's up instead
            d = f0.R * Eigen::Vector3d(0.0, -1.0, 0.0);
            dh = d - d.dot(up) * up;
          }
          if (dh.norm() < 1e-6) dh = up.unitOrthogonal();
          const Eigen::Vector3d x = dh.normalized(), z = up, y = z.cross(x);
          Eigen::Matrix3d G;
          G.row(0) = x.transpose();
          G.row(1) = y.transpose();
          G.row(2) = z.transpose();
          for (size_t i = a; i <= b; ++i) {
            const ChainFrame& f = frames[i];
            if (!f.valid) continue;
            SegmentPose p;
            p.stamp_ns = f.stamp_ns;
            p.frame = f.index;
            p.world_from_camera.linear() = G * f.R;
            p.world_from_camera.translation() = s.scale * (G * (f.C - f0.C));
            s.poses.push_back(p);
          }
        }
      }
    }
    json e;
    Status st = emit(&s, &e);
    self->segments_.push_back(e);
    return st;
  }

  Status closeSegment(const std::string& end) {
    if (!open) return Status::ok();
    open = false;
    tail.reset();
    // Split at runs of unsupported frames of at least support_gap_frames (runs closer than that are one run), and
    // at the unsupported frames the segment starts or ends with: a segment starts and ends at supported frames.
    const size_t n = frames.size();
    const size_t gap = static_cast<size_t>(o.anchor.support_gap_frames);
    auto ok = [&](size_t i) { return frames[i].valid && frames[i].support.supported; };
    std::vector<std::pair<size_t, size_t>> runs;  // [a, b)
    for (size_t i = 0; i < n;) {
      if (ok(i)) {
        ++i;
        continue;
      }
      size_t j = i;
      while (j < n && !ok(j)) ++j;
      if (j - i >= gap || i == 0 || j == n) {
        if (!runs.empty() && i - runs.back().second < gap) {
          runs.back().second = j;
        } else {
          runs.emplace_back(i, j);
        }
      }
      i = j;
    }
    size_t start = 0;
    Status st;
    for (const auto& r : runs) {
      if (r.first > start && !(st = candidate(start, r.first - 1, false, "support_gap"))) return st;
      if (!(st = candidate(r.first, r.second - 1, true, r.second == n ? end : "support_gap"))) return st;
      start = r.second;
    }
    if (start < n && !(st = candidate(start, n - 1, false, end))) return st;
    frames.clear();
    seg_windows.clear();
    return Status::ok();
  }

  JoinResult join(const Tail& t, const Window& w, const std::vector<Eigen::Matrix3d>& R,
                  const std::vector<Eigen::Vector3d>& C, const WindowEstimate& e) {
    JoinResult r;
    const bool fixed = e.metric && t.metric && o.chain.fix_metric_scale;
    std::vector<int> idx;
    for (int i = 0; i < w.overlap && i < static_cast<int>(w.frames.size()); ++i) {
      auto it = t.frames.find(w.frames[i].index);
      if (it != t.frames.end() && it->second.valid && e.pose_valid[i]) idx.push_back(i);
    }
    r.frames = static_cast<int>(idx.size());
    if (r.frames < o.chain.min_join_frames) {
      r.method = "none";
      r.reason = "join_rejected: " + std::to_string(r.frames) + " overlap frames with poses in both windows (minimum " +
                 std::to_string(o.chain.min_join_frames) + ")";
      return r;
    }
    Eigen::Matrix3Xd src(3, r.frames), dst(3, r.frames);
    std::vector<Eigen::Matrix3d> rel;
    std::vector<double> depths, ratios;
    for (int k = 0; k < r.frames; ++k) {
      const int i = idx[k];
      const TailFrame& tf = t.frames.at(w.frames[i].index);
      src.col(k) = C[i];
      dst.col(k) = tf.C;
      rel.push_back(tf.R * R[i].transpose());
      if (tf.median_depth > 0.0) depths.push_back(tf.median_depth);
      if (!fixed && i < static_cast<int>(e.depth.size())) {
        double q = depthRatio(tf.depth, e.depth[i]);
        if (!std::isfinite(q)) {
          const double a = medianDepth(tf.depth), b = medianDepth(e.depth[i]);
          if (a > 0.0 && b > 0.0) q = a / b;
        }
        if (std::isfinite(q) && q > 0.0) ratios.push_back(q * t.scale);
      }
    }
    for (int k = 1; k < r.frames; ++k) r.motion += (dst.col(k) - dst.col(k - 1)).norm();
    r.median_depth = depths.empty() ? 0.0 : median(depths);
    const bool has_depth = r.median_depth > 0.0;
    const bool metric = e.metric && t.metric;
    r.floor = has_depth ? o.chain.motion_floor_depth * r.median_depth : (metric ? o.chain.motion_floor_m : 0.0);
    const double stationary = has_depth ? o.chain.stationary_depth * r.median_depth : (metric ? o.chain.stationary_m : 0.0);
    const Eigen::Vector3d spread = pointSpread(dst);
    const Eigen::Matrix3d Rrot = meanRotation(rel);
    const Eigen::Vector3d ms = src.rowwise().mean(), md = dst.rowwise().mean();
    Sim3 T;
    if (spread(0) <= stationary) {
      r.method = "stationary";
      T.R = Rrot;
      if (!fixed) {
        if (ratios.empty()) {
          r.reason = "join_rejected: stationary overlap and no depth in both windows: the relative scale is not observable";
          return r;
        }
        T.s = median(ratios);
      }
    } else if (spread(1) < o.chain.collinear_ratio * spread(0)) {
      r.method = "collinear";
      T.R = Rrot;
      if (!fixed) {
        double num = 0.0, den = 0.0;
        for (int k = 0; k < r.frames; ++k) {
          const Eigen::Vector3d p = T.R * (src.col(k) - ms);
          num += (dst.col(k) - md).dot(p);
          den += p.squaredNorm();
        }
        T.s = den > 0.0 ? num / den : 0.0;
      }
    } else {
      r.method = "umeyama";
      if (!alignPoints(src, dst, !fixed, &T)) {
        r.reason = "join_rejected: the Umeyama alignment of the overlap is degenerate";
        return r;
      }
    }
    if (!(T.s > 0.0) || !std::isfinite(T.s)) {
      r.reason = fmt("join_rejected: relative scale %.4g is not positive (", T.s) + r.method + ")";
      return r;
    }
    T.t = md - T.s * (T.R * ms);  // the least-squares translation (also Umeyama's)
    r.T = T;
    r.rms = alignmentRms(src, dst, T);
    double rot_sq = 0.0;
    for (int k = 0; k < r.frames; ++k) {
      const double ang = rotationAngle((T.R * R[idx[k]]).transpose() * t.frames.at(w.frames[idx[k]].index).R);
      rot_sq += ang * ang;
    }
    r.rotation_rms_deg = std::sqrt(rot_sq / r.frames) / kDeg;
    const double denom = std::max(r.motion, r.floor);
    r.rms_relative = denom > 0.0 ? r.rms / denom : (r.rms > 0.0 ? std::numeric_limits<double>::infinity() : 0.0);
    if (r.rms_relative > o.chain.max_join_rms_relative) {
      r.reason = fmt("join_rejected: overlap RMS %.4g is %.3f of the motion (maximum %.3f)", r.rms, r.rms_relative,
                     o.chain.max_join_rms_relative);
      return r;
    }
    if (r.rotation_rms_deg > o.chain.max_join_rotation_deg) {
      r.reason = fmt("join_rejected: overlap orientations disagree by %.2f deg RMS (maximum %.2f)", r.rotation_rms_deg,
                     o.chain.max_join_rotation_deg);
      return r;
    }
    r.accepted = true;
    return r;
  }

  Status checkEstimate(const Window& w, const WindowEstimate& e) {
    const size_t n = w.frames.size();
    if (e.camera_from_world.size() != n || e.pose_valid.size() != n)
      return Status(StatusCode::kInvalidArgument, "the estimate has " + std::to_string(e.camera_from_world.size()) +
                                                      " poses for " + std::to_string(n) + " frames");
    if (!e.depth.empty() && (e.depth.size() != n || e.depth_K.size() != n))
      return Status(StatusCode::kInvalidArgument, "the estimate's depth maps or their intrinsics do not match the frames");
    if (!e.depth_confidence.empty() && e.depth_confidence.size() != n)
      return Status(StatusCode::kInvalidArgument, "the estimate's depth confidence does not match the frames");
    int valid = 0;
    for (size_t i = 0; i < n; ++i) {
      if (!e.pose_valid[i]) continue;
      const Eigen::Matrix4d m = e.camera_from_world[i].matrix();
      const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
      if (!m.allFinite() || (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0.0)
        return Status(StatusCode::kInvalidArgument, "pose " + std::to_string(i) + " is not a finite rigid transform");
      ++valid;
    }
    if (valid < std::min<int>(o.chain.min_join_frames, static_cast<int>(n)))
      return Status(StatusCode::kUnsupported, "only " + std::to_string(valid) + " frames with poses");
    return Status::ok();
  }

  Status addWindow(const Window& w) {
    json wj;
    wj["index"] = w.index;
    wj["first_frame"] = w.frames.front().index;
    wj["last_frame"] = w.frames.back().index;
    wj["t_start"] = seconds(w.frames.front().stamp_ns);
    wj["t_end"] = seconds(w.frames.back().stamp_ns);
    wj["frames"] = w.frames.size();
    wj["overlap"] = w.overlap;
    // The phone's VIO over this chunk, whatever the backend.
    const VioCheck vc = checkVio(w.frames, o.vio_check);
    if (vc.checked) {
      ++vio_chunks;
      if (!vc.plausible) {
        ++vio_implausible;
        for (const auto& f : vc.failures) ++vio_failures[f];
      }
      wj["vio"] = {{"plausible", vc.plausible}, {"reason", vc.reason}};
    }
    WindowEstimate e;
    Status st = estimator->estimate(w.frames, w.index, &e);
    if (st) st = checkEstimate(w, e);
    json diag = json::object();
    for (const auto& kv : e.diagnostics) diag[kv.first] = kv.second;
    if (!st) {
      ++windows_failed;
      wj["status"] = "failed";
      const std::string why = st.message;
      wj["reason"] = "estimator_failed: " + why;
      wj["diagnostics"] = diag;
      self->windows_.push_back(wj);
      if (!(st = closeSegment("estimator_failed"))) return st;
      failed_reasons.push_back("window " + std::to_string(w.index) + ": " + why);
      failed_windows.insert(w.index);
      for (const Frame& f : w.frames) {
        if (f.index > last_assigned &&
            (failed_frames.empty() || f.index > failed_frames.back().first))
          failed_frames.emplace_back(f.index, f.stamp_ns);
      }
      return Status::ok();
    }
    ++windows_ok;
    const size_t n = w.frames.size();
    std::vector<Eigen::Matrix3d> R(n);
    std::vector<Eigen::Vector3d> C(n);
    std::vector<FrameSupport> sup(n);
    std::vector<double> med(n, 0.0);
    int supported = 0;
    for (size_t i = 0; i < n; ++i) {
      R[i] = e.camera_from_world[i].linear().transpose();
      C[i] = cameraCentre(e.camera_from_world[i]);
      if (!e.depth.empty() && !e.depth[i].empty()) {
        const Frame& f = w.frames[i];
        const cv::Mat pc = e.depth_confidence.empty() ? cv::Mat() : e.depth_confidence[i];
        if (f.hasLidar()) {
          sup[i] = frameSupport(f.lidar_depth, f.lidar_confidence, f.lidar_K, e.depth[i], e.depth_K[i], pc, o.anchor);
        }
        med[i] = medianDepth(e.depth[i]);
      }
      if (sup[i].supported && e.pose_valid[i]) ++supported;
    }
    // Join to the chain.
    Sim3 T;
    bool joined = false;
    std::string break_reason = "end";
    if (open && tail && w.overlap > 0 && tail->window == w.index - 1) {
      const JoinResult j = join(*tail, w, R, C, e);
      json jj;
      jj["frames"] = j.frames;
      jj["method"] = j.method;
      jj["rms"] = j.rms;
      jj["rms_relative"] = std::isfinite(j.rms_relative) ? json(j.rms_relative) : json(nullptr);
      jj["rotation_rms_deg"] = j.rotation_rms_deg;
      jj["motion"] = j.motion;
      jj["floor"] = j.floor;
      jj["accepted"] = j.accepted;
      if (!j.accepted) jj["reason"] = j.reason;
      wj["join"] = jj;
      ++join_methods[j.method.empty() ? "none" : j.method];
      if (j.accepted) {
        ++joins_accepted;
        joined = true;
        T = j.T;
      } else {
        ++joins_rejected;
        break_reason = "join_rejected";
      }
    } else if (open && w.overlap == 0) {
      break_reason = "break";
    }
    if (!joined) {
      Status cs = closeSegment(break_reason);
      if (!cs) return cs;
      if (!(cs = emitFailed(w.frames.front().index))) return cs;
      open = true;
      open_metric = e.metric;
      frames.clear();
      seg_windows.clear();
    }
    wj["relative_scale"] = T.s;
    wj["metric"] = e.metric;
    // Into the chain.
    const int ov = w.overlap;
    for (size_t i = 0; i < n; ++i) {
      const Frame& f = w.frames[i];
      ChainFrame c;
      c.index = f.index;
      c.stamp_ns = f.stamp_ns;
      c.window = w.index;
      c.valid = e.pose_valid[i];
      if (c.valid) {
        c.R = T.R * R[i];
        c.C = T.apply(C[i]);
      }
      c.support = sup[i];
      if (c.support.supported) c.support.ratio = sup[i].ratio / T.s;
      c.has_vio = f.has_vio;
      c.vio_R = f.vio_world_from_camera.linear();
      c.imu_at_rest = f.imu_at_rest;
      c.imu_up = f.imu_up_camera;
      if (f.index <= last_assigned) {
        if (!joined) continue;
        // An overlap frame of this segment: blend towards this window across the overlap.
        auto it = std::find_if(frames.rbegin(), frames.rend(), [&](const ChainFrame& x) { return x.index == f.index; });
        if (it == frames.rend()) continue;
        const double wgt = (static_cast<double>(i) + 1.0) / (ov + 1.0);
        if (!it->valid && c.valid) {
          *it = c;
        } else if (it->valid && c.valid) {
          it->C = (1.0 - wgt) * it->C + wgt * c.C;
          it->R = slerp(it->R, c.R, wgt);
          if (wgt >= 0.5) {
            it->support = c.support;
            it->window = w.index;
          }
        }
        continue;
      }
      frames.push_back(c);
      last_assigned = f.index;
    }
    seg_windows.push_back(w.index);
    // What the next window's join needs.
    tail = std::make_unique<Tail>();
    tail->window = w.index;
    tail->scale = T.s;
    tail->metric = e.metric;
    const int64_t next_first = w.frames.front().index + o.windows.stride();
    for (size_t i = 0; i < n; ++i) {
      if (w.frames[i].index < next_first) continue;
      TailFrame tf;
      tf.valid = e.pose_valid[i];
      tf.R = T.R * R[i];
      tf.C = T.apply(C[i]);
      if (!e.depth.empty()) tf.depth = e.depth[i];
      tf.median_depth = med[i] * T.s;
      tail->frames[w.frames[i].index] = tf;
    }
    wj["status"] = "ok";
    wj["reason"] = "";
    wj["anchor"] = {{"supported_frames", supported}};
    wj["diagnostics"] = diag;
    self->windows_.push_back(wj);
    return Status::ok();
  }
};

Recovery::Recovery(const RecoveryOptions& options, WindowEstimator* estimator, SegmentSink sink)
    : impl_(std::make_unique<Impl>()) {
  impl_->o = options;
  impl_->estimator = estimator;
  impl_->sink = std::move(sink);
  impl_->self = this;
}

Recovery::~Recovery() = default;

Status Recovery::addWindow(const Window& window) {
  if (window.frames.empty()) return Status::ok();
  return impl_->addWindow(window);
}

Status Recovery::finish() {
  Status st = impl_->closeSegment("end");
  if (!st) return st;
  return impl_->emitFailed(std::numeric_limits<int64_t>::max());
}

json Recovery::summary() const {
  const Impl& m = *impl_;
  json j;
  j["windows"] = {{"total", m.windows_ok + m.windows_failed}, {"ok", m.windows_ok}, {"failed", m.windows_failed}};
  json jm = json::object();
  for (const auto& kv : m.join_methods) jm[kv.first] = kv.second;
  j["joins"] = {{"accepted", m.joins_accepted}, {"rejected", m.joins_rejected}, {"methods", jm}};
  int accepted = 0, frames_out = 0;
  json reasons = json::object();
  for (const auto& s : segments_) {
    if (s["accepted"].get<bool>()) {
      ++accepted;
      frames_out += s["posed_frames"].get<int>();
    } else {
      const std::string r = s["reason"].get<std::string>();
      const std::string code = r.substr(0, r.find(':'));
      reasons[code] = reasons.value(code, 0) + 1;
    }
  }
  j["segments"] = {{"candidates", segments_.size()},
                   {"accepted", accepted},
                   {"rejected", static_cast<int>(segments_.size()) - accepted},
                   {"rejected_by_reason", reasons},
                   {"frames_recovered", frames_out}};
  json vf = json::object();
  for (const auto& kv : m.vio_failures) vf[kv.first] = kv.second;
  j["vio"] = {{"chunks", m.vio_chunks},
              {"implausible_chunks", m.vio_implausible},
              {"implausible_share", m.vio_chunks > 0 ? static_cast<double>(m.vio_implausible) / m.vio_chunks : 0.0},
              {"failures_by_check", vf}};
  return j;
}

}  // namespace trajectory
}  // namespace uni_nav
