// chair_monitor_node: prints what the chair receives on cmd_vel, once per interval, and a summary at the end.
// Source and reason come from the deadman mux's state topic; while the mux forwards a zero policy command, the
// reason is the waypoint controller's (stand-still prediction, stale waypoints...). See README.md, "ROS API".
// When the chain runs from a camera (demo.launch, wheelchair.launch) it also counts frames and policy steps and
// measures the camera-frame-to-cmd_vel latency by stage (uni_nav/chain_latency.h) from the messages' receipt times.
// With odometry (odom: sim_chair_node's or the chair's) it adds the stage cmd_vel -> pose and what the chair did
// (distance, where it ended), and a simulated chair's terrain event (sim_chair/event).
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/Twist.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CompressedImage.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include "uni_nav/ChairEvent.h"
#include "uni_nav/ControllerState.h"
#include "uni_nav/MuxState.h"
#include "uni_nav/Waypoints.h"
#include "uni_nav/chain_latency.h"
#include "uni_nav/command_summary.h"
#include "uni_nav/node_options.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

class ChairMonitorNode {
 public:
  ChairMonitorNode(ros::NodeHandle& nh, double interval, double duration)
      : summary_(interval), duration_(duration) {
    cmd_sub_ = nh.subscribe("cmd_vel", 100, &ChairMonitorNode::onCmd, this);
    state_sub_ = nh.subscribe("mux_state", 100, &ChairMonitorNode::onState, this);
    controller_sub_ = nh.subscribe("controller_state", 100, &ChairMonitorNode::onControllerState, this);
    // Receipt times (ros::MessageEvent), not callback times: the latency split must not include this node's spinning.
    frame_sub_ = nh.subscribe("camera/image_raw/compressed", 100, &ChairMonitorNode::onFrame, this,
                              ros::TransportHints().tcpNoDelay());
    waypoints_sub_ =
        nh.subscribe("waypoints", 100, &ChairMonitorNode::onWaypoints, this, ros::TransportHints().tcpNoDelay());
    diagnostics_sub_ = nh.subscribe("/diagnostics", 20, &ChairMonitorNode::onDiagnostics, this);
    policy_cmd_sub_ = nh.subscribe("cmd_vel_policy", 100, &ChairMonitorNode::onPolicyCmd, this,
                                   ros::TransportHints().tcpNoDelay());
    odom_sub_ = nh.subscribe("odom", 100, &ChairMonitorNode::onOdom, this, ros::TransportHints().tcpNoDelay());
    event_sub_ = nh.subscribe("sim_chair/event", 1, &ChairMonitorNode::onEvent, this);
    std::printf("%8s  %-7s %7s %7s %7s %6s  %s\n", "t [s]", "source", "v mean", "v max", "|w|max", "zeros",
                "reason (end of interval)");
    std::fflush(stdout);
  }

  void finish() {
    if (auto row = summary_.flush()) print(*row);
    const CommandTotals& t = summary_.totals();
    std::printf("\nsummary: %d cmd_vel cycles: %d moved the chair (%d policy, %d teleop), %d zero (%d of them "
                "forwarded policy zeros: the controller stopping); max linear %.3f m/s, max |angular| %.3f rad/s, "
                "longest gap %.3f s\n",
                t.cycles, t.moving_cycles, t.policy_moving_cycles, t.teleop_moving_cycles, t.zero_cycles,
                t.policy_zero_cycles, t.max_linear, t.max_abs_angular, t.max_gap);
    for (const auto& kv : t.zero_reasons) std::printf("  zero cycles %6d  %s\n", kv.second, kv.first.c_str());
    if (frames_ > 0 || policy_steps_ > 0) {
      const double span = last_frame_ - first_frame_;
      std::printf("camera: %d frames received (%.1f Hz)\n", frames_, span > 0 ? (frames_ - 1) / span : 0.0);
      std::printf("policy: %d steps (%s), %d with the goal reached\n", policy_steps_, model_.c_str(),
                  reached_steps_);
      if (!policy_diag_.empty()) {
        std::printf("  model file %s%s\n", policy_diag_["model file"].c_str(),
                    policy_diag_["random init"] == "True" ? " -- RANDOM-INITIALISED: the predictions are meaningless"
                                                          : "");
        std::printf("  step time p50 %s ms (inference), capture -> waypoints p50 %s ms, p99 %s ms "
                    "(policy_node's diagnostics)\n",
                    policy_diag_["step time p50 (ms)"].c_str(), policy_diag_["capture -> waypoints p50 (ms)"].c_str(),
                    policy_diag_["capture -> waypoints p99 (ms)"].c_str());
      }
      const ChainLatencyStats st = latency_.stats();
      std::printf("latency camera frame -> cmd_vel, %zu frames (ms; receipt times at this node):\n", st.total.n);
      auto row = [](const char* name, const Percentiles& p) {
        std::printf("  %-42s p50 %7.1f  p99 %7.1f  max %7.1f\n", name, p.p50 * 1e3, p.p99 * 1e3, p.max * 1e3);
      };
      row("receiver (capture -> image)", st.receiver);
      row("policy (image -> waypoints)", st.policy);
      row("controller (waypoints -> cmd_vel_policy)", st.controller);
      row("mux (cmd_vel_policy -> cmd_vel)", st.mux);
      row("total (capture -> cmd_vel)", st.total);
      if (st.chair.n > 0) {
        row("chair (cmd_vel -> odom pose)", st.chair);
        row("loop (capture -> the pose it commanded)", st.loop);
      }
      if (latency_.unmatchedWaypoints() || latency_.supersededWaypoints())
        std::printf("  (%d waypoints without a received frame, %d superseded before a controller cycle)\n",
                    latency_.unmatchedWaypoints(), latency_.supersededWaypoints());
    }
    if (odom_count_ > 0) {
      std::printf("chair: travelled %.2f m (odom), from (%.2f, %.2f, yaw %.2f rad) to (%.2f, %.2f, yaw %.2f rad)\n",
                  travelled_, first_x_, first_y_, first_yaw_, last_x_, last_y_, last_yaw_);
    }
    if (event_) {
      std::printf("chair: TERRAIN EVENT at %.1f s (%s): %s -- the chair stopped there\n",
                  have_start_ ? (event_->header.stamp - start_).toSec() : 0.0, event_->kind.c_str(),
                  event_->detail.c_str());
    } else if (event_seen_) {
      std::printf("chair: no terrain event (no curb, staircase or obstacle hit)\n");
    }
    std::fflush(stdout);
  }

  bool done() const { return duration_ > 0.0 && have_start_ && (ros::Time::now() - start_).toSec() >= duration_; }

 private:
  void onState(const MuxState::ConstPtr& msg) {
    source_ = msg->source;
    reason_ = msg->reason;
  }

  void onControllerState(const ControllerState::ConstPtr& msg) { controller_reason_ = msg->reason; }

  void onFrame(const ros::MessageEvent<sensor_msgs::CompressedImage const>& ev) {
    const double t = ev.getReceiptTime().toSec();
    if (frames_++ == 0) first_frame_ = t;
    last_frame_ = t;
    latency_.frame(ev.getMessage()->header.stamp.toSec(), t);
  }

  void onWaypoints(const ros::MessageEvent<Waypoints const>& ev) {
    ++policy_steps_;
    if (ev.getMessage()->reached_goal) ++reached_steps_;
    model_ = ev.getMessage()->model;
    latency_.waypoints(ev.getMessage()->header.stamp.toSec(), ev.getReceiptTime().toSec());
  }

  // The policy's status (the one with a "random init" key): which model, and its own step timing.
  void onDiagnostics(const diagnostic_msgs::DiagnosticArray::ConstPtr& msg) {
    for (const auto& st : msg->status) {
      std::map<std::string, std::string> kv;
      for (const auto& v : st.values) kv[v.key] = v.value;
      if (kv.count("random init")) policy_diag_ = kv;
    }
  }

  void onPolicyCmd(const ros::MessageEvent<geometry_msgs::Twist const>& ev) {
    latency_.controllerCommand(ev.getReceiptTime().toSec());
  }

  void onOdom(const ros::MessageEvent<nav_msgs::Odometry const>& ev) {
    latency_.chairPose(ev.getReceiptTime().toSec());
    const auto& p = ev.getMessage()->pose.pose;
    const double yaw = 2.0 * std::atan2(p.orientation.z, p.orientation.w);  // planar part (sim: small roll/pitch)
    if (odom_count_++ == 0) {
      first_x_ = p.position.x;
      first_y_ = p.position.y;
      first_yaw_ = std::atan2(std::sin(yaw), std::cos(yaw));
    } else {
      travelled_ += std::hypot(p.position.x - last_x_, p.position.y - last_y_);
    }
    last_x_ = p.position.x;
    last_y_ = p.position.y;
    last_yaw_ = std::atan2(std::sin(yaw), std::cos(yaw));
  }

  void onEvent(const ChairEvent::ConstPtr& msg) {
    event_seen_ = true;
    if (!msg->kind.empty()) event_ = *msg;
  }

  void onCmd(const ros::MessageEvent<geometry_msgs::Twist const>& ev) {
    const geometry_msgs::Twist::ConstPtr msg = ev.getMessage();
    latency_.muxCommand(ev.getReceiptTime().toSec());
    const ros::Time now = ros::Time::now();
    if (!have_start_) {
      start_ = now;
      have_start_ = true;
    }
    CommandSample s;
    s.t = (now - start_).toSec();
    s.cmd = Twist2D{msg->linear.x, msg->angular.z};
    s.source = source_;
    s.reason = reason_;
    if (source_ == "policy" && s.cmd.isZero() && !controller_reason_.empty()) s.reason = "policy: " + controller_reason_;
    if (auto row = summary_.add(s)) print(*row);
  }

  static void print(const IntervalRow& r) {
    std::printf("%8.1f  %-7s %7.3f %7.3f %7.3f %3d/%-3d %s\n", r.start, r.source.c_str(), r.mean_linear, r.max_linear,
                r.max_abs_angular, r.zero_cycles, r.cycles, r.reason.c_str());
    std::fflush(stdout);
  }

  CommandSummary summary_;
  double duration_;
  ros::Subscriber cmd_sub_, state_sub_, controller_sub_, frame_sub_, waypoints_sub_, policy_cmd_sub_,
      diagnostics_sub_, odom_sub_, event_sub_;
  int odom_count_ = 0;
  double travelled_ = 0.0, first_x_ = 0.0, first_y_ = 0.0, first_yaw_ = 0.0, last_x_ = 0.0, last_y_ = 0.0,
         last_yaw_ = 0.0;
  std::optional<ChairEvent> event_;
  bool event_seen_ = false;
  std::map<std::string, std::string> policy_diag_;
  ChainLatencyTracker latency_;
  int frames_ = 0, policy_steps_ = 0, reached_steps_ = 0;
  double first_frame_ = 0.0, last_frame_ = 0.0;
  std::string model_ = "?";
  std::string source_ = "?", reason_ = "no mux state yet", controller_reason_;
  bool have_start_ = false;
  ros::Time start_;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "chair_monitor");
  ros::NodeHandle nh, pnh("~");
  uni_nav::ChairMonitorOptions o;
  uni_nav::ParamReader params(pnh);
  auto problems = params.readAndValidate(o);
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::ChairMonitorNode node(nh, o.interval, o.duration);
  while (ros::ok() && !node.done()) {
    ros::spinOnce();
    ros::WallDuration(0.02).sleep();
  }
  node.finish();
  return 0;
}
