// The `vio` window estimator: the phone's ARKit VIO poses of the window's frames, metric, in the VIO world
// (gravity-aligned); with the walking plausibility check (vio_check.h), a window whose VIO is implausible fails
// with the check's reason (the chain breaks there). Depth out: the frames' LiDAR depth on its own grid (metres),
// so that the pipeline's anchor measures the LiDAR support of the segment (and a scale of exactly 1).
// Stateless. ROS-free.
#pragma once

#include "uni_nav/trajectory/vio_check.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

class VioEstimator : public WindowEstimator {
 public:
  VioEstimator(bool check_plausibility, const VioCheckOptions& check, bool lidar_depth);
  std::string name() const override { return "vio"; }
  bool needsRgb() const override { return false; }
  /// kUnsupported: fewer than two frames with VIO, or implausible VIO ("implausible VIO: speed 4.10 m/s ...").
  /// Diagnostics: vio_frames, max_speed_mps, max_accel_mps2, max_step_m, max_rotation_rate_dps, longest_frozen.
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  bool check_;
  VioCheckOptions options_;
  bool lidar_depth_;
};

}  // namespace trajectory
}  // namespace uni_nav
