// Reading a phone recording (MCAP) through a recording profile: which channel serves each stream, and the samples
// of the chosen streams in log-time order as typed values converted to ROS conventions (REP-103 axes, optical
// frames, depth in metres with NaN for invalid pixels). Built on mcap::IndexedReader + makeDecoder + fromValue;
// damaged files read as far as IndexedReader reads them. ROS-free. See docs/recording-profile.md.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/recording/profile.h"

namespace uni_nav {
namespace recording {

// --- Conventions (free functions; what the reader applies) ----------------------------------------------------------

struct Pose {
  mcap::Vector3 position;
  mcap::Quaternion orientation;  ///< x, y, z, w (not renormalised)
};

/// A vector in ARKit axes (world or device: x right, y up, z backward) in REP-103 axes (x forward, y left, z up):
/// (x, y, z) -> (-z, -x, y). Exact.
mcap::Vector3 arkitToRep103(const mcap::Vector3& v);

/// The camera poses in the REP-103 world from a recorded pose `in` (camera/device in world) of convention `c`:
///   `body`:    the camera body frame (x forward = viewing direction, y left, z up);
///   `optical`: the camera optical frame (x right, y down, z forward).
/// arkit: p = M p_arkit, R_body = M R M^T, R_optical = M R diag(1, -1, -1), M the axis map above.
/// rep103: `in` is the body pose; R_optical = R_body * R_body_optical (quaternion -0.5, 0.5, -0.5, 0.5).
void cameraPoses(const Pose& in, AxisConvention c, Pose* body, Pose* optical);

/// An IMU sample in the REP-103 body axes (x forward, y left, z up): angular velocity and linear acceleration
/// rotated (arkit) and the acceleration scaled, covariances transformed alike (C' = M C M^T, exact), orientation
/// conjugated (q' = q_M q q_M^-1: device and reference frame both re-axed). An orientation marked absent
/// (orientation_covariance[0] == -1) is left as it is. frame_id is not changed.
mcap::Imu imuToRep103(const mcap::Imu& in, AxisConvention c, double linear_acceleration_scale);

/// Depth in metres, NaN where invalid.
struct DepthImage {
  uint32_t width = 0;
  uint32_t height = 0;
  std::vector<float> metres;    ///< row-major, width * height
  std::string source_encoding;  ///< "32FC1", "16UC1", "mono16"
  double scale = 1.0;           ///< metres per raw unit that was applied
  bool confidence_applied = false;
  mcap::Timestamp confidence_log_time = 0;  ///< of the confidence image applied
  uint32_t valid_pixels = 0;
};

/// Depth conversion of one image: encoding 32FC1 (float) or 16UC1 / mono16 (uint16), little-endian, rows `step`
/// apart; raw values in options.invalid_values, NaN and infinities -> NaN; raw * scale (options.scale, or auto:
/// 32FC1 1.0, 16UC1 0.001) outside [min_range, max_range] -> NaN; with `confidence` (mono8 / 8UC1 of the same size;
/// nullptr: none) pixels below options.min_confidence -> NaN (min_confidence 0: confidence ignored).
/// kUnsupported for other encodings, kInvalidArgument for a confidence image of another size or encoding, or
/// data shorter than step * height.
Status convertDepth(const mcap::RawImage& depth, const mcap::RawImage* confidence, const DepthOptions& options,
                    DepthImage* out);

// --- Samples --------------------------------------------------------------------------------------------------------

struct PoseSample {
  Pose optical;                       ///< camera_optical in the REP-103 world (frames.world)
  Pose body;                          ///< camera body (frames.camera) in the REP-103 world
  Pose raw;                           ///< as recorded, in the recording's convention
  std::string source_frame_id;        ///< PoseInFrame frame_id / FrameTransform parent_frame_id
  std::string source_child_frame_id;  ///< FrameTransform child_frame_id ("" for PoseInFrame)
};

struct ImuSample {
  mcap::Imu imu;  ///< REP-103 body axes, frame_id = frames.imu
  mcap::Imu raw;  ///< as recorded
};

/// One sample of one stream. `data` holds the alternative for the stream (see the accessors).
struct Sample {
  Stream stream = Stream::kRgb;
  mcap::Timestamp log_time = 0;  ///< the phone's monotonic clock, ns
  mcap::Timestamp publish_time = 0;
  mcap::Time stamp;      ///< the message's header / timestamp field
  std::string frame_id;  ///< the output frame (profile frames): see docs/recording-profile.md
  std::string topic;
  uint16_t channel_id = 0;
  std::variant<std::monostate, mcap::CompressedImage, mcap::CameraCalibration, DepthImage, mcap::RawImage, PoseSample,
               ImuSample, mcap::LocationFix, mcap::RawAudio>
      data;

  const mcap::CompressedImage* rgb() const { return std::get_if<mcap::CompressedImage>(&data); }  ///< original bytes
  const mcap::CameraCalibration* calibration() const { return std::get_if<mcap::CameraCalibration>(&data); }
  const DepthImage* depth() const { return std::get_if<DepthImage>(&data); }
  const mcap::RawImage* confidence() const { return std::get_if<mcap::RawImage>(&data); }
  const PoseSample* pose() const { return std::get_if<PoseSample>(&data); }
  const ImuSample* imu() const { return std::get_if<ImuSample>(&data); }
  const mcap::LocationFix* gps() const { return std::get_if<mcap::LocationFix>(&data); }
  const mcap::RawAudio* audio() const { return std::get_if<mcap::RawAudio>(&data); }
};

// --- The reader -----------------------------------------------------------------------------------------------------

/// The channels serving a stream: every usable channel of the first topic (in the stream's `topics`) that has one.
struct StreamBinding {
  Stream stream = Stream::kRgb;
  std::string topic;
  std::vector<uint16_t> channel_ids;
  std::string schema_name;       ///< of the first channel ("" without schema)
  std::string message_encoding;  ///< of the first channel
};

/// A channel no stream reads, and why ("no stream: ...", "undecodable: ...", "schema ... not accepted ...",
/// "stream ... is served by ...").
struct SkippedChannel {
  uint16_t channel_id = 0;
  std::string topic;
  std::string schema_name;
  std::string message_encoding;
  std::string reason;
};

/// What the "recording" metadata record says (docs/recording-profile.md, "Clock").
struct RecordingInfo {
  bool has_metadata = false;  ///< a Metadata record named "recording" was found
  mcap::KeyValueMap metadata;
  std::string device;
  std::string app;
  bool has_start_unix_time = false;
  int64_t start_unix_time_ns = 0;  ///< wall time (Unix, ns) of start_log_time
  /// The log_time start_unix_time_ns refers to: metadata "start_log_time_ns", else the first message's log_time.
  mcap::Timestamp start_log_time = 0;
  mcap::Timestamp end_log_time = 0;      ///< the last message's log_time (statistics or indexes)
  std::vector<std::string> attachments;  ///< attachment names ("ground_truth.tum", ...)
};

struct ReadOptions {
  std::set<Stream> streams;                                           ///< empty: every bound stream
  mcap::Timestamp start = 0;                                          ///< log_time, inclusive
  mcap::Timestamp end = std::numeric_limits<mcap::Timestamp>::max();  ///< exclusive
  /// With start > 0: deliver first, for each calibration stream read, its last message before `start` (log_time
  /// < start), so that a reader starting mid-recording knows the intrinsics.
  bool calibrations_before_start = true;
  bool verify_crcs = true;
  bool read_ahead = true;  ///< mcap::ReadMessageOptions::read_ahead
};

/// Counts of the last read().
struct ReadStats {
  std::array<uint64_t, kStreamCount> samples{};  ///< delivered, per stream
  uint64_t problems = 0;                         ///< reported through on_problem
  uint64_t depth_without_confidence = 0;         ///< depth delivered with no confidence image within max dt
  uint64_t poses_ignored = 0;                    ///< FrameTransforms of another child frame
};

class RecordingReader {
 public:
  RecordingReader();
  ~RecordingReader();
  RecordingReader(const RecordingReader&) = delete;
  RecordingReader& operator=(const RecordingReader&) = delete;

  /// Opens a file (mapped) / a source (which must outlive the reader) and binds channels to streams. Fails only
  /// when the file cannot be opened or is not MCAP, or the profile is invalid; problems met while opening (a
  /// damaged summary, a bad "recording" metadata value) are in openProblems().
  Status open(const std::string& path, const RecordingProfile& profile);
  Status open(const mcap::Source& source, const RecordingProfile& profile);

  const RecordingProfile& profile() const { return profile_; }
  const std::vector<StreamBinding>& bindings() const { return bindings_; }
  /// nullptr when no channel serves the stream.
  const StreamBinding* binding(Stream stream) const;
  const std::vector<SkippedChannel>& skippedChannels() const { return skipped_; }
  const RecordingInfo& info() const { return info_; }
  const mcap::Summary& summary() const;
  const std::vector<Status>& openProblems() const { return open_problems_; }

  /// Unix time (ns) of a log time: start_unix_time_ns + (log_time - start_log_time). False without
  /// start_unix_time_ns in the metadata.
  bool unixTimeNs(mcap::Timestamp log_time, int64_t* out) const;

  /// The attachment of that name (the first one); kInvalidArgument when there is none.
  Status readAttachment(const std::string& name, mcap::Attachment* out) const;

  /// Return false to stop reading.
  using SampleCallback = std::function<bool(const Sample&)>;
  using ProblemCallback = std::function<void(const Status&)>;
  /// Delivers the samples of the chosen streams in log-time order (ties: file order), converted (see Sample).
  /// Problems (an undecodable message, a message of the wrong shape, a bad CRC chunk, a pose in another frame)
  /// go to `on_problem`, naming the topic and log time, and reading goes on. Depth is held back until every
  /// confidence image within confidence_max_dt of it was read (a few messages). Returns the reader's status
  /// (ok also when problems were reported); kMissingRecord when messages of the file could not be delivered
  /// because their channel has no Channel record in it (reported through on_problem; every other sample was
  /// delivered): the recording is damaged.
  Status read(const ReadOptions& options, const SampleCallback& on_sample, const ProblemCallback& on_problem = {});
  const ReadStats& lastReadStats() const { return stats_; }

  struct ChannelState;

 private:
  Status bind();
  void readInfo();

  RecordingProfile profile_;
  std::unique_ptr<mcap::FileSource> file_;
  const mcap::Source* source_ = nullptr;
  std::unique_ptr<mcap::IndexedReader> reader_;
  std::vector<StreamBinding> bindings_;
  std::vector<SkippedChannel> skipped_;
  std::vector<std::unique_ptr<ChannelState>> channels_;  ///< one per bound channel
  RecordingInfo info_;
  std::vector<Status> open_problems_;
  ReadStats stats_;
};

}  // namespace recording
}  // namespace uni_nav
