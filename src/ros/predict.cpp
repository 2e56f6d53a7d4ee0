#include "uni_nav/ros/predict.h"

#include <rosbag/bag.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>

#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/runner.h"
#include "uni_nav/policy/topomap_io.h"
#include "uni_nav/ros/policy_conversion.h"

namespace uni_nav {

namespace {

using namespace policy;

/// The camera mount for the frames' camera frame: fixed by the options, or base <- camera from the bag's tf.
class MountSource {
 public:
  MountSource(const PredictOptions& o, FrameSource& src) : o_(o) {
    fixed_ = o.camera_x || o.camera_y || o.camera_yaw;
    if (!fixed_ && src.bag()) tf_ = readBagTransforms(*src.bag(), src.begin(), src.end(), 1.0).buffer;
  }

  CameraMount at(const std::string& camera_frame, double stamp) {
    if (fixed_ || !tf_ || camera_frame.empty()) return fixed();
    auto it = cache_.find(camera_frame);
    if (it != cache_.end() && it->second.is_static) return it->second.mount;
    for (const ros::Time when : {ros::Time(stamp), ros::Time(0)}) {
      try {
        const geometry_msgs::TransformStamped t = tf_->lookupTransform(o_.frame_id, camera_frame, when);
        const auto& r = t.transform.rotation;
        const auto& p = t.transform.translation;
        Entry e{cameraMountFromTransform(p.x, p.y, p.z, r.x, r.y, r.z, r.w), t.header.stamp.isZero()};
        cache_[camera_frame] = e;
        described_ = "tf " + o_.frame_id + " <- " + camera_frame + (e.is_static ? " (static)" : "");
        return e.mount;
      } catch (const tf2::TransformException&) {
      }
    }
    if (described_.empty()) described_ = "none (no tf " + o_.frame_id + " <- " + camera_frame + " in the bag): 0 0 0";
    return fixed();
  }
  std::string describe() const {
    if (fixed_) return "options (--camera-x/-y/-yaw)";
    return described_.empty() ? std::string(tf_ ? "none: 0 0 0" : "none (no tf in the input): 0 0 0") : described_;
  }

 private:
  struct Entry {
    CameraMount mount;
    bool is_static = false;
  };
  CameraMount fixed() const {
    CameraMount m;
    m.x = o_.camera_x.value_or(0.0);
    m.y = o_.camera_y.value_or(0.0);
    m.yaw = o_.camera_yaw.value_or(0.0);
    return m;
  }
  const PredictOptions& o_;
  bool fixed_ = false;
  std::shared_ptr<tf2::BufferCore> tf_;
  std::map<std::string, Entry> cache_;
  std::string described_;
};

std::string reasonKind(const std::string& reason) {
  return reason.substr(0, reason.find_first_of("0123456789("));  // the kind, without the numbers
}

}  // namespace

std::vector<std::string> PredictOptions::validate() const {
  std::vector<std::string> p;
  if (input.empty() || model.empty() || out.empty()) p.push_back("INPUT, --model and --out are required (--help)");
  if ((!goal_image.empty()) + (!topomap.empty()) + explore != 1)
    p.push_back("exactly one of --goal-image, --topomap, --explore");
  if (!(rate > 0.0) || !std::isfinite(rate)) p.push_back("--rate must be > 0");
  if (seed < 0) p.push_back("--seed must be >= 0");
  ContextMode mode;
  if (!parseContextMode(context_mode, &mode)) p.push_back("--context-mode timestamp|camera_rate");
  if (threads < 1 || threads > 64) p.push_back("--threads must be in [1, 64]");
  if (frame_id.empty()) p.push_back("--frame-id must not be empty");
  return p;
}

std::string PredictResult::summary(const std::string& input) const {
  char buf[2048];
  std::snprintf(buf, sizeof buf,
                "uni_predict: %s: %lu frames, %lu steps, %lu predictions (%s%s), %lu undecodable; median step %.1f "
                "ms; %.1f s wall; camera mount: %s; wrote %s and %s\n",
                input.c_str(), static_cast<unsigned long>(frames), static_cast<unsigned long>(steps),
                static_cast<unsigned long>(produced), model_type.c_str(),
                random_init ? ", RANDOM-INITIALISED model" : "", static_cast<unsigned long>(undecodable),
                median_step_ms, wall_s, mount.c_str(), csv_path.c_str(), bag_path.c_str());
  std::string s = buf;
  for (const auto& [reason, n] : reasons) {
    std::snprintf(buf, sizeof buf, "uni_predict:   %lu steps without prediction: %s\n", static_cast<unsigned long>(n),
                  reason.c_str());
    s += buf;
  }
  return s;
}

JobStatus runPrediction(const PredictOptions& o, PredictResult* result,
                        const std::function<void(const std::string&)>& progress) {
  const std::vector<std::string> invalid = o.validate();
  if (!invalid.empty()) return JobStatus::badInput(invalid.front());
  *result = PredictResult();
  PredictResult& r = *result;
  const auto wall0 = std::chrono::steady_clock::now();
  std::unique_ptr<Policy> policy;
  try {
    LoadOptions lo;
    lo.intra_op_threads = 1;
    lo.batch_workers = o.threads;
    PolicyOptions po;
    parseContextMode(o.context_mode, &po.context.mode);
    po.center_crop = o.center_crop;
    po.waypoint_index = o.waypoint_index;
    po.waypoint_spacing = o.waypoint_spacing;
    po.num_samples = o.num_samples;
    po.seed = static_cast<uint64_t>(o.seed);
    if (o.reference_topomap) po.topomap = TopomapOptions::reference();
    policy = std::make_unique<Policy>(PolicyModel::load(o.model, lo), po);
    if (!o.goal_image.empty()) policy->setGoal(readRgb(o.goal_image));
    if (!o.topomap.empty()) policy->setTopomap(loadTopomap(o.topomap), o.goal_node, o.start_node);
    if (o.explore) policy->setMode(PolicyMode::kExplore);
  } catch (const std::exception& e) {
    return JobStatus::badInput(e.what());
  }
  const ModelInfo& info = policy->info();
  r.model_type = toString(info.type);
  r.random_init = info.random_init;

  FrameSourceOptions fo;
  fo.image_topic = o.image_topic;
  fo.start = o.start;
  fo.end = o.end;
  std::unique_ptr<FrameSource> src;
  JobStatus s = FrameSource::open(o.input, fo, &src);
  if (!s) return s;
  r.image_topic = src->imageTopic();
  r.image_type = src->imageType();
  if (progress)
    progress("uni_predict: " + o.input + ": images from " + r.image_topic + " (" + r.image_type + ")");
  MountSource mounts(o, *src);

  r.csv_path = o.out + ".csv";
  r.bag_path = o.out + ".bag";
  const std::string csv_partial = r.csv_path + ".partial", bag_partial = r.bag_path + ".partial";
  auto removePartials = [&] {
    std::remove(csv_partial.c_str());
    std::remove(bag_partial.c_str());
  };
  std::ofstream csv(csv_partial);
  if (!csv) return JobStatus::failure("cannot write " + csv_partial);
  csv << "capture_stamp,step_time,produced,reason,model,distance,reached_goal,track_index,closest_node,track_node,"
         "step_ms,frames_encoded";
  for (int k = 0; k < info.len_traj_pred; ++k) csv << ",x" << k << ",y" << k << ",yaw" << k;
  csv << "\n";
  rosbag::Bag out_bag;
  try {
    out_bag.open(bag_partial, rosbag::bagmode::Write);
  } catch (const std::exception& e) {
    csv.close();
    removePartials();
    return JobStatus::failure(bag_partial + ": " + e.what());
  }

  StepSchedule schedule(o.rate);
  PolicyRunner runner(policy.get(), schedule.period());
  std::vector<double> step_ms;
  JobStatus written;  // the first write error, if any
  auto runStep = [&](double t) {
    const RunnerStep rs = runner.step(t);
    const PolicyStep& st = rs.step;
    if (rs.undecodable && progress)
      progress("uni_predict: frame before " + std::to_string(t) + " s: " + rs.decode_error + " (skipped)");
    ++r.steps;
    std::vector<BaseWaypoint> base;
    if (st.produced) base = toBase(st.waypoints, mounts.at(rs.frame_id, st.stamp));
    csv << std::fixed;
    csv.precision(6);
    csv << st.stamp << "," << t << "," << (st.produced ? 1 : 0) << ",\"" << (st.produced ? "" : st.reason) << "\","
        << r.model_type << ",";
    csv.precision(4);
    csv << st.distance << "," << (st.reached_goal ? 1 : 0) << "," << st.track_index << ","
        << (st.topomap.valid ? st.topomap.closest : -1) << "," << (st.topomap.valid ? st.topomap.track_node : -1)
        << "," << st.timing.total_ms << "," << st.timing.frames_encoded;
    for (int k = 0; k < info.len_traj_pred; ++k) {
      if (st.produced && k < static_cast<int>(base.size()))
        csv << "," << base[k].x << "," << base[k].y << "," << (base[k].has_yaw ? base[k].yaw : std::nan(""));
      else
        csv << ",,,";
    }
    csv << "\n";
    if (!st.produced) {
      ++r.reasons[reasonKind(st.reason)];
      return;
    }
    ++r.produced;
    step_ms.push_back(st.timing.total_ms);
    try {
      out_bag.write("/waypoints", ros::Time(t), toWaypointsMessage(st, base, o.frame_id, r.model_type));
    } catch (const std::exception& e) {
      if (written) written = JobStatus::failure(bag_partial + ": " + e.what());
    }
  };
  s = src->read([&](SourceFrame&& f) {
    ++r.frames;
    // Steps due before this frame arrived run on the newest earlier frame.
    for (double t : schedule.before(f.message_time)) runStep(t);
    RunnerFrame rf;
    rf.stamp = f.stamp;
    rf.frame_id = f.frame_id;
    rf.decode = std::move(f.decode);
    runner.offer(std::move(rf));
    if (progress && r.frames % 300 == 0) {
      char line[200];
      std::snprintf(line, sizeof line, "uni_predict: %.1f s of recording, %lu steps, %lu predictions",
                    f.message_time - src->begin(), static_cast<unsigned long>(r.steps),
                    static_cast<unsigned long>(r.produced));
      progress(line);
    }
    return bool(written);
  });
  if (s && written)
    if (const auto t = schedule.finish()) runStep(*t);
  csv.close();
  out_bag.close();
  if (s && !written) s = written;
  if (s && !csv) s = JobStatus::failure("cannot write " + csv_partial);
  if (!s) {
    removePartials();
    return s;
  }
  if (std::rename(csv_partial.c_str(), r.csv_path.c_str()) != 0 ||
      std::rename(bag_partial.c_str(), r.bag_path.c_str()) != 0) {
    removePartials();
    return JobStatus::failure("cannot rename the outputs into place");
  }
  r.undecodable = runner.undecodable();
  r.skipped = runner.skipped();
  r.mount = mounts.describe();
  std::sort(step_ms.begin(), step_ms.end());
  r.median_step_ms = step_ms.empty() ? std::nan("") : step_ms[step_ms.size() / 2];
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return JobStatus::ok();
}

}  // namespace uni_nav
