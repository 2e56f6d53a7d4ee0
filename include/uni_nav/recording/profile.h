// Recording profile: which MCAP channels of a phone recording serve which stream (RGB, depth, pose, IMU, ...), in
// which units, frames and axis conventions; and the names of the ROS frames the streams are published in.
// Configuration, not code: a recording from another app reads with another profile (docs/recording-profile.md,
// config/recording_profile.yaml = defaultProfile(), config/recording_profile_other_app.yaml). ROS-free.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace recording {

using mcap::Status;
using mcap::StatusCode;

/// The streams of a recording. The names (streamName) are the YAML keys under `streams`.
enum class Stream : uint8_t {
  kRgb,               ///< "rgb": CompressedImage (JPEG)
  kRgbCalibration,    ///< "rgb_calibration": CameraCalibration of the RGB camera
  kDepth,             ///< "depth": RawImage 32FC1 metres or 16UC1 millimetres
  kDepthCalibration,  ///< "depth_calibration": CameraCalibration of the depth image
  kConfidence,        ///< "confidence": RawImage mono8, 0 low / 1 medium / 2 high
  kPose,              ///< "pose": PoseInFrame or FrameTransform (VIO: camera in world)
  kImu,               ///< "imu": sensor_msgs/Imu (ros1) or JSON uni_nav.Imu
  kGps,               ///< "gps": LocationFix
  kAudio,             ///< "audio": RawAudio
};
constexpr size_t kStreamCount = 9;

/// Every stream, in the order above.
const std::array<Stream, kStreamCount>& allStreams();
/// "rgb", "rgb_calibration", "depth", "depth_calibration", "confidence", "pose", "imu", "gps", "audio".
const char* streamName(Stream stream);
/// The inverse of streamName(); false for an unknown name.
bool parseStreamName(const std::string& name, Stream* out);

/// Axis conventions of poses and IMU samples in a recording.
enum class AxisConvention : uint8_t {
  /// "arkit": world y up (gravity along -y), x and z horizontal; device/camera x right, y up, z backward (the
  /// camera looks along -z). ROS (REP-103) from ARKit: x = -z, y = -x, z = y, for the world and for the device.
  kArkit,
  /// "rep103": already ROS: world x forward, y left, z up (REP-103/105); the pose's child frame is the camera body
  /// (x forward = viewing direction, y left, z up); IMU axes the same body axes.
  kRep103,
};
const char* conventionName(AxisConvention convention);
bool parseConvention(const std::string& name, AxisConvention* out);

/// Where a stream comes from.
struct StreamSource {
  /// Candidate topics, in order of preference: the first one present in the file with a usable channel wins.
  /// Empty: the stream is not read.
  std::vector<std::string> topics;
  /// Accepted schema names ("foxglove.RawImage", "sensor_msgs/Imu", "" for channels without a schema); empty: any.
  std::vector<std::string> schemas;
};

/// Depth conversion and invalidation (applied in this order; an invalid pixel reads NaN).
struct DepthOptions {
  /// Metres per raw unit; 0 = "auto": 32FC1 metres (1.0), 16UC1 / mono16 millimetres (0.001).
  double scale = 0.0;
  /// Raw values that mean "no measurement" (compared before scaling; NaN in the list matches NaN; NaN and
  /// infinite depths are always invalid).
  std::vector<double> invalid_values = {0.0, std::numeric_limits<double>::quiet_NaN()};
  double min_range = 0.1;  ///< m; nearer is invalid
  double max_range = 5.0;  ///< m; farther is invalid
  /// Pixels whose confidence (matched confidence image) is below this are invalid; 0 ignores confidence.
  int min_confidence = 1;
  /// s; a confidence image belongs to the depth image nearest in log_time, at most this far apart.
  double confidence_max_dt = 0.02;
};

struct PoseOptions {
  AxisConvention convention = AxisConvention::kArkit;
  /// The world frame the recording's poses are in (PoseInFrame frame_id, FrameTransform parent); "" accepts any.
  std::string frame_id = "arkit_world";
  /// FrameTransform only: the camera/device frame (child); transforms with another child are ignored (a /tf
  /// channel may carry several); "" accepts any.
  std::string child_frame_id;
};

struct ImuOptions {
  AxisConvention convention = AxisConvention::kArkit;
  /// Multiplies linear_acceleration (m/s^2 specific force expected; -9.80665 turns CoreMotion's g units, which
  /// point along gravity, into it). Covariance is scaled by its square.
  double linear_acceleration_scale = 1.0;
};

/// Frame names of the outputs (ROS side).
struct FrameNames {
  std::string world = "odom";                     ///< REP-105 odometry frame: the VIO world, z up
  std::string camera = "camera";                  ///< camera body: x forward, y left, z up
  std::string camera_optical = "camera_optical";  ///< x right, y down, z forward (RGB image frame)
  std::string depth_optical = "depth_optical";    ///< depth image frame (registered to the RGB camera)
  std::string imu = "imu";                        ///< IMU: the camera body axes (x forward, y left, z up)
  std::string gps = "gps";                        ///< LocationFix frame
  /// REP-105 base frame on the ground below the camera, x = the viewing direction made horizontal, z up (training
  /// bags: nav_msgs/Odometry child frame, /tf parent of `camera`)
  std::string base = "base_link";
};

/// How the phone was carried.
struct MountOptions {
  /// m: the camera above the ground (0.40 on the rollator, 0.80 in the wheelchair's holder): where training bags put
  /// the base frame; in (0, 3].
  double camera_height = 0.40;
};

struct RecordingProfile {
  std::string name;  ///< free text
  std::array<StreamSource, kStreamCount> streams;
  DepthOptions depth;
  PoseOptions pose;
  ImuOptions imu;
  FrameNames frames;
  MountOptions mount;

  const StreamSource& source(Stream s) const { return streams[static_cast<size_t>(s)]; }
  StreamSource& source(Stream s) { return streams[static_cast<size_t>(s)]; }

  /// kInvalidArgument naming the option: ranges (0 <= min_range < max_range, finite), scale >= 0,
  /// min_confidence in [0, 255], confidence_max_dt in [0, 1] s, linear_acceleration_scale finite and non-zero,
  /// non-empty frame names, non-empty topics, a topic listed by two streams, mount.camera_height in (0, 3] m.
  Status validate() const;
};

/// The profile of our phone recorder (what config/recording_profile.yaml holds).
RecordingProfile defaultProfile();

/// Parses a profile from YAML text. Keys a stream or section does not know are errors naming the key (a misspelled
/// key would otherwise silently keep its default); so are values of the wrong type. Streams not listed are not
/// read; options not given keep the defaults above. `origin` (the file name) prefixes the messages. Never throws.
Status parseProfile(const std::string& yaml_text, const std::string& origin, RecordingProfile* out);
/// Reads and parses a profile file (kIoError when it cannot be read).
Status loadProfile(const std::string& path, RecordingProfile* out);

}  // namespace recording
}  // namespace uni_nav
