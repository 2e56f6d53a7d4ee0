// The `rgbd` window estimator: metric RGB-D odometry from the RGB image and the phone's LiDAR depth: per step a
// sparse-feature pose (feature_guess: Shi-Tomasi corners with LiDAR depth, pyramidal Lucas-Kanade, PnP + RANSAC)
// refined with OpenCV contrib's rgbd module (cv::rgbd::RgbdOdometry by default: dense photometric alignment of the
// grey image with the depth, coarse to fine; RgbdICPOdometry and ICPOdometry as options).
//
// Registration: per frame, the RGB image is converted to grey and resized to a working grid of `work_width` pixels
// (the LiDAR's width by default: 256 x 144 for a 16:9 image), and the LiDAR depth is registered onto that grid with
// both intrinsics: the phone's depth camera is the RGB camera (same centre, same axes) on another pixel grid
// (ARKit's sceneDepth is 4:3, the RGB 16:9: the depth sees more above and below), so a working pixel takes the
// depth of the LiDAR pixel its ray passes through (nearest; z-depth is unchanged). Invalid (NaN / 0),
// low-confidence, near and far pixels are masked out.
//
// Odometry: frame to frame through the window. The dense alignment converges only from a guess near the answer: at
// 4 Hz a walker moves ~0.3 m between frames, and where the LiDAR sees only the pavement (a plane: its depth does not
// change under motion along it) and the pavement's slabs repeat at about a step's length, a wrong basin aligns the
// images about as well as the right one. Feature start (feature_guess, default): from each guess below (it places
// the corners' tracks), a PnP pose; the one with most inliers is refined by the dense odometry (kept when the
// refinement moves it by less than refine_agreement_m / _deg) and scored as below; where no feature pose is
// consistent, the dense odometry from the guesses as follows. Guesses: the phone's VIO motion between the two
// frames (`use_vio_prior`, where both frames have a VIO pose) and the previous step (constant velocity), then no
// motion; where they agree (within prior_agreement_m / _deg) the first is aligned and kept if consistent; where
// they disagree (a VIO jump or freeze, or a bad previous step) both are aligned and the better score wins; no
// motion is the last resort. A result is
// scored on the two frames: the source's textured pixels with depth, moved into the destination, must find the
// destination's depth within `consistency` (else they cost as much as the truncation) and the same grey level
// (truncated absolute difference); a result with fewer than `min_consistent_fraction` consistent pixels is refused
// (the guesses themselves compete with `keep_unrefined_guess`). A step is a failure when no candidate is
// consistent; it is retried against up to `max_gap_frames` earlier tracked frames; where none links, tracking is
// lost and a new chain starts. The longest chain is the window's estimate (other frames: pose_valid false). Frames
// without usable depth get no pose. The motion comes from the alignment of RGB and LiDAR depth; the prior only picks
// its starting point.
//
// Out: camera_from_world with the world = the chain's first camera, metric = true. Depth: the registered LiDAR depth
// on the working grid (metres), so the pipeline's anchor on it checks the registration (scale ~1.0), and its
// confidence (0 / 1 / 2 as float).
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
  RgbdMethod method = RgbdMethod::kRgbd;
  /// Width of the working grid (RGB resized, LiDAR registered onto it; aspect of the RGB kept), px, [32, 4096].
  /// 256 = the phone LiDAR's width: the registration is then 1:1 on a 1280x720 phone image.
  int work_width = 256;
  double min_depth_m = 0.25;       ///< nearer LiDAR pixels are not used, m
  double max_depth_m = 4.9;        ///< farther ones are not used (the phone's LiDAR saturates at 5 m), m
  int min_confidence = 1;          ///< LiDAR confidence below this (0 low, 1 medium, 2 high) is not used; 0: ignored
  double max_depth_diff_m = 0.07;  ///< cv::rgbd: correspondences whose depths differ more are rejected, m
  /// Share of the working pixels sampled per pyramid level (cv::rgbd maxPointsPart), (0, 1].
  double max_points_part = 0.15;
  /// Iterations per pyramid level, finest first (its size = the number of levels, 1..6).
  std::vector<int> iterations = {7, 7, 7};
  /// Minimum image gradient magnitude per pyramid level (rgbd, rgbd_icp); same size as `iterations`.
  std::vector<double> min_gradient = {10, 10, 10};
  /// A step (frame to frame, 0.25 s at 4 Hz) that moves more than this is refused, m / degrees.
  double max_translation_m = 0.6;
  double max_rotation_deg = 30.0;
  /// Use the frames' VIO poses for the first guess of each step (the result still comes from RGB + depth).
  bool use_vio_prior = true;
  /// VIO and constant-velocity guesses further apart than this disagree: both are aligned, the better score wins.
  double prior_agreement_m = 0.1;
  double prior_agreement_deg = 5.0;
  /// Let an unrefined guess (the VIO motion, the previous step) win when it scores better than every alignment
  /// (counted in the diagnostic prior_kept); false: only aligned results.
  bool keep_unrefined_guess = false;
  /// Scoring: a moved pixel is depth-consistent when |z - z_destination| <= max(consistency x z, 0.03 m), (0, 1).
  double consistency = 0.03;
  /// A candidate with fewer consistent pixels (of those that land on destination depth) fails, (0, 1).
  double min_consistent_fraction = 0.6;
  /// Frames with fewer valid registered depth pixels than this share of the working grid get no pose, (0, 1).
  double min_depth_fraction = 0.05;
  /// On a failed step, earlier tracked frames (up to this many back) to retry against, [0, 10].
  int max_gap_frames = 2;
  /// The window fails (Status) when the longest tracked chain has fewer frames than this share of the window.
  double min_tracked_fraction = 0.5;
  /// Sparse-feature start of each step (feature_* / pnp_*): Shi-Tomasi corners of the source frame that have LiDAR
  /// depth, tracked into the destination by pyramidal Lucas-Kanade (forward-backward checked), the relative pose by
  /// PnP + RANSAC on their 3D points; the dense odometry then refines it. false: the dense odometry from the guesses.
  bool feature_guess = true;
  /// Width of the feature grid (the RGB resized, aspect kept; never above the image's width), px, [64, 4096].
  int feature_width = 640;
  int max_features = 400;                 ///< corners per source frame, [20, 5000]
  double feature_min_distance_px = 6.0;   ///< between corners on the feature grid, px, > 0
  double feature_quality = 0.001;         ///< Shi-Tomasi quality level (of the best corner's), (0, 1)
  /// A corner whose depth differs from a neighbour's within depth_smooth_px by more than depth_smooth x its depth
  /// (x (1 + distance / radius)) lies on a depth step and is not used, (0, 1) / px [1, 10].
  double depth_smooth = 0.05;
  int depth_smooth_px = 3;
  int flow_window_px = 15;                ///< Lucas-Kanade window (odd), px, [5, 61]
  int flow_levels = 3;                    ///< Lucas-Kanade pyramid levels above the image, [0, 8]
  double flow_backward_px = 2.0;          ///< a track whose backward track misses its start by more is dropped, px, > 0
  double pnp_reprojection_px = 2.0;       ///< RANSAC inlier threshold on the feature grid, px, > 0
  int min_pnp_inliers = 15;               ///< fewer inliers: no feature pose for the step (the guesses instead), >= 6
  /// Refine the feature pose with the dense odometry (`method`); a refinement that moves it by more than this is
  /// refused (the feature pose kept: counted in the diagnostic refine_refused), m / degrees. false: the feature pose.
  bool refine = true;
  double refine_agreement_m = 0.1;
  double refine_agreement_deg = 3.0;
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
  /// Diagnostics: frames_with_depth, median_depth_fraction, chains, tracked, failed_steps (links that found no
  /// consistent candidate), gap_steps (linked past an untracked frame), prior_kept (steps where an unrefined
  /// guess scored best), feature_steps (steps posed by the feature start), refine_refused (refinements refused),
  /// median_inliers (PnP), median_cost (grey levels), median_consistent (fraction).
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  struct Impl;
  RgbdOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trajectory
}  // namespace uni_nav
