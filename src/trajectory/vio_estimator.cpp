#include "uni_nav/trajectory/vio_estimator.h"

namespace uni_nav {
namespace trajectory {

VioEstimator::VioEstimator(bool check_plausibility, const VioCheckOptions& check, bool lidar_depth)
    : check_(check_plausibility), options_(check), lidar_depth_(lidar_depth) {}

Status VioEstimator::estimate(const std::vector<Frame>& frames, int64_t /*window_index*/, WindowEstimate* out) {
  *out = WindowEstimate();
  out->metric = true;
  const VioCheck c = checkVio(frames, options_);
  out->diagnostics = {{"vio_frames", c.frames},
                      {"max_speed_mps", c.max_speed},
                      {"max_accel_mps2", c.max_accel},
                      {"max_step_m", c.max_step},
                      {"max_rotation_rate_dps", c.max_rotation_rate},
                      {"longest_frozen", c.longest_frozen}};
  if (!c.checked) {
    return Status(StatusCode::kUnsupported,
                  "no VIO: " + std::to_string(c.frames) + " of " + std::to_string(frames.size()) + " frames have a pose");
  }
  if (check_ && !c.plausible) return Status(StatusCode::kUnsupported, "implausible VIO: " + c.reason);
  for (const Frame& f : frames) {
    out->camera_from_world.push_back(f.vio_world_from_camera.inverse());
    out->pose_valid.push_back(f.has_vio);
    if (lidar_depth_) {
      out->depth.push_back(f.hasLidar() ? f.lidar_depth : cv::Mat());
      out->depth_K.push_back(f.lidar_K);
    }
  }
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
