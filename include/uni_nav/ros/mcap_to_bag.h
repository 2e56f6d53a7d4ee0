// MCAP recording -> ROS 1 bag, the library behind the `mcap_to_bag` tool (its main() parses arguments and calls
// this): plain conversion (convertMcapToBag: the recording streams of a profile through RecordingToRos, every other
// channel through ChannelConverter) and training bags (writeTrainingBags in training_bag.h). Bags are written as
// OUT.partial and renamed when complete.
#pragma once

#include <rosbag/bag.h>
#include <topic_tools/shape_shifter.h>

#include <cstdint>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"
#include "uni_nav/mcap/tools.h"

namespace uni_nav {

/// How a conversion ended, for the tool's exit status (0 ok, 1 failure, 2 bad input, 64 usage).
enum class ConversionFailure {
  kNone,     ///< converted (also a damaged input that converted as far as it reads)
  kUsage,    ///< invalid options (a profile that does not load included)
  kInput,    ///< the input cannot be read / is not what it should be
  kOutput,   ///< writing failed
  /// converted and written, but messages of the input could not be delivered (their channel has no Channel record
  /// anywhere in the file): the output holds every other message; exit status 1
  kIncomplete,
};
int exitCode(ConversionFailure failure);

/// What every conversion result starts with.
struct ConversionOutcome {
  ConversionFailure failure = ConversionFailure::kNone;
  std::string error;  ///< why (failure != kNone), naming the file
};
/// `result` with its failure set: `return failed(result, ConversionFailure::kInput, "...")`.
template <typename Result>
Result failed(Result result, ConversionFailure failure, const std::string& why) {
  result.failure = failure;
  result.error = why;
  return result;
}
/// The problems of an options' validate(), joined with "; " ("" when there are none).
std::string joinProblems(const std::vector<std::string>& problems);

/// "lz4" / "bz2" / "none" -> the rosbag compression; false for anything else.
bool parseBagCompression(const std::string& name, rosbag::compression::CompressionType* out);
/// --start / --end: the MCAP tools' time argument (uni_nav/mcap/tools.h).
using mcap::parseTimeArgument;

/// Writes one message with a full connection header (type, md5, definition, callerid "/mcap_to_bag" when empty,
/// latching), so that `rosbag play` republishes it as recorded. Throws what rosbag::Bag::write throws.
void writeBagMessage(rosbag::Bag* bag, const std::string& topic, const ros::Time& time,
                     const topic_tools::ShapeShifter& message, bool latched, const std::string& callerid = "");

/// Progress on stderr for long offline jobs: a bar on a terminal, every 10 % otherwise; nothing when quiet.
class ProgressPrinter {
 public:
  ProgressPrinter(std::string tool, uint64_t t0, uint64_t t1, bool quiet);
  /// `log_time` within [t0, t1]; `what` e.g. "pass 1, 123 messages".
  void update(uint64_t log_time, const std::string& what);
  /// Resets the percentage (a new pass).
  void reset() { last_pct_ = -1; }
  /// Ends the bar line on a terminal.
  void finish();

 private:
  std::string tool_;
  uint64_t t0_, t1_;
  bool quiet_, tty_;
  int last_pct_ = -1;
};

struct McapToBagOptions {
  std::string input;   ///< IN.mcap
  std::string output;  ///< OUT.bag (written as OUT.bag.partial)
  rosbag::compression::CompressionType compression = rosbag::compression::LZ4;
  uint32_t chunk_size = 768 * 1024;
  std::set<std::string> topics;   ///< convert only these MCAP topics (empty: all)
  std::set<std::string> exclude;  ///< skip these
  uint64_t start = 0;                                        ///< log time, inclusive
  uint64_t end = std::numeric_limits<uint64_t>::max();       ///< exclusive
  bool time_range_given = false;                             ///< --start or --end was given (for the warning)
  bool header_stamps = false;  ///< bag time = the message's header stamp (channels converted one by one)
  /// "auto" | "default" | "none" | a profile YAML file.
  std::string profile = "auto";
  bool decode_rgb = false;
  bool quiet = false;

  /// Every problem (empty: valid): input/output names, chunk size, an empty time range, an empty profile name.
  std::vector<std::string> validate() const;
};

struct McapToBagResult : ConversionOutcome {
  /// What the tool prints on stdout when it succeeded: the per-topic table, skipped channels, input damage.
  std::string summary;
  /// Warnings for stderr (damage found while opening, a time range with no message, a profile without streams).
  std::vector<std::string> warnings;
  uint64_t messages_written = 0;
};

/// Converts options.input into options.output (see the tool's --help, src/tools/mcap_to_bag.cpp). Progress and
/// warnings go to stderr as they happen unless quiet.
McapToBagResult convertMcapToBag(const McapToBagOptions& options);

}  // namespace uni_nav
