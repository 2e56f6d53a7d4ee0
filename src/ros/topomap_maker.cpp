#include "uni_nav/ros/topomap_maker.h"

#include <fcntl.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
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
#include <limits>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>

#include "uni_nav/recording/reader.h"

namespace uni_nav {

namespace fs = std::filesystem;
using policy::CandidateFrame;
using policy::Pose2D;
using policy::SpacingMode;
using policy::TopomapBuilder;

namespace {

/// Inside makeTopomap: bad input (kBadInput) and everything else (kFailure), turned into a JobStatus at its end.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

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

/// Where the poses come from and how to get one at an image stamp.
struct Poses {
  std::string type = "none";  ///< odometry, tf, vio, none
  std::string topic, frame, child_frame;
  size_t count = 0;           ///< poses read (tf: dynamic transforms)
  std::function<std::optional<Pose2D>(double stamp)> at;  ///< empty without a pose source
};

Poses bagPoses(const TopomapJobOptions& o, FrameSource& src, SpacingMode mode) {
  rosbag::Bag& bag = *src.bag();
  std::map<std::string, std::string> types;
  {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types.emplace(c->topic, c->datatype);
  }
  auto typeOf = [&](const std::string& t) { return types.count(t) ? types.at(t) : std::string(); };
  Poses p;
  std::string odom = o.odom_topic;
  if (!odom.empty()) {
    const std::string ty = typeOf(odom);
    if (ty.empty()) throw BadInput(o.input + ": no topic " + odom + " (--odom-topic)");
    if (ty != "nav_msgs/Odometry") throw BadInput(o.input + ": " + odom + " is " + ty + ", not nav_msgs/Odometry");
  } else {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections())
      if (c->datatype == "nav_msgs/Odometry" && odom.empty()) odom = c->topic;
  }
  const double t0 = src.rangeStart();
  const double t1 = std::isinf(src.rangeEnd()) ? src.end() + 1.0 : src.rangeEnd();
  const double margin = 1.0;  // poses around the range, for interpolation at its ends
  if (!odom.empty()) {
    p.type = "odometry";
    p.topic = odom;
    auto track = std::make_shared<policy::PoseTrack>(0.5, 0.1);
    rosbag::View v(bag, rosbag::TopicQuery(odom), fromSeconds(t0 - margin), fromSeconds(t1 + margin));
    for (const rosbag::MessageInstance& m : v) {
      const auto od = m.instantiate<nav_msgs::Odometry>();
      if (!od) continue;
      if (p.frame.empty()) {
        p.frame = od->header.frame_id;
        p.child_frame = od->child_frame_id;
      }
      const double stamp = od->header.stamp.isZero() ? toSeconds(m.getTime()) : toSeconds(od->header.stamp);
      const auto& q = od->pose.pose;
      track->add(stamp, Pose2D{q.position.x, q.position.y, yawOfForward(q.orientation, false)});
    }
    p.count = track->size();
    p.at = [track](double stamp) { return track->at(stamp); };
    return p;
  }
  if (typeOf("/tf") != "tf2_msgs/TFMessage") return p;
  // /tf (+ /tf_static): a transform buffer over the whole range.
  const BagTransforms tf = readBagTransforms(bag, t0, t1, margin);
  const std::set<std::string> parents(tf.parents.begin(), tf.parents.end()),
      children(tf.children.begin(), tf.children.end());
  std::string world, body;
  if (!o.tf_frames.empty()) {
    world = o.tf_frames.substr(0, o.tf_frames.find(':'));
    body = o.tf_frames.substr(o.tf_frames.find(':') + 1);
  } else {
    for (const char* w : {"odom", "map", "world"})
      if (world.empty() && parents.count(w) && !children.count(w)) world = w;
    for (const auto& q : parents)
      if (world.empty() && !children.count(q)) world = q;
    std::string image_frame;
    rosbag::View v(bag, rosbag::TopicQuery(src.imageTopic()));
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
  if (!world.empty() && !body.empty() && tf.buffer->canTransform(world, body, ros::Time(0))) {
    p.type = "tf";
    p.topic = "/tf";
    p.frame = world;
    p.child_frame = body;
    const bool optical = containsWord(body, "optical");
    p.count = tf.dynamic;
    auto buffer = tf.buffer;
    p.at = [buffer, world, body, optical](double stamp) -> std::optional<Pose2D> {
      try {
        const geometry_msgs::TransformStamped t = buffer->lookupTransform(world, body, fromSeconds(stamp));
        return Pose2D{t.transform.translation.x, t.transform.translation.y,
                      yawOfForward(t.transform.rotation, optical)};
      } catch (const tf2::TransformException&) {
        return std::nullopt;  // no pose at this stamp
      }
    };
  } else if (!o.tf_frames.empty() || mode == SpacingMode::kMetres) {
    std::fprintf(stderr, "uni_topomap: /tf: no transform %s -> %s (frames:%s; --tf-frames WORLD:BODY)\n",
                 world.empty() ? "?" : world.c_str(), body.empty() ? "?" : body.c_str(), frame_list.c_str());
  }
  return p;
}

Poses recordingPoses(const TopomapJobOptions& o, FrameSource& src) {
  recording::RecordingReader& rec = *src.recording();
  Poses p;
  const recording::StreamBinding* pose = rec.binding(recording::Stream::kPose);
  if (!pose) return p;
  p.type = "vio";
  p.topic = pose->topic;
  p.frame = src.profile().frames.world;
  p.child_frame = src.profile().frames.camera;
  auto track = std::make_shared<policy::PoseTrack>(0.5, 0.1);
  auto ns = [](double s) { return static_cast<mcap::Timestamp>(std::llround(s * 1e9)); };
  const mcap::Timestamp margin = 1000000000;  // poses around the range, for interpolation at its ends
  const mcap::Timestamp start_ns = ns(src.rangeStart());
  const mcap::Timestamp end_ns =
      std::isinf(src.rangeEnd()) ? std::numeric_limits<mcap::Timestamp>::max() : ns(src.rangeEnd());
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kPose};
  ro.start = start_ns > margin ? start_ns - margin : 0;
  ro.end = end_ns < std::numeric_limits<mcap::Timestamp>::max() - margin ? end_ns + margin : end_ns;
  const recording::Status rs = rec.read(
      ro,
      [&](const recording::Sample& smp) {
        if (const recording::PoseSample* ps = smp.pose()) {
          const auto& b = ps->body;
          const double stamp = (smp.stamp.sec == 0 && smp.stamp.nsec == 0)
                                   ? static_cast<double>(smp.log_time) * 1e-9
                                   : static_cast<double>(smp.stamp.sec) + static_cast<double>(smp.stamp.nsec) * 1e-9;
          track->add(stamp, Pose2D{b.position.x, b.position.y,
                                   policy::yawOf(b.orientation.x, b.orientation.y, b.orientation.z, b.orientation.w)});
        }
        return true;
      },
      [&](const recording::Status& problem) { src.addProblem(problem.describe(o.input)); });
  if (!rs) throw BadInput(rs.describe(o.input));
  p.count = track->size();
  p.at = [track](double stamp) { return track->at(stamp); };
  return p;
}

cv::Mat toBgr(const cv::Mat& rgb) {
  cv::Mat bgr;
  if (!rgb.empty()) cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

/// A frame's image for a node: BGR 8-bit; empty + *error when it does not decode (or is not a colour/grey image).
cv::Mat nodeImage(const SourceFrame& f, std::string* error) {
  // The map's nodes: 8-bit colour or grey only (a depth or float image is an input error, not a node).
  if (!f.compressed && f.encoding != "rgb8" && f.encoding != "bgr8" && f.encoding != "mono8") {
    *error = "unsupported encoding '" + f.encoding + "' (rgb8, bgr8, mono8)";
    return {};
  }
  return toBgr(f.decode(error));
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
      if (!empty_dir && !force) throw BadInput(final_.string() + " exists and is not empty (--force replaces it)");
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

std::vector<std::string> TopomapJobOptions::validate() const {
  std::vector<std::string> p;
  if (input.empty()) p.push_back("no INPUT given");
  if (spacing_m.has_value() == spacing_s.has_value()) {
    p.push_back("give one of --spacing-m and --spacing-s");
  } else if (!((spacing_m ? *spacing_m : *spacing_s) > 0)) {
    p.push_back("the spacing must be > 0");
  }
  if (out.empty()) p.push_back("--out DIR is required");
  if (start && *start < 0) p.push_back("--start must be >= 0");
  if (end && *end <= start.value_or(0.0)) p.push_back("--end must be after --start");
  if (smooth && *smooth < 0) p.push_back("--smooth must be >= 0");
  if (max_speed && !(*max_speed > 0)) p.push_back("--max-speed must be > 0");
  if (max_width < 0 || max_width > 100000) p.push_back("--max-width must be a positive integer");
  if (!tf_frames.empty() && tf_frames.find(':') == std::string::npos) p.push_back("--tf-frames must be WORLD:BODY");
  return p;
}

std::string TopomapJobResult::summary(const std::string& input) const {
  std::string s;
  char buf[1024];
  auto add = [&](const char* f, auto... v) {
    std::snprintf(buf, sizeof buf, f, v...);
    s += buf;
  };
  add("uni_topomap: %s -> %s: %zu nodes every %g %s from %" PRIu64 " frames of %s\n", input.c_str(), out.c_str(),
      nodes, spacing, mode == SpacingMode::kMetres ? "m" : "s", stats.frames, image_topic.c_str());
  add("  duration %.2f s, ", stats.duration_s());
  if (pose_type != "none")
    add("path length %.2f m (poses: %s %s, %zu)\n", stats.path_length_m, pose_type.c_str(), pose_topic.c_str(),
        pose_count);
  else
    add("no poses\n");
  add("  images %dx%d", source_width, source_height);
  if (image_width != source_width || image_height != source_height)
    add(" written as %dx%d", image_width, image_height);
  add("%s; %.1f s\n", mixed_sizes ? " (sizes vary)" : "", wall_s);
  if (stats.frames_without_pose && mode == SpacingMode::kMetres)
    add("  %" PRIu64 " frames without a pose were not used\n", stats.frames_without_pose);
  for (const auto& j : stats.jumps)
    add("  pose jump at %.6f s: %.2f m in %.3f s (%s)\n", j.stamp, j.distance_m, j.dt_s,
        j.counted ? "counted" : "not counted as travel");
  if (undecodable)
    add("  %" PRIu64 " images did not decode and were skipped; first: %s\n", undecodable, first_undecodable.c_str());
  for (const auto& p : input_problems) s += "  input problem: " + p + "\n";
  if (input_problem_count > 10) add("  ... %" PRIu64 " input problems in all\n", input_problem_count);
  return s;
}

JobStatus makeTopomap(const TopomapJobOptions& o, TopomapJobResult* result,
                      const std::function<void(const std::string&)>& progress) {
  const auto wall_start = std::chrono::steady_clock::now();
  const std::vector<std::string> invalid = o.validate();
  if (!invalid.empty()) return JobStatus::badInput(invalid.front());
  *result = TopomapJobResult();
  try {
    std::error_code ec;
    if (!fs::exists(o.input, ec)) throw BadInput(o.input + ": no such file");
    if (fs::is_directory(o.input, ec)) throw BadInput(o.input + ": is a directory, not a bag or recording");
    if (sniffInput(o.input) == InputKind::kUnknown) throw BadInput(o.input + ": neither a ROS bag nor an MCAP file");
    const SpacingMode mode = o.spacing_m ? SpacingMode::kMetres : SpacingMode::kSeconds;
    fs::path out = fs::path(o.out).lexically_normal();
    if (!out.has_filename()) out = out.parent_path();
    // The output first (an existing map is refused before any reading), removed again on any error.
    PartialDir dir(out, o.force);

    FrameSourceOptions fo;
    fo.image_topic = o.image_topic;
    fo.profile_file = o.profile;
    fo.start = o.start;
    fo.end = o.end;
    std::unique_ptr<FrameSource> src;
    if (sniffInput(o.input) == InputKind::kMcap) fo.pose_topic = o.odom_topic;
    const JobStatus opened = FrameSource::open(o.input, fo, &src);
    if (!opened) return opened;
    Poses poses = src->kind() == InputKind::kBag ? bagPoses(o, *src, mode) : recordingPoses(o, *src);
    if (mode == SpacingMode::kMetres && (!poses.at || poses.count == 0))
      throw BadInput(
          o.input + ": --spacing-m needs poses, and " +
          (poses.type == "none"
               ? std::string(src->kind() == InputKind::kBag
                                 ? "there is no nav_msgs/Odometry topic (--odom-topic) nor /tf"
                                 : "the recording has no pose stream (--odom-topic, --profile)")
               : poses.topic + " has no pose in the time range") +
          "; use --spacing-s for a map by time");

    policy::TopomapBuilderOptions bo;
    bo.mode = mode;
    bo.spacing = o.spacing_m ? *o.spacing_m : *o.spacing_s;
    bo.include_last = o.include_last;
    if (o.smooth) bo.smoothing_s = *o.smooth;
    if (o.max_speed) bo.max_speed_mps = *o.max_speed;
    TopomapBuilder builder(bo);

    std::vector<NodeExtra> extras;
    uint64_t undecodable = 0, frame_number = 0;
    std::string first_undecodable;
    int source_w = 0, source_h = 0;
    bool mixed_sizes = false;
    std::optional<SourceFrame> last_eligible;
    auto last_progress = std::chrono::steady_clock::now();
    const double span_begin = src->rangeStart();
    const double span_end = std::min(src->end(), src->rangeEnd());

    // Decodes and writes the builder's newest node; rejects it when the image does not decode.
    auto writeNode = [&](const SourceFrame& f) {
      const policy::TopomapNode& n = builder.nodes().back();
      std::string error;
      cv::Mat bgr = nodeImage(f, &error);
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
      if (o.max_width > 0 && bgr.cols > o.max_width) {
        const int h = std::max(1, static_cast<int>(std::lround(static_cast<double>(bgr.rows) * o.max_width / bgr.cols)));
        cv::Mat small;
        cv::resize(bgr, small, cv::Size(o.max_width, h), 0, 0, cv::INTER_AREA);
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

    const JobStatus read = src->read([&](SourceFrame&& f) {
      CandidateFrame c;
      c.stamp = f.stamp;
      if (poses.at) c.pose = poses.at(f.stamp);
      c.index = frame_number++;
      TopomapBuilder::Result r;
      try {
        r = builder.add(c);
      } catch (const policy::TopomapError& e) {
        throw BadInput(o.input + ": " + src->imageTopic() + ": " + e.what());
      }
      if (r != TopomapBuilder::Result::kNoPose) last_eligible = f;
      if (r == TopomapBuilder::Result::kNode) writeNode(f);
      if (progress) {
        const auto now = std::chrono::steady_clock::now();
        if (now - last_progress > std::chrono::seconds(2)) {
          last_progress = now;
          const double pct =
              span_end > span_begin ? 100.0 * (f.message_time - span_begin) / (span_end - span_begin) : 0;
          char line[160];
          std::snprintf(line, sizeof line, "uni_topomap: %5.1f%%  %" PRIu64 " frames, %zu nodes, %.1f m",
                        std::clamp(pct, 0.0, 100.0), builder.stats().frames, builder.nodes().size(),
                        builder.distance());
          progress(line);
        }
      }
      return true;
    });
    if (!read) return read;
    if (builder.stats().frames == 0)
      throw BadInput(o.input + ": no image on " + src->imageTopic() +
                     (o.start || o.end
                          ? " in the time range (the input spans " + fmt("%.3f", src->end() - src->begin()) + " s)"
                          : ""));
    const policy::TopomapNode* final_node = nullptr;
    try {
      final_node = builder.finish();
    } catch (const policy::TopomapError& e) {
      throw BadInput(o.input + ": " + e.what() + " (pose source " + poses.topic +
                     " does not cover the images; use --spacing-s)");
    }
    if (final_node && last_eligible) writeNode(*last_eligible);
    const auto& nodes = builder.nodes();
    if (nodes.empty())
      throw BadInput(o.input + ": no node: " +
                     (undecodable ? std::to_string(undecodable) + " images did not decode, first: " + first_undecodable
                                  : std::string("no usable frame")));

    // topomap.yaml
    const policy::TopomapStats& st = builder.stats();
    YAML::Emitter y;
    y << YAML::BeginMap;
    y << YAML::Key << "format" << YAML::Value << "uni_nav topomap";
    y << YAML::Key << "format_version" << YAML::Value << 1;
    y << YAML::Key << "source" << YAML::Value << fs::absolute(o.input).lexically_normal().string();
    y << YAML::Key << "source_type" << YAML::Value << src->kindName();
    y << YAML::Key << "image_topic" << YAML::Value << src->imageTopic();
    y << YAML::Key << "image_type" << YAML::Value << src->imageType();
    y << YAML::Key << "pose_source" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "type" << YAML::Value << poses.type;
    if (poses.type != "none") {
      y << YAML::Key << "topic" << YAML::Value << poses.topic;
      y << YAML::Key << "frame" << YAML::Value << poses.frame;
      y << YAML::Key << "child_frame" << YAML::Value << poses.child_frame;
      y << YAML::Key << "poses" << YAML::Value << poses.count;
    }
    y << YAML::EndMap;
    y << YAML::Key << "spacing" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "mode" << YAML::Value << policy::toString(mode);
    y << YAML::Key << "value";
    emitDouble(y, bo.spacing, 9);
    y << YAML::EndMap;
    y << YAML::Key << "include_last" << YAML::Value << o.include_last;
    y << YAML::Key << "time_range" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "start_s";
    if (o.start)
      emitDouble(y, *o.start, 9);
    else
      y << YAML::Value << YAML::Null;
    y << YAML::Key << "end_s";
    if (o.end)
      emitDouble(y, *o.end, 9);
    else
      y << YAML::Value << YAML::Null;
    y << YAML::EndMap;
    y << YAML::Key << "max_width" << YAML::Value;
    if (o.max_width > 0)
      y << o.max_width;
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

    TopomapJobResult& r = *result;
    r.out = out.string();
    r.source_type = src->kindName();
    r.image_topic = src->imageTopic();
    r.image_type = src->imageType();
    r.pose_type = poses.at ? poses.type : "none";
    r.pose_topic = poses.topic;
    r.pose_count = poses.count;
    r.nodes = nodes.size();
    r.stats = st;
    r.mode = mode;
    r.spacing = bo.spacing;
    r.source_width = source_w;
    r.source_height = source_h;
    r.image_width = extras[0].width;
    r.image_height = extras[0].height;
    r.mixed_sizes = mixed_sizes;
    r.undecodable = undecodable;
    r.first_undecodable = first_undecodable;
    r.input_problems = src->problems();
    r.input_problem_count = src->problemCount();
    r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    return JobStatus::ok();
  } catch (const BadInput& e) {
    return JobStatus::badInput(e.what());
  } catch (const Failure& e) {
    return JobStatus::failure(e.what());
  } catch (const std::exception& e) {
    return JobStatus::failure(e.what());
  }
}

}  // namespace uni_nav
