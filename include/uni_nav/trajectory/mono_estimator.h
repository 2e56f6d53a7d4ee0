// The `mono` window estimator: up-to-scale structure from motion over one window of RGB frames, on the CPU with
// OpenCV (imgproc, video, calib3d). A real estimator with a real estimator's errors for the pipeline's chaining and
// LiDAR anchor (the `da3` backend's predictions come from a GPU machine).
//
// Per window:
//   1-2. tracks: Shi-Tomasi corners on the grey image resized to `work_width`, followed frame to frame by pyramidal
//      Lucas-Kanade (forward-backward check, then an essential matrix by RANSAC between the two frames); where the
//      image has no tracked corner within `min_distance_px`, new corners start new tracks. (Descriptor matching
//      between 4 Hz frames finds almost only the distant facades: the pavement's slabs repeat and change scale.)
//   3. initialisation: the first frame with features is the reference; the first later frame whose tracks show a
//      parallax of `init_parallax_deg` (75th percentile over the common tracks: distant facades have none) after
//      removing the best pure rotation between them gives the essential matrix, the relative pose (baseline 1)
//      and the first points (linear triangulation, Gauss-Newton); when the reference has no such partner, later
//      references are tried;
//   4. every other frame: PnP (RANSAC + Levenberg-Marquardt) on its tracked points, then new points from its
//      tracks (all their posed views; cheirality, reprojection and parallax checks); a frame with too few points
//      whose tracks shared with the previous posed frame show no parallax beyond a rotation (a pivot on the spot:
//      the old points leave the view, the new ones cannot be triangulated yet) gets that frame's centre and the
//      fitted rotation (diagnostic rotation_only); with parallax, the essential matrix's rotation and direction and
//      the previous step's length (diagnostic essential_only);
//   5. refinement: `refine_iterations` sweeps of resection-intersection (all points re-estimated from all their
//      views, observations beyond `max_reprojection_px` dropped; every pose but the reference's re-fitted), a
//      block-coordinate form of bundle adjustment.
// No baseline in the whole window (standing still, turning on the spot): the frames get the rotations between them
// (fitted on the tracks' bearings) and equal camera centres, no depth, diagnostic `no_parallax` = 1. Too little
// texture (fewer than `min_features` corners in too many frames): a Status.
//
// Out: camera_from_world in the reference frame's camera (scale: the initial baseline = 1), metric = false; sparse
// depth maps on a grid `depth_width` wide (the triangulated points each frame sees, z-depth in the poses' unit;
// 0 elsewhere) with confidence = the number of views of the point.
//
// Stateless between windows; estimate() keeps no state in the instance (one instance may serve one thread at a
// time; OpenCV's own threading inside calls is untouched).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct MonoOptions {
  int work_width = 640;          ///< images resized to this width (aspect kept) for features, px, [160, 4096]
  int max_features = 1000;       ///< corners tracked per frame, [50, 20000]
  int min_distance_px = 10;      ///< between corners, at work_width, [1, 200]
  double quality_level = 0.005;  ///< Shi-Tomasi: relative to the strongest corner, (0, 1)
  int min_features = 60;         ///< a frame with fewer corners has too little texture, [8, max_features]
  int lk_window_px = 21;         ///< Lucas-Kanade window, [5, 101]
  int lk_levels = 4;             ///< pyramid levels above the image (large motions at 4 Hz), [0, 8]
  double max_fb_error_px = 1.0;  ///< forward-backward tracking disagreement allowed, px
  double ransac_px = 1.0;        ///< inlier threshold of the essential matrix and PnP RANSAC at work_width, px
  double max_reprojection_px = 2.0;  ///< observations farther from their point's projection are dropped, px
  double init_parallax_deg = 0.7;    ///< rotation-compensated parallax (75th percentile) of the initial pair, deg
  double min_parallax_deg = 0.5;     ///< a point needs this angle between its farthest views, degrees
  int min_points = 15;           ///< PnP inliers (or shared tracks, rotation only) needed to pose a frame, >= 6
  int min_init_points = 50;      ///< shared tracks and points of the initial pair, >= min_points
  int refine_iterations = 4;     ///< resection-intersection sweeps, [0, 50]
  int depth_width = 320;         ///< width of the sparse depth maps (aspect of the RGB kept), px, [16, 4096]
  /// The window fails (Status) when fewer frames than this share get a pose, (0, 1].
  double min_tracked_fraction = 0.5;

  /// Every problem, empty when valid.
  std::vector<std::string> validate() const;
};

class MonoEstimator : public WindowEstimator {
 public:
  /// Invalid options are reported by estimate() (kInvalidArgument listing every problem); check validate() first.
  explicit MonoEstimator(const MonoOptions& options = MonoOptions());
  ~MonoEstimator() override;

  std::string name() const override { return "mono"; }
  const MonoOptions& options() const { return options_; }

  /// kInvalidArgument: no frames, an RGB image or intrinsics missing or inconsistent, invalid options.
  /// kUnsupported: too little texture, or fewer than min_tracked_fraction of the frames posed.
  /// Diagnostics: median_features, median_tracked (continued from the previous frame), init_first, init_second,
  /// init_parallax_deg, no_parallax, points, posed, rotation_only, essential_only, median_reprojection_px, median_depth_points.
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  struct Impl;
  MonoOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trajectory
}  // namespace uni_nav
