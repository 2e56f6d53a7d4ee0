// The `da3` window estimator: Depth Anything 3 predictions made per window on a GPU machine, read from files.
//
// File layout (docs/trajectory-recovery.md, "DA3 files"): one folder per window under a root,
//   ROOT/window_000012/window.json       the window's frames (uni_recover --export-windows writes it):
//                                          {"format": "uni_nav da3 window 1", "window": 12,
//                                           "frames": [{"index": 432, "stamp_ns": 123564000000000,
//                                                       "image": "frames/000.jpg"}, ...],
//                                           "rgb_intrinsics": {"width", "height", "fx", "fy", "cx", "cy"} | null}
//   ROOT/window_000012/frames/NNN.jpg    the recorded images (with --export-windows)
//   ROOT/window_000012/depth.npy         (N, H, W) float32, depth along the optical axis, the prediction's unit
//   ROOT/window_000012/conf.npy          (N, H, W) float32, optional
//   ROOT/window_000012/extrinsics.npy    (N, 3, 4) (or (N, 4, 4)) world-to-camera [R | t], OpenCV axes
//   ROOT/window_000012/intrinsics.npy    (N, 3, 3) of the depth grid (H x W)
//   ROOT/window_000012/prediction.json   {"format": "uni_nav da3 prediction 1", "stamps_ns": [...] (N, the
//                                         frames in order), "model", "process_res", "ref_view_strategy", ...};
//                                         written last: a window without it has no prediction
// scripts/da3_predict.py writes the .npy files and prediction.json with DA3's Python API; uni_da3_synth writes
// DA3-like ones from uni_synth's ground truth. ROS-free.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "uni_nav/trajectory/selection.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

/// ROOT/window_000012
std::string da3WindowDir(const std::string& root, int64_t window);

/// Writes ROOT/window_N/window.json and, with `images`, frames/NNN.<ext> (the recorded bytes, or PNG-encoded
/// `rgb` where there are none): the input of scripts/da3_predict.py.
Status writeDa3WindowInput(const std::string& root, const Window& window, bool images);

/// One window's prediction, as in the files.
struct Da3Prediction {
  std::vector<uint64_t> stamps_ns;
  std::vector<Eigen::Isometry3d> camera_from_world;
  std::vector<cv::Mat> depth;       ///< CV_32FC1
  std::vector<cv::Mat> confidence;  ///< CV_32FC1, or empty
  std::vector<PinholeIntrinsics> K;
  nlohmann::ordered_json meta = nlohmann::ordered_json::object();  ///< extra prediction.json keys
};

/// Writes the prediction files of a window (the .npy files, then prediction.json).
Status writeDa3Prediction(const std::string& root, int64_t window, const Da3Prediction& prediction);
/// Reads them. kIoError when the window has no prediction.json; kInvalidRecord (naming the file) for arrays of
/// inconsistent shapes, non-finite poses or intrinsics.
Status readDa3Prediction(const std::string& root, int64_t window, Da3Prediction* out);

class Da3Estimator : public WindowEstimator {
 public:
  Da3Estimator(std::string root, double stamp_tolerance_s);
  std::string name() const override { return "da3"; }
  bool needsRgb() const override { return false; }
  /// Reads window `window_index`'s prediction and matches its frames by stamp (every frame must be there).
  /// Diagnostics: predicted_frames, depth_width, depth_height.
  Status estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) override;

 private:
  std::string root_;
  double tolerance_ns_;
};

}  // namespace trajectory
}  // namespace uni_nav
