// The `rgbd` window estimator: metric RGB-D odometry from the RGB image and the phone's LiDAR depth with OpenCV
// contrib's rgbd module (cv::rgbd::RgbdICPOdometry by default: photometric + point-to-plane ICP, coarse to fine).
//
// Per frame, the RGB image is converted to grey and resized to a working grid of `work_width` pixels (the LiDAR's
// width by default: 256 x 144 for a 16:9 image), and the LiDAR depth is registered onto that grid with both
// intrinsics: the phone's depth camera is the RGB camera (same centre, same axes) on another pixel grid (ARKit's
// sceneDepth is 4:3, the RGB 16:9: the depth sees more above and below), so a working pixel takes the depth at the
// LiDAR pixel its ray passes through (nearest; z-depth is unchanged). Invalid (NaN / 0), low-confidence, near and
// far pixels are masked out.
//
// Frame-to-frame odometry through the window (initial guess: the previous step, then the identity); a step that
// fails (too few points, a motion beyond max_translation / max_rotation) is retried against up to
// `max_gap_frames` earlier tracked frames; where none links, tracking is lost and a new chain starts. The longest
// chain is the window's estimate (other frames: pose_valid false). Frames without depth get no pose. Poses are
// camera_from_world with the world = the chain's first camera; metric. Depth out: the registered LiDAR depth on the
// working grid (metres), so the pipeline's anchor on it checks the registration (scale ~1.0).
//
// Stateless between windows. Not thread-safe per instance (the OpenCV odometry object is reused); one instance per
// thread.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

/// The odometry method of cv::rgbd.
enum class RgbdMethod {
  kRgbdIcp,  ///< "rgbd_icp": cv::rgbd::RgbdICPOdometry (photometric + geometric)
  kRgbd,     ///< "rgbd": cv::rgbd::RgbdOdometry (photometric, dense; Steinbruecker et al. 2011)
  kIcp,      ///< "icp": cv::rgbd::ICPOdometry (geometric only; ignores RGB)
};
const char* toString(RgbdMethod method);
/// The inverse of toString(); false for an unknown name.
bool parseRgbdMethod(const std::string& name, RgbdMethod* out);

struct RgbdOptions {
  RgbdMethod method = RgbdMethod::kRgbdIcp;
  /// Width of the working grid (RGB resized, LiDAR registered onto it; aspect of the RGB kept), px, [32, 4096].
  /// 256 = the phone LiDAR's width: the registration is then 1:1 on a 1280x720 phone image.
  int work_width = 256;
  double min_depth_m = 0.25;     ///< nearer LiDAR pixels are not used, m
  double max_depth_m = 4.9;      ///< farther ones are not used (the phone's LiDAR saturates at 5 m), m
  int min_confidence = 1;        ///< LiDAR confidence below this (0 low, 1 medium, 2 high) is not used; 0: ignored
  double max_depth_diff_m = 0.07;  ///< correspondences whose depths differ more are rejected (cv::rgbd), m
  /// Share of the working pixels sampled per pyramid level (cv::rgbd maxPointsPart), (0, 1].
  double max_points_part = 0.15;
  /// Iterations per pyramid level, finest first (its size = the number of levels, 1..6).
  std::vector<int> iterations = {7, 7, 10};
  /// Minimum image gradient magnitude per pyramid level (rgbd, rgbd_icp); same size as `iterations`.
  std::vector<double> min_gradient = {10, 10, 10};
  /// A step (frame to frame, 0.25 s at 4 Hz) that moves more than this is refused as a failure, m / degrees.
  double max_translation_m = 0.6;
  double max_rotation_deg = 30.0;
  /// Frames with fewer valid registered depth pixels than this share of the working grid get no pose, (0, 1).
  double min_depth_fraction = 0.05;
  /// On a failed step, earlier tracked frames (up to this many back) to retry against, >= 0.
  int max_gap_frames = 2;
  /// The window fails (Status) when the longest tracked chain has fewer frames than this share of the window.
  double min_tracked_fraction = 0.5;
  /// Write the registered LiDAR depth (and its confidence) as the window's depth maps.
  bool output_depth = true;

  /// Every problem, empty when valid.
  std::vector<std::string> validate() const;
};

/// The registration of a LiDAR depth image onto a working grid of the RGB camera (see the header comment).
/// `depth` CV_32FC1 metres (NaN / 0 invalid), `confidence` CV_8UC1 or empty; pixels outside [min, max] or below
/// min_confidence become NaN in `out` (CV_32FC1 of grid's size).
void registerDepth(const cv::Mat& depth, const PinholeIntrinsics& depth_K, const cv::Mat& confidence,
                   const PinholeIntrinsics& grid_K, double min_depth_m, double max_depth_m, int min_confidence,
                   cv::Mat* out);

class RgbdEstimator : public WindowEstimator {
 public:
  /// Invalid options are reported by estimate() (kInvalidArgument listing every problem); check validate() first.
  explicit RgbdEstimator(const RgbdOptions& options = RgbdOptions());
  ~RgbdEstimator() override;

  std::string name() const override { return "rgbd"; }
  bool needsLidar() const override { return true; }
  const RgbdOptions& options() const { return options_; }

  /// kInvalidArgument: no frames, an RGB image or intrinsics missing or inconsistent, invalid options.
  /// kUnsupported: too few frames with usable depth, or tracking covers less than min_tracked_fraction.
  /// Diagnostics: frames_with_depth, tracked, chains, failed_steps, retried_steps, median_depth_fraction.
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  struct Impl;
  RgbdOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trajectory
}  // namespace uni_nav
