// mcap_to_bag: convert an MCAP recording (ros1, Foxglove protobuf or JSON channels) into a ROS 1 bag with standard
// message types and the recording's times. `mcap_to_bag --help`.
#include <rosbag/bag.h>
#include <unistd.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/mcap/reader.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/mcap_conversion.h"
#include "uni_nav/ros/recording_conversion.h"

using namespace uni_nav;
using mcap::Status;

namespace {

const char* kUsage = R"(mcap_to_bag: convert an MCAP recording into a ROS 1 bag

usage: mcap_to_bag IN.mcap OUT.bag [options]

options:
  --compression lz4|bz2|none   bag chunk compression (default lz4)
  --chunk-size BYTES           bag chunk threshold (default 786432)
  --topics A,B                 convert only these MCAP topics
  --exclude A,B                skip these MCAP topics
  --start TIME --end TIME      time range on the recording clock (seconds, or nanoseconds with "ns"; end exclusive)
  --stamps log|header          bag time = MCAP log_time (default) or the message's header stamp (channels
                               converted one by one; recording streams always use the log time)
  --profile auto|default|none|FILE
                               recording profile (config/recording_profile.yaml format). With a profile whose
                               streams are found (auto: the default profile, if it matches), the recording's
                               streams become /camera/rgb/image_raw/compressed + camera_info, /camera/depth/image_raw
                               (32FC1 metres, NaN invalid) + camera_info, /camera/depth/confidence, /vio/odom
                               (nav_msgs/Odometry) + /tf, /imu/data, /gps/fix, /audio, and /tf_static for the camera
                               frames; every other channel is converted as below (default auto)
  --decode-rgb                 also write the decoded RGB image (/camera/rgb/image_raw, bgr8)
  --quiet                      no progress bar

Channels: ros1 channels are copied byte for byte (type, md5 from the channel metadata or computed from the ros1msg
schema, callerid, latching); Foxglove CompressedImage -> sensor_msgs/CompressedImage (original bytes),
RawImage -> sensor_msgs/Image, CameraCalibration -> sensor_msgs/CameraInfo, PoseInFrame -> geometry_msgs/PoseStamped,
FrameTransform -> tf2_msgs/TFMessage (/tf_static latched), LocationFix -> sensor_msgs/NavSatFix,
RawAudio -> uni_nav/RawAudio, IMU (JSON or protobuf) -> sensor_msgs/Imu, in protobuf or JSON encoding. Channels
without a conversion are skipped and listed at the end. Damaged inputs (truncated, bad CRC) convert every complete
message; what was lost is reported. The bag is written as OUT.bag.partial and renamed when complete.
Exit status: 0 ok (also for a damaged input that converted), 1 failure, or messages that could not be delivered
(their channel has no Channel record in the input: the bag holds every other message), 2 input unreadable, 64 usage.
)";

bool parseTime(const std::string& s, uint64_t* t) {
  char* end = nullptr;
  if (s.size() > 2 && s.compare(s.size() - 2, 2, "ns") == 0) {
    *t = std::strtoull(s.c_str(), &end, 10);
    return end == s.c_str() + s.size() - 2;
  }
  const double v = std::strtod(s.c_str(), &end);
  if (*end != '\0' || !(v >= 0) || !std::isfinite(v)) return false;
  *t = static_cast<uint64_t>(std::llround(v * 1e9));
  return true;
}

std::set<std::string> splitList(const std::string& s) {
  std::set<std::string> out;
  std::stringstream ss(s);
  std::string t;
  while (std::getline(ss, t, ','))
    if (!t.empty()) out.insert(t);
  return out;
}

struct TopicStats {
  std::string mcap_type, ros_type;
  uint64_t in = 0, out = 0, failed = 0;
  std::string first_error;
};

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> pos;
  std::map<std::string, std::string> opt;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a == "--quiet") {
      quiet = true;
    } else if (a == "--decode-rgb") {
      opt["decode-rgb"] = "1";
    } else if (a.rfind("--", 0) == 0) {
      static const std::set<std::string> known = {"compression", "chunk-size", "topics", "exclude", "start", "end",
                                                  "stamps", "profile"};
      const std::string name = a.substr(2);
      if (!known.count(name) || i + 1 >= argc) {
        std::fprintf(stderr, "mcap_to_bag: unknown option or missing value: %s\n(mcap_to_bag --help)\n", a.c_str());
        return 64;
      }
      opt[name] = argv[++i];
    } else {
      pos.push_back(a);
    }
  }
  if (pos.size() != 2) {
    std::fputs(kUsage, stderr);
    return 64;
  }
  const std::string in = pos[0], out = pos[1];
  rosbag::compression::CompressionType compression = rosbag::compression::LZ4;
  if (opt.count("compression")) {
    const std::string c = opt["compression"];
    if (c == "lz4") compression = rosbag::compression::LZ4;
    else if (c == "bz2") compression = rosbag::compression::BZ2;
    else if (c == "none") compression = rosbag::compression::Uncompressed;
    else {
      std::fprintf(stderr, "mcap_to_bag: --compression must be lz4, bz2 or none\n");
      return 64;
    }
  }
  uint32_t chunk_size = 768 * 1024;
  if (opt.count("chunk-size")) chunk_size = static_cast<uint32_t>(std::strtoul(opt["chunk-size"].c_str(), nullptr, 10));
  mcap::ReadMessageOptions ro;
  if (opt.count("topics")) ro.topics = splitList(opt["topics"]);
  const std::set<std::string> exclude = opt.count("exclude") ? splitList(opt["exclude"]) : std::set<std::string>{};
  if (opt.count("start") && !parseTime(opt["start"], &ro.start)) {
    std::fprintf(stderr, "mcap_to_bag: bad --start\n");
    return 64;
  }
  if (opt.count("end") && !parseTime(opt["end"], &ro.end)) {
    std::fprintf(stderr, "mcap_to_bag: bad --end\n");
    return 64;
  }
  const bool header_stamps = opt.count("stamps") && opt["stamps"] == "header";
  if (opt.count("stamps") && opt["stamps"] != "header" && opt["stamps"] != "log") {
    std::fprintf(stderr, "mcap_to_bag: --stamps must be log or header\n");
    return 64;
  }

  std::unique_ptr<mcap::FileSource> src;
  Status s = mcap::FileSource::open(in, &src);
  if (!s) {
    std::fprintf(stderr, "mcap_to_bag: %s\n", s.describe().c_str());
    return 2;
  }
  mcap::IndexedReader reader;
  s = reader.open(*src);
  if (!s) {
    std::fprintf(stderr, "mcap_to_bag: %s\n", s.describe(in).c_str());
    return 2;
  }
  const mcap::Summary& sum = reader.summary();
  if (!sum.scan_status.isOk())
    std::fprintf(stderr, "mcap_to_bag: %s is damaged; converting every complete message: %s\n", in.c_str(),
                 sum.scan_status.describe().c_str());

  // Recording mode: the profile's streams through the recording reader, the other channels generically.
  const std::string profile_arg = opt.count("profile") ? opt["profile"] : "auto";
  recording::RecordingProfile profile = recording::defaultProfile();
  if (profile_arg != "auto" && profile_arg != "default" && profile_arg != "none") {
    s = recording::loadProfile(profile_arg, &profile);
    if (!s) {
      std::fprintf(stderr, "mcap_to_bag: %s\n", s.describe().c_str());
      return 64;
    }
  }
  recording::RecordingReader rec;
  std::set<uint16_t> stream_channels;
  std::set<recording::Stream> selected_streams;
  bool recording_mode = false;
  if (profile_arg != "none") {
    s = rec.open(*src, profile);
    if (!s) {
      std::fprintf(stderr, "mcap_to_bag: %s\n", s.describe(in).c_str());
      return 2;
    }
    // auto: a phone recording is recognised by its RGB stream; an explicit profile needs any of its streams.
    recording_mode = profile_arg == "auto" ? rec.binding(recording::Stream::kRgb) != nullptr : !rec.bindings().empty();
    if (!recording_mode && profile_arg != "auto")
      std::fprintf(stderr, "mcap_to_bag: no stream of profile '%s' found in %s; converting channels one by one\n",
                   profile.name.c_str(), in.c_str());
    if (recording_mode)
      for (const auto& b : rec.bindings()) {
        // --topics / --exclude select streams by their source topic.
        if ((!ro.topics.empty() && !ro.topics.count(b.topic)) || exclude.count(b.topic)) continue;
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
    if (exclude.count(c.topic)) continue;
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
      if (!found) std::fprintf(stderr, "mcap_to_bag: no channel with topic '%s'\n", t.c_str());
    }
  // Read only channels that convert.
  std::set<std::string> wanted;
  for (const auto& kv : converters) wanted.insert(sum.channels.at(kv.first).topic);
  ro.topics = wanted;

  const std::string partial = out + ".partial";
  rosbag::Bag bag;
  try {
    bag.open(partial, rosbag::bagmode::Write);
    bag.setCompression(compression);
    bag.setChunkThreshold(chunk_size);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mcap_to_bag: cannot write %s: %s\n", partial.c_str(), e.what());
    return 1;
  }

  const uint64_t t0 = sum.statistics.message_start_time, t1 = sum.statistics.message_end_time;
  const bool tty = isatty(STDERR_FILENO);
  int last_pct = -1;
  uint64_t written = 0;
  std::vector<Status> problems;
  std::string failure;
  // Reading errors: a message that could not be delivered (no Channel record) still gives a bag, but exit status 1.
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
  auto progress = [&](uint64_t log_time, int pass) {
    if (quiet || t1 <= t0) return;
    const int pct = static_cast<int>(100.0 * (log_time - std::min(log_time, t0)) / (t1 - t0));
    if (pct == last_pct || (!tty && pct % 10 != 0)) return;
    last_pct = pct;
    if (tty)
      std::fprintf(stderr, "\r[%-50s] %3d%% pass %d, %" PRIu64 " messages", std::string(pct / 2, '#').c_str(), pct,
                   pass, written);
    else
      std::fprintf(stderr, "mcap_to_bag: pass %d %3d%% (%" PRIu64 " messages)\n", pass, pct, written);
  };
  auto write_one = [&](const std::string& topic, const ros::Time& stamp, const topic_tools::ShapeShifter& msg,
                       bool latched, const std::string& callerid) {
    auto header = boost::make_shared<ros::M_string>();
    (*header)["topic"] = topic;
    (*header)["type"] = msg.getDataType();
    (*header)["md5sum"] = msg.getMD5Sum();
    (*header)["message_definition"] = msg.getMessageDefinition();
    (*header)["callerid"] = callerid.empty() ? std::string("/mcap_to_bag") : callerid;
    (*header)["latching"] = latched ? "1" : "0";
    bag.write(topic, stamp, msg, header);
  };

  if (recording_mode && !selected_streams.empty()) {
    RecordingToRos to_ros(profile, RecordingTopics{}.absolute(), opt.count("decode-rgb") > 0);
    recording::ReadOptions rro;
    rro.streams = selected_streams;
    rro.start = ro.start;
    rro.end = ro.end;
    std::vector<RosOutput> outs;
    bool wrote_static = false;
    std::map<std::string, std::string> stream_source;
    for (const auto& b : rec.bindings()) stream_source[recording::streamName(b.stream)] = b.topic;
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
            for (const RosOutput& o : outs) {
              write_one(o.topic, o.time, o.message, o.latched, "");
              TopicStats& out_st = stats[o.topic];
              out_st.ros_type = o.message.getDataType();
              ++out_st.out;
              ++written;
            }
            in_st.ros_type = outs.empty() ? "(with the images)" : "";
            progress(smp.log_time, 1);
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

  last_pct = -1;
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
          if (header_stamps && !header_stamp.isZero()) stamp = header_stamp;
          try {
            write_one(c.topic, stamp, shape, conv.latching(), conv.callerid());
          } catch (const std::exception& e) {
            failure = std::string("writing the bag failed: ") + e.what();
            return false;
          }
          ++st.out;
          ++written;
          progress(m.log_time, recording_mode ? 2 : 1);
          return true;
        },
        [&](const Status& p) { problems.push_back(p); });
    keep_error(s);
  }
  if (!quiet && tty) std::fprintf(stderr, "\n");
  try {
    bag.close();
  } catch (const std::exception& e) {
    failure = std::string("closing the bag failed: ") + e.what();
  }
  if (!failure.empty() || !read_error.isOk()) {
    std::fprintf(stderr, "mcap_to_bag: %s\n", failure.empty() ? read_error.describe(in).c_str() : failure.c_str());
    std::remove(partial.c_str());
    return 1;
  }
  if (std::rename(partial.c_str(), out.c_str()) != 0) {
    std::fprintf(stderr, "mcap_to_bag: cannot rename %s to %s\n", partial.c_str(), out.c_str());
    return 1;
  }

  std::printf("%s -> %s: %" PRIu64 " messages on %zu topics\n", in.c_str(), out.c_str(), written, stats.size());
  if (written == 0 && (opt.count("start") || opt.count("end")) && reader.summary().has_statistics) {
    const auto& st = reader.summary().statistics;
    std::fprintf(stderr,
                 "mcap_to_bag: warning: no message in the time range; the recording spans %.9f .. %.9f s on its "
                 "clock (--start/--end are times on that clock, not offsets from its start)\n",
                 st.message_start_time * 1e-9, st.message_end_time * 1e-9);
  }
  std::printf("  %-36s %-28s %-30s %9s %9s\n", "topic", "MCAP schema", "ROS type", "in", "written");
  uint64_t failed = 0;
  for (const auto& kv : stats) {
    std::printf("  %-36s %-28s %-30s %9" PRIu64 " %9" PRIu64 "\n", kv.first.c_str(), kv.second.mcap_type.c_str(),
                kv.second.ros_type.c_str(), kv.second.in, kv.second.out);
    if (kv.second.failed) {
      std::printf("    %" PRIu64 " messages did not convert, first: %s\n", kv.second.failed, kv.second.first_error.c_str());
      failed += kv.second.failed;
    }
  }
  if (!skipped.empty()) {
    std::printf("skipped channels (%zu):\n", skipped.size());
    for (const auto& k : skipped) std::printf("  %s\n", k.c_str());
  }
  if (!problems.empty() || !sum.scan_status.isOk()) {
    std::printf("input damage:\n");
    if (!sum.scan_status.isOk()) std::printf("  %s\n", sum.scan_status.describe(in).c_str());
    for (const auto& p : problems) std::printf("  %s\n", p.describe(in).c_str());
  }
  if (!not_delivered.isOk()) {
    std::fprintf(stderr, "mcap_to_bag: %s (the bag holds every other message)\n", not_delivered.describe(in).c_str());
    return 1;
  }
  return 0;
}
