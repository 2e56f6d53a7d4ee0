#include "uni_nav/ros/mcap_to_bag.h"

#include <unistd.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>

#include "../core/format.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/mcap_conversion.h"
#include "uni_nav/ros/recording_conversion.h"

namespace uni_nav {

using detail::format;
using mcap::Status;

int exitCode(ConversionFailure failure) {
  switch (failure) {
    case ConversionFailure::kNone:
      return 0;
    case ConversionFailure::kUsage:
      return 64;
    case ConversionFailure::kInput:
      return 2;
    case ConversionFailure::kOutput:
    case ConversionFailure::kIncomplete:
      return 1;
  }
  return 1;
}

std::string joinProblems(const std::vector<std::string>& problems) {
  std::string all;
  for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
  return all;
}

bool parseBagCompression(const std::string& name, rosbag::compression::CompressionType* out) {
  if (name == "lz4") *out = rosbag::compression::LZ4;
  else if (name == "bz2") *out = rosbag::compression::BZ2;
  else if (name == "none") *out = rosbag::compression::Uncompressed;
  else return false;
  return true;
}

void writeBagMessage(rosbag::Bag* bag, const std::string& topic, const ros::Time& time,
                     const topic_tools::ShapeShifter& msg, bool latched, const std::string& callerid) {
  auto header = boost::make_shared<ros::M_string>();
  (*header)["topic"] = topic;
  (*header)["type"] = msg.getDataType();
  (*header)["md5sum"] = msg.getMD5Sum();
  (*header)["message_definition"] = msg.getMessageDefinition();
  (*header)["callerid"] = callerid.empty() ? std::string("/mcap_to_bag") : callerid;
  (*header)["latching"] = latched ? "1" : "0";
  bag->write(topic, time, msg, header);
}

ProgressPrinter::ProgressPrinter(std::string tool, uint64_t t0, uint64_t t1, bool quiet)
    : tool_(std::move(tool)), t0_(t0), t1_(t1), quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0) {}

void ProgressPrinter::update(uint64_t log_time, const std::string& what) {
  if (quiet_ || t1_ <= t0_) return;
  const int pct =
      std::min(100, static_cast<int>(100.0 * static_cast<double>(log_time - std::min(log_time, t0_)) / (t1_ - t0_)));
  if (pct == last_pct_ || (!tty_ && pct % 10 != 0)) return;
  last_pct_ = pct;
  if (tty_)
    std::fprintf(stderr, "\r[%-50s] %3d%% %s", std::string(pct / 2, '#').c_str(), pct, what.c_str());
  else
    std::fprintf(stderr, "%s: %3d%% %s\n", tool_.c_str(), pct, what.c_str());
}

void ProgressPrinter::finish() {
  if (!quiet_ && tty_) std::fprintf(stderr, "\n");
}

std::vector<std::string> McapToBagOptions::validate() const {
  std::vector<std::string> p;
  if (input.empty()) p.push_back("no input MCAP file");
  if (output.empty()) p.push_back("no output bag");
  if (chunk_size == 0) p.push_back("--chunk-size must be > 0");
  if (end <= start) p.push_back("--end must be after --start");
  if (profile.empty()) p.push_back("--profile must be auto, default, none or a file");
  return p;
}

namespace {

struct TopicStats {
  std::string mcap_type, ros_type;
  uint64_t in = 0, out = 0, failed = 0;
  std::string first_error;
};

}  // namespace

McapToBagResult convertMcapToBag(const McapToBagOptions& o) {
  McapToBagResult result;
  auto warn = [&](const std::string& w) {
    std::fprintf(stderr, "mcap_to_bag: %s\n", w.c_str());
    result.warnings.push_back(w);
  };
  const std::string bad_options = joinProblems(o.validate());
  if (!bad_options.empty()) return failed(result, ConversionFailure::kUsage, bad_options);
  const std::string& in = o.input;
  const std::string& out = o.output;
  mcap::ReadMessageOptions ro;
  ro.topics = o.topics;
  ro.start = o.start;
  ro.end = o.end;

  std::unique_ptr<mcap::FileSource> src;
  Status s = mcap::FileSource::open(in, &src);
  if (!s) return failed(result, ConversionFailure::kInput, s.describe());
  mcap::IndexedReader reader;
  s = reader.open(*src);
  if (!s) return failed(result, ConversionFailure::kInput, s.describe(in));
  const mcap::Summary& sum = reader.summary();
  if (!sum.scan_status.isOk())
    warn(in + " is damaged; converting every complete message: " + sum.scan_status.describe());

  // Recording mode: the profile's streams through the recording reader, the other channels generically.
  recording::RecordingProfile profile = recording::defaultProfile();
  if (o.profile != "auto" && o.profile != "default" && o.profile != "none") {
    s = recording::loadProfile(o.profile, &profile);
    if (!s) return failed(result, ConversionFailure::kUsage, s.describe());
  }
  recording::RecordingReader rec;
  std::set<uint16_t> stream_channels;
  std::set<recording::Stream> selected_streams;
  bool recording_mode = false;
  if (o.profile != "none") {
    s = rec.open(*src, profile);
    if (!s) return failed(result, ConversionFailure::kInput, s.describe(in));
    // auto: a phone recording is recognised by its RGB stream; an explicit profile needs any of its streams.
    recording_mode = o.profile == "auto" ? rec.binding(recording::Stream::kRgb) != nullptr : !rec.bindings().empty();
    if (!recording_mode && o.profile != "auto")
      warn("no stream of profile '" + profile.name + "' found in " + in + "; converting channels one by one");
    if (recording_mode)
      for (const auto& b : rec.bindings()) {
        // --topics / --exclude select streams by their source topic.
        if ((!ro.topics.empty() && !ro.topics.count(b.topic)) || o.exclude.count(b.topic)) continue;
        stream_channels.insert(b.channel_ids.begin(), b.channel_ids.end());
        selected_streams.insert(b.stream);
      }
  }

  // One converter per channel; skipped channels with their reason.
  std::map<uint16_t, std::unique_ptr<ChannelConverter>> converters;
  std::vector<std::string> skipped;
  std::map<std::string, TopicStats> stats;
  for (const auto& kv : sum.channels) {
    const mcap::Channel& c = kv.second;
    if (!ro.topics.empty() && !ro.topics.count(c.topic)) continue;
    if (o.exclude.count(c.topic)) continue;
    if (stream_channels.count(c.id)) continue;  // converted as a recording stream
    const auto sc = sum.schemas.find(c.schema_id);
    const mcap::Schema* schema = sc == sum.schemas.end() ? nullptr : &sc->second;
    std::unique_ptr<ChannelConverter> conv;
    Status cs = ChannelConverter::create(c, schema, &conv);
    if (!cs) {
      skipped.push_back(c.topic + " [" + c.message_encoding + "/" + (schema ? schema->name : "no schema") + "]: " +
                        cs.message);
      continue;
    }
    TopicStats& st = stats[c.topic];
    st.mcap_type = schema ? schema->name : "";
    st.ros_type = conv->rosType();
    converters[c.id] = std::move(conv);
  }
  if (!ro.topics.empty())
    for (const auto& t : ro.topics) {
      bool found = false;
      for (const auto& kv : sum.channels) found = found || kv.second.topic == t;
      if (!found) warn("no channel with topic '" + t + "'");
    }
  // Read only channels that convert.
  std::set<std::string> wanted;
  for (const auto& kv : converters) wanted.insert(sum.channels.at(kv.first).topic);
  ro.topics = wanted;

  const std::string partial = out + ".partial";
  rosbag::Bag bag;
  try {
    bag.open(partial, rosbag::bagmode::Write);
    bag.setCompression(o.compression);
    bag.setChunkThreshold(o.chunk_size);
  } catch (const std::exception& e) {
    return failed(result, ConversionFailure::kOutput, "cannot write " + partial + ": " + e.what());
  }

  ProgressPrinter progress("mcap_to_bag", sum.statistics.message_start_time, sum.statistics.message_end_time,
                           o.quiet);
  uint64_t written = 0;
  std::vector<Status> problems;
  std::string failure;
  // Reading errors: a message that could not be delivered (no Channel record) still gives a bag, but kIncomplete.
  Status read_error, not_delivered;
  auto keep_error = [&](const Status& r) {
    if (r.code == mcap::StatusCode::kMissingRecord) {
      if (not_delivered.isOk()) not_delivered = r;
    } else if (!r.isOk() && read_error.isOk()) {
      read_error = r;
    }
  };
  // Messages on a channel without a Channel record (known from the summary) cannot convert, whatever is read.
  for (const Status& p : sum.problems)
    if (p.code == mcap::StatusCode::kMissingRecord) keep_error(p);
  topic_tools::ShapeShifter shape;
  auto show = [&](uint64_t log_time, int pass) {
    progress.update(log_time, format("pass %d, %" PRIu64 " messages", pass, written));
  };
  auto write_one = [&](const std::string& topic, const ros::Time& stamp, const topic_tools::ShapeShifter& msg,
                       bool latched, const std::string& callerid) {
    writeBagMessage(&bag, topic, stamp, msg, latched, callerid);
  };

  if (recording_mode && !selected_streams.empty()) {
    RecordingToRos to_ros(profile, RecordingTopics{}.absolute(), o.decode_rgb);
    recording::ReadOptions rro;
    rro.streams = selected_streams;
    rro.start = ro.start;
    rro.end = ro.end;
    std::vector<RosOutput> outs;
    bool wrote_static = false;
    try {
      s = rec.read(
          rro,
          [&](const recording::Sample& smp) {
            if (!wrote_static) {
              // Calibrations from before --start are delivered first: the static tf stays inside the range.
              const RosOutput st = to_ros.staticTransforms(toRosTime(std::max(smp.log_time, ro.start)));
              write_one(st.topic, st.time, st.message, true, "");
              wrote_static = true;
            }
            outs.clear();
            const Status cs = to_ros.convert(smp, &outs);
            TopicStats& in_st = stats[std::string("[") + recording::streamName(smp.stream) + "] " + smp.topic];
            in_st.mcap_type = "stream " + std::string(recording::streamName(smp.stream));
            ++in_st.in;
            if (!cs) {
              if (in_st.failed++ == 0) in_st.first_error = cs.describe();
              return true;
            }
            for (const RosOutput& ro_out : outs) {
              write_one(ro_out.topic, ro_out.time, ro_out.message, ro_out.latched, "");
              TopicStats& out_st = stats[ro_out.topic];
              out_st.ros_type = ro_out.message.getDataType();
              ++out_st.out;
              ++written;
            }
            in_st.ros_type = outs.empty() ? "(with the images)" : "";
            show(smp.log_time, 1);
            return true;
          },
          [&](const Status& p) { problems.push_back(p); });
    } catch (const std::exception& e) {
      failure = std::string("writing the bag failed: ") + e.what();
    }
    keep_error(s);
    for (const auto& k : rec.skippedChannels())
      if (!converters.count(k.channel_id) && !stream_channels.count(k.channel_id) &&
          k.reason.find("no stream") == std::string::npos)
        skipped.push_back(k.topic + ": " + k.reason);
  }

  progress.reset();
  if (!wanted.empty() && failure.empty()) {
    s = reader.readMessages(
        ro,
        [&](const mcap::Message& m, const mcap::Channel& c, const mcap::Schema*) {
          TopicStats& st = stats[c.topic];
          ++st.in;
          const ChannelConverter& conv = *converters.at(c.id);
          ros::Time stamp = toRosTime(m.log_time);
          ros::Time header_stamp = stamp;
          Status cs = conv.convert(m, &shape, &header_stamp);
          if (!cs) {
            if (st.failed++ == 0) st.first_error = cs.describe();
            return true;
          }
          if (o.header_stamps && !header_stamp.isZero()) stamp = header_stamp;
          try {
            write_one(c.topic, stamp, shape, conv.latching(), conv.callerid());
          } catch (const std::exception& e) {
            failure = std::string("writing the bag failed: ") + e.what();
            return false;
          }
          ++st.out;
          ++written;
          show(m.log_time, recording_mode ? 2 : 1);
          return true;
        },
        [&](const Status& p) { problems.push_back(p); });
    keep_error(s);
  }
  progress.finish();
  try {
    bag.close();
  } catch (const std::exception& e) {
    failure = std::string("closing the bag failed: ") + e.what();
  }
  if (!failure.empty() || !read_error.isOk()) {
    std::remove(partial.c_str());
    return failed(result, ConversionFailure::kOutput, failure.empty() ? read_error.describe(in) : failure);
  }
  if (std::rename(partial.c_str(), out.c_str()) != 0) {
    std::remove(partial.c_str());
    return failed(result, ConversionFailure::kOutput, "cannot rename " + partial + " to " + out);
  }
  result.messages_written = written;

  std::string& text = result.summary;
  text += format("%s -> %s: %" PRIu64 " messages on %zu topics\n", in.c_str(), out.c_str(), written, stats.size());
  if (written == 0 && o.time_range_given && reader.summary().has_statistics) {
    const auto& st = reader.summary().statistics;
    warn(format("warning: no message in the time range; the recording spans %.9f .. %.9f s on its clock "
                "(--start/--end are times on that clock, not offsets from its start)",
                st.message_start_time * 1e-9, st.message_end_time * 1e-9));
  }
  text += format("  %-36s %-28s %-30s %9s %9s\n", "topic", "MCAP schema", "ROS type", "in", "written");
  for (const auto& kv : stats) {
    text += format("  %-36s %-28s %-30s %9" PRIu64 " %9" PRIu64 "\n", kv.first.c_str(), kv.second.mcap_type.c_str(),
                   kv.second.ros_type.c_str(), kv.second.in, kv.second.out);
    if (kv.second.failed)
      text += format("    %" PRIu64 " messages did not convert, first: ", kv.second.failed) + kv.second.first_error +
              "\n";
  }
  if (!skipped.empty()) {
    text += format("skipped channels (%zu):\n", skipped.size());
    for (const auto& k : skipped) text += "  " + k + "\n";
  }
  if (!problems.empty() || !sum.scan_status.isOk()) {
    text += "input damage:\n";
    if (!sum.scan_status.isOk()) text += "  " + sum.scan_status.describe(in) + "\n";
    for (const auto& p : problems) text += "  " + p.describe(in) + "\n";
  }
  if (!not_delivered.isOk()) {
    result.failure = ConversionFailure::kIncomplete;
    result.error = not_delivered.describe(in) + " (the bag holds every other message)";
  }
  return result;
}

}  // namespace uni_nav
