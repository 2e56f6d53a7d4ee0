// uni_topomap: a topological map (goal images at a spacing in metres of travelled path or in seconds) from a ROS bag
// or a phone recording (MCAP), in the layout the policy node reads (0.png, 1.png, ... + topomap.yaml).
// `uni_topomap --help`. Node choice: uni_nav::policy::TopomapBuilder (topomap_builder.h).
#include <fcntl.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
#include <tf2_msgs/TFMessage.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/ros/image_conversion.h"
#include "uni_nav/policy/topomap_builder.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"

namespace fs = std::filesystem;
using namespace uni_nav;
using policy::CandidateFrame;
using policy::Pose2D;
using policy::SpacingMode;
using policy::TopomapBuilder;

namespace {

const char* kUsage =
    R"(uni_topomap: build a topological map (goal images along a route) from a ROS bag or a phone recording

usage: uni_topomap INPUT (--spacing-m D | --spacing-s T) --out DIR [options]

INPUT                 a ROS bag (.bag) or a phone recording (.mcap; recognised by content)
--spacing-m D         a node every D metres of travelled path (needs poses; standing still adds no node)
--spacing-s T         a node every T seconds of capture time
--out DIR             the map directory: 0.png, 1.png, ... along the route + topomap.yaml; built as DIR.partial
                      and renamed when complete
options:
  --image-topic T     bag: sensor_msgs/CompressedImage or sensor_msgs/Image (rgb8, bgr8, mono8) topic (default:
                      the first CompressedImage topic, else the first Image topic not named depth/confidence);
                      MCAP: the RGB stream's topic (default: the recording profile's)
  --odom-topic T      bag: nav_msgs/Odometry topic (default: the first one; without one, /tf is used if present);
                      MCAP: the pose stream's topic (default: the profile's, the VIO camera pose)
  --tf-frames W:B     bag without odometry: the pose of frame B in frame W from /tf + /tf_static (default: W the
                      root of the tree, preferring odom, map, world; B base_link, base_footprint or the images'
                      frame)
  --start S --end S   only frames from S to E seconds after the start of the input (E exclusive)
  --max-width W       downscale wider images to W pixels wide, keeping the aspect ratio (default: keep the size)
  --include-last      the final frame is a node too
  --force             replace an existing, non-empty DIR
  --profile YAML      MCAP: recording profile (config/recording_profile.yaml format; default: the built-in one)
  --smooth S          metres: positions averaged over S seconds before the path length integrates them
                      (default 0.25; 0 = raw)
  --max-speed V       metres: a pose step faster than V m/s (and longer than 0.3 m) is a jump (relocalisation):
                      reported, not counted as travel (default 3.0)
  --quiet             no progress on stderr
  --help              this text

Poses: bag Odometry (pose.pose) or /tf, interpolated at each image's header stamp; MCAP: the pose stream's camera
body pose (REP-103 world), interpolated at each image's stamp. The first frame (with a pose, in metres mode) is
node 0; images are decoded only for nodes, written as PNG. An image that does not decode is skipped and counted,
and the next frame takes its place. topomap.yaml: source, topics, pose source, spacing, per node its index,
capture stamp, message time, x, y, yaw and path length (with poses).
Exit status: 0 ok, 1 failure (writing the map), 2 input error (missing or unreadable input, no image topic, metres
without poses, time going backwards, no node, an existing DIR without --force), 64 usage; the output is never left
half written under DIR.
)";

constexpr int kExitFailure = 1;
constexpr int kExitInput = 2;

/// Input errors (exit 2).
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
/// Everything else (exit 1).
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

struct Args {
  std::string input, out, image_topic, odom_topic, tf_frames, profile;
  std::optional<double> spacing_m, spacing_s, start, end, smooth, max_speed;
  int max_width = 0;
  bool include_last = false, force = false, quiet = false;
};

/// The command line (uni_nav::cli). std::nullopt: main returns *status (0 after --help, 64 after a usage error,
/// already reported).
std::optional<Args> parseArgs(int argc, char** argv, int* status) {
  Args a;
  const double unset = std::numeric_limits<double>::quiet_NaN();  // the parser refuses NaN input
  double spacing_m = unset, spacing_s = unset, start = unset, end = unset, smooth = unset, max_speed = unset;
  uni_nav::cli::Args args("uni_topomap", kUsage);
  args.positional("INPUT", &a.input).option("--spacing-m", &spacing_m).option("--spacing-s", &spacing_s);
  args.option("--out", &a.out).option("--image-topic", &a.image_topic).option("--odom-topic", &a.odom_topic);
  args.option("--tf-frames", &a.tf_frames).option("--start", &start).option("--end", &end);
  args.option("--max-width", &a.max_width).option("--profile", &a.profile).option("--smooth", &smooth);
  args.option("--max-speed", &max_speed).flag("--include-last", &a.include_last).flag("--force", &a.force);
  args.flag("--quiet", &a.quiet);
  if (auto rc = args.parse(argc, argv)) {
    *status = *rc;
    return std::nullopt;
  }
  auto given = [](double v) { return std::isnan(v) ? std::optional<double>() : std::optional<double>(v); };
  a.spacing_m = given(spacing_m);
  a.spacing_s = given(spacing_s);
  a.start = given(start);
  a.end = given(end);
  a.smooth = given(smooth);
  a.max_speed = given(max_speed);
  std::string why;
  if (a.spacing_m.has_value() == a.spacing_s.has_value())
    why = "give one of --spacing-m and --spacing-s";
  else if (!((a.spacing_m ? *a.spacing_m : *a.spacing_s) > 0))
    why = "the spacing must be > 0";
  else if (a.out.empty())
    why = "--out DIR is required";
  else if (a.start && *a.start < 0)
    why = "--start must be >= 0";
  else if (a.end && *a.end <= a.start.value_or(0.0))
    why = "--end must be after --start";
  else if (a.smooth && *a.smooth < 0)
    why = "--smooth must be >= 0";
  else if (a.max_speed && !(*a.max_speed > 0))
    why = "--max-speed must be > 0";
  else if (!a.tf_frames.empty() && a.tf_frames.find(':') == std::string::npos)
    why = "--tf-frames must be WORLD:BODY";
  else if (a.max_width < 0 || a.max_width > 100000)
    why = "--max-width must be a positive integer";
  if (!why.empty()) {
    *status = args.usage(why);
    return std::nullopt;
  }
  return a;
}

// --- Images ---------------------------------------------------------------------------------------------------------

/// A frame's image, decoded only when the frame becomes a node.
using Decoder = std::function<cv::Mat(std::string* error)>;  ///< BGR 8-bit, empty + error when it fails

cv::Mat toBgr(const cv::Mat& rgb) {
  cv::Mat bgr;
  if (!rgb.empty()) cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

cv::Mat decodeCompressed(const uint8_t* data, size_t size, const std::string& format, std::string* error) {
  return toBgr(uni_nav::compressedToRgb(data, size, format, error));
}

cv::Mat decodeRaw(const sensor_msgs::Image& m, std::string* error) {
  // The map's nodes: 8-bit colour or grey only (a depth or float image is an input error, not a node).
  if (m.encoding != "rgb8" && m.encoding != "bgr8" && m.encoding != "mono8") {
    *error = "unsupported encoding '" + m.encoding + "' (rgb8, bgr8, mono8)";
    return {};
  }
  return toBgr(uni_nav::rosImageToRgb(m, error));
}

// --- Frames from the inputs -----------------------------------------------------------------------------------------

struct Frame {
  double stamp = 0.0;         ///< capture time (header stamp; the message time when it is 0)
  double message_time = 0.0;  ///< bag time / MCAP log time
  Decoder decode;
};

struct PoseSource {
  std::string type;  ///< odometry, tf, vio, none
  std::string topic, frame, child_frame;
};

/// What an input gives: the frames in order (through a callback) and the poses.
struct Input {
  std::string type;  ///< bag, mcap
  std::string image_topic, image_type;
  PoseSource pose_source;
  size_t pose_count = 0;                                       ///< poses read (tf: dynamic transforms)
  std::function<std::optional<Pose2D>(double stamp)> pose_at;  ///< empty without a pose source
  double begin = 0.0, end = 0.0;                               ///< the input's time span (message times)
  std::vector<std::string> problems;
  uint64_t problem_count = 0;
  /// Reads the frames in the time range (message-time order), calling on_frame for each.
  std::function<void(const std::function<void(const Frame&)>& on_frame)> read;
};

double toSeconds(const ros::Time& t) { return static_cast<double>(t.sec) + static_cast<double>(t.nsec) * 1e-9; }

ros::Time fromSeconds(double s) {
  if (!(s > 0)) return ros::Time(0, 0);
  if (s > 4.29e9) return ros::TIME_MAX;
  return ros::Time(s);
}

double yawOfForward(const geometry_msgs::Quaternion& q, bool optical) {
  if (!optical) return policy::yawOf(q.x, q.y, q.z, q.w);
  // Optical frame (x right, y down, z forward): where its z axis points.
  return std::atan2(2.0 * (q.y * q.z - q.w * q.x), 2.0 * (q.x * q.z + q.w * q.y));
}

bool containsWord(const std::string& topic, const char* word) { return topic.find(word) != std::string::npos; }

std::unique_ptr<Input> openBag(const Args& args, SpacingMode mode, std::shared_ptr<rosbag::Bag>* keep) {
  auto bag = std::make_shared<rosbag::Bag>();
  try {
    bag->open(args.input, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw InputError(args.input + ": not a readable ROS bag: " + e.what());
  }
  *keep = bag;
  auto in = std::make_unique<Input>();
  in->type = "bag";
  std::vector<std::pair<std::string, std::string>> topics;  // in connection order, unique
  {
    rosbag::View all(*bag);
    in->begin = toSeconds(all.getBeginTime());
    in->end = toSeconds(all.getEndTime());
    std::set<std::string> seen;
    for (const rosbag::ConnectionInfo* c : all.getConnections())
      if (seen.insert(c->topic).second) topics.emplace_back(c->topic, c->datatype);
  }
  auto typeOf = [&](const std::string& topic) -> std::string {
    for (const auto& [t, ty] : topics)
      if (t == topic) return ty;
    return "";
  };
  std::string image_list;
  for (const auto& [t, ty] : topics)
    if (ty == "sensor_msgs/CompressedImage" || ty == "sensor_msgs/Image") image_list += " " + t + " [" + ty + "]";
  if (image_list.empty()) image_list = " none";

  // The image topic.
  if (!args.image_topic.empty()) {
    const std::string ty = typeOf(args.image_topic);
    if (ty.empty()) throw InputError(args.input + ": no topic " + args.image_topic + "; image topics:" + image_list);
    if (ty != "sensor_msgs/CompressedImage" && ty != "sensor_msgs/Image")
      throw InputError(args.input + ": " + args.image_topic + " is " + ty +
                       ", not sensor_msgs/CompressedImage or sensor_msgs/Image");
    in->image_topic = args.image_topic;
  } else {
    for (const auto& [t, ty] : topics)
      if (ty == "sensor_msgs/CompressedImage" && in->image_topic.empty()) in->image_topic = t;
    for (int pass = 0; pass < 2 && in->image_topic.empty(); ++pass)
      for (const auto& [t, ty] : topics)
        if (ty == "sensor_msgs/Image" && in->image_topic.empty() &&
            (pass == 1 || (!containsWord(t, "depth") && !containsWord(t, "confidence"))))
          in->image_topic = t;
    if (in->image_topic.empty())
      throw InputError(args.input + ": no image topic (sensor_msgs/CompressedImage or sensor_msgs/Image)");
  }
  in->image_type = typeOf(in->image_topic);

  // Poses: Odometry, else /tf.
  std::string odom = args.odom_topic;
  if (!odom.empty()) {
    const std::string ty = typeOf(odom);
    if (ty.empty()) throw InputError(args.input + ": no topic " + odom + " (--odom-topic)");
    if (ty != "nav_msgs/Odometry") throw InputError(args.input + ": " + odom + " is " + ty + ", not nav_msgs/Odometry");
  } else {
    for (const auto& [t, ty] : topics)
      if (ty == "nav_msgs/Odometry" && odom.empty()) odom = t;
  }
  const double t0 = in->begin + args.start.value_or(0.0);
  const double t1 = args.end ? in->begin + *args.end : in->end + 1.0;
  const double margin = 1.0;  // poses around the range, for interpolation at its ends
  if (!odom.empty()) {
    in->pose_source.type = "odometry";
    in->pose_source.topic = odom;
    auto track = std::make_shared<policy::PoseTrack>(0.5, 0.1);
    rosbag::View v(*bag, rosbag::TopicQuery(odom), fromSeconds(t0 - margin), fromSeconds(t1 + margin));
    for (const rosbag::MessageInstance& m : v) {
      const auto o = m.instantiate<nav_msgs::Odometry>();
      if (!o) continue;
      if (in->pose_source.frame.empty()) {
        in->pose_source.frame = o->header.frame_id;
        in->pose_source.child_frame = o->child_frame_id;
      }
      const double stamp = o->header.stamp.isZero() ? toSeconds(m.getTime()) : toSeconds(o->header.stamp);
      const auto& p = o->pose.pose;
      track->add(stamp, Pose2D{p.position.x, p.position.y, yawOfForward(p.orientation, false)});
    }
    in->pose_count = track->size();
    in->pose_at = [track](double stamp) { return track->at(stamp); };
  } else if (typeOf("/tf") == "tf2_msgs/TFMessage") {
    // /tf (+ /tf_static): a transform buffer over the whole range.
    auto buffer = std::make_shared<tf2::BufferCore>(ros::Duration(std::max(10.0, t1 - t0 + 4 * margin)));
    std::set<std::string> parents, children;
    std::vector<std::string> tf_topics = {"/tf"};
    if (typeOf("/tf_static") == "tf2_msgs/TFMessage") tf_topics.push_back("/tf_static");
    size_t dynamic = 0;
    {
      rosbag::View v(*bag, rosbag::TopicQuery(tf_topics));
      for (const rosbag::MessageInstance& m : v) {
        const auto tf = m.instantiate<tf2_msgs::TFMessage>();
        if (!tf) continue;
        const bool is_static = m.getTopic() == "/tf_static";
        for (const auto& t : tf->transforms) {
          if (!is_static && (toSeconds(t.header.stamp) < t0 - margin || toSeconds(t.header.stamp) > t1 + margin))
            continue;
          parents.insert(t.header.frame_id);
          children.insert(t.child_frame_id);
          buffer->setTransform(t, "bag", is_static);
          if (!is_static) ++dynamic;
        }
      }
    }
    std::string world, body;
    if (!args.tf_frames.empty()) {
      world = args.tf_frames.substr(0, args.tf_frames.find(':'));
      body = args.tf_frames.substr(args.tf_frames.find(':') + 1);
    } else {
      for (const char* w : {"odom", "map", "world"})
        if (world.empty() && parents.count(w) && !children.count(w)) world = w;
      for (const auto& p : parents)
        if (world.empty() && !children.count(p)) world = p;
      std::string image_frame;
      rosbag::View v(*bag, rosbag::TopicQuery(in->image_topic));
      for (const rosbag::MessageInstance& m : v) {
        if (const auto c = m.instantiate<sensor_msgs::CompressedImage>()) image_frame = c->header.frame_id;
        if (const auto r = m.instantiate<sensor_msgs::Image>()) image_frame = r->header.frame_id;
        break;
      }
      for (const std::string& b : {std::string("base_link"), std::string("base_footprint"), image_frame})
        if (body.empty() && !b.empty() && children.count(b)) body = b;
    }
    std::string frame_list;
    std::set<std::string> frames = parents;
    frames.insert(children.begin(), children.end());
    for (const auto& f : frames) frame_list += " " + f;
    if (!world.empty() && !body.empty() && buffer->canTransform(world, body, ros::Time(0))) {
      in->pose_source = {"tf", "/tf", world, body};
      const bool optical = containsWord(body, "optical");
      in->pose_count = dynamic;
      in->pose_at = [buffer, world, body, optical](double stamp) -> std::optional<Pose2D> {
        try {
          const geometry_msgs::TransformStamped t = buffer->lookupTransform(world, body, fromSeconds(stamp));
          return Pose2D{t.transform.translation.x, t.transform.translation.y,
                        yawOfForward(t.transform.rotation, optical)};
        } catch (const tf2::TransformException&) {
          return std::nullopt;  // no pose at this stamp
        }
      };
    } else if (!args.tf_frames.empty() || mode == SpacingMode::kMetres) {
      std::fprintf(stderr, "uni_topomap: /tf: no transform %s -> %s (frames:%s; --tf-frames WORLD:BODY)\n",
                   world.empty() ? "?" : world.c_str(), body.empty() ? "?" : body.c_str(), frame_list.c_str());
    }
  }
  if (in->pose_source.type.empty()) in->pose_source.type = "none";

  const std::string image_topic = in->image_topic;
  in->read = [bag, image_topic, t0, t1](const std::function<void(const Frame&)>& on_frame) {
    rosbag::View v(*bag, rosbag::TopicQuery(image_topic), fromSeconds(t0), fromSeconds(t1));
    for (const rosbag::MessageInstance& m : v) {
      if (toSeconds(m.getTime()) >= t1) break;  // end exclusive
      Frame f;
      f.message_time = toSeconds(m.getTime());
      if (const auto c = m.instantiate<sensor_msgs::CompressedImage>()) {
        f.stamp = c->header.stamp.isZero() ? f.message_time : toSeconds(c->header.stamp);
        f.decode = [c](std::string* error) {
          return decodeCompressed(c->data.data(), c->data.size(), c->format, error);
        };
      } else if (const auto r = m.instantiate<sensor_msgs::Image>()) {
        f.stamp = r->header.stamp.isZero() ? f.message_time : toSeconds(r->header.stamp);
        f.decode = [r](std::string* error) { return decodeRaw(*r, error); };
      } else {
        continue;
      }
      on_frame(f);
    }
  };
  return in;
}

std::unique_ptr<Input> openMcap(const Args& args, std::unique_ptr<recording::RecordingReader>* keep) {
  recording::RecordingProfile profile = recording::defaultProfile();
  if (!args.profile.empty()) {
    const recording::Status s = recording::loadProfile(args.profile, &profile);
    if (!s) throw InputError(s.describe());
  }
  if (!args.image_topic.empty()) profile.source(recording::Stream::kRgb).topics = {args.image_topic};
  if (!args.odom_topic.empty()) profile.source(recording::Stream::kPose).topics = {args.odom_topic};
  auto rec = std::make_unique<recording::RecordingReader>();
  const recording::Status s = rec->open(args.input, profile);
  if (!s) throw InputError(s.describe(args.input));
  auto in = std::make_unique<Input>();
  in->type = "mcap";
  for (const auto& p : rec->openProblems()) in->problems.push_back(p.describe(args.input));
  const recording::StreamBinding* rgb = rec->binding(recording::Stream::kRgb);
  if (!rgb) {
    std::string why;
    for (const auto& k : rec->skippedChannels())
      if (k.reason.find("no stream") == std::string::npos) why += "; " + k.topic + ": " + k.reason;
    std::string wanted;
    for (const auto& t : profile.source(recording::Stream::kRgb).topics) wanted += " " + t;
    throw InputError(args.input +
                     ": no image stream (RGB topics of the profile:" + (wanted.empty() ? " none" : wanted) + ")" + why);
  }
  in->image_topic = rgb->topic;
  in->image_type = rgb->schema_name;
  // The input's span: the first and last message (statistics, else what the reader found).
  const mcap::Summary& sum = rec->summary();
  const mcap::Timestamp first = sum.has_statistics && sum.statistics.message_count ? sum.statistics.message_start_time
                                                                                   : rec->info().start_log_time;
  const mcap::Timestamp last =
      sum.has_statistics && sum.statistics.message_count ? sum.statistics.message_end_time : rec->info().end_log_time;
  in->begin = static_cast<double>(first) * 1e-9;
  in->end = static_cast<double>(last) * 1e-9;
  auto offset_ns = [](double s) { return static_cast<mcap::Timestamp>(std::llround(s * 1e9)); };
  const mcap::Timestamp start_ns = first + offset_ns(args.start.value_or(0.0));
  const mcap::Timestamp end_ns = args.end ? first + offset_ns(*args.end) : std::numeric_limits<mcap::Timestamp>::max();
  const mcap::Timestamp margin = 1000000000;  // poses around the range, for interpolation at its ends
  auto stampOf = [](const recording::Sample& smp) {
    return (smp.stamp.sec == 0 && smp.stamp.nsec == 0)
               ? static_cast<double>(smp.log_time) * 1e-9
               : static_cast<double>(smp.stamp.sec) + static_cast<double>(smp.stamp.nsec) * 1e-9;
  };
  recording::RecordingReader* r = rec.get();
  Input* raw_in = in.get();
  auto problem = [raw_in, input = args.input](const recording::Status& p) {
    if (raw_in->problem_count++ < 10) raw_in->problems.push_back(p.describe(input));
  };
  if (const recording::StreamBinding* pose = rec->binding(recording::Stream::kPose)) {
    in->pose_source = {"vio", pose->topic, profile.frames.world, profile.frames.camera};
    auto track = std::make_shared<policy::PoseTrack>(0.5, 0.1);
    recording::ReadOptions ro;
    ro.streams = {recording::Stream::kPose};
    ro.start = start_ns > margin ? start_ns - margin : 0;
    ro.end = end_ns < std::numeric_limits<mcap::Timestamp>::max() - margin ? end_ns + margin : end_ns;
    const recording::Status rs = r->read(
        ro,
        [&](const recording::Sample& smp) {
          if (const recording::PoseSample* p = smp.pose()) {
            const auto& b = p->body;
            track->add(stampOf(smp),
                       Pose2D{b.position.x, b.position.y,
                              policy::yawOf(b.orientation.x, b.orientation.y, b.orientation.z, b.orientation.w)});
          }
          return true;
        },
        problem);
    if (!rs) throw InputError(rs.describe(args.input));
    in->pose_count = track->size();
    in->pose_at = [track](double stamp) { return track->at(stamp); };
  } else {
    in->pose_source.type = "none";
  }
  in->read = [r, start_ns, end_ns, stampOf, problem,
              input = args.input](const std::function<void(const Frame&)>& on_frame) {
    recording::ReadOptions ro;
    ro.streams = {recording::Stream::kRgb};
    ro.start = start_ns;
    ro.end = end_ns;
    const recording::Status rs = r->read(
        ro,
        [&](const recording::Sample& smp) {
          const mcap::CompressedImage* img = smp.rgb();
          if (!img) return true;
          Frame f;
          f.stamp = stampOf(smp);
          f.message_time = static_cast<double>(smp.log_time) * 1e-9;
          auto copy = std::make_shared<const mcap::CompressedImage>(*img);
          f.decode = [copy](std::string* error) {
            return decodeCompressed(copy->data.data(), copy->data.size(), copy->format, error);
          };
          on_frame(f);
          return true;
        },
        problem);
    if (!rs) throw InputError(rs.describe(input));
  };
  *keep = std::move(rec);
  return in;
}

enum class InputKind { kBag, kMcap, kUnknown };

InputKind sniff(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[13] = {};
  f.read(magic, sizeof magic);
  const std::string m(magic, static_cast<size_t>(f.gcount()));
  if (m.rfind("#ROSBAG V", 0) == 0) return InputKind::kBag;
  if (m.size() >= 8 && m.compare(0, 8, std::string("\x89MCAP0\r\n", 8)) == 0) return InputKind::kMcap;
  return InputKind::kUnknown;
}

// --- The output directory -------------------------------------------------------------------------------------------

/// DIR.partial, removed unless committed.
class PartialDir {
 public:
  PartialDir(const fs::path& final_path, bool force) : final_(final_path), partial_(final_path) {
    partial_ += ".partial";
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(final_, ec);
    if (fs::exists(st)) {
      const bool empty_dir = fs::is_directory(st) && fs::is_empty(final_, ec) && !ec;
      if (!empty_dir && !force) throw InputError(final_.string() + " exists and is not empty (--force replaces it)");
    }
    if (fs::exists(fs::symlink_status(partial_, ec))) {
      std::fprintf(stderr, "uni_topomap: removing %s (left by an interrupted run)\n", partial_.c_str());
      fs::remove_all(partial_, ec);
      if (ec) throw Failure("cannot remove " + partial_.string() + ": " + ec.message());
    }
    fs::create_directories(partial_, ec);
    if (ec) throw Failure("cannot create " + partial_.string() + ": " + ec.message());
    active_ = true;
  }
  ~PartialDir() {
    if (!active_) return;
    std::error_code ec;
    fs::remove_all(partial_, ec);
  }
  PartialDir(const PartialDir&) = delete;
  PartialDir& operator=(const PartialDir&) = delete;

  const fs::path& path() const { return partial_; }

  /// Renames DIR.partial to DIR; an existing DIR (--force) is swapped out atomically and then removed.
  void commit() {
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(final_, ec);
    const bool replace = fs::exists(st) && !(fs::is_directory(st) && fs::is_empty(final_, ec));
    if (!replace) {
      if (std::rename(partial_.c_str(), final_.c_str()) != 0)
        throw Failure("cannot rename " + partial_.string() + " to " + final_.string() + ": " + std::strerror(errno));
      active_ = false;
      return;
    }
    if (::renameat2(AT_FDCWD, partial_.c_str(), AT_FDCWD, final_.c_str(), RENAME_EXCHANGE) == 0) {
      // DIR is the new map; DIR.partial holds the old content, removed by the destructor.
      return;
    }
    // No RENAME_EXCHANGE on this file system: move the old one aside first.
    fs::path old = final_;
    old += ".old.partial";
    fs::remove_all(old, ec);
    if (std::rename(final_.c_str(), old.c_str()) != 0)
      throw Failure("cannot move " + final_.string() + " aside: " + std::strerror(errno));
    if (std::rename(partial_.c_str(), final_.c_str()) != 0) {
      const std::string why = std::strerror(errno);
      if (std::rename(old.c_str(), final_.c_str()) != 0) {
        // leave the old map where it is, named
      }
      throw Failure("cannot rename " + partial_.string() + " to " + final_.string() + ": " + why);
    }
    active_ = false;
    fs::remove_all(old, ec);
  }

 private:
  fs::path final_, partial_;
  bool active_ = false;
};

// --- The map ---------------------------------------------------------------------------------------------------------

struct NodeExtra {
  double message_time = 0.0;
  int width = 0, height = 0;
};

void emitDouble(YAML::Emitter& y, double v, int precision) {
  // Fixed decimals: stamps to the nanosecond, positions to 0.1 mm, without yaml-cpp's 17 significant digits.
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", precision, v);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s += '0';
  }
  if (s == "-0.0") s = "0.0";
  y << YAML::Value << s;
}

}  // namespace

int main(int argc, char** argv) {
  int status = 0;
  const std::optional<Args> parsed = parseArgs(argc, argv, &status);
  if (!parsed) return status;
  const Args& args = *parsed;
  const auto wall_start = std::chrono::steady_clock::now();
  try {
    std::error_code ec;
    if (!fs::exists(args.input, ec)) throw InputError(args.input + ": no such file");
    if (fs::is_directory(args.input, ec)) throw InputError(args.input + ": is a directory, not a bag or recording");
    const InputKind kind = sniff(args.input);
    if (kind == InputKind::kUnknown) throw InputError(args.input + ": neither a ROS bag nor an MCAP file");
    const SpacingMode mode = args.spacing_m ? SpacingMode::kMetres : SpacingMode::kSeconds;
    fs::path out = fs::path(args.out).lexically_normal();
    if (!out.has_filename()) out = out.parent_path();
    // The output first (an existing map is refused before any reading), removed again on any error.
    PartialDir dir(out, args.force);

    std::shared_ptr<rosbag::Bag> bag;
    std::unique_ptr<recording::RecordingReader> rec;
    std::unique_ptr<Input> in = kind == InputKind::kBag ? openBag(args, mode, &bag) : openMcap(args, &rec);
    if (mode == SpacingMode::kMetres && (!in->pose_at || in->pose_count == 0))
      throw InputError(
          args.input + ": --spacing-m needs poses, and " +
          (in->pose_source.type == "none"
               ? std::string(kind == InputKind::kBag ? "there is no nav_msgs/Odometry topic (--odom-topic) nor /tf"
                                                     : "the recording has no pose stream (--odom-topic, --profile)")
               : in->pose_source.topic + " has no pose in the time range") +
          "; use --spacing-s for a map by time");

    policy::TopomapBuilderOptions bo;
    bo.mode = mode;
    bo.spacing = args.spacing_m ? *args.spacing_m : *args.spacing_s;
    bo.include_last = args.include_last;
    if (args.smooth) bo.smoothing_s = *args.smooth;
    if (args.max_speed) bo.max_speed_mps = *args.max_speed;
    TopomapBuilder builder(bo);

    std::vector<NodeExtra> extras;
    uint64_t undecodable = 0, frame_number = 0;
    std::string first_undecodable;
    int source_w = 0, source_h = 0;
    bool mixed_sizes = false;
    std::optional<Frame> last_eligible;
    auto last_progress = std::chrono::steady_clock::now();
    const double span_begin = in->begin + args.start.value_or(0.0);
    const double span_end = args.end ? std::min(in->end, in->begin + *args.end) : in->end;

    // Decodes and writes the builder's newest node; rejects it when the image does not decode.
    auto writeNode = [&](const Frame& f) {
      const policy::TopomapNode& n = builder.nodes().back();
      std::string error;
      cv::Mat bgr = f.decode(&error);
      if (bgr.empty()) {
        if (undecodable++ == 0)
          first_undecodable =
              "frame at " + fmt("%.9f", f.stamp) + " s (message time " + fmt("%.9f", f.message_time) + " s): " + error;
        builder.rejectLastNode();
        return;
      }
      if (source_w == 0) {
        source_w = bgr.cols;
        source_h = bgr.rows;
      } else if (bgr.cols != source_w || bgr.rows != source_h) {
        mixed_sizes = true;
      }
      if (args.max_width > 0 && bgr.cols > args.max_width) {
        const int h =
            std::max(1, static_cast<int>(std::lround(static_cast<double>(bgr.rows) * args.max_width / bgr.cols)));
        cv::Mat small;
        cv::resize(bgr, small, cv::Size(args.max_width, h), 0, 0, cv::INTER_AREA);
        bgr = small;
      }
      const fs::path file = dir.path() / (std::to_string(n.node) + ".png");
      bool ok = false;
      try {
        ok = cv::imwrite(file.string(), bgr);  // BGR in, RGB in the file
      } catch (const cv::Exception& e) {
        throw Failure("cannot write " + file.string() + ": " + e.what());
      }
      if (!ok) throw Failure("cannot write " + file.string());
      extras.resize(n.node);
      extras.push_back({f.message_time, bgr.cols, bgr.rows});
    };

    in->read([&](const Frame& f) {
      CandidateFrame c;
      c.stamp = f.stamp;
      if (in->pose_at) c.pose = in->pose_at(f.stamp);
      c.index = frame_number++;
      TopomapBuilder::Result r;
      try {
        r = builder.add(c);
      } catch (const policy::TopomapError& e) {
        throw InputError(args.input + ": " + in->image_topic + ": " + e.what());
      }
      if (r != TopomapBuilder::Result::kNoPose) last_eligible = f;
      if (r == TopomapBuilder::Result::kNode) writeNode(f);
      if (!args.quiet) {
        const auto now = std::chrono::steady_clock::now();
        if (now - last_progress > std::chrono::seconds(2)) {
          last_progress = now;
          const double pct =
              span_end > span_begin ? 100.0 * (f.message_time - span_begin) / (span_end - span_begin) : 0;
          std::fprintf(stderr, "uni_topomap: %5.1f%%  %" PRIu64 " frames, %zu nodes, %.1f m\n",
                       std::clamp(pct, 0.0, 100.0), builder.stats().frames, builder.nodes().size(), builder.distance());
        }
      }
    });
    if (builder.stats().frames == 0)
      throw InputError(args.input + ": no image on " + in->image_topic +
                       (args.start || args.end
                            ? " in the time range (the input spans " + fmt("%.3f", in->end - in->begin) + " s)"
                            : ""));
    const policy::TopomapNode* final_node = nullptr;
    try {
      final_node = builder.finish();
    } catch (const policy::TopomapError& e) {
      throw InputError(args.input + ": " + e.what() + " (pose source " + in->pose_source.topic +
                       " does not cover the images; use --spacing-s)");
    }
    if (final_node && last_eligible) writeNode(*last_eligible);
    const auto& nodes = builder.nodes();
    if (nodes.empty())
      throw InputError(args.input + ": no node: " +
                       (undecodable
                            ? std::to_string(undecodable) + " images did not decode, first: " + first_undecodable
                            : std::string("no usable frame")));

    // topomap.yaml
    const policy::TopomapStats& st = builder.stats();
    YAML::Emitter y;
    y << YAML::BeginMap;
    y << YAML::Key << "format" << YAML::Value << "uni_nav topomap";
    y << YAML::Key << "format_version" << YAML::Value << 1;
    y << YAML::Key << "source" << YAML::Value << fs::absolute(args.input).lexically_normal().string();
    y << YAML::Key << "source_type" << YAML::Value << in->type;
    y << YAML::Key << "image_topic" << YAML::Value << in->image_topic;
    y << YAML::Key << "image_type" << YAML::Value << in->image_type;
    y << YAML::Key << "pose_source" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "type" << YAML::Value << in->pose_source.type;
    if (in->pose_source.type != "none") {
      y << YAML::Key << "topic" << YAML::Value << in->pose_source.topic;
      y << YAML::Key << "frame" << YAML::Value << in->pose_source.frame;
      y << YAML::Key << "child_frame" << YAML::Value << in->pose_source.child_frame;
      y << YAML::Key << "poses" << YAML::Value << in->pose_count;
    }
    y << YAML::EndMap;
    y << YAML::Key << "spacing" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "mode" << YAML::Value << policy::toString(mode);
    y << YAML::Key << "value";
    emitDouble(y, bo.spacing, 9);
    y << YAML::EndMap;
    y << YAML::Key << "include_last" << YAML::Value << args.include_last;
    y << YAML::Key << "time_range" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "start_s";
    if (args.start)
      emitDouble(y, *args.start, 9);
    else
      y << YAML::Value << YAML::Null;
    y << YAML::Key << "end_s";
    if (args.end)
      emitDouble(y, *args.end, 9);
    else
      y << YAML::Value << YAML::Null;
    y << YAML::EndMap;
    y << YAML::Key << "max_width" << YAML::Value;
    if (args.max_width > 0)
      y << args.max_width;
    else
      y << YAML::Null;
    y << YAML::Key << "source_image_size" << YAML::Value << YAML::Flow << YAML::BeginSeq << source_w << source_h
      << YAML::EndSeq;
    y << YAML::Key << "image_size" << YAML::Value;
    if (mixed_sizes)
      y << YAML::Null;
    else
      y << YAML::Flow << YAML::BeginSeq << extras[0].width << extras[0].height << YAML::EndSeq;
    y << YAML::Key << "frames" << YAML::Value << st.frames;
    y << YAML::Key << "frames_without_pose" << YAML::Value << st.frames_without_pose;
    y << YAML::Key << "duration_s";
    emitDouble(y, st.duration_s(), 9);
    y << YAML::Key << "path_length_m";
    emitDouble(y, st.path_length_m, 4);
    y << YAML::Key << "odometer" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "smoothing_s";
    emitDouble(y, bo.smoothing_s, 6);
    y << YAML::Key << "min_step_m";
    emitDouble(y, bo.min_step_m, 6);
    y << YAML::Key << "max_speed_mps";
    emitDouble(y, bo.max_speed_mps, 6);
    y << YAML::Key << "jump_min_m";
    emitDouble(y, bo.jump_min_m, 6);
    y << YAML::EndMap;
    y << YAML::Key << "pose_jumps" << YAML::Value << YAML::BeginSeq;
    for (const auto& j : st.jumps) {
      y << YAML::Flow << YAML::BeginMap << YAML::Key << "stamp";
      emitDouble(y, j.stamp, 9);
      y << YAML::Key << "distance_m";
      emitDouble(y, j.distance_m, 4);
      y << YAML::Key << "dt_s";
      emitDouble(y, j.dt_s, 6);
      y << YAML::Key << "counted" << YAML::Value << j.counted << YAML::EndMap;
    }
    y << YAML::EndSeq;
    y << YAML::Key << "undecodable_images" << YAML::Value << undecodable;
    y << YAML::Key << "nodes" << YAML::Value << YAML::BeginSeq;
    for (const auto& n : nodes) {
      y << YAML::Flow << YAML::BeginMap;
      y << YAML::Key << "index" << YAML::Value << n.node;
      y << YAML::Key << "image" << YAML::Value << std::to_string(n.node) + ".png";
      y << YAML::Key << "stamp";
      emitDouble(y, n.frame.stamp, 9);
      y << YAML::Key << "message_time";
      emitDouble(y, extras[n.node].message_time, 9);
      if (n.frame.pose) {
        y << YAML::Key << "x";
        emitDouble(y, n.frame.pose->x, 4);
        y << YAML::Key << "y";
        emitDouble(y, n.frame.pose->y, 4);
        y << YAML::Key << "yaw";
        emitDouble(y, n.frame.pose->yaw, 5);
        y << YAML::Key << "distance_m";
        emitDouble(y, n.distance_m, 4);
      }
      if (n.final_frame) y << YAML::Key << "final" << YAML::Value << true;
      y << YAML::EndMap;
    }
    y << YAML::EndSeq;
    y << YAML::EndMap;
    if (!y.good()) throw Failure(std::string("topomap.yaml: ") + y.GetLastError());
    {
      const fs::path yaml_path = dir.path() / "topomap.yaml";
      std::ofstream f(yaml_path);
      f << "# uni_topomap: a topological map, node images 0.png ... " << nodes.size() - 1 << ".png along the route\n"
        << y.c_str() << "\n";
      f.close();
      if (!f) throw Failure("cannot write " + yaml_path.string());
    }
    dir.commit();

    // Summary.
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    std::printf("uni_topomap: %s -> %s: %zu nodes every %g %s from %" PRIu64 " frames of %s\n", args.input.c_str(),
                out.c_str(), nodes.size(), bo.spacing, mode == SpacingMode::kMetres ? "m" : "s", st.frames,
                in->image_topic.c_str());
    std::printf("  duration %.2f s, ", st.duration_s());
    if (in->pose_at)
      std::printf("path length %.2f m (poses: %s %s, %zu)\n", st.path_length_m, in->pose_source.type.c_str(),
                  in->pose_source.topic.c_str(), in->pose_count);
    else
      std::printf("no poses\n");
    std::printf("  images %dx%d", source_w, source_h);
    if (!extras.empty() && (extras[0].width != source_w || extras[0].height != source_h))
      std::printf(" written as %dx%d", extras[0].width, extras[0].height);
    std::printf("%s; %.1f s\n", mixed_sizes ? " (sizes vary)" : "", wall);
    if (st.frames_without_pose && mode == SpacingMode::kMetres)
      std::printf("  %" PRIu64 " frames without a pose were not used\n", st.frames_without_pose);
    for (const auto& j : st.jumps)
      std::printf("  pose jump at %.6f s: %.2f m in %.3f s (%s)\n", j.stamp, j.distance_m, j.dt_s,
                  j.counted ? "counted" : "not counted as travel");
    if (undecodable)
      std::printf("  %" PRIu64 " images did not decode and were skipped; first: %s\n", undecodable,
                  first_undecodable.c_str());
    for (const auto& p : in->problems) std::printf("  input problem: %s\n", p.c_str());
    if (in->problem_count > 10) std::printf("  ... %" PRIu64 " input problems in all\n", in->problem_count);
    return 0;
  } catch (const InputError& e) {
    std::fprintf(stderr, "uni_topomap: %s\n", e.what());
    return kExitInput;
  } catch (const Failure& e) {
    std::fprintf(stderr, "uni_topomap: %s\n", e.what());
    return kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "uni_topomap: %s\n", e.what());
    return kExitFailure;
  }
}
