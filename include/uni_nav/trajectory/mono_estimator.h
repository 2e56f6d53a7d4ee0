// The `mono` window estimator: up-to-scale structure from motion over one window of RGB frames, on the CPU with
// OpenCV (features2d, calib3d). A real estimator with a real estimator's errors for the pipeline's chaining and
// LiDAR anchor (the `da3` backend's predictions come from a GPU machine).
//
// Per window:
//   1. features: ORB on the grey image resized to `work_width`, kept evenly over a grid of cells (the strongest per
//      cell), so that texture-rich facades do not take every feature;
//   2. tracks: each frame's descriptors are matched to the previous frame's (nearest two, ratio test, one to one),
//      verified by an essential matrix (RANSAC); where that leaves few matches, also to up to `max_match_gap`
//      frames back; matches join tracks;
//   3. initialisation: the first frame with features is the reference; the first later frame whose tracks show a
//      median parallax of `init_parallax_deg` after removing the best pure rotation between them gives the
//      essential matrix, the relative pose (baseline 1) and the first points (linear triangulation, Gauss-Newton);
//   4. every other frame: PnP (RANSAC + Levenberg-Marquardt) on its tracked points, then new points from its
//      tracks (the other posed view of largest parallax; cheirality, reprojection and parallax checks);
//   5. refinement: `refine_iterations` sweeps of resection-intersection (all points re-estimated from all their
//      views, observations beyond `max_reprojection_px` dropped; every pose but the reference's re-fitted), a
//      block-coordinate form of bundle adjustment.
// No baseline in the whole window (standing still, turning on the spot): the frames get the rotations between them
// (fitted on the tracks' bearings) and equal camera centres, no depth, diagnostic `no_parallax` = 1. Too little
// texture (fewer than `min_features` features in most frames): a Status.
//
// Out: camera_from_world in the reference frame's camera (scale: the initial baseline = 1), metric = false; sparse
// depth maps on a grid `depth_width` wide (the triangulated points each frame sees, z-depth in the poses' unit;
// 0 elsewhere) with confidence = the number of views of the point.
//
// Stateless between windows; const apart from the options (one instance may serve several threads? no: OpenCV's
// ORB object is reused; one instance per thread).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct MonoOptions {
  int work_width = 640;          ///< images resized to this width (aspect kept) for features, px, [160, 4096]
  int max_features = 1500;       ///< per frame, [50, 20000]
  int grid_cols = 8;             ///< feature grid (max_features / cells kept per cell), [1, 32]
  int grid_rows = 5;             ///< [1, 32]
  int fast_threshold = 10;       ///< ORB's FAST threshold, [1, 100]
  int min_features = 100;        ///< a frame with fewer has too little texture, [8, max_features]
  double match_ratio = 0.8;      ///< nearest / second-nearest descriptor distance, (0, 1]
  int max_match_gap = 3;         ///< frames back to match when the previous one gives few matches, [1, 10]
  double ransac_px = 1.0;        ///< inlier threshold of the essential matrix and PnP RANSAC at work_width, px
  double max_reprojection_px = 2.0;  ///< observations farther from their point's projection are dropped, px
  double init_parallax_deg = 2.0;    ///< median rotation-compensated parallax of the initial pair, degrees
  double min_parallax_deg = 1.0;     ///< a point needs this angle between its farthest views, degrees
  int min_points = 40;           ///< initial points / PnP inliers needed to pose a frame, >= 6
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
  /// Diagnostics: median_features, init_first, init_second, init_parallax_deg, no_parallax, points, posed,
  /// median_reprojection_px, median_depth_points.
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  struct Impl;
  MonoOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trajectory
}  // namespace uni_nav
