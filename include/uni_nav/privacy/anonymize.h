// The anonymizer behind `uni_anonymize IN.mcap OUT.mcap`: faces and license plates in the RGB stream of a phone
// recording (found through the recording profile) are detected, consolidated over frames (detect.h) and blurred;
// frames with something to blur are re-encoded at the source's size, chroma sampling and quantisation tables
// (jpeg_quality.h), every other frame keeps its exact bytes. Every other message (data, log/publish time, sequence,
// channel), every schema and channel record, attachment and metadata record is copied unchanged (the chunks are
// rebuilt: chunking and compression are not content); a metadata record "uni_anonymize" says what was done.
// Written as OUT.partial and renamed when complete. ROS-free; docs/anonymization.md.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/privacy/detect.h"
#include "uni_nav/privacy/jpeg_quality.h"
#include "uni_nav/recording/profile.h"

namespace uni_nav {
namespace privacy {

constexpr const char* kAnonymizeVersion = "1";

struct AnonymizeOptions {
  recording::RecordingProfile profile = recording::defaultProfile();  ///< finds the RGB stream
  /// Run the detectors on every k-th frame only (the frames between are covered by the tracking: keep
  /// track.hold_frames >= k - 1 and track.max_gap_frames >= k). 1: every frame.
  int detect_every = 1;
  TrackOptions track;
  BlurOptions blur;
  EncodeLikeOptions encode;  ///< quality 0: the source's own tables
  std::string preview_dir;   ///< non-empty: a contact sheet PNG of blurred frames goes there
  int preview_frames = 24;
  std::string compression;  ///< output chunk compression: "" = the input's (zstd when it has no chunks), zstd, lz4, none
  uint64_t chunk_size = 4u << 20;

  Status validate() const;  ///< every problem, one per line
};

struct ClassCounts {
  uint64_t detections = 0;             ///< boxes the detectors returned (after their thresholds and NMS)
  uint64_t frames_with_detection = 0;  ///< frames where a detector found one
  uint64_t frames_blurred = 0;         ///< frames with a box of this class blurred (detected, held or interpolated)
  uint64_t boxes_blurred = 0, boxes_held = 0, boxes_interpolated = 0;
};

struct AnonymizeReport {
  std::string input, output, rgb_topic, preview_png;
  uint64_t rgb_frames = 0;        ///< RGB messages read
  uint64_t frames_detected = 0;   ///< frames the detectors ran on
  uint64_t frames_reencoded = 0;  ///< frames with something blurred
  uint64_t frames_unchanged = 0;  ///< byte-identical copies
  uint64_t frames_dropped = 0;    ///< RGB messages that could not be decoded (not copied: they cannot be checked)
  uint64_t frames_with_detection = 0, frames_blurred = 0;  ///< any class
  uint64_t other_messages = 0, schemas = 0, channels = 0, attachments = 0, metadata = 0;
  std::map<std::string, ClassCounts> classes;  ///< "face", "license_plate"
  int source_quality = 0;           ///< IJG quality estimated from the first frame's quantisation tables
  double source_quality_mismatch = 0.0;
  std::string output_quality;       ///< "source tables (IJG ~Q)" or "IJG Q"
  uint64_t exif_dropped = 0;
  double seconds = 0, detect_seconds = 0, reencode_seconds = 0;
  std::vector<nlohmann::ordered_json> detectors;
  std::vector<Status> problems;     ///< undecodable frames, damaged input (reading went on)

  double shareWithDetection() const { return rgb_frames ? double(frames_with_detection) / rgb_frames : 0.0; }
  double framesPerSecond() const { return seconds > 0 ? rgb_frames / seconds : 0.0; }
  nlohmann::ordered_json toJson() const;
};

using AnonymizeProgress = std::function<void(uint64_t frames_done, uint64_t frames_total)>;

/// Anonymizes `in` into `out` (through out.partial). `detectors` (not owned, at least one) run on the frames picked by
/// detect_every. kIoError / kNotMcap: the input cannot be read (nothing written); kInvalidArgument: no RGB stream,
/// bad options, out == in. Damaged input: everything readable is processed, the problems are in the report.
Status anonymizeRecording(const std::string& in, const std::string& out, const AnonymizeOptions& options,
                          const std::vector<Detector*>& detectors, AnonymizeReport* report,
                          const AnonymizeProgress& progress = {});

/// A CompressedImage message with its image bytes replaced and everything else byte for byte as it was: protobuf
/// (the length-delimited field whose payload is `old_data`), ros1 (the trailing uint8[] data) or json (the base64
/// string of `old_data`). kUnsupported for other encodings, kInvalidArgument when `old_data` is not found once.
Status replaceImageData(const uint8_t* message, size_t size, const std::string& message_encoding,
                        const mcap::ByteArray& old_data, const mcap::ByteArray& new_data, mcap::ByteArray* out);

}  // namespace privacy
}  // namespace uni_nav
