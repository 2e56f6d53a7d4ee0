// One reader of camera frames for the offline tools (uni_topomap, uni_predict): a ROS bag (sensor_msgs/CompressedImage
// or sensor_msgs/Image) or an MCAP phone recording (through the recording profile), recognised by content, in message
// time order, over a time range; each frame decoded only when asked (RGB 8-bit). Errors are values (JobStatus); the
// problems met in a recording (damaged chunks, undecodable messages) are collected, reading goes on.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/recording/profile.h"

namespace rosbag {
class Bag;
}
namespace tf2 {
class BufferCore;
}

namespace uni_nav {
namespace recording {
class RecordingReader;
}

/// The outcome of an offline job, with the exit code a tool gives it: 0 ok, 1 failure (e.g. writing the output),
/// 2 bad or unreadable input.
struct JobStatus {
  enum class Kind { kOk, kBadInput, kFailure };
  Kind kind = Kind::kOk;
  std::string message;

  static JobStatus ok() { return {}; }
  static JobStatus badInput(std::string m) { return {Kind::kBadInput, std::move(m)}; }
  static JobStatus failure(std::string m) { return {Kind::kFailure, std::move(m)}; }
  explicit operator bool() const { return kind == Kind::kOk; }
  int exitCode() const { return kind == Kind::kOk ? 0 : kind == Kind::kBadInput ? 2 : 1; }
};

enum class InputKind { kBag, kMcap, kUnknown };
/// By the first bytes: "#ROSBAG V" or the MCAP magic.
InputKind sniffInput(const std::string& path);

/// One camera frame of an input.
struct SourceFrame {
  double stamp = 0.0;         ///< capture time (s): the header stamp, the message time when that is 0
  double message_time = 0.0;  ///< bag time / MCAP log time (s): when it was recorded, i.e. arrived
  std::string frame_id;       ///< header.frame_id (MCAP: the profile's camera frame)
  std::string encoding;       ///< CompressedImage format ("jpeg", ...) or Image encoding ("rgb8", ...)
  bool compressed = true;
  /// Decodes to RGB 8-bit; empty (with *error) when it does not decode. Keeps its message alive.
  std::function<cv::Mat(std::string* error)> decode;
};

struct FrameSourceOptions {
  /// Bag: a sensor_msgs/CompressedImage or sensor_msgs/Image topic ("" = the first CompressedImage topic, else the
  /// first Image topic not named depth/confidence, else the first Image topic). MCAP: the RGB stream's topic ("" =
  /// the profile's).
  std::string image_topic;
  std::string profile_file;  ///< MCAP: a recording profile ("" = the built-in one)
  std::string pose_topic;    ///< MCAP: overrides the profile's pose stream topic (when not "")
  std::optional<double> start, end;  ///< seconds after the input's first message; end exclusive
};

class FrameSource {
 public:
  ~FrameSource();
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  /// Opens `path` (a bag or an MCAP recording, by content) and chooses the image topic. Bad input: kBadInput with
  /// the file, the topic and the reason (no such file, neither format, no image topic, a topic of another type).
  static JobStatus open(const std::string& path, const FrameSourceOptions& options, std::unique_ptr<FrameSource>* out);

  InputKind kind() const { return kind_; }
  const char* kindName() const { return kind_ == InputKind::kBag ? "bag" : "mcap"; }
  const std::string& path() const { return path_; }
  const std::string& imageTopic() const { return image_topic_; }
  const std::string& imageType() const { return image_type_; }  ///< message type / schema name
  double begin() const { return begin_; }  ///< the input's first message time (s)
  double end() const { return end_; }      ///< its last message time (s)
  double rangeStart() const { return range_start_; }  ///< the frames read: message time in [rangeStart, rangeEnd)
  double rangeEnd() const { return range_end_; }      ///< +inf without options.end

  /// Streams the frames in the range in message-time order; on_frame returns false to stop. Problems of a
  /// recording go to problems() (the first 10) and problemCount(); kBadInput only when reading fails as a whole.
  JobStatus read(const std::function<bool(SourceFrame&&)>& on_frame);

  const std::vector<std::string>& problems() const { return problems_; }
  uint64_t problemCount() const { return problem_count_; }

  /// The open bag (kBag) / recording (kMcap), for other topics and streams of the same input; nullptr otherwise.
  rosbag::Bag* bag() const { return bag_.get(); }
  recording::RecordingReader* recording() const { return recording_.get(); }
  const recording::RecordingProfile& profile() const { return profile_; }
  /// Records a problem met while reading this input (counted; the first 10 kept).
  void addProblem(const std::string& problem);

 private:
  FrameSource() = default;

  InputKind kind_ = InputKind::kUnknown;
  std::string path_, image_topic_, image_type_;
  double begin_ = 0.0, end_ = 0.0, range_start_ = 0.0, range_end_ = 0.0;
  std::vector<std::string> problems_;
  uint64_t problem_count_ = 0;
  std::shared_ptr<rosbag::Bag> bag_;
  std::unique_ptr<recording::RecordingReader> recording_;
  recording::RecordingProfile profile_;
};

/// The bag's /tf and /tf_static (when they are tf2_msgs/TFMessage) in a transform buffer covering [t0, t1] (s,
/// message/stamp time) with `margin` s either side; static transforms whatever their time. Also every parent and
/// child frame seen, and the number of dynamic transforms. nullptr when the bag has neither topic.
struct BagTransforms {
  std::shared_ptr<tf2::BufferCore> buffer;
  std::vector<std::string> parents, children;  ///< sorted, unique
  size_t dynamic = 0;
};
BagTransforms readBagTransforms(rosbag::Bag& bag, double t0, double t1, double margin);

}  // namespace uni_nav
