// The synthetic street seen from any pose: the camera image a recording of the same seed and size would hold, for a
// camera on a simulated robot (sim_camera_node), goal images (uni_sim_view) and tests. ROS-free.
//
// The pixels are those of uni_synth's recordings: the same scene (StreetScene for the seed), intrinsics
// (rgbIntrinsics for the seed and size), render radius, ray caster, reduced-scale cast + bilinear resize and JPEG
// encoder (renderRgbFrame is the one function both use). Pedestrians are not drawn (they belong to a route's time).
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

#include "uni_nav/mcap/status.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/synth/scene.h"

namespace uni_nav {
namespace synth {

/// m of street drawn around the camera (the haze hides the cut); the recordings use the same.
constexpr double kRenderRadius = 260.0;

/// RGB of one frame as a recording renders it: `frame` (the street gathered around the camera, kRenderRadius) is cast
/// at K_render's size and, if that differs from K's, resized bilinearly to K's size. *small receives the cast image,
/// *out the final one (they share data when no resize is needed).
void renderRgbFrame(const FrameScene& frame, const Eigen::Isometry3d& world_from_optical, const Intrinsics& K,
                    const Intrinsics& K_render, RayCaster* caster, cv::Mat* small, cv::Mat* out);

/// The intrinsics the RGB is cast at for a render scale (>= 16 px a side), as uni_synth computes them.
Intrinsics renderIntrinsics(const Intrinsics& K, double render_scale);

/// Where a camera sits on a robot: its body frame (x forward, y left, z up) in the robot's base frame, as
/// scripts/camera_mount.py publishes it (fixed-axis roll, pitch, yaw as in URDF; positive pitch tilts it down).
struct CameraMount {
  double x = 0.45, y = 0.0, z = 0.80;  ///< m: the wheelchair's phone holder (urdf/wheelchair.urdf)
  double roll = 0.0, pitch = 0.0, yaw = 0.0;  ///< rad
};

/// world_from_base of a robot base at (x, y, z) with attitude roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
Eigen::Isometry3d basePose(double x, double y, double z, double roll, double pitch, double yaw);
/// world_from_optical of a camera mounted on a base at world_from_base (optical frame: x right, y down, z forward).
Eigen::Isometry3d cameraPose(const Eigen::Isometry3d& world_from_base, const CameraMount& mount);

struct ViewOptions {
  uint64_t seed = 1;               ///< the street (and the intrinsics' draw), as uni_synth --seed
  int width = 640, height = 360;   ///< image size; intrinsics scale with the width (the recordings' field of view)
  double render_scale = 0.5;       ///< cast at this fraction of the size, resized bilinearly, (0, 1]
  int jpeg_quality = 85;           ///< [1, 100]
  double street_length = 500.0;    ///< m of street laid out along x from the origin, > 0

  uni_nav::mcap::Status validate() const;
};

/// A street of one seed, rendered from poses on request. Not thread-safe (one frame's buffers are reused).
class StreetView {
 public:
  /// `options` must be valid (validate()); throws std::invalid_argument otherwise.
  explicit StreetView(const ViewOptions& options);

  const StreetScene& scene() const { return scene_; }
  const ViewOptions& options() const { return options_; }
  /// The camera's intrinsics at the image size (a recording of this seed and size has the same).
  const Intrinsics& intrinsics() const { return K_; }

  /// 8-bit BGR, width x height, of the street from world_from_optical.
  void render(const Eigen::Isometry3d& world_from_optical, cv::Mat* bgr);
  /// JPEG of an image at the options' quality (OpenCV imencode, as uni_synth); false if encoding failed.
  bool encodeJpeg(const cv::Mat& bgr, std::vector<uint8_t>* jpeg) const;

 private:
  ViewOptions options_;
  StreetScene scene_;
  Intrinsics K_, K_render_;
  FrameScene frame_;
  RayCaster caster_;
  cv::Mat small_;
};

}  // namespace synth
}  // namespace uni_nav
