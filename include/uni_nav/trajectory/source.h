// Where recovery gets its frames: a phone recording (MCAP, through the recording reader and a profile) or a TUM
// RGB-D dataset folder. Both select frames at the target rate by capture time (selection.h) and pair each RGB
// frame with the LiDAR depth (+ confidence) and the VIO pose of the same instant. Streaming: memory does not grow
// with the recording. ROS-free.
//
// MCAP: the profile's streams (docs/recording-profile.md); depth is read raw (the profile's range and confidence
// invalidation off: the anchor applies its own), only the recording's invalid markers are NaN. Intrinsics: the
// latest calibration message at or before the frame. The IMU (if any) marks frames at rest (+-imu_rest_window_s / 2:
// gyro and accelerometer steady, specific force ~ g) with the up vector in the camera optical frame.
// TUM RGB-D (a directory with rgb.txt): rgb.txt and depth.txt (timestamp + file), depth PNGs of 16 bits at
// tum_depth_scale per metre registered to the RGB image (0 = none); intrinsics from the options, else
// DIR/intrinsics.txt ("fx fy cx cy", written by uni_synth --tum-rgbd); no VIO, no IMU.
#pragma once

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/trajectory/selection.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct SourceOptions {
  SelectionOptions selection;
  bool all_frames = false;    ///< every RGB frame instead of the selection (exports)
  bool decode_rgb = true;     ///< decode the images (false: only rgb_encoded)
  bool keep_encoded = false;  ///< fill Frame::rgb_encoded
  std::string profile_path;   ///< MCAP: a recording profile YAML; "" = the default profile
  PinholeIntrinsics tum_rgb_K;   ///< TUM: fx fy cx cy (width/height from the images); invalid = DIR/intrinsics.txt
  double tum_depth_scale = 5000.0;  ///< TUM: raw depth units per metre, > 0
  double imu_rest_window_s = 1.0;   ///< s, (0, 10]
  double imu_rest_max_gyro = 0.01;  ///< mean angular rate at rest, rad/s
  double imu_rest_max_accel_std = 0.05;      ///< spread of the specific force at rest, m/s^2
  double imu_rest_gravity_tolerance = 0.5;   ///< | |mean specific force| - 9.80665 | at rest, m/s^2
  std::vector<std::string> validate() const;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// Delivers the selected frames in time order; stops at the first error on_frame returns (and returns it).
  /// Damaged input: what can be read is delivered and the problems are in describe(); the returned Status is
  /// not ok only when reading could not go on at all.
  virtual Status read(const std::function<Status(Frame&&)>& on_frame) = 0;
  /// "kind" ("mcap" / "tum_rgbd"), "path", the streams found, counts (frames read, selected, with LiDAR, with VIO,
  /// without intrinsics, ...), "problems" (the first 20) and "problem_count".
  virtual nlohmann::ordered_json describe() const = 0;
  /// The recorded span: first and last time, s (recording clock), for progress; 0 if unknown.
  double start_s = 0, end_s = 0;
};

/// Opens an MCAP recording or a TUM RGB-D folder. kIoError / kNotMcap / kInvalidArgument (a folder without
/// rgb.txt, TUM without intrinsics, a bad profile), naming the path.
Status openFrameSource(const std::string& path, const SourceOptions& options, std::unique_ptr<FrameSource>* out);

/// Writes a recording as a TUM RGB-D folder: rgb/<t>.png, depth/<t>.png (the LiDAR registered onto the RGB grid
/// with both intrinsics, 16 bits, 5000 per metre, 0 = none or low confidence), rgb.txt, depth.txt, groundtruth.txt
/// (the recording's ground_truth.tum attachment, if any), intrinsics.txt. Every RGB frame (rate_hz 0) or the
/// selection at rate_hz. Written as DIR.partial and renamed (an existing DIR is replaced).
Status exportTumRgbd(const std::string& recording, const std::string& dir, double rate_hz, int* frames = nullptr);

}  // namespace trajectory
}  // namespace uni_nav
