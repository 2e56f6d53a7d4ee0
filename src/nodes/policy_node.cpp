// policy_node: GNM / ViNT / NoMaD on LibTorch (uni_nav::policy::Policy) between the camera and the waypoint
// controller. See README.md, "ROS API".
//
// Camera callbacks offer each message to the policy runner (uni_nav/policy/runner.h: it keeps the frame of each
// step time, decodes only what a step uses); a timer at the grid times k / ~rate (its own callback queue and
// thread, so inference never delays the subscribers) runs a policy step and publishes waypoints stamped with the
// frame's capture time, in ~base_frame (the camera mount from tf, policy/camera_mount.h). uni_predict runs the same
// runner offline. While frames are stale, the context is not full, no goal is set or tf is missing, no waypoints are
// published (the controller then stops by its own timeout) and diagnostics say why.
#include <diagnostic_updater/diagnostic_updater.h>
#include <nav_msgs/Path.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Bool.h>
#include <std_msgs/Float32.h>
#include <tf2/LinearMath/Matrix3x3.h>
#include <tf2/LinearMath/Quaternion.h>
#include <tf2/LinearMath/Transform.h>
#include <tf2_geometry_msgs/tf2_geometry_msgs.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <thread>
#include <vector>

#include "uni_nav/LoadTopomap.h"
#include "uni_nav/SetGoal.h"
#include "uni_nav/SetMode.h"
#include "uni_nav/Waypoints.h"
#include "uni_nav/percentile.h"
#include "uni_nav/policy/node_options.h"
#include "uni_nav/policy/overlay.h"
#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/runner.h"
#include "uni_nav/policy/topomap_io.h"
#include "uni_nav/ros/image_conversion.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/ros/policy_conversion.h"

namespace uni_nav {

namespace {

policy::RunnerFrame runnerFrame(const sensor_msgs::CompressedImage::ConstPtr& msg) {
  policy::RunnerFrame f;
  f.stamp = msg->header.stamp.toSec();
  f.frame_id = msg->header.frame_id;
  f.decode = [msg](std::string* why) { return compressedToRgb(msg->data.data(), msg->data.size(), msg->format, why); };
  return f;
}
policy::RunnerFrame runnerFrame(const sensor_msgs::Image::ConstPtr& msg) {
  policy::RunnerFrame f;
  f.stamp = msg->header.stamp.toSec();
  f.frame_id = msg->header.frame_id;
  f.decode = [msg](std::string* why) { return rosImageToRgb(*msg, why); };
  return f;
}

}  // namespace

class PolicyNode {
 public:
  PolicyNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const PolicyNodeOptions& o, std::unique_ptr<policy::Policy> p)
      : o_(o),
        policy_(std::move(p)),
        tf_listener_(tf_buffer_),
        schedule_(o.rate),
        runner_(policy_.get(), schedule_.period()) {
    const auto& info = policy_->info();
    model_name_ = policy::toString(info.type);
    if (o_.image_transport == "compressed")
      image_sub_ = nh.subscribe("camera/image_raw/compressed", 1, &PolicyNode::onCompressed, this,
                                ros::TransportHints().tcpNoDelay());
    else
      image_sub_ = nh.subscribe("camera/image_raw", 1, &PolicyNode::onRaw, this, ros::TransportHints().tcpNoDelay());
    info_sub_ = nh.subscribe("camera/camera_info", 1, &PolicyNode::onInfo, this);
    waypoints_pub_ = nh.advertise<Waypoints>("waypoints", 1);
    path_pub_ = pnh.advertise<nav_msgs::Path>("path", 1);
    samples_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("samples", 1);
    overlay_pub_ = pnh.advertise<sensor_msgs::Image>("overlay", 1);
    distance_pub_ = pnh.advertise<std_msgs::Float32>("distance", 1);
    reached_pub_ = pnh.advertise<std_msgs::Bool>("reached_goal", 1, true);
    goal_srv_ = pnh.advertiseService("set_goal", &PolicyNode::onSetGoal, this);
    topomap_srv_ = pnh.advertiseService("load_topomap", &PolicyNode::onLoadTopomap, this);
    mode_srv_ = pnh.advertiseService("set_mode", &PolicyNode::onSetMode, this);
    updater_.setHardwareID(policy_->model().deviceName());
    updater_.add("policy", this, &PolicyNode::diagnose);

    // Inference on its own queue and thread: image callbacks keep only the newest frame meanwhile. A one-shot timer
    // re-armed for the next grid time after each step (the step schedule, StepSchedule).
    ros::NodeHandle step_nh(nh);
    step_nh.setCallbackQueue(&step_queue_);
    timer_ = step_nh.createTimer(untilNextStep(ros::Time::now()), &PolicyNode::onStep, this, /*oneshot=*/true);
    step_thread_ = std::thread([this] {
      while (ros::ok()) step_queue_.callAvailable(ros::WallDuration(0.05));
    });
    ROS_INFO("policy_node: %s from '%s'%s on %s, %d batch worker(s) x %d intra-op thread(s), %.1f Hz, context %d frames %s, waypoint "
             "spacing %.3f m/unit, tracking waypoint %d, base frame '%s', input %s",
             model_name_.c_str(), o_.model_file.c_str(),
             info.random_init ? " (RANDOM-INITIALISED: predictions are meaningless)" : "",
             policy_->model().deviceName().c_str(), o_.batch_workers, o_.intra_op_threads, o_.rate, info.frames(),
             policy_->options().context.mode == policy::ContextMode::kCameraRate ? "at the camera rate (reference behaviour)"
                                                     : ("every " + std::to_string(policy_->options().context.spacing) +
                                                        " s by capture time").c_str(),
             policy_->waypointSpacing(), policy_->options().waypoint_index, o_.base_frame.c_str(),
             o_.image_transport == "compressed" ? "camera/image_raw/compressed" : "camera/image_raw");
    if (info.random_init)
      ROS_WARN("policy_node: the model file is a random-initialised %s (export_policy.py --random-init): for tests "
               "and the demo only", model_name_.c_str());
  }

  ~PolicyNode() {
    timer_.stop();
    if (step_thread_.joinable()) step_thread_.join();
  }

  /// Goal at start-up from parameters; false (logged) when it cannot be loaded.
  bool loadInitialGoal() {
    try {
      if (!o_.topomap_dir.empty()) {
        auto nodes = policy::loadTopomap(o_.topomap_dir);
        std::lock_guard<std::mutex> lock(policy_mutex_);
        policy_->setTopomap(nodes, o_.goal_node, o_.start_node);
        ROS_INFO("policy_node: topological map '%s', %zu nodes", o_.topomap_dir.c_str(), nodes.size());
      } else if (!o_.goal_image.empty()) {
        cv::Mat goal = policy::readRgb(o_.goal_image);
        std::lock_guard<std::mutex> lock(policy_mutex_);
        policy_->setGoal(goal);
        ROS_INFO("policy_node: goal image '%s'", o_.goal_image.c_str());
      }
      policy::PolicyMode mode;
      policy::parsePolicyMode(o_.mode, &mode);
      if (mode != policy::PolicyMode::kNavigate) {
        std::lock_guard<std::mutex> lock(policy_mutex_);
        policy_->setMode(mode);
      }
    } catch (const std::exception& e) {
      ROS_FATAL("policy_node: %s", e.what());
      return false;
    }
    return true;
  }

 private:
  // --- inputs ---------------------------------------------------------------------------------------------------
  void onCompressed(const sensor_msgs::CompressedImage::ConstPtr& msg) { runner_.offer(runnerFrame(msg)); }
  void onRaw(const sensor_msgs::Image::ConstPtr& msg) { runner_.offer(runnerFrame(msg)); }
  void onInfo(const sensor_msgs::CameraInfo::ConstPtr& msg) {
    std::lock_guard<std::mutex> lock(input_mutex_);
    camera_info_ = msg;
  }

  // --- services -------------------------------------------------------------------------------------------------
  static void logResult(const char* service, bool success, const std::string& message) {
    if (success)
      ROS_INFO("policy_node: %s: %s", service, message.c_str());
    else
      ROS_WARN("policy_node: %s: %s", service, message.c_str());
  }

  bool onSetGoal(SetGoal::Request& req, SetGoal::Response& res) {
    try {
      std::lock_guard<std::mutex> lock(policy_mutex_);
      if (req.from_current) {
        res.success = policy_->setGoalFromCurrent();
        res.message = res.success ? "goal = the newest camera frame" : "no camera frame yet";
      } else {
        policy_->setGoal(policy::readRgb(req.image_file));
        res.success = true;
        res.message = "goal = " + req.image_file;
      }
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
    }
    logResult("set_goal", res.success, res.message);
    return true;
  }

  bool onLoadTopomap(LoadTopomap::Request& req, LoadTopomap::Response& res) {
    try {
      auto nodes = policy::loadTopomap(req.directory);
      std::lock_guard<std::mutex> lock(policy_mutex_);
      policy_->setTopomap(nodes, req.goal_node, req.start_node);
      res.success = true;
      res.nodes = static_cast<int>(nodes.size());
      res.message = "loaded " + std::to_string(nodes.size()) + " nodes from " + req.directory;
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
    }
    logResult("load_topomap", res.success, res.message);
    return true;
  }

  bool onSetMode(SetMode::Request& req, SetMode::Response& res) {
    policy::PolicyMode mode;
    if (!policy::parsePolicyMode(req.mode, &mode)) {
      res.success = false;
      res.message = "mode must be \"navigate\" or \"explore\" (got \"" + req.mode + "\")";
    } else {
      try {
        std::lock_guard<std::mutex> lock(policy_mutex_);
        policy_->setMode(mode);
        res.success = true;
        res.message = "mode " + req.mode;
      } catch (const std::exception& e) {
        res.success = false;
        res.message = e.what();
      }
    }
    logResult("set_mode", res.success, res.message);
    return true;
  }

  // --- the step -------------------------------------------------------------------------------------------------
  ros::Duration untilNextStep(const ros::Time& now) const {
    return ros::Duration(std::max(1e-4, schedule_.next(now.toSec()) - now.toSec()));
  }

  void onStep(const ros::TimerEvent&) {
    const ros::Time now = ros::Time::now();
    timer_.stop();
    timer_.setPeriod(untilNextStep(now));
    timer_.start();
    sensor_msgs::CameraInfo::ConstPtr info;
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      info = camera_info_;
    }
    policy::RunnerStep rs;
    {
      std::lock_guard<std::mutex> lock(policy_mutex_);
      rs = runner_.step(schedule_.due(now.toSec()));
      last_ = rs.step;
      if (!rs.newest_rgb.empty()) {
        newest_rgb_ = rs.newest_rgb;
        newest_frame_id_ = rs.frame_id;
      }
    }
    if (rs.clock_jumped)
      ROS_WARN("policy_node: time jumped backwards (%.3f -> %.3f s): context and caches cleared", rs.jumped_from,
               rs.time);
    ++steps_;
    if (!last_.produced) {
      noteReason(last_.reason);
      updater_.update();
      return;
    }
    const std::string camera_frame = o_.camera_frame.empty() ? newest_frame_id_ : o_.camera_frame;
    tf2::Transform base_from_camera;
    if (!lookup(camera_frame, &base_from_camera)) {
      updater_.update();
      return;
    }
    // Camera ground frame (x along the optical axis projected on the ground, y left, z up) -> base frame.
    const policy::CameraMount mount = mountOf(base_from_camera);
    auto toBase = [&](const std::vector<policy::MetricWaypoint>& w) { return policy::toBase(w, mount); };
    const ros::Time capture = ros::Time(last_.stamp);
    const Waypoints out = toWaypointsMessage(last_, toBase(last_.waypoints), o_.base_frame, model_name_);
    waypoints_pub_.publish(out);
    ++published_;
    latency_ms_.push_back((ros::Time::now() - capture).toSec() * 1000.0);
    step_ms_.push_back(last_.timing.total_ms);
    if (latency_ms_.size() > 200) latency_ms_.pop_front();
    if (step_ms_.size() > 200) step_ms_.pop_front();
    noteReason("publishing");

    std_msgs::Float32 d;
    d.data = last_.distance;
    distance_pub_.publish(d);
    if (!reached_published_ || last_reached_ != last_.reached_goal) {
      std_msgs::Bool b;
      b.data = last_.reached_goal;
      reached_pub_.publish(b);
      reached_published_ = true;
      last_reached_ = last_.reached_goal;
    }
    if (path_pub_.getNumSubscribers() > 0) {
      nav_msgs::Path path;
      path.header = out.header;
      geometry_msgs::PoseStamped origin;
      origin.header = out.header;
      origin.pose.position.x = mount.x;
      origin.pose.position.y = mount.y;
      origin.pose.orientation.w = 1.0;
      path.poses.push_back(origin);
      for (const auto& p : out.poses) {
        geometry_msgs::PoseStamped ps;
        ps.header = out.header;
        ps.pose = p;
        if (ps.pose.orientation.w == 0 && ps.pose.orientation.z == 0) ps.pose.orientation.w = 1.0;
        path.poses.push_back(ps);
      }
      path_pub_.publish(path);
    }
    if (samples_pub_.getNumSubscribers() > 0) publishSamples(out.header, toBase);
    if (overlay_pub_.getNumSubscribers() > 0 && !newest_rgb_.empty())
      publishOverlay(out, info, camera_frame, capture);
    updater_.update();
  }

  static policy::CameraMount mountOf(const tf2::Transform& t) {
    const tf2::Vector3& o = t.getOrigin();
    const tf2::Quaternion q = t.getRotation();
    return policy::cameraMountFromTransform(o.x(), o.y(), o.z(), q.x(), q.y(), q.z(), q.w());
  }

  bool lookup(const std::string& camera_frame, tf2::Transform* base_from_camera) {
    if (camera_frame.empty()) {
      noteReason("the camera frame is unknown (empty header.frame_id and no ~camera_frame)");
      return false;
    }
    try {
      geometry_msgs::TransformStamped t = tf_buffer_.lookupTransform(o_.base_frame, camera_frame, ros::Time(0));
      tf2::fromMsg(t.transform, *base_from_camera);
      return true;
    } catch (const tf2::TransformException& e) {
      noteReason("no transform '" + o_.base_frame + "' <- '" + camera_frame + "': " + e.what());
      return false;
    }
  }

  template <typename ToBase>
  void publishSamples(const std_msgs::Header& header, const ToBase& toBase) {
    visualization_msgs::MarkerArray array;
    visualization_msgs::Marker clear;
    clear.action = visualization_msgs::Marker::DELETEALL;
    array.markers.push_back(clear);
    const auto& samples = last_.samples.empty() ? std::vector<std::vector<policy::MetricWaypoint>>{last_.waypoints}
                                                : last_.samples;
    for (size_t i = 0; i < samples.size(); ++i) {
      const bool chosen = last_.samples.empty() || static_cast<int>(i) == last_.chosen_sample;
      visualization_msgs::Marker m;
      m.header = header;
      m.ns = chosen ? "chosen" : "samples";
      m.id = static_cast<int>(i);
      m.type = visualization_msgs::Marker::LINE_STRIP;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.orientation.w = 1.0;
      m.scale.x = chosen ? 0.05 : 0.02;
      m.color.a = chosen ? 1.0 : 0.5;
      m.color.r = chosen ? 0.1 : 0.6;
      m.color.g = chosen ? 0.9 : 0.6;
      m.color.b = chosen ? 0.2 : 0.9;
      for (const auto& w : toBase(samples[i])) m.points.push_back(toPose(w).position);
      array.markers.push_back(m);
    }
    samples_pub_.publish(array);
  }

  // The frame with the waypoints (uni_nav/policy/overlay.h: projected where the camera sees them, a band below the
  // frame for those below its edge, a top-down inset of all of them), whatever the prediction.
  void publishOverlay(const Waypoints& out, const sensor_msgs::CameraInfo::ConstPtr& info,
                      const std::string& camera_frame, const ros::Time& capture) {
    cv::Mat img;
    cv::cvtColor(newest_rgb_, img, cv::COLOR_RGB2BGR);
    policy::OverlayInput in;
    in.text = model_name_ + (policy_->info().random_init ? " (random init)" : "") + "  d=" +
              std::to_string(static_cast<int>(std::lround(out.distance)));
    in.reached_goal = out.reached_goal;
    in.track_index = out.track_index;
    for (const auto& p : out.poses) in.waypoints.push_back({p.position.x, p.position.y});
    in.have_intrinsics = info && info->K[0] > 0 && info->K[4] > 0 && info->width > 0;
    if (in.have_intrinsics) {
      // Intrinsics scaled to the decoded image size (the receiver may decode at a reduced scale).
      const double sx = static_cast<double>(img.cols) / info->width, sy = static_cast<double>(img.rows) / info->height;
      in.fx = info->K[0] * sx;
      in.cx = (info->K[2] + 0.5) * sx - 0.5;
      in.fy = info->K[4] * sy;
      in.cy = (info->K[5] + 0.5) * sy - 0.5;
    }
    try {
      const geometry_msgs::TransformStamped t = tf_buffer_.lookupTransform(camera_frame, o_.base_frame, ros::Time(0));
      tf2::Transform cam_from_base;
      tf2::fromMsg(t.transform, cam_from_base);
      const tf2::Matrix3x3 R(cam_from_base.getRotation());
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) in.R[static_cast<size_t>(r * 3 + c)] = R[r][c];
        in.t[static_cast<size_t>(r)] = cam_from_base.getOrigin()[r];
      }
      in.have_pose = true;
      const tf2::Vector3 cam_in_base = cam_from_base.inverse().getOrigin();
      in.camera_x = cam_in_base.x();
      in.camera_y = cam_in_base.y();
    } catch (const tf2::TransformException&) {
      in.have_pose = false;
    }
    const cv::Mat canvas = policy::drawWaypointOverlay(img, in);
    sensor_msgs::Image msg;
    msg.header.stamp = capture;
    msg.header.frame_id = camera_frame;
    msg.encoding = "bgr8";
    msg.width = canvas.cols;
    msg.height = canvas.rows;
    msg.step = canvas.cols * 3;
    msg.data.assign(canvas.data, canvas.data + canvas.total() * 3);
    overlay_pub_.publish(msg);
  }

  // Logs when the kind of reason changes (not its numbers, e.g. a growing frame age).
  void noteReason(const std::string& reason) {
    status_ = reason;
    const std::string key = reason.substr(0, reason.find_first_of("0123456789"));
    if (key == logged_key_) return;
    logged_key_ = key;
    if (reason == "publishing")
      ROS_INFO("policy_node: publishing waypoints");
    else
      ROS_WARN("policy_node: no waypoints: %s", reason.c_str());
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const auto& info = policy_->info();
    if (status_ != "publishing")
      stat.summary(DiagnosticStatus::WARN, "no waypoints: " + status_);
    else if (info.random_init)
      stat.summary(DiagnosticStatus::WARN, "publishing from a RANDOM-INITIALISED model (meaningless predictions)");
    else
      stat.summary(DiagnosticStatus::OK, "publishing waypoints");
    std::vector<double> lat(latency_ms_.begin(), latency_ms_.end()), step(step_ms_.begin(), step_ms_.end());
    stat.add("model", model_name_);
    stat.add("model file", o_.model_file);
    stat.add("random init", info.random_init);
    stat.add("device", policy_->model().deviceName());
    stat.add("mode", policy::toString(policy_->mode()));
    stat.add("goal", policy_->topomapSize() ? "topological map of " + std::to_string(policy_->topomapSize()) + " nodes"
                                            : (policy_->hasGoal() ? "image" : "none"));
    stat.add("frames received", runner_.framesOffered());
    stat.add("undecodable frames", runner_.undecodable());
    stat.add("frames skipped (not newer)", runner_.skipped());
    stat.add("steps", steps_);
    stat.add("waypoint messages", published_);
    stat.addf("step time p50 (ms)", "%.1f", percentile(step, 0.5));
    stat.addf("capture -> waypoints p50 (ms)", "%.1f", percentile(lat, 0.5));
    stat.addf("capture -> waypoints p99 (ms)", "%.1f", percentile(lat, 0.99));
    stat.add("cached encodings", policy_->cachedEncodings());
    stat.addf("context max slot error (s)", "%.3f", last_.context_max_slot_error);
    if (last_.topomap.valid) {
      stat.add("closest node", last_.topomap.closest);
      stat.add("tracked node", last_.topomap.track_node);
    }
    stat.addf("distance (steps)", "%.2f", last_.distance);
    stat.add("reached goal", last_.reached_goal);
  }

  PolicyNodeOptions o_;
  std::unique_ptr<policy::Policy> policy_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  const policy::StepSchedule schedule_;
  policy::PolicyRunner runner_;  ///< offer() from the callbacks, step() under policy_mutex_
  std::string model_name_;
  ros::Subscriber image_sub_, info_sub_;
  ros::Publisher waypoints_pub_, path_pub_, samples_pub_, overlay_pub_, distance_pub_, reached_pub_;
  ros::ServiceServer goal_srv_, topomap_srv_, mode_srv_;
  diagnostic_updater::Updater updater_;
  ros::CallbackQueue step_queue_;
  ros::Timer timer_;
  std::thread step_thread_;

  std::mutex input_mutex_;  ///< guards camera_info_
  sensor_msgs::CameraInfo::ConstPtr camera_info_;

  std::mutex policy_mutex_;  ///< guards the policy (step thread vs services)
  cv::Mat newest_rgb_;
  std::string newest_frame_id_;
  policy::PolicyStep last_;
  std::string status_ = "starting", logged_key_;
  uint64_t steps_ = 0, published_ = 0;
  std::deque<double> latency_ms_, step_ms_;
  bool reached_published_ = false, last_reached_ = false;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "policy_node");
  ros::NodeHandle nh, pnh("~");
  uni_nav::PolicyNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;
  const uni_nav::policy::PolicyOptions po = o.policyOptions();

  std::unique_ptr<uni_nav::policy::Policy> policy;
  try {
    uni_nav::policy::LoadOptions lo;
    lo.device = o.device;
    lo.intra_op_threads = o.intra_op_threads;
    lo.batch_workers = o.batch_workers;
    uni_nav::policy::parseOptimize(o.optimize, &lo.optimize);
    auto model = uni_nav::policy::PolicyModel::load(o.model_file, lo);
    policy = std::make_unique<uni_nav::policy::Policy>(std::move(model), po);
  } catch (const std::exception& e) {
    ROS_FATAL("%s: cannot start: %s", ros::this_node::getName().c_str(), e.what());
    return 1;
  }
  uni_nav::PolicyNode node(nh, pnh, o, std::move(policy));
  if (!node.loadInitialGoal()) return 1;
  ros::spin();
  return 0;
}
