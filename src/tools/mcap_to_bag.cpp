// mcap_to_bag: convert an MCAP recording (ros1, Foxglove protobuf or JSON channels) into a ROS 1 bag with standard
// message types and the recording's times; with --trajectory, training bags (the recording's images with the metric
// trajectory as nav_msgs/Odometry). `mcap_to_bag --help`. The work is done by the library (uni_nav/ros/mcap_to_bag.h,
// uni_nav/ros/training_bag.h); this file parses the arguments.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/ros/mcap_to_bag.h"
#include "uni_nav/ros/training_bag.h"

using namespace uni_nav;

namespace {

const char* kUsage = R"(mcap_to_bag: convert an MCAP recording into a ROS 1 bag

usage: mcap_to_bag IN.mcap OUT.bag [options]
       mcap_to_bag IN.mcap OUT_DIR --trajectory PREFIX|FILE.tum [training bag options]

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

Training bags (--trajectory): per accepted segment of the metric trajectory (a recovery PREFIX with
PREFIX.report.json + PREFIX.seg<N>.tum, or a plain TUM such as uni_synth's rec.tum), OUT_DIR/<outing>_seg<N>.bag
(_part<k> where the trajectory has gaps) with the original JPEGs (/camera/rgb/image_raw/compressed + camera_info)
and, at each image's capture time, nav_msgs/Odometry of the trajectory (/odom: odom -> base_link, linear position,
slerp rotation between its samples) in a REP-105 base frame on the ground below the camera, /tf (odom -> base_link
-> camera), /tf_static and /uni_nav/training_bag (latched JSON: recording, outing, segment, time range). Images
outside accepted segments are left out and counted; OUT_DIR/<outing>.training_bags.json lists the bags.
docs/training-data.md.
  --trajectory PREFIX|FILE.tum the recovery output (or a TUM file) of IN.mcap
  --outing NAME                bag names' prefix (default: IN's file name without .mcap)
  --camera-height M            camera above the ground, m (default: the profile's mount.camera_height, 0.40)
  --stamp-tolerance S          a trajectory stamp must be an image's capture time within S (default 0.001)
  --max-gap S                  trajectory samples further apart are a gap: a new bag (default 0.5)
  also --compression, --chunk-size, --profile (not none), --quiet

Exit status: 0 ok (also for a damaged input that converted), 1 failure, 2 input unreadable (with --trajectory
also: no accepted segment, a trajectory that is not this recording's), 64 usage.
)";

int usageError(const std::string& what) {
  std::fprintf(stderr, "mcap_to_bag: %s\n(mcap_to_bag --help)\n", what.c_str());
  return 64;
}

std::set<std::string> splitList(const std::string& s) {
  std::set<std::string> out;
  std::stringstream ss(s);
  std::string t;
  while (std::getline(ss, t, ','))
    if (!t.empty()) out.insert(t);
  return out;
}

bool parseNumber(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0' && std::isfinite(*out);
}

int report(ConversionFailure failure, const std::string& error, const std::string& summary) {
  if (failure != ConversionFailure::kNone) {
    std::fprintf(stderr, "mcap_to_bag: %s\n", error.c_str());
    return exitCode(failure);
  }
  std::fputs(summary.c_str(), stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> pos;
  std::map<std::string, std::string> opt;
  bool quiet = false, decode_rgb = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a == "--quiet") {
      quiet = true;
    } else if (a == "--decode-rgb") {
      decode_rgb = true;
    } else if (a.rfind("--", 0) == 0) {
      static const std::set<std::string> known = {"compression", "chunk-size", "topics", "exclude", "start", "end",
                                                  "stamps", "profile", "trajectory", "outing", "camera-height",
                                                  "stamp-tolerance", "max-gap"};
      const std::string name = a.substr(2);
      if (!known.count(name) || i + 1 >= argc) return usageError("unknown option or missing value: " + a);
      opt[name] = argv[++i];
    } else {
      pos.push_back(a);
    }
  }
  if (pos.size() != 2) {
    std::fputs(kUsage, stderr);
    return 64;
  }
  rosbag::compression::CompressionType compression = rosbag::compression::LZ4;
  if (opt.count("compression") && !parseBagCompression(opt["compression"], &compression))
    return usageError("--compression must be lz4, bz2 or none");
  uint32_t chunk_size = 768 * 1024;
  if (opt.count("chunk-size")) chunk_size = static_cast<uint32_t>(std::strtoul(opt["chunk-size"].c_str(), nullptr, 10));
  const std::string profile = opt.count("profile") ? opt["profile"] : "auto";

  if (opt.count("trajectory")) {
    for (const char* other : {"topics", "exclude", "start", "end", "stamps"})
      if (opt.count(other)) return usageError(std::string("--") + other + " does not apply with --trajectory");
    if (decode_rgb) return usageError("--decode-rgb does not apply with --trajectory");
    TrainingBagOptions o;
    o.recording = pos[0];
    o.out_dir = pos[1];
    o.trajectory = opt["trajectory"];
    if (opt.count("outing")) o.outing = opt["outing"];
    o.profile = profile;
    o.compression = compression;
    o.chunk_size = chunk_size;
    o.quiet = quiet;
    const std::pair<const char*, double*> numbers[] = {
        {"camera-height", &o.camera_height}, {"stamp-tolerance", &o.stamp_tolerance}, {"max-gap", &o.max_gap}};
    for (const auto& n : numbers)
      if (opt.count(n.first) && !parseNumber(opt[n.first], n.second))
        return usageError(std::string("--") + n.first + " needs a number");
    const TrainingBagResult r = writeTrainingBags(o);
    return report(r.failure, r.error, r.summary);
  }
  for (const char* only : {"outing", "camera-height", "stamp-tolerance", "max-gap"})
    if (opt.count(only)) return usageError(std::string("--") + only + " needs --trajectory");

  McapToBagOptions o;
  o.input = pos[0];
  o.output = pos[1];
  o.compression = compression;
  o.chunk_size = chunk_size;
  if (opt.count("topics")) o.topics = splitList(opt["topics"]);
  if (opt.count("exclude")) o.exclude = splitList(opt["exclude"]);
  if (opt.count("start") && !parseTimeArgument(opt["start"], &o.start)) return usageError("bad --start");
  if (opt.count("end") && !parseTimeArgument(opt["end"], &o.end)) return usageError("bad --end");
  o.time_range_given = opt.count("start") || opt.count("end");
  if (opt.count("stamps") && opt["stamps"] != "header" && opt["stamps"] != "log")
    return usageError("--stamps must be log or header");
  o.header_stamps = opt.count("stamps") && opt["stamps"] == "header";
  o.profile = profile;
  o.decode_rgb = decode_rgb;
  o.quiet = quiet;
  const McapToBagResult r = convertMcapToBag(o);
  return report(r.failure, r.error, r.summary);
}
