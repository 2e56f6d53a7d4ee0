// mcap_to_bag: convert an MCAP recording (ros1, Foxglove protobuf or JSON channels) into a ROS 1 bag with standard
// message types and the recording's times; with --trajectory, training bags (the recording's images with the metric
// trajectory as nav_msgs/Odometry). `mcap_to_bag --help`. The work is done by the library (uni_nav/ros/mcap_to_bag.h,
// uni_nav/ros/training_bag.h); this file parses the arguments.
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>

#include "uni_nav/cli.h"
#include "uni_nav/mcap/tools.h"
#include "uni_nav/ros/mcap_to_bag.h"
#include "uni_nav/ros/training_bag.h"

using namespace uni_nav;
namespace cli = uni_nav::cli;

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

Exit status: 0 ok (also for a damaged input that converted), 1 failure, or messages that could not be delivered
(their channel has no Channel record in the input: the bag holds every other message), 2 input unreadable (with
--trajectory also: no accepted segment, a trajectory that is not this recording's), 64 usage.
)";

int report(ConversionFailure failure, const std::string& error, const std::string& summary) {
  // kIncomplete: the bag was written (its summary is printed), but messages could not be delivered.
  if (failure == ConversionFailure::kNone || failure == ConversionFailure::kIncomplete)
    std::fputs(summary.c_str(), stdout);
  if (failure != ConversionFailure::kNone) std::fprintf(stderr, "mcap_to_bag: %s\n", error.c_str());
  return exitCode(failure);
}

}  // namespace

int main(int argc, char** argv) {
  std::string in, out, compression_name = "lz4", topics, exclude, start, end, stamps, profile = "auto", trajectory,
                       outing;
  int64_t chunk_size = 768 * 1024;
  const double unset = std::numeric_limits<double>::quiet_NaN();  // cli::Args takes finite numbers only
  double camera_height = unset, stamp_tolerance = unset, max_gap = unset;
  bool quiet = false, decode_rgb = false;
  cli::Args args("mcap_to_bag", kUsage);
  args.option("--compression", &compression_name).option("--chunk-size", &chunk_size);
  args.option("--topics", &topics).option("--exclude", &exclude).option("--start", &start).option("--end", &end);
  args.option("--stamps", &stamps).option("--profile", &profile).flag("--decode-rgb", &decode_rgb);
  args.flag("--quiet", &quiet).option("--trajectory", &trajectory).option("--outing", &outing);
  args.option("--camera-height", &camera_height).option("--stamp-tolerance", &stamp_tolerance);
  args.option("--max-gap", &max_gap);
  args.positional("IN.mcap", &in).positional("OUT.bag (OUT_DIR with --trajectory)", &out);
  if (auto rc = args.parse(argc, argv)) return *rc;
  rosbag::compression::CompressionType compression = rosbag::compression::LZ4;
  if (!parseBagCompression(compression_name, &compression))
    return args.usage("--compression must be lz4, bz2 or none");
  if (chunk_size <= 0 || chunk_size > std::numeric_limits<uint32_t>::max())
    return args.usage("--chunk-size must be a positive number of bytes (< 4 GiB)");

  const std::pair<const char*, bool> plain_only[] = {{"--topics", !topics.empty()}, {"--exclude", !exclude.empty()},
                                                     {"--start", !start.empty()},   {"--end", !end.empty()},
                                                     {"--stamps", !stamps.empty()}, {"--decode-rgb", decode_rgb}};
  const std::pair<const char*, bool> training_only[] = {{"--outing", !outing.empty()},
                                                        {"--camera-height", !std::isnan(camera_height)},
                                                        {"--stamp-tolerance", !std::isnan(stamp_tolerance)},
                                                        {"--max-gap", !std::isnan(max_gap)}};
  if (!trajectory.empty()) {
    for (const auto& p : plain_only)
      if (p.second) return args.usage(std::string(p.first) + " does not apply with --trajectory");
    TrainingBagOptions o;
    o.recording = in;
    o.out_dir = out;
    o.trajectory = trajectory;
    o.outing = outing;
    o.profile = profile;
    o.compression = compression;
    o.chunk_size = static_cast<uint32_t>(chunk_size);
    o.quiet = quiet;
    o.camera_height = camera_height;  // NaN: the profile's
    if (!std::isnan(stamp_tolerance)) o.stamp_tolerance = stamp_tolerance;
    if (!std::isnan(max_gap)) o.max_gap = max_gap;
    const TrainingBagResult r = writeTrainingBags(o);
    return report(r.failure, r.error, r.summary);
  }
  for (const auto& p : training_only)
    if (p.second) return args.usage(std::string(p.first) + " needs --trajectory");

  McapToBagOptions o;
  o.input = in;
  o.output = out;
  o.compression = compression;
  o.chunk_size = static_cast<uint32_t>(chunk_size);
  o.topics = mcap::parseTopicList(topics);
  o.exclude = mcap::parseTopicList(exclude);
  if (!start.empty() && !parseTimeArgument(start, &o.start)) return args.usage("bad --start");
  if (!end.empty() && !parseTimeArgument(end, &o.end)) return args.usage("bad --end");
  o.time_range_given = !start.empty() || !end.empty();
  if (!stamps.empty() && stamps != "header" && stamps != "log") return args.usage("--stamps must be log or header");
  o.header_stamps = stamps == "header";
  o.profile = profile;
  o.decode_rgb = decode_rgb;
  o.quiet = quiet;
  const McapToBagResult r = convertMcapToBag(o);
  return report(r.failure, r.error, r.summary);
}
