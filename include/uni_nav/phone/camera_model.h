// Camera intrinsics for the published camera_info: from a calibration file (the camera_calibration YAML that ROS
// camera drivers read), from the intrinsics the phone sends with its frames, or "uncalibrated" (K all zero, as the
// sensor_msgs/CameraInfo convention says) -- never invented. Scaled to the published image size. ROS-free.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

struct CameraModel {
  enum class Source { kNone, kFile, kPhone };
  Source source = Source::kNone;  ///< kNone: uncalibrated (K, P zero)
  int width = 0, height = 0;      ///< the image size the numbers refer to
  std::string distortion_model = "plumb_bob";
  std::vector<double> D;                   ///< empty when uncalibrated or for the phone's (undistorted) intrinsics
  std::array<double, 9> K{};               ///< row-major
  std::array<double, 9> R{{1, 0, 0, 0, 1, 0, 0, 0, 1}};
  std::array<double, 12> P{};              ///< row-major 3x4

  bool calibrated() const { return source != Source::kNone && K[0] > 0.0; }
  /// The same camera at another image size (K and P rows scaled about pixel centres: c' = (c + 0.5) s - 0.5).
  /// An uncalibrated model only takes the new size.
  CameraModel scaledTo(int out_width, int out_height) const;
};

/// Pinhole intrinsics of a width x height image (no distortion; P = [K | 0]).
CameraModel modelFromIntrinsics(int width, int height, double fx, double fy, double cx, double cy);

/// Reads a camera_calibration YAML file (image_width, image_height, camera_name, camera_matrix, distortion_model,
/// distortion_coefficients, rectification_matrix, projection_matrix; each matrix {rows, cols, data}).
/// Errors name the file and the key.
Status loadCalibrationFile(const std::string& path, CameraModel* out);

/// Reads a pre-shared key file (docs/phone-protocol.md, "Key file"). Either hex text: only hex digits (either case)
/// and ASCII whitespace, which is ignored; an even number of digits, decoding to at least kMinKeySize bytes. Or raw
/// binary: any other content, used byte for byte, at least kMinKeySize bytes and not printable text (a passphrase or
/// a hex key with a typo would otherwise become a key no phone reproduces). Anything else is refused with the reason.
/// *world_readable is set when group or others may read the file.
Status loadKeyFile(const std::string& path, std::vector<uint8_t>* key, bool* world_readable = nullptr);

}  // namespace phone
}  // namespace uni_nav
