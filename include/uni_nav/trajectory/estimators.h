// The registry of window estimators (backends) of trajectory recovery: a name -> a WindowEstimator.
//   da3   Depth Anything 3 predictions made on a GPU machine, read from files (da3_estimator.h)
//   mono  up-to-scale monocular estimator on the CPU (mono_estimator.h): not offered yet (kUnsupported)
//   rgbd  metric RGB-D odometry, features + PnP refined by OpenCV rgbd (rgbd_estimator.h): not offered yet
//         (kUnsupported unless the param rgbd.experimental=true, for measuring it; rgbd.<field> sets RgbdOptions);
//         both build, but their windows are not accurate enough on uni_synth (docs/trajectory-recovery.md, "Backends")
//   vio   the phone's ARKit VIO with a walking plausibility check (vio_estimator.h)
// Adding a backend: its header + src/trajectory/<name>_estimator.cpp (listed in cmake/trajectory.cmake), its
// options as a field of EstimatorOptions, one branch in makeEstimator() (src/trajectory/estimators.cpp: "Backends
// are created here") and its name in estimatorNames(). ROS-free.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "uni_nav/trajectory/rgbd_estimator.h"
#include "uni_nav/trajectory/vio_check.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct EstimatorOptions {
  // da3
  std::string da3_dir;                ///< the per-window prediction folders (da3_estimator.h)
  double da3_stamp_tolerance_s = 0.002;  ///< a prediction's frame stamp may differ from the frame's by this, s
  // vio
  bool vio_check_plausibility = true;  ///< windows whose VIO is implausible for walking fail
  VioCheckOptions vio_check;
  bool vio_lidar_depth = true;  ///< the LiDAR depth is the window's depth (the anchor then checks scale ~1)
  // rgbd
  RgbdOptions rgbd;
  // mono: its options struct goes here.

  /// Backend options as "name=value" ("vio.check_plausibility=false", "da3.stamp_tolerance_s=0.01"): applied by
  /// makeEstimator() to the fields above (or the backend's own), an unknown name is an error naming the known ones.
  std::vector<std::pair<std::string, std::string>> params;
};

/// The backends offered: "da3", "vio".
std::vector<std::string> estimatorNames();

/// The backend of that name with these options. kInvalidArgument for an unknown name, a bad param or invalid
/// options (every problem listed); kUnsupported for mono and rgbd (not offered yet; rgbd with rgbd.experimental=true).
Status makeEstimator(const std::string& name, const EstimatorOptions& options, std::unique_ptr<WindowEstimator>* out);

}  // namespace trajectory
}  // namespace uni_nav
