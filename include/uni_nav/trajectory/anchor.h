// The LiDAR anchor of trajectory recovery: one absolute scale per chained segment from the phone's depth.
//
// Per frame: the LiDAR depth is resampled onto the predicted depth grid with both intrinsics (the phone's depth is
// the RGB camera on a 4:3 256x192 grid, the RGB 16:9: a predicted pixel's ray is projected into the LiDAR image and
// takes the nearest LiDAR pixel; z-depth is the same along a ray for two grids of one camera). Excluded: predicted
// pixels without a positive depth (or below min_prediction_confidence), rays outside the LiDAR image, LiDAR pixels
// that are invalid (NaN / 0), of low confidence, nearer than near_range_m (a hand over the sensor, the rollator's
// own frame) or at / beyond saturation_m (the sensor saturates at 5 m). The frame's ratio is the median of
// LiDAR / predicted over the valid pixels; it is supported with at least min_valid_pixels valid pixels making up at
// least min_valid_fraction of the predicted pixels that fall inside the LiDAR image.
// Per segment: the scale is the median of the supported frames' ratios; a segment with fewer than
// min_supported_frames supported frames, or a smaller share than min_supported_fraction, has no metric support and
// is rejected (never given a forced scale). ROS-free.
#pragma once

#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct AnchorOptions {
  double near_range_m = 0.25;            ///< LiDAR depth nearer than this is excluded, m, [0, saturation_m)
  double saturation_m = 4.9;             ///< LiDAR depth at or beyond this is excluded (5 m sensor limit), m
  int min_confidence = 1;                ///< LiDAR confidence below this is excluded (0 low, 1 medium, 2 high); 0: all
  double min_prediction_confidence = 0;  ///< predicted-depth confidence below this is excluded (backend's unit); 0: all
  int min_valid_pixels = 50;             ///< a frame needs at least this many valid pixels to be supported, >= 1
  /// ... and this share of its predicted pixels inside the LiDAR image, [0, 1]. Walking, the ground and the
  /// facades within 5 m fill over half the image; a camera pointed at the sky (a carried rollator) keeps a strip.
  double min_valid_fraction = 0.35;
  int min_supported_frames = 4;          ///< a segment needs at least this many supported frames, >= 1
  double min_supported_fraction = 0.25;  ///< ... and this share of its frames, [0, 1]
  /// A run of at least this many consecutive frames without support splits a segment: the run becomes its own
  /// candidate segment (rejected: no_metric_support), the parts before and after are anchored separately; runs
  /// closer than this (a few supported frames between them) are one run. 2 s at 4 Hz: an occluded lens or a
  /// carried rollator, not a moment looking at the sky. Unsupported frames at either end of a chain are split off
  /// the same way whatever their number (a segment starts and ends at supported frames). >= 1.
  int support_gap_frames = 8;
  /// Metric backends (rgbd, vio): a segment whose anchor scale differs from 1 by more than this share is rejected
  /// (metric_mismatch), [0, 1].
  double metric_tolerance = 0.1;

  std::vector<std::string> validate() const;
};

/// The per-frame result of the anchor.
struct FrameSupport {
  bool supported = false;
  double ratio = 0;          ///< median LiDAR / predicted over the valid pixels (0 when none)
  int predicted_pixels = 0;  ///< predicted pixels with a usable depth inside the LiDAR image
  int valid_pixels = 0;      ///< of those, with a usable LiDAR depth
  int invalid = 0, low_confidence = 0, near = 0, saturated = 0;  ///< LiDAR exclusions among predicted_pixels
  int outside = 0;           ///< predicted pixels whose ray misses the LiDAR image
};

/// The nearest LiDAR pixel of each pixel of `grid_K`'s grid (CV_32FC1 of its size, NaN where none / invalid):
/// the registration of depth onto another grid of the same camera. With `confidence` (CV_8UC1, or empty),
/// pixels below min_confidence are NaN too.
void resampleDepth(const cv::Mat& depth, const PinholeIntrinsics& depth_K, const cv::Mat& confidence,
                   int min_confidence, const PinholeIntrinsics& grid_K, cv::Mat* out);

/// The anchor ratio of one frame: LiDAR (`lidar`, CV_32FC1 m; `confidence` CV_8UC1 or empty; `lidar_K`) against a
/// predicted depth map (`predicted` CV_32FC1, `predicted_K`; `predicted_confidence` CV_32FC1 or empty).
FrameSupport frameSupport(const cv::Mat& lidar, const cv::Mat& confidence, const PinholeIntrinsics& lidar_K,
                          const cv::Mat& predicted, const PinholeIntrinsics& predicted_K,
                          const cv::Mat& predicted_confidence, const AnchorOptions& options);

}  // namespace trajectory
}  // namespace uni_nav
