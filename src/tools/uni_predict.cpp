// uni_predict: runs a navigation policy offline over a ROS bag or an MCAP phone recording, stepping at the policy
// rate on the recording's clock exactly as policy_node does live, and writes every prediction with its timestamps as
// CSV and as a bag of uni_nav/Waypoints, for evaluation.
#include <ros/time.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/LinearMath/Quaternion.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "uni_nav/Waypoints.h"
#include "uni_nav/cli.h"
#include "uni_nav/percentile.h"
#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/topomap_io.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/image_conversion.h"

namespace {

const char* kUsage =
    R"(usage: uni_predict INPUT --model FILE.pt (--goal-image FILE | --topomap DIR | --explore) --out PREFIX
                   [--image-topic T] [--rate HZ] [--start S] [--end S] [--goal-node N] [--start-node N]
                   [--context-mode timestamp|camera_rate] [--waypoint-index K] [--waypoint-spacing M]
                   [--num-samples N] [--seed S] [--threads T] [--frame-id F] [--camera-x M] [--camera-y M]
                   [--center-crop] [--reference-topomap] [--quiet]

Runs a GNM / ViNT / NoMaD policy (scripts/export_policy.py) over INPUT (a .bag with sensor_msgs/CompressedImage or
sensor_msgs/Image, or a .mcap phone recording read through config/recording_profile.yaml) and writes
  PREFIX.csv   one row per policy step: capture stamp, step time, whether a prediction was made and why not,
               distance, reached_goal, topological-map node, the waypoints x_k y_k yaw_k (metres)
  PREFIX.bag   /waypoints (uni_nav/Waypoints stamped with the capture time, in --frame-id)
Steps run every 1/--rate s (default 4 Hz) of recorded time on the newest frame, like policy_node.

  --image-topic T       bag image topic (default: the first CompressedImage or Image topic)
  --start/--end S       seconds from the first frame
  --frame-id F          frame of the waypoints (default base_link); the camera's ground point is at
                        (--camera-x, --camera-y) in it, looking along +x (defaults 0, 0)
  --reference-topomap   the reference's localisation rule without hysteresis
  --threads T           threads (default 2): T batch workers with one torch intra-op thread each
Exit status: 0 done, 1 no prediction at all or an output not written, 2 input error, 64 usage.
)";

struct Args {
  std::string input, model, goal_image, topomap, out, image_topic, context_mode = "timestamp", frame_id = "base_link";
  bool explore = false, center_crop = false, reference_topomap = false, quiet = false;
  double rate = 4.0, start = 0.0, end = 1e18, waypoint_spacing = 0.0, camera_x = 0.0, camera_y = 0.0;
  int goal_node = -1, start_node = 0, waypoint_index = 2, num_samples = 8, threads = 2;
  int64_t seed = 0;
};

/// An input error (or, with kFailure, an output that cannot be written): the message, then exit.
[[noreturn]] void fail(const std::string& what, int status = uni_nav::cli::kBadInput) {
  std::cerr << "uni_predict: " << what << "\n";
  std::exit(status);
}

Args parse(int argc, char** argv) {
  Args a;
  uni_nav::cli::Args args("uni_predict", kUsage);
  args.positional("INPUT", &a.input).option("--model", &a.model).option("--goal-image", &a.goal_image);
  args.option("--topomap", &a.topomap).flag("--explore", &a.explore).option("--out", &a.out);
  args.option("--image-topic", &a.image_topic).option("--rate", &a.rate).option("--start", &a.start);
  args.option("--end", &a.end).option("--goal-node", &a.goal_node).option("--start-node", &a.start_node);
  args.option("--context-mode", &a.context_mode).option("--waypoint-index", &a.waypoint_index);
  args.option("--waypoint-spacing", &a.waypoint_spacing).option("--num-samples", &a.num_samples);
  args.option("--seed", &a.seed).option("--threads", &a.threads).option("--frame-id", &a.frame_id);
  args.option("--camera-x", &a.camera_x).option("--camera-y", &a.camera_y);
  args.flag("--center-crop", &a.center_crop).flag("--reference-topomap", &a.reference_topomap);
  args.flag("--quiet", &a.quiet);
  auto usage = [&](const std::string& why) { std::exit(args.usage(why)); };
  if (auto rc = args.parse(argc, argv)) std::exit(*rc);
  if (a.model.empty() || a.out.empty()) usage("--model and --out are required");
  if ((!a.goal_image.empty()) + (!a.topomap.empty()) + a.explore != 1)
    usage("exactly one of --goal-image, --topomap, --explore");
  if (!(a.rate > 0.0)) usage("--rate must be > 0");
  if (a.seed < 0) usage("--seed must be >= 0");
  return a;
}

/// One camera frame of the input: capture time (s) and a way to decode it (only frames that are stepped on are).
struct Frame {
  double stamp = 0.0;
  std::function<cv::Mat(std::string*)> decode;
};

cv::Mat decodeJpeg(const std::vector<uint8_t>& bytes, std::string* why) {
  return uni_nav::compressedToRgb(bytes.data(), bytes.size(), "jpeg", why);
}

/// Streams the frames of a bag in bag order to `on_frame`; returns false (with the reason) on input errors.
bool readBag(const Args& a, const std::function<void(Frame&&)>& on_frame, std::string* why) {
  rosbag::Bag bag;
  try {
    bag.open(a.input, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    *why = a.input + ": " + e.what();
    return false;
  }
  std::string topic = a.image_topic;
  std::string type;
  {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      const bool image = c->datatype == "sensor_msgs/CompressedImage" || c->datatype == "sensor_msgs/Image";
      if ((topic.empty() && image) || c->topic == topic) {
        topic = c->topic;
        type = c->datatype;
        break;
      }
    }
  }
  if (type.empty()) {
    *why = a.input + ": " + (a.image_topic.empty() ? "no sensor_msgs/CompressedImage or Image topic"
                                                   : "no topic '" + a.image_topic + "'");
    return false;
  }
  if (type != "sensor_msgs/CompressedImage" && type != "sensor_msgs/Image") {
    *why = a.input + ": topic '" + topic + "' is " + type + ", not an image";
    return false;
  }
  if (!a.quiet) std::fprintf(stderr, "uni_predict: %s: images from %s (%s)\n", a.input.c_str(), topic.c_str(),
                             type.c_str());
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  for (const rosbag::MessageInstance& m : view) {
    Frame f;
    if (auto c = m.instantiate<sensor_msgs::CompressedImage>()) {
      f.stamp = (c->header.stamp.isZero() ? m.getTime() : c->header.stamp).toSec();
      f.decode = [c](std::string* w) { return decodeJpeg(c->data, w); };
    } else if (auto r = m.instantiate<sensor_msgs::Image>()) {
      f.stamp = (r->header.stamp.isZero() ? m.getTime() : r->header.stamp).toSec();
      f.decode = [r](std::string* w) { return uni_nav::rosImageToRgb(*r, w); };
    } else {
      continue;
    }
    on_frame(std::move(f));
  }
  return true;
}

bool readRecording(const Args& a, const std::function<void(Frame&&)>& on_frame, std::string* why) {
  using namespace uni_nav;
  recording::RecordingReader rec;
  mcap::Status s = rec.open(a.input, recording::defaultProfile());
  if (!s) {
    *why = s.describe(a.input);
    return false;
  }
  if (!rec.binding(recording::Stream::kRgb)) {
    *why = a.input + ": no RGB stream (config/recording_profile.yaml)";
    return false;
  }
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb};
  uint64_t problems = 0;
  s = rec.read(
      ro,
      [&](const recording::Sample& sample) {
        const mcap::CompressedImage* img = sample.rgb();
        if (!img) return true;
        Frame f;
        f.stamp = static_cast<double>(sample.log_time) * 1e-9;
        auto bytes = std::make_shared<std::vector<uint8_t>>(img->data);
        f.decode = [bytes](std::string* w) { return decodeJpeg(*bytes, w); };
        on_frame(std::move(f));
        return true;
      },
      [&](const mcap::Status& p) {
        ++problems;
        std::fprintf(stderr, "uni_predict: %s\n", p.describe(a.input).c_str());
      });
  if (!s) {
    *why = s.describe(a.input);
    return false;
  }
  return true;
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  using namespace uni_nav::policy;
  std::unique_ptr<Policy> policy;
  try {
    LoadOptions lo;
    lo.intra_op_threads = 1;
    lo.batch_workers = std::max(1, a.threads);
    PolicyOptions po;
    if (!parseContextMode(a.context_mode, &po.context.mode))
      std::exit(uni_nav::cli::Args("uni_predict", "").usage("--context-mode timestamp|camera_rate"));
    po.center_crop = a.center_crop;
    po.waypoint_index = a.waypoint_index;
    po.waypoint_spacing = a.waypoint_spacing;
    po.num_samples = a.num_samples;
    po.seed = static_cast<uint64_t>(a.seed);
    if (a.reference_topomap) po.topomap = TopomapOptions::reference();
    policy = std::make_unique<Policy>(PolicyModel::load(a.model, lo), po);
    if (!a.goal_image.empty()) policy->setGoal(readRgb(a.goal_image));
    if (!a.topomap.empty()) policy->setTopomap(loadTopomap(a.topomap), a.goal_node, a.start_node);
    if (a.explore) policy->setMode(PolicyMode::kExplore);
  } catch (const std::exception& e) {
    fail(e.what());
  }
  const ModelInfo& info = policy->info();
  const std::string csv_path = a.out + ".csv", bag_path = a.out + ".bag";
  std::ofstream csv(csv_path + ".partial");
  if (!csv) fail("cannot write " + csv_path + ".partial", uni_nav::cli::kFailure);
  csv << "capture_stamp,step_time,produced,reason,model,distance,reached_goal,track_index,closest_node,track_node,"
         "step_ms,frames_encoded";
  for (int k = 0; k < info.len_traj_pred; ++k) csv << ",x" << k << ",y" << k << ",yaw" << k;
  csv << "\n";
  rosbag::Bag out_bag;
  try {
    out_bag.open(bag_path + ".partial", rosbag::bagmode::Write);
  } catch (const std::exception& e) {
    fail(bag_path + ".partial: " + e.what(), uni_nav::cli::kFailure);
  }

  const double period = 1.0 / a.rate;
  double first = std::nan(""), next_step = std::nan("");
  Frame latest;
  bool have_latest = false;
  uint64_t frames = 0, steps = 0, produced = 0, undecodable = 0;
  std::map<std::string, uint64_t> reasons;
  std::vector<double> step_ms;
  const auto wall0 = std::chrono::steady_clock::now();
  auto runStep = [&](double t) {
    std::string why;
    cv::Mat rgb = latest.decode(&why);
    if (rgb.empty()) {
      ++undecodable;
      std::fprintf(stderr, "uni_predict: frame at %.3f s: %s (skipped)\n", latest.stamp, why.c_str());
    } else {
      policy->addFrame(latest.stamp, rgb);
    }
    PolicyStep s = policy->step(t);
    ++steps;
    csv << std::fixed;
    csv.precision(6);
    csv << s.stamp << "," << t << "," << (s.produced ? 1 : 0) << ",\"" << (s.produced ? "" : s.reason) << "\","
        << toString(info.type) << ",";
    csv.precision(4);
    csv << s.distance << "," << (s.reached_goal ? 1 : 0) << "," << s.track_index << ","
        << (s.topomap.valid ? s.topomap.closest : -1) << "," << (s.topomap.valid ? s.topomap.track_node : -1) << ","
        << s.timing.total_ms << "," << s.timing.frames_encoded;
    for (int k = 0; k < info.len_traj_pred; ++k) {
      if (s.produced && k < static_cast<int>(s.waypoints.size()))
        csv << "," << s.waypoints[k].x + a.camera_x << "," << s.waypoints[k].y + a.camera_y << ","
            << (s.waypoints[k].has_yaw ? s.waypoints[k].yaw : std::nan(""));
      else
        csv << ",,,";
    }
    csv << "\n";
    if (!s.produced) {
      ++reasons[s.reason.substr(0, s.reason.find_first_of("0123456789("))];  // the kind, without the numbers
      return;
    }
    ++produced;
    step_ms.push_back(s.timing.total_ms);
    uni_nav::Waypoints msg;
    msg.header.stamp = ros::Time(s.stamp);
    msg.header.frame_id = a.frame_id;
    for (const MetricWaypoint& w : s.waypoints) {
      geometry_msgs::Pose p;
      p.position.x = w.x + a.camera_x;
      p.position.y = w.y + a.camera_y;
      if (w.has_yaw) {
        tf2::Quaternion q;
        q.setRPY(0, 0, w.yaw);
        p.orientation.x = q.x();
        p.orientation.y = q.y();
        p.orientation.z = q.z();
        p.orientation.w = q.w();
      }
      msg.poses.push_back(p);
    }
    msg.track_index = static_cast<uint8_t>(s.track_index);
    msg.distance = s.distance;
    msg.model = toString(info.type);
    msg.reached_goal = s.reached_goal;
    out_bag.write("/waypoints", ros::Time(t), msg);
  };
  auto onFrame = [&](Frame&& f) {
    if (std::isnan(first)) first = f.stamp;
    const double rel = f.stamp - first;
    if (rel < a.start || rel >= a.end) return;
    ++frames;
    if (std::isnan(next_step)) next_step = f.stamp;
    // Steps due before this frame arrived run on the newest earlier frame.
    while (have_latest && f.stamp > next_step) {
      runStep(next_step);
      next_step += period;
    }
    latest = std::move(f);
    have_latest = true;
    if (!a.quiet && frames % 300 == 0)
      std::fprintf(stderr, "uni_predict: %.1f s of recording, %lu steps, %lu predictions\n", rel,
                   static_cast<unsigned long>(steps), static_cast<unsigned long>(produced));
  };
  std::string why;
  const bool ok = endsWith(a.input, ".mcap") ? readRecording(a, onFrame, &why) : readBag(a, onFrame, &why);
  if (ok && have_latest && latest.stamp >= next_step) runStep(latest.stamp);
  csv.close();
  out_bag.close();
  if (!ok) {
    std::remove((csv_path + ".partial").c_str());
    std::remove((bag_path + ".partial").c_str());
    fail(why);
  }
  if (std::rename((csv_path + ".partial").c_str(), csv_path.c_str()) != 0 ||
      std::rename((bag_path + ".partial").c_str(), bag_path.c_str()) != 0)
    fail("cannot rename the outputs into place", uni_nav::cli::kFailure);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  std::sort(step_ms.begin(), step_ms.end());
  std::fprintf(stderr,
               "uni_predict: %s: %lu frames, %lu steps, %lu predictions (%s%s), %lu undecodable; median step %.1f "
               "ms; %.1f s wall; wrote %s and %s\n",
               a.input.c_str(), static_cast<unsigned long>(frames), static_cast<unsigned long>(steps),
               static_cast<unsigned long>(produced), toString(info.type),
               info.random_init ? ", RANDOM-INITIALISED model" : "", static_cast<unsigned long>(undecodable),
               uni_nav::percentile(step_ms, 0.5), wall, csv_path.c_str(),
               bag_path.c_str());
  for (const auto& [reason, n] : reasons)
    std::fprintf(stderr, "uni_predict:   %lu steps without prediction: %s\n", static_cast<unsigned long>(n),
                 reason.c_str());
  return produced > 0 ? 0 : 1;
}
