// The window-estimator interface of metric trajectory recovery (the paper's DA3+Anchor pipeline): a backend turns
// the frames of one window (48 frames at 4 Hz) into per-frame camera poses and depth maps, up to one unknown scale
// (DA3, mono) or metric (rgbd, vio). The pipeline (chaining, LiDAR anchor, decisions) does not know where they come
// from. ROS-free; OpenCV core containers for images, Eigen for poses.
//
// Conventions (docs/trajectory-recovery.md):
//   - camera frame = the optical frame of the RGB camera (x right, y down, z forward);
//   - poses out are camera_from_world (world-to-camera, as DA3 returns them: x_cam = R x_world + t), in the
//     estimator's own gauge (any origin, orientation and, unless `metric`, scale) shared by all frames of the window;
//   - depth maps are z-depth (along the optical axis) in the same unit as the translations, CV_32FC1, invalid pixels
//     NaN or 0; sparse maps (a few hundred triangulated points) are fine;
//   - intrinsics are pinhole, pixel centres at integer coordinates (OpenCV / ROS CameraInfo), no distortion.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace trajectory {

using mcap::Status;
using mcap::StatusCode;

/// Pinhole intrinsics of an image grid.
struct PinholeIntrinsics {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  bool valid() const { return width > 0 && height > 0 && fx > 0 && fy > 0; }
  /// The same camera on a grid scaled by (sx, sy) to w x h: u' = sx (u + 0.5) - 0.5.
  PinholeIntrinsics scaled(double sx, double sy, int w, int h) const {
    return {w, h, fx * sx, fy * sy, sx * (cx + 0.5) - 0.5, sy * (cy + 0.5) - 0.5};
  }
};

/// One selected frame of a recording, as handed to an estimator.
struct Frame {
  int64_t index = 0;        ///< position in the recording's selected (4 Hz) frame sequence
  uint64_t stamp_ns = 0;    ///< capture time on the recording clock (the RGB message's log time), ns
  cv::Mat rgb;              ///< CV_8UC3 BGR, decoded from the recorded JPEG at full size
  PinholeIntrinsics rgb_K;  ///< of `rgb`
  /// The recorded compressed image (JPEG) when the source has one (also when `rgb` is not decoded); else null.
  std::shared_ptr<const std::vector<uint8_t>> rgb_encoded;
  std::string rgb_format;  ///< "jpeg", "png" (of rgb_encoded)

  /// The phone's LiDAR depth nearest in time (within the selection's tolerance), empty if none.
  cv::Mat lidar_depth;          ///< CV_32FC1 metres, NaN where the recording marked it invalid
  cv::Mat lidar_confidence;     ///< CV_8UC1 0 low / 1 medium / 2 high; empty if the recording has none
  PinholeIntrinsics lidar_K;    ///< of `lidar_depth` (256x192, 4:3, on the phone)
  bool hasLidar() const { return !lidar_depth.empty() && lidar_K.valid(); }

  /// The phone's VIO pose of the camera at this frame, if recorded: world_from_camera (optical axes) in the
  /// REP-103 world of the recording reader (x forward at the start, y left, z up = against gravity).
  bool has_vio = false;
  Eigen::Isometry3d vio_world_from_camera = Eigen::Isometry3d::Identity();

  /// The IMU at rest around this frame (recording IMU, +-0.5 s, no rotation, specific force ~ g): the unit vector
  /// against gravity in the camera optical frame (the pipeline's fallback gravity when there is no VIO).
  bool imu_at_rest = false;
  Eigen::Vector3d imu_up_camera = Eigen::Vector3d::Zero();
};

/// What an estimator returns for one window: one entry per input frame, in input order.
struct WindowEstimate {
  std::vector<Eigen::Isometry3d> camera_from_world;  ///< world-to-camera (optical axes), the estimator's gauge
  std::vector<bool> pose_valid;                      ///< false: no pose for this frame (entry ignored)
  std::vector<cv::Mat> depth;                        ///< per frame, CV_32FC1 z-depth in the poses' unit; may be empty
  std::vector<PinholeIntrinsics> depth_K;            ///< of each depth map
  std::vector<cv::Mat> depth_confidence;             ///< optional, CV_32FC1 (higher = better), same size as depth
  /// True when translations and depths are in metres already (rgbd, vio). The pipeline still anchors them (the
  /// anchor's scale then checks the estimate) unless the backend cannot supply depth.
  bool metric = false;
  /// Free-form per-window diagnostics for the report (inlier counts, residuals, plausibility flags), as key/value.
  std::vector<std::pair<std::string, double>> diagnostics;
};

/// A backend. Implementations are stateless between windows unless documented (the pipeline may call estimate()
/// for windows in any order).
class WindowEstimator {
 public:
  virtual ~WindowEstimator() = default;
  /// "da3", "mono", "rgbd", "vio".
  virtual std::string name() const = 0;
  /// True when the backend needs `lidar_depth` in its frames (rgbd); the pipeline then skips frames without it.
  virtual bool needsLidar() const { return false; }
  /// True when the backend needs decoded `rgb` in its frames (false lets the pipeline skip JPEG decoding: vio, da3).
  virtual bool needsRgb() const { return true; }
  /// Estimates one window. `window_index` counts windows from 0 over the recording (the da3 backend finds its
  /// files by it). A failure (not enough texture, no files) is a Status, never an exception; the pipeline records it
  /// and breaks the chain there.
  virtual Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) = 0;
};

}  // namespace trajectory
}  // namespace uni_nav
