// chair_monitor_node: prints what the chair receives on cmd_vel, once per interval, and a summary at the end.
// Source and reason come from the deadman mux's state topic; while the mux forwards a zero policy command, the
// reason is the waypoint controller's (stand-still prediction, stale waypoints...). See README.md, "ROS API".
#include <geometry_msgs/Twist.h>
#include <ros/ros.h>

#include <cstdio>

#include "uni_nav/ControllerState.h"
#include "uni_nav/MuxState.h"
#include "uni_nav/command_summary.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

class ChairMonitorNode {
 public:
  ChairMonitorNode(ros::NodeHandle& nh, double interval, double duration)
      : summary_(interval), duration_(duration) {
    cmd_sub_ = nh.subscribe("cmd_vel", 100, &ChairMonitorNode::onCmd, this);
    state_sub_ = nh.subscribe("mux_state", 100, &ChairMonitorNode::onState, this);
    controller_sub_ = nh.subscribe("controller_state", 100, &ChairMonitorNode::onControllerState, this);
    std::printf("%8s  %-7s %7s %7s %7s %6s  %s\n", "t [s]", "source", "v mean", "v max", "|w|max", "zeros",
                "reason (end of interval)");
    std::fflush(stdout);
  }

  void finish() {
    if (auto row = summary_.flush()) print(*row);
    const CommandTotals& t = summary_.totals();
    std::printf("\nsummary: %d cmd_vel messages received, %d forwarded policy, %d teleop, %d zero; max linear %.3f "
                "m/s, max |angular| %.3f rad/s, longest gap %.3f s\n",
                t.cycles, t.policy_cycles, t.teleop_cycles, t.zero_cycles, t.max_linear, t.max_abs_angular,
                t.max_gap);
    for (const auto& kv : t.zero_reasons) std::printf("  zero cycles %6d  %s\n", kv.second, kv.first.c_str());
    std::fflush(stdout);
  }

  bool done() const { return duration_ > 0.0 && have_start_ && (ros::Time::now() - start_).toSec() >= duration_; }

 private:
  void onState(const MuxState::ConstPtr& msg) {
    source_ = msg->source;
    reason_ = msg->reason;
  }

  void onControllerState(const ControllerState::ConstPtr& msg) { controller_reason_ = msg->reason; }

  void onCmd(const geometry_msgs::Twist::ConstPtr& msg) {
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
  ros::Subscriber cmd_sub_, state_sub_, controller_sub_;
  std::string source_ = "?", reason_ = "no mux state yet", controller_reason_;
  bool have_start_ = false;
  ros::Time start_;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "chair_monitor");
  ros::NodeHandle nh, pnh("~");
  double interval = 1.0, duration = 0.0;
  uni_nav::ParamReader params(pnh);
  params.get("interval", interval);
  params.get("duration", duration);
  auto problems = params.problems();
  if (!(interval > 0.0)) problems.push_back("~interval must be > 0");
  if (!(duration >= 0.0)) problems.push_back("~duration must be >= 0 (0: until shutdown)");
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::ChairMonitorNode node(nh, interval, duration);
  while (ros::ok() && !node.done()) {
    ros::spinOnce();
    ros::WallDuration(0.02).sleep();
  }
  node.finish();
  return 0;
}
