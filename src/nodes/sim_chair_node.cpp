// sim_chair_node: ROS adapter of uni_nav::ChairSimulator, a kinematic wheelchair that integrates cmd_vel and publishes
// odometry and tf. See README.md, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/TransformStamped.h>
#include <geometry_msgs/Twist.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <tf2_ros/transform_broadcaster.h>

#include <cmath>

#include "uni_nav/chair_simulator.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

class SimChairNode {
 public:
  SimChairNode(ros::NodeHandle& nh, const ChairSimulatorOptions& options, double rate, const std::string& odom_frame,
               const std::string& base_frame, bool publish_tf, double x, double y, double yaw)
      : sim_(options, x, y, yaw), odom_frame_(odom_frame), base_frame_(base_frame), publish_tf_(publish_tf) {
    odom_pub_ = nh.advertise<nav_msgs::Odometry>("odom", 10);
    sub_ = nh.subscribe("cmd_vel", 10, &SimChairNode::onCommand, this, ros::TransportHints().tcpNoDelay());
    updater_.setHardwareID("simulated chair");
    updater_.add("simulated chair", this, &SimChairNode::diagnose);
    sim_.update(ros::Time::now().toSec());
    timer_ = nh.createTimer(ros::Duration(1.0 / rate), &SimChairNode::onTimer, this);
    ROS_INFO("sim_chair: %.1f Hz, %s -> %s%s, caps %.2f m/s (reverse %.2f), %.2f rad/s, accel %.2f/%.2f m/s^2, "
             "cmd_timeout %.2f s, dead band %.3f m/s %.3f rad/s",
             rate, odom_frame_.c_str(), base_frame_.c_str(), publish_tf_ ? " (tf)" : " (no tf)",
             options.max_linear_speed, options.max_reverse_speed, options.max_angular_speed, options.max_linear_accel,
             options.max_linear_decel, options.cmd_timeout, options.linear_dead_band, options.angular_dead_band);
  }

 private:
  void onCommand(const geometry_msgs::Twist::ConstPtr& msg) {
    const uint64_t rejected = sim_.rejected_commands();
    sim_.command(ros::Time::now().toSec(), msg->linear.x, msg->angular.z);
    if (sim_.rejected_commands() != rejected)
      ROS_WARN_THROTTLE(1.0, "sim_chair: non-finite cmd_vel taken as a stop command");
  }

  void onTimer(const ros::TimerEvent&) {
    const ros::Time now = ros::Time::now();
    const uint64_t jumps = sim_.clock_jumps();
    const ChairState& s = sim_.update(now.toSec());
    if (sim_.clock_jumps() != jumps) ROS_WARN("sim_chair: %s", s.reason.c_str());
    if (s.commanded != was_commanded_) {
      was_commanded_ = s.commanded;
      ROS_INFO("sim_chair: %s", s.reason.c_str());
    }

    const double qz = std::sin(0.5 * s.yaw), qw = std::cos(0.5 * s.yaw);
    nav_msgs::Odometry odom;
    odom.header.stamp = now;
    odom.header.frame_id = odom_frame_;
    odom.child_frame_id = base_frame_;
    odom.pose.pose.position.x = s.x;
    odom.pose.pose.position.y = s.y;
    odom.pose.pose.orientation.z = qz;
    odom.pose.pose.orientation.w = qw;
    odom.twist.twist.linear.x = s.linear;
    odom.twist.twist.angular.z = s.angular;
    // Exact kinematics: tiny variances for the planar axes, the others "unknown" (large), as planar odometry does.
    for (int i = 0; i < 6; ++i) {
      const double var = (i == 0 || i == 1 || i == 5) ? 1e-6 : 1e6;
      odom.pose.covariance[i * 7] = var;
      odom.twist.covariance[i * 7] = var;
    }
    odom_pub_.publish(odom);

    if (publish_tf_ && now != last_tf_stamp_) {  // tf2 rejects repeated stamps (sim time between clock ticks)
      last_tf_stamp_ = now;
      geometry_msgs::TransformStamped tf;
      tf.header = odom.header;
      tf.child_frame_id = base_frame_;
      tf.transform.translation.x = s.x;
      tf.transform.translation.y = s.y;
      tf.transform.rotation.z = qz;
      tf.transform.rotation.w = qw;
      tf_broadcaster_.sendTransform(tf);
    }
    ++cycles_;
    updater_.update();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const ChairState& s = sim_.state();
    const bool fault = sim_.clock_jumps() > 0 || sim_.rejected_commands() > 0;
    stat.summary(fault ? DiagnosticStatus::WARN : DiagnosticStatus::OK, s.reason);
    stat.add("commanded", s.commanded);
    stat.addf("x (m)", "%.3f", s.x);
    stat.addf("y (m)", "%.3f", s.y);
    stat.addf("yaw (rad)", "%.3f", s.yaw);
    stat.addf("linear (m/s)", "%.3f", s.linear);
    stat.addf("angular (rad/s)", "%.3f", s.angular);
    stat.addf("target linear (m/s)", "%.3f", s.target_linear);
    stat.addf("target angular (rad/s)", "%.3f", s.target_angular);
    stat.addf("distance (m)", "%.3f", s.distance);
    stat.add("commands", sim_.commands());
    stat.add("non-finite commands", sim_.rejected_commands());
    stat.add("clock jumps backwards", sim_.clock_jumps());
    stat.add("cycles", cycles_);
  }

  ChairSimulator sim_;
  std::string odom_frame_, base_frame_;
  bool publish_tf_;
  bool was_commanded_ = false;
  ros::Publisher odom_pub_;
  ros::Subscriber sub_;
  ros::Timer timer_;
  ros::Time last_tf_stamp_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  diagnostic_updater::Updater updater_;
  uint64_t cycles_ = 0;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_chair");
  ros::NodeHandle nh, pnh("~");
  uni_nav::ChairSimulatorOptions o;
  double rate = 50.0, x = 0.0, y = 0.0, yaw = 0.0;
  std::string odom_frame = "odom", base_frame = "base_link";
  bool publish_tf = true;
  uni_nav::ParamReader params(pnh);
  params.get("rate", rate);
  params.get("odom_frame", odom_frame);
  params.get("base_frame", base_frame);
  params.get("publish_tf", publish_tf);
  params.get("initial_x", x);
  params.get("initial_y", y);
  params.get("initial_yaw", yaw);
  params.get("max_linear_speed", o.max_linear_speed);
  params.get("max_reverse_speed", o.max_reverse_speed);
  params.get("max_angular_speed", o.max_angular_speed);
  params.get("max_linear_accel", o.max_linear_accel);
  params.get("max_linear_decel", o.max_linear_decel);
  params.get("max_angular_accel", o.max_angular_accel);
  params.get("max_angular_decel", o.max_angular_decel);
  params.get("cmd_timeout", o.cmd_timeout);
  params.get("linear_dead_band", o.linear_dead_band);
  params.get("angular_dead_band", o.angular_dead_band);
  params.get("max_step", o.max_step);
  params.allow("diagnostic_period");
  auto problems = params.problems();
  if (!(rate > 0.0) || !std::isfinite(rate)) problems.push_back("~rate must be a finite number > 0");
  if (odom_frame.empty()) problems.push_back("~odom_frame must not be empty");
  if (base_frame.empty()) problems.push_back("~base_frame must not be empty");
  if (odom_frame == base_frame) problems.push_back("~odom_frame and ~base_frame must differ");
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(yaw))
    problems.push_back("~initial_x, ~initial_y, ~initial_yaw must be finite");
  const auto invalid = o.validate();
  problems.insert(problems.end(), invalid.begin(), invalid.end());
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::SimChairNode node(nh, o, rate, odom_frame, base_frame, publish_tf, x, y, yaw);
  ros::spin();
  return 0;
}
