#include "uni_nav/audit/signals.h"

#include <algorithm>
#include <cmath>
#include <deque>

#include "uni_nav/recording/reader.h"

namespace uni_nav {
namespace audit {

Eigen::Matrix3d bodyFromOptical() {
  // The recording library's convention (recording::cameraPoses): the optical pose of an identity body pose.
  recording::Pose identity, body, optical;
  identity.orientation = {0.0, 0.0, 0.0, 1.0};
  recording::cameraPoses(identity, recording::AxisConvention::kRep103, &body, &optical);
  const auto& q = optical.orientation;
  return Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized().toRotationMatrix();
}

void AttitudeFilter::update(const ImuPoint& p) {
  const double n = p.accel.norm();
  if (!ready_) {
    if (!(n > 1e-6)) return;
    // The rotation taking the measured up direction to the world's z (no yaw).
    const Eigen::Vector3d a = p.accel / n, axis = a.cross(Eigen::Vector3d::UnitZ());
    const double s = axis.norm();
    q_ = s > 1e-12 ? Eigen::Quaterniond(Eigen::AngleAxisd(std::atan2(s, a.z()), axis / s))
                   : Eigen::Quaterniond(a.z() > 0 ? Eigen::Quaterniond::Identity()
                                                  : Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())));
    ready_ = true;
    last_t_ = p.t;
    return;
  }
  const double dt = std::clamp(p.t - last_t_, 0.0, 0.1);
  last_t_ = p.t;
  const double w = p.gyro.norm();
  if (w * dt > 1e-12) q_ = q_ * Eigen::Quaterniond(Eigen::AngleAxisd(w * dt, p.gyro / w));
  q_.normalize();
  // Tilt correction towards the measured gravity direction (only near 1 g: not during a jolt).
  if (n > 0.7 * kGravity && n < 1.3 * kGravity && tau_ > 0.0) {
    const Eigen::Vector3d measured_up = q_ * (p.accel / n);
    const Eigen::Vector3d axis = measured_up.cross(Eigen::Vector3d::UnitZ());
    const double s = axis.norm();
    if (s > 1e-9) {
      const double angle = std::atan2(s, measured_up.z()) * std::min(1.0, dt / tau_);
      q_ = Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis / s)) * q_;
      q_.normalize();
    }
  }
}

double AttitudeFilter::verticalAcceleration(const Eigen::Vector3d& accel) const { return (q_ * accel).z() - kGravity; }

std::vector<double> integrateHeight(const std::vector<VerticalSample>& a, size_t i0, size_t i1) {
  std::vector<double> z;
  if (a.empty() || i0 > i1 || i1 >= a.size()) return z;
  z.assign(i1 - i0 + 1, 0.0);
  const double T = a[i1].t - a[i0].t;
  if (!(T > 0)) return z;
  double area = 0.0;
  for (size_t k = i0 + 1; k <= i1; ++k) area += 0.5 * (a[k - 1].a + a[k].a) * (a[k].t - a[k - 1].t);
  const double mean = area / T;  // trapezoid-weighted: the velocity ends at exactly 0
  double v = 0.0, h = 0.0;
  for (size_t k = i0 + 1; k <= i1; ++k) {
    const double dt = a[k].t - a[k - 1].t;
    const double v1 = v + 0.5 * ((a[k - 1].a - mean) + (a[k].a - mean)) * dt;
    h += 0.5 * (v + v1) * dt;
    v = v1;
    z[k - i0] = h;
  }
  return z;
}

std::vector<size_t> findImpulses(const std::vector<VerticalSample>& a, double threshold, double min_separation_s,
                                 double mean_window_s) {
  const size_t n = a.size();
  std::vector<size_t> out;
  if (n < 3) return out;
  std::vector<double> prefix(n + 1, 0.0), e(n, 0.0);
  for (size_t k = 0; k < n; ++k) prefix[k + 1] = prefix[k] + a[k].a;
  size_t lo = 0, hi = 0;
  for (size_t k = 0; k < n; ++k) {
    while (a[k].t - a[lo].t > 0.5 * mean_window_s) ++lo;
    while (hi + 1 < n && a[hi + 1].t - a[k].t <= 0.5 * mean_window_s) ++hi;
    const double mean = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi + 1 - lo);
    e[k] = std::abs(a[k].a - mean);
  }
  for (size_t k = 0; k < n; ++k) {
    if (e[k] < threshold) continue;
    bool is_max = true;
    for (size_t j = k; j-- > 0 && a[k].t - a[j].t < min_separation_s;) is_max = is_max && e[j] < e[k];
    for (size_t j = k + 1; j < n && a[j].t - a[k].t < min_separation_s; ++j) is_max = is_max && e[j] <= e[k];
    if (is_max) out.push_back(k);
  }
  return out;
}

double largestChange(const std::vector<double>& z, int sign, size_t max_span, size_t* i_out, size_t* j_out) {
  double best = 0.0;
  size_t bi = 0, bj = 0;
  std::deque<size_t> mins;  // indices of increasing sign*z (sliding-window minimum)
  for (size_t j = 0; j < z.size(); ++j) {
    if (max_span > 0)
      while (!mins.empty() && j - mins.front() > max_span) mins.pop_front();
    if (!mins.empty()) {
      const double c = sign * (z[j] - z[mins.front()]);
      if (c > best) {
        best = c;
        bi = mins.front();
        bj = j;
      }
    }
    while (!mins.empty() && sign * z[mins.back()] >= sign * z[j]) mins.pop_back();
    mins.push_back(j);
  }
  if (i_out) *i_out = bi;
  if (j_out) *j_out = bj;
  return best;
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

struct Level {
  double d, h;
};

// The level of the bins in [d_lo, d_hi] when they are flat (at least 2 bins); false otherwise.
bool flatLevel(const std::vector<Level>& bins, double d_lo, double d_hi, double tol, double* level) {
  std::vector<double> hs;
  for (const Level& b : bins)
    if (b.d >= d_lo - 1e-9 && b.d <= d_hi + 1e-9) hs.push_back(b.h);
  if (hs.size() < 2) return false;
  *level = median(hs);
  for (double h : hs)
    if (std::abs(h - *level) > tol) return false;
  return true;
}

}  // namespace

StepProfile analyzeStepProfile(const float* depth, int width, int height, const DepthIntrinsics& K,
                               const Eigen::Vector3d& up_optical, const StepProfileOptions& o) {
  StepProfile r;
  if (!depth || width <= 0 || height <= 0 || !(K.fx > 0) || !(K.fy > 0) || !(up_optical.norm() > 0)) return r;
  const Eigen::Vector3d up = up_optical.normalized();
  Eigen::Vector3d fwd = Eigen::Vector3d::UnitZ() - up.z() * up;
  if (fwd.norm() < 1e-6) return r;  // looking straight down or up
  fwd.normalize();
  const Eigen::Vector3d lat = up.cross(fwd);
  const int nb = std::max(1, static_cast<int>(std::ceil((o.max_distance_m - o.min_distance_m) / o.bin_m)));
  std::vector<std::vector<double>> bins(nb);
  const int s = std::max(1, o.pixel_stride);
  for (int v = 0; v < height; v += s) {
    const float* row = depth + static_cast<size_t>(v) * width;
    const double yv = (v - K.cy) / K.fy;
    for (int u = 0; u < width; u += s) {
      const double z = row[u];
      if (!(z > 0.0) || !std::isfinite(z)) continue;
      const Eigen::Vector3d p((u - K.cx) / K.fx * z, yv * z, z);
      const double f = p.dot(fwd);
      if (f < o.min_distance_m || f >= o.max_distance_m || std::abs(p.dot(lat)) > o.corridor_half_width_m) continue;
      bins[static_cast<int>((f - o.min_distance_m) / o.bin_m)].push_back(p.dot(up));
    }
  }
  std::vector<Level> levels;
  for (int b = 0; b < nb; ++b) {
    if (static_cast<int>(bins[b].size()) < o.min_points) continue;
    levels.push_back(Level{o.min_distance_m + (b + 0.5) * o.bin_m, median(bins[b])});
  }
  r.bins = static_cast<int>(levels.size());
  if (levels.size() < 3) return r;
  r.ground = true;
  r.ground_height = median({levels[0].h, levels[1].h, levels[2].h});
  // Edges: between consecutive levelled bins (optionally skipping up to two bins that straddle a vertical face).
  double best = 0.0;
  for (size_t i = 0; i + 1 < levels.size(); ++i) {
    for (size_t skip = 0; skip <= 2 && i + 1 + skip < levels.size(); ++skip) {
      const Level& a = levels[i];
      const Level& b = levels[i + 1 + skip];
      if (b.d - a.d - o.bin_m > o.max_gap_m + 1e-9) continue;
      double near = 0, far = 0;
      if (!flatLevel(levels, a.d - o.level_span_m, a.d, o.flat_tolerance_m, &near)) continue;
      if (!flatLevel(levels, b.d, b.d + o.level_span_m, o.flat_tolerance_m, &far)) continue;
      const double step = far - near;
      if (std::abs(step) > std::abs(best)) {
        best = step;
        r.distance_m = 0.5 * (a.d + b.d);
      }
    }
  }
  if (best != 0.0) {
    r.step = true;
    r.step_m = best;
  }
  return r;
}

}  // namespace audit
}  // namespace uni_nav
