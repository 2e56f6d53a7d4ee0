// Typed views of decoded messages: a Value (from protobuf, JSON or ROS 1) -> plain structs for the Foxglove schemas a
// phone recording uses, and sensor_msgs/Imu. Field names are the Foxglove ones (timestamp, frame_id, ...); ROS 1
// messages of the same shape read too (sensor_msgs/CompressedImage, Image, CameraInfo, NavSatFix, PoseStamped,
// TransformStamped): where the Foxglove "timestamp" is absent, header.stamp / header.frame_id are used.
//
// Every function returns kInvalidRecord naming the struct and the field ("RawImage: field 'step': ...") when a field
// is missing, of the wrong type or out of range; on error *out is unspecified. The caller adds the topic.
//
// Reading rules (shared by all):
//  - Numbers: any numeric kind where a double is expected; integers (or integral doubles) in range where an integer
//    is expected. JSON null where a double is expected reads NaN (toJson() writes NaN as null).
//  - Times: {seconds, nanos} (google.protobuf.Timestamp), {sec, nsec} (Foxglove JSON) or {secs, nsecs} (ROS 1),
//    nanoseconds in [0, 1e9). A null time (an unset protobuf Timestamp) reads 0.
//  - A null nested message (unset in protobuf) reads as that message with every field at its default (0, "").
//  - Bytes: bytes; a string that is valid base64 (JSON without a schema); an array of integers 0..255.
//  - Fixed-size arrays (K, R, P, covariances) must have exactly their length.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/mcap/value.h"

namespace uni_nav {
namespace mcap {

struct Time {
  int64_t sec = 0;
  uint32_t nsec = 0;  ///< [0, 1e9)
};

struct Vector3 {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
};

struct Quaternion {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
  double w = 1.0;  ///< a default-constructed Quaternion is the identity (a decoded one has what the message says)
};

/// foxglove.CompressedImage (sensor_msgs/CompressedImage).
struct CompressedImage {
  Time stamp;
  std::string frame_id;
  std::string format;  ///< "jpeg", "png", "webp", "avif"
  ByteArray data;
};

/// foxglove.RawImage (sensor_msgs/Image). Checked: data.size() >= step * height, and step >= width * bytes per pixel
/// for the encodings bytesPerPixel() knows.
struct RawImage {
  Time stamp;
  std::string frame_id;
  uint32_t width = 0;
  uint32_t height = 0;
  std::string encoding;  ///< "rgb8", "bgr8", "mono8", "16UC1", "32FC1", ...
  uint32_t step = 0;     ///< bytes per row
  ByteArray data;
};

/// Bytes per pixel of an image encoding: mono8 / 8UC1 1, 8UC2 / mono16 / 16UC1 / 16SC1 / yuv422 / uyvy / yuyv 2,
/// rgb8 / bgr8 / 8UC3 3, rgba8 / bgra8 / 8UC4 / 32FC1 / 32SC1 4, 16UC3 6, 64FC1 8; 0 for an unknown encoding.
uint32_t bytesPerPixel(const std::string& encoding);

/// foxglove.CameraCalibration (sensor_msgs/CameraInfo).
struct CameraCalibration {
  Time stamp;
  std::string frame_id;
  uint32_t width = 0;
  uint32_t height = 0;
  std::string distortion_model;  ///< "plumb_bob", "rational_polynomial", "kannala_brandt", ...
  std::vector<double> D;
  std::array<double, 9> K{};   ///< 3x3 row-major intrinsics
  std::array<double, 9> R{};   ///< 3x3 rectification
  std::array<double, 12> P{};  ///< 3x4 projection
};

/// foxglove.PoseInFrame (geometry_msgs/PoseStamped).
struct PoseInFrame {
  Time stamp;
  std::string frame_id;
  Vector3 position;
  Quaternion orientation;
};

/// foxglove.FrameTransform (geometry_msgs/TransformStamped: header.frame_id is the parent, transform.* the pose).
struct FrameTransform {
  Time stamp;
  std::string parent_frame_id;
  std::string child_frame_id;
  Vector3 translation;
  Quaternion rotation;
};

/// foxglove.LocationFix (sensor_msgs/NavSatFix).
struct LocationFix {
  Time stamp;
  std::string frame_id;
  double latitude = 0.0;                        ///< degrees
  double longitude = 0.0;                       ///< degrees
  double altitude = 0.0;                        ///< metres
  std::array<double, 9> position_covariance{};  ///< m^2, ENU, row-major
  /// 0 unknown, 1 approximated, 2 diagonal known, 3 known. Read from a number or from the protobuf enum's name
  /// ("UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN", optionally prefixed "COVARIANCE_TYPE_").
  uint8_t position_covariance_type = 0;
};

/// foxglove.RawAudio.
struct RawAudio {
  Time stamp;
  ByteArray data;
  std::string format;  ///< "pcm-s16"
  uint32_t sample_rate = 0;
  uint32_t number_of_channels = 0;
};

/// sensor_msgs/Imu (ros1, stamp in header.stamp) or a JSON IMU object with the same field names whose stamp is
/// header.stamp or a top-level "timestamp" (then frame_id is the top-level "frame_id", or "" when absent).
struct Imu {
  Time stamp;
  std::string frame_id;
  Quaternion orientation;
  std::array<double, 9> orientation_covariance{};
  Vector3 angular_velocity;  ///< rad/s
  std::array<double, 9> angular_velocity_covariance{};
  Vector3 linear_acceleration;  ///< m/s^2
  std::array<double, 9> linear_acceleration_covariance{};
};

/// A time value on its own (see the rules above).
Status fromValue(const Value& value, Time* out);
Status fromValue(const Value& value, CompressedImage* out);
Status fromValue(const Value& value, RawImage* out);
Status fromValue(const Value& value, CameraCalibration* out);
Status fromValue(const Value& value, PoseInFrame* out);
Status fromValue(const Value& value, FrameTransform* out);
Status fromValue(const Value& value, LocationFix* out);
Status fromValue(const Value& value, RawAudio* out);
Status fromValue(const Value& value, Imu* out);

}  // namespace mcap
}  // namespace uni_nav
