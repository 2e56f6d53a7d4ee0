// What uni_sim_view does, as library functions: the synthetic street seen from a robot base standing on it, written
// to an image file (goal images) or rendered and encoded in a loop (the sim camera's render benchmark). ROS-free.
#pragma once

#include <Eigen/Geometry>

#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/synth/view.h"

namespace uni_nav {
namespace synth {

/// "1,2.5,-3" with exactly n finite numbers -> *out; false for anything else.
bool parseNumbers(const std::string& text, size_t n, std::vector<double>* out);
/// "wheelchair" (CameraMount's defaults), "rollator" (0.42,0,0.40,0,0.14,0: the phone tilted 8 deg down as in the
/// synthetic recordings) or "X,Y,Z,ROLL,PITCH,YAW"; false for anything else.
bool parseCameraMount(const std::string& text, CameraMount* out);

/// world_from_optical of the camera `mount`ed on a base at (x, y) heading yaw, standing level on the street's
/// surface there (the top of a step on a staircase).
Eigen::Isometry3d cameraOnStreet(const StreetTerrain& terrain, const CameraMount& mount, double x, double y,
                                 double yaw);

struct ViewJob {
  ViewOptions view;    ///< the street and the image; its street_length grows to reach 100 m beyond x
  CameraMount mount;
  double x = 0, y = 0, yaw = 0;  ///< the base in the street's world frame (m, m, rad)

  mcap::Status validate() const;  ///< the view's options and a finite pose
};

/// Renders the job's view and writes it to `path`: .jpg / .jpeg as JPEG at the view's quality (as sim_camera_node
/// streams it), anything else as PNG (lossless); through path.partial, renamed when complete. kInvalidArgument for
/// an invalid job, kIoError when the image cannot be encoded or written (no .partial left behind).
mcap::Status writeViewImage(const ViewJob& job, const std::string& path);

struct ViewBench {
  Intrinsics K, K_render;  ///< the image's and the cast's intrinsics
  std::vector<double> render_ms, encode_ms, cpu_ms;  ///< per frame: wall time of the render and of the JPEG encode,
                                                     ///< process CPU time of both
};
/// Renders and JPEG-encodes `frames` (>= 1) frames while the base drives 1 m/s along its heading (a frame every
/// 0.1 s of the drive). kInvalidArgument for an invalid job or frame count.
mcap::Status benchView(const ViewJob& job, int frames, ViewBench* out);

}  // namespace synth
}  // namespace uni_nav
