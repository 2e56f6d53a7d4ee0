#include "uni_nav/ros/training_bag.h"

#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <std_msgs/String.h>
#include <sys/stat.h>
#include <unistd.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "../core/format.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/mcap_conversion.h"
#include "uni_nav/ros/recording_conversion.h"
#include "uni_nav/trajectory/recovery_output.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {

using detail::format;
using mcap::Status;
namespace tr = trajectory;

std::vector<std::string> TrainingBagOptions::validate() const {
  std::vector<std::string> p;
  if (recording.empty()) p.push_back("no recording (IN.mcap)");
  if (trajectory.empty()) p.push_back("no --trajectory (a recovery PREFIX or a FILE.tum)");
  if (out_dir.empty()) p.push_back("no output folder");
  if (outing.find('/') != std::string::npos) p.push_back("--outing must not contain '/'");
  if (profile.empty() || profile == "none") p.push_back("--profile must be auto, default or a file with --trajectory");
  if (!std::isnan(camera_height) && !(camera_height > 0.0 && camera_height <= 3.0))
    p.push_back("--camera-height must be in (0, 3] m");
  if (!(stamp_tolerance >= 0.0 && stamp_tolerance <= 0.1)) p.push_back("--stamp-tolerance must be in [0, 0.1] s");
  if (!(max_gap > 0.0 && max_gap <= 60.0)) p.push_back("--max-gap must be in (0, 60] s");
  if (chunk_size == 0) p.push_back("--chunk-size must be > 0");
  return p;
}

namespace {

uint64_t toNs(double s) { return static_cast<uint64_t>(std::llround(s * 1e9)); }
double toS(uint64_t ns) { return static_cast<double>(ns) * 1e-9; }

std::string baseName(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string stem(const std::string& path) {
  std::string b = baseName(path);
  const size_t dot = b.rfind('.');
  return dot == std::string::npos || dot == 0 ? b : b.substr(0, dot);
}

/// mkdir -p; `created` receives the folders made (outermost first).
Status makeDirs(const std::string& dir, std::vector<std::string>* created) {
  size_t pos = 0;
  while (pos != std::string::npos) {
    pos = dir.find('/', pos + 1);
    const std::string so_far = dir.substr(0, pos);
    if (so_far.empty()) continue;
    struct stat st;
    if (::stat(so_far.c_str(), &st) == 0) {
      if (!S_ISDIR(st.st_mode)) return Status(mcap::StatusCode::kIoError, so_far + " exists and is not a folder");
      continue;
    }
    if (::mkdir(so_far.c_str(), 0777) != 0 && errno != EEXIST)
      return Status(mcap::StatusCode::kIoError, "cannot create " + so_far + ": " + std::strerror(errno));
    created->push_back(so_far);
  }
  return Status::ok();
}

template <typename M>
topic_tools::ShapeShifter shapeOf(const M& msg) {
  topic_tools::ShapeShifter s;
  toShapeShifter(msg, &s);
  return s;
}

void toRos(const Eigen::Isometry3d& t, geometry_msgs::Pose* p) {
  const Eigen::Quaterniond q(t.linear());
  p->position.x = t.translation().x();
  p->position.y = t.translation().y();
  p->position.z = t.translation().z();
  p->orientation.x = q.x();
  p->orientation.y = q.y();
  p->orientation.z = q.z();
  p->orientation.w = q.w();
}

geometry_msgs::TransformStamped toTransform(const ros::Time& stamp, const std::string& parent,
                                            const std::string& child, const Eigen::Isometry3d& t) {
  geometry_msgs::TransformStamped tf;
  tf.header.stamp = stamp;
  tf.header.frame_id = parent;
  tf.child_frame_id = child;
  const Eigen::Quaterniond q(t.linear());
  tf.transform.translation.x = t.translation().x();
  tf.transform.translation.y = t.translation().y();
  tf.transform.translation.z = t.translation().z();
  tf.transform.rotation.x = q.x();
  tf.transform.rotation.y = q.y();
  tf.transform.rotation.z = q.z();
  tf.transform.rotation.w = q.w();
  return tf;
}

/// One run of an accepted segment between gaps: one bag.
struct Run {
  int segment = 0, part = -1;
  std::string name, path, partial;
  const std::vector<tr::StampedPose>* all = nullptr;  ///< the segment's poses
  std::vector<tr::StampedPose> poses;                 ///< this run's
  uint64_t keep_from = 0, keep_to = 0;                ///< images kept: [first - tol, last + tol]
  uint64_t images = 0;
};

/// The pose of the run at `t`: interpolated inside, the end sample within the tolerance outside.
Eigen::Isometry3d poseAt(const Run& run, uint64_t t) {
  const uint64_t first = run.poses.front().stamp_ns, last = run.poses.back().stamp_ns;
  const uint64_t clamped = std::min(std::max(t, first), last);
  return *tr::interpolatePose(run.poses, clamped, std::numeric_limits<uint64_t>::max());
}

}  // namespace

TrainingBagResult writeTrainingBags(const TrainingBagOptions& o) {
  TrainingBagResult result;
  const std::string bad_options = joinProblems(o.validate());
  if (!bad_options.empty()) return failed(result, ConversionFailure::kUsage, bad_options);
  recording::RecordingProfile profile = recording::defaultProfile();
  if (o.profile != "auto" && o.profile != "default") {
    Status s = recording::loadProfile(o.profile, &profile);
    if (!s) return failed(result, ConversionFailure::kUsage, s.describe());
  }
  const double height = std::isnan(o.camera_height) ? profile.mount.camera_height : o.camera_height;
  result.camera_height = height;
  result.outing = o.outing.empty() ? stem(o.recording) : o.outing;
  const uint64_t tol = toNs(o.stamp_tolerance), max_gap = toNs(o.max_gap);

  // The trajectory first: nothing is created for a trajectory without an accepted segment.
  tr::RecoveryOutput traj;
  Status s = tr::loadRecoveryOutput(o.trajectory, &traj);
  if (!s) return failed(result, ConversionFailure::kInput, s.describe());
  for (const auto& seg : traj.segments)
    if (!seg.accepted) result.rejected.push_back("#" + std::to_string(seg.index) + " " + seg.reason);
  if (traj.acceptedCount() == 0)
    return failed(result, ConversionFailure::kInput, "no accepted segment in " + o.trajectory + " (" + traj.rejectedSummary() +
                                               "): no training bag for " + o.recording);

  recording::RecordingReader rec;
  s = rec.open(o.recording, profile);
  if (!s) return failed(result, ConversionFailure::kInput, s.describe(o.recording));
  if (!rec.binding(recording::Stream::kRgb))
    return failed(result, ConversionFailure::kInput, o.recording + ": no RGB stream of profile '" + profile.name + "'");
  if (traj.from_report && !traj.recording.empty() && baseName(traj.recording) != baseName(o.recording))
    std::fprintf(stderr, "mcap_to_bag: warning: %s was made from %s, not %s (checking the stamps)\n",
                 traj.report_path.c_str(), traj.recording.c_str(), o.recording.c_str());

  // Runs (one bag each) and the trajectory stamps to match.
  std::vector<Run> runs;
  std::vector<uint64_t> stamps;
  std::vector<std::pair<uint64_t, uint64_t>> rejected_ranges, segment_ranges;
  for (const auto& seg : traj.segments) {
    if (!seg.accepted) {
      rejected_ranges.emplace_back(toNs(seg.t_start), toNs(seg.t_end));
      continue;
    }
    const auto& poses = seg.trajectory.poses;
    segment_ranges.emplace_back(poses.front().stamp_ns, poses.back().stamp_ns);
    const std::vector<tr::PoseRun> parts = tr::splitAtGaps(poses, max_gap);
    for (size_t k = 0; k < parts.size(); ++k) {
      Run r;
      r.segment = seg.index;
      r.part = parts.size() > 1 ? static_cast<int>(k) : -1;
      r.name = result.outing + "_seg" + std::to_string(seg.index) + (r.part >= 0 ? "_part" + std::to_string(k) : "");
      r.path = o.out_dir + "/" + r.name + ".bag";
      r.partial = r.path + ".partial";
      r.all = &poses;
      r.poses.assign(poses.begin() + static_cast<long>(parts[k].first),
                     poses.begin() + static_cast<long>(parts[k].last) + 1);
      r.keep_from = r.poses.front().stamp_ns - std::min(tol, r.poses.front().stamp_ns);
      r.keep_to = r.poses.back().stamp_ns + tol;
      runs.push_back(std::move(r));
    }
    for (const auto& p : poses) stamps.push_back(p.stamp_ns);
  }
  std::sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.keep_from < b.keep_from; });
  for (size_t i = 1; i < runs.size(); ++i)
    if (runs[i].keep_from <= runs[i - 1].keep_to)
      return failed(result, ConversionFailure::kInput, o.trajectory + ": segments " + runs[i - 1].name + " and " + runs[i].name +
                                                 " overlap in time");

  // A trajectory outside the recording's time span belongs to another recording (or another clock).
  const mcap::Summary& sum = rec.summary();
  const uint64_t rec_start = sum.statistics.message_start_time, rec_end = sum.statistics.message_end_time;
  const uint64_t traj_start = runs.front().poses.front().stamp_ns, traj_end = runs.back().poses.back().stamp_ns;
  if (sum.has_statistics && (traj_start + tol < rec_start || traj_end > rec_end + tol))
    return failed(result, ConversionFailure::kInput,
                format("the trajectory %s spans %.9f .. %.9f s, the recording %s %.9f .. %.9f s on its clock: it is "
                       "not this recording's trajectory",
                       o.trajectory.c_str(), toS(traj_start), toS(traj_end), o.recording.c_str(), toS(rec_start),
                       toS(rec_end)));

  std::vector<std::string> created_dirs;
  std::vector<std::string> partials;
  // On failure: no .partial left, and the folders this call made are removed again (when empty).
  auto cleanup = [&]() {
    for (const auto& p : partials) std::remove(p.c_str());
    for (auto it = created_dirs.rbegin(); it != created_dirs.rend(); ++it) ::rmdir(it->c_str());
  };
  s = makeDirs(o.out_dir, &created_dirs);
  if (!s) {
    cleanup();
    return failed(result, ConversionFailure::kOutput, s.message);
  }
  result.summary_json_path = o.out_dir + "/" + result.outing + ".training_bags.json";
  const std::string summary_partial = result.summary_json_path + ".partial";
  {
    std::ofstream probe(summary_partial, std::ios::trunc);
    if (!probe) {
      const std::string why = std::strerror(errno);
      cleanup();
      return failed(result, ConversionFailure::kOutput, "cannot write in " + o.out_dir + ": " + summary_partial + ": " + why);
    }
  }
  partials.push_back(summary_partial);

  RecordingToRos to_ros(profile, RecordingTopics{}.absolute(), false);
  const RecordingTopics topics = RecordingTopics{}.absolute();
  const std::string odom_topic = "/odom", info_topic = "/uni_nav/training_bag";
  const auto& frames = profile.frames;
  tr::StampMatcher matcher(stamps, tol);
  ProgressPrinter progress("mcap_to_bag", rec_start, rec_end, o.quiet);
  std::unique_ptr<rosbag::Bag> bag;
  size_t current = runs.size();  ///< index of the open run
  size_t cursor = 0;             ///< first run not yet finished
  std::string failure;
  std::vector<RosOutput> outs;
  std::vector<std::string> read_problems;

  auto open_run = [&](size_t i, const ros::Time& first_time) {
    Run& r = runs[i];
    bag = std::make_unique<rosbag::Bag>();
    partials.push_back(r.partial);
    bag->open(r.partial, rosbag::bagmode::Write);
    bag->setCompression(o.compression);
    bag->setChunkThreshold(o.chunk_size);
    current = i;
    nlohmann::json info = {{"format", "uni_nav training bag 1"},
                           {"recording", o.recording},
                           {"trajectory", o.trajectory},
                           {"trajectory_backend", traj.backend},
                           {"outing", result.outing},
                           {"name", r.name},
                           {"segment", r.segment},
                           {"part", r.part},
                           {"t_start", toS(r.poses.front().stamp_ns)},
                           {"t_end", toS(r.poses.back().stamp_ns)},
                           {"trajectory_samples", r.poses.size()},
                           {"camera_height_m", height},
                           {"topics", {{"image", topics.rgb_compressed}, {"odometry", odom_topic}}},
                           {"frames", {{"odom", frames.world}, {"base", frames.base}, {"camera", frames.camera}}}};
    std_msgs::String msg;
    msg.data = info.dump();
    writeBagMessage(bag.get(), info_topic, first_time, shapeOf(msg), true);
    const RosOutput st = to_ros.staticTransforms(first_time);
    writeBagMessage(bag.get(), st.topic, st.time, st.message, true);
  };
  auto close_run = [&]() {
    if (!bag) return;
    bag->close();
    bag.reset();
    current = runs.size();
  };
  auto classify_left_out = [&](uint64_t t) {
    for (const auto& r : rejected_ranges)
      if (t + tol >= r.first && t <= r.second + tol) return "rejected_segment";
    for (const auto& r : segment_ranges)
      if (t > r.first && t < r.second) return "gap";
    return "outside_trajectory";
  };

  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb, recording::Stream::kRgbCalibration};
  try {
    s = rec.read(
        ro,
        [&](const recording::Sample& smp) {
          if (smp.stream == recording::Stream::kRgbCalibration) {
            outs.clear();
            (void)to_ros.convert(smp, &outs);  // remembered, published with the next images
            return true;
          }
          const mcap::CompressedImage* img = smp.rgb();
          if (!img) return true;
          const uint64_t t = smp.log_time;
          ++result.images_total;
          matcher.addImage(t);
          progress.update(t, format("%" PRIu64 " images kept", result.images_kept));
          while (cursor < runs.size() && runs[cursor].keep_to < t) {
            if (current == cursor) close_run();
            ++cursor;
          }
          if (cursor >= runs.size() || t < runs[cursor].keep_from) {
            ++result.left_out[classify_left_out(t)];
            return true;
          }
          Run& run = runs[cursor];
          const ros::Time bag_time = toRosTime(t);
          if (current != cursor) open_run(cursor, bag_time);
          outs.clear();
          const Status cs = to_ros.convert(smp, &outs);
          if (!cs) {
            if (read_problems.size() < 10) read_problems.push_back(cs.describe());
            ++result.left_out["undecodable"];
            return true;
          }
          for (const RosOutput& out : outs) writeBagMessage(bag.get(), out.topic, out.time, out.message, false);

          const ros::Time stamp = toRosTime(img->stamp);
          const tr::BasePose base = tr::basePose(poseAt(run, t), height);
          // Twist: central difference over +-50 ms inside the run, in the base frame.
          const uint64_t dt = 50000000ull;
          const uint64_t ta = std::max(t > dt ? t - dt : 0, run.poses.front().stamp_ns);
          const uint64_t tb = std::min(t + dt, run.poses.back().stamp_ns);
          nav_msgs::Odometry odom;
          odom.header.stamp = stamp;
          odom.header.frame_id = frames.world;
          odom.child_frame_id = frames.base;
          toRos(base.world_from_base, &odom.pose.pose);
          if (tb > ta) {
            const tr::BasePose a = tr::basePose(poseAt(run, ta), height), b = tr::basePose(poseAt(run, tb), height);
            const double span = toS(tb - ta);
            const Eigen::Vector3d v = base.world_from_base.linear().transpose() *
                                      (b.world_from_base.translation() - a.world_from_base.translation()) / span;
            odom.twist.twist.linear.x = v.x();
            odom.twist.twist.linear.y = v.y();
            odom.twist.twist.linear.z = v.z();
            odom.twist.twist.angular.z = std::remainder(b.yaw - a.yaw, 2 * M_PI) / span;
          }
          writeBagMessage(bag.get(), odom_topic, bag_time, shapeOf(odom), false);
          tf2_msgs::TFMessage tf;
          tf.transforms.push_back(toTransform(stamp, frames.world, frames.base, base.world_from_base));
          tf.transforms.push_back(toTransform(stamp, frames.base, frames.camera, base.base_from_body));
          writeBagMessage(bag.get(), topics.tf, bag_time, shapeOf(tf), false);
          ++run.images;
          ++result.images_kept;
          return true;
        },
        [&](const Status& p) {
          if (read_problems.size() < 10) read_problems.push_back(p.describe(o.recording));
        });
    close_run();
  } catch (const std::exception& e) {
    failure = std::string("writing the bag failed: ") + e.what();
  }
  progress.finish();
  if (!failure.empty() || !s) {
    cleanup();
    return failed(result, failure.empty() ? ConversionFailure::kInput : ConversionFailure::kOutput,
                failure.empty() ? s.describe(o.recording) : failure);
  }
  if (matcher.unmatched() > 0) {
    cleanup();
    const std::vector<uint64_t> first = matcher.unmatchedStamps(3);
    std::string list;
    for (uint64_t u : first) list += (list.empty() ? "" : ", ") + tr::formatStamp(u);
    return failed(result, ConversionFailure::kInput,
                format("%zu of %zu trajectory stamps of %s match no image of %s within %.3f ms (first: %s): the "
                       "trajectory is not this recording's",
                       matcher.unmatched(), matcher.size(), o.trajectory.c_str(), o.recording.c_str(),
                       o.stamp_tolerance * 1e3, list.c_str()));
  }

  // Summary JSON, then every bag under its final name.
  nlohmann::json j = {{"format", "uni_nav training bags 1"},
                      {"recording", o.recording},
                      {"trajectory", o.trajectory},
                      {"trajectory_backend", traj.backend},
                      {"outing", result.outing},
                      {"camera_height_m", height},
                      {"images_total", result.images_total},
                      {"images_kept", result.images_kept},
                      {"left_out", result.left_out},
                      {"rejected_segments", result.rejected},
                      {"bags", nlohmann::json::array()}};
  for (const Run& r : runs) {
    TrainingBagInfo b;
    b.path = r.path;
    b.name = r.name;
    b.segment = r.segment;
    b.part = r.part;
    b.t_start_ns = r.poses.front().stamp_ns;
    b.t_end_ns = r.poses.back().stamp_ns;
    b.images = r.images;
    b.trajectory_samples = r.poses.size();
    result.bags.push_back(b);
    j["bags"].push_back({{"file", baseName(r.path)},
                         {"name", r.name},
                         {"segment", r.segment},
                         {"part", r.part},
                         {"t_start", toS(b.t_start_ns)},
                         {"t_end", toS(b.t_end_ns)},
                         {"images", r.images},
                         {"trajectory_samples", b.trajectory_samples}});
  }
  {
    std::ofstream out(summary_partial, std::ios::trunc);
    out << j.dump(2) << "\n";
    out.flush();
    if (!out) {
      cleanup();
      return failed(result, ConversionFailure::kOutput, "cannot write " + summary_partial);
    }
  }
  for (const Run& r : runs) {
    if (r.images == 0) continue;  // (cannot happen once every stamp matched an image)
    if (std::rename(r.partial.c_str(), r.path.c_str()) != 0) {
      cleanup();
      return failed(result, ConversionFailure::kOutput, "cannot rename " + r.partial + " to " + r.path);
    }
  }
  if (std::rename(summary_partial.c_str(), result.summary_json_path.c_str()) != 0) {
    cleanup();
    return failed(result, ConversionFailure::kOutput, "cannot rename " + summary_partial);
  }

  std::string& text = result.summary;
  uint64_t left = 0;
  for (const auto& kv : result.left_out) left += kv.second;
  text += format("%s + %s -> %zu training bag(s) in %s: %" PRIu64 " of %" PRIu64 " images kept, %" PRIu64
                 " left out",
                 o.recording.c_str(), o.trajectory.c_str(), runs.size(), o.out_dir.c_str(), result.images_kept,
                 result.images_total, left);
  std::string reasons;
  for (const auto& kv : result.left_out) reasons += format("%s%s %" PRIu64, reasons.empty() ? "" : ", ",
                                                           kv.first.c_str(), kv.second);
  text += reasons.empty() ? "\n" : " (" + reasons + ")\n";
  text += format("  camera height %.3f m; base frame %s below %s\n", height, frames.base.c_str(),
                 frames.camera.c_str());
  for (const auto& b : result.bags)
    text += format("  %-40s segment %d%s  %.3f .. %.3f s  %" PRIu64 " images, %" PRIu64 " trajectory samples\n",
                   baseName(b.path).c_str(), b.segment, b.part >= 0 ? format(" part %d", b.part).c_str() : "",
                   toS(b.t_start_ns), toS(b.t_end_ns), b.images, b.trajectory_samples);
  for (const auto& r : result.rejected) text += "  rejected segment " + r + "\n";
  for (const auto& p : read_problems) text += "  input problem: " + p + "\n";
  return result;
}

}  // namespace uni_nav
