// DA3-like window predictions from a uni_synth recording's ground truth, in the da3 backend's file layout
// (da3_estimator.h): what Depth Anything 3 would give for each window, with its unknowns and errors made explicit,
// so that the da3 path (files -> chaining -> anchor) can be tested and measured without a GPU.
//
// Per window (the same selection and layout as uni_recover): an unknown scale s_w (log-uniform in
// [scale_min, scale_max]) shared by poses and depths (the depths' own scale off by depth_scale_jitter), the gauge of
// DA3's "middle" reference view (world = the middle frame's camera) under a random rigid transform; per frame the true
// pose with white rotation and position noise and a smooth drift along the window, and the true z-depth rendered at
// DA3's processing resolution (long side process_res, sides multiples of 14: 504x280 for 16:9) with smooth and
// white multiplicative noise; sky (no surface) at sky_depth_m. Frames DA3 cannot reconstruct (a covered lens: mean
// luminance below dark_luma; nothing but sky: fewer than min_surface_fraction of the pixels on a surface) get
// garbage: a pose thrown off by ~0.5 m and 20 degrees and a flat depth. Everything is drawn from `seed` and the
// window index. ROS-free (uses the synthetic renderer).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "uni_nav/trajectory/pipeline.h"
#include "uni_nav/trajectory/source.h"

namespace uni_nav {
namespace trajectory {

struct Da3SynthOptions {
  uint64_t seed = 1;
  int process_res = 504;           ///< long side of the depth grid, px, [28, 2048]
  double scale_min = 0.3, scale_max = 3.0;  ///< the per-window unknown scale, > 0
  bool random_gauge = true;        ///< a random rigid transform on top of the reference-view gauge
  double rotation_noise_deg = 0.3;   ///< per frame, 1 sigma per axis
  double position_noise = 0.004;     ///< per frame, 1 sigma per axis, share of the window's median depth
  double drift = 0.01;               ///< position error growing to this share of the distance from the reference
  double depth_noise = 0.03;         ///< smooth multiplicative depth error, 1 sigma
  double depth_white_noise = 0.01;   ///< white multiplicative depth error, 1 sigma
  double depth_scale_jitter = 0.01;  ///< per window, the depths' scale vs the poses', 1 sigma
  double sky_depth_m = 200.0;        ///< depth given to sky pixels (times s_w)
  double dark_luma = 25.0;           ///< frames darker than this (mean of the grey image, 0-255) get garbage
  double min_surface_fraction = 0.05;  ///< frames with fewer pixels on a surface get garbage
  std::vector<int64_t> corrupt_windows;  ///< these windows get a corrupted pose (tests of join rejection)
  /// The corruption: frames 6 (the middle of the default overlap) to the middle of the window shifted sideways by
  /// this: a pose jump inside the overlap with the previous window.
  double corrupt_jump_m = 1.0;
  /// No noise at all (exact up to scale and gauge), for exactness tests.
  void noiseless();
  std::vector<std::string> validate() const;
};

/// Writes ROOT/window_N/{window.json, depth.npy, conf.npy, extrinsics.npy, intrinsics.npy, prediction.json} for
/// every window of the recording (layout from `options`). kInvalidArgument when the recording is not a uni_synth
/// one (no "uni_synth" metadata) or options are invalid; *windows counts what was written; the truth used per
/// window (scale, garbage frames) goes into prediction.json ("synthetic").
Status generateDa3Like(const std::string& recording, const std::string& root, const RecoveryOptions& options,
                       const Da3SynthOptions& synth, const std::function<void(double done_s, double total_s)>& progress,
                       int* windows);

}  // namespace trajectory
}  // namespace uni_nav
