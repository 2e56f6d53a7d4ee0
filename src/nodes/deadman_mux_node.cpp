// deadman_mux_node: ROS adapter of uni_nav::DeadmanMux. See README.md, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/Twist.h>
#include <geometry_msgs/TwistStamped.h>
#include <ros/ros.h>
#include <sensor_msgs/Joy.h>
#include <std_msgs/Bool.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "uni_nav/MuxState.h"
#include "uni_nav/command_summary.h"
#include "uni_nav/deadman_mux.h"
#include "uni_nav/stop_inputs.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/ros/safe_spin.h"

namespace uni_nav {

class DeadmanMuxNode {
 public:
  DeadmanMuxNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const DeadmanMuxOptions& options, bool policy_stamped,
                 const std::vector<std::string>& inhibit_topics)
      : mux_(options) {
    cmd_pub_ = nh.advertise<geometry_msgs::Twist>("cmd_vel", 1, /*latch=*/false);
    state_pub_ = pnh.advertise<MuxState>("state", 10);
    joy_sub_ = nh.subscribe("joy", 10, &DeadmanMuxNode::onJoy, this, ros::TransportHints().tcpNoDelay());
    if (policy_stamped)
      policy_sub_ = nh.subscribe("cmd_vel_policy", 1, &DeadmanMuxNode::onTwistStamped, this,
                                 ros::TransportHints().tcpNoDelay());
    else
      policy_sub_ =
          nh.subscribe("cmd_vel_policy", 1, &DeadmanMuxNode::onTwist, this, ros::TransportHints().tcpNoDelay());
    if (!inhibit_topics.empty()) {
      // The stop inputs, one or several, combined here (StopInputs) and fed to the mux as its one stop input on every
      // message and every cycle; StopInputs names which input blocks and does the per-input silence timeout.
      std::vector<std::string> names;
      for (const auto& topic : inhibit_topics) names.push_back(nh.resolveName(topic));
      stops_ = std::make_unique<StopInputs>(names, options.inhibit_timeout);
      for (std::size_t i = 0; i < names.size(); ++i) {
        boost::function<void(const std_msgs::Bool::ConstPtr&)> cb = [this, i](const std_msgs::Bool::ConstPtr& m) {
          const double now = ros::Time::now().toSec();
          stops_->on(i, now, m->data);
          feedStops(now);
        };
        stop_subs_.push_back(
            nh.subscribe<std_msgs::Bool>(names[i], 10, cb, ros::VoidConstPtr(), ros::TransportHints().tcpNoDelay()));
        ROS_INFO("deadman_mux: stop input %s (std_msgs/Bool, true or silent for %.3f s blocks the policy)",
                 names[i].c_str(), options.inhibit_timeout);
      }
    }
    updater_.setHardwareID("none");
    updater_.add("deadman mux", this, &DeadmanMuxNode::diagnose);
    timer_ = nh.createTimer(ros::Duration(1.0 / options.rate), &DeadmanMuxNode::onTimer, this);
    ROS_INFO("deadman_mux: %.1f Hz, enable button %d, joy_timeout %.3f s, policy_timeout %.3f s, caps %.2f m/s "
             "forward, %.2f m/s reverse, %.2f rad/s; teleop button %d",
             options.rate, options.enable_button, options.joy_timeout, options.policy_timeout, options.max_linear,
             options.max_reverse, options.max_angular, options.teleop_enable_button);
  }

  void publishZero() {
    for (int i = 0; i < 3; ++i) {
      cmd_pub_.publish(geometry_msgs::Twist());
      ros::WallDuration(0.01).sleep();
    }
    ROS_INFO("deadman_mux: shutting down, sent zero");
  }

 private:
  void onJoy(const sensor_msgs::Joy::ConstPtr& msg) {
    JoyInput joy;
    joy.axes.assign(msg->axes.begin(), msg->axes.end());
    joy.buttons.assign(msg->buttons.begin(), msg->buttons.end());
    mux_.onJoy(ros::Time::now().toSec(), joy);
    ++joy_count_;
  }

  void onTwist(const geometry_msgs::Twist::ConstPtr& msg) {
    mux_.onPolicy(ros::Time::now().toSec(), Twist2D{msg->linear.x, msg->angular.z});
    ++policy_count_;
  }

  void onTwistStamped(const geometry_msgs::TwistStamped::ConstPtr& msg) {
    mux_.onPolicy(ros::Time::now().toSec(), Twist2D{msg->twist.linear.x, msg->twist.angular.z});
    ++policy_count_;
  }

  void feedStops(double now) {
    const std::string problem = stops_->problem(now);
    mux_.onInhibit(now, !problem.empty(), problem);
    inhibit_active_ = !problem.empty();
  }

  void onTimer(const ros::TimerEvent&) {
    const ros::Time now = ros::Time::now();
    if (stops_) feedStops(now.toSec());
    last_ = mux_.update(now.toSec());
    geometry_msgs::Twist cmd;
    cmd.linear.x = last_.cmd.linear;
    cmd.angular.z = last_.cmd.angular;
    cmd_pub_.publish(cmd);

    MuxState state;
    state.header.stamp = now;
    state.source = toString(last_.source);
    state.armed = last_.armed;
    state.reason = last_.reason;
    state.joy_age = last_.joy_age;
    state.policy_age = last_.policy_age;
    state.enable_held = last_.enable_held;
    state.linear = last_.cmd.linear;
    state.angular = last_.cmd.angular;
    state_pub_.publish(state);

    ++cycles_;
    if (last_.cmd.isZero()) ++zero_cycles_;
    if (have_cycle_) max_period_ = std::max(max_period_, (now - last_cycle_).toSec());
    have_cycle_ = true;
    last_cycle_ = now;
    logTransition();
    updater_.update();
  }

  void logTransition() {
    const std::string key = std::string(toString(last_.source)) + "|" + reasonKey(last_.reason);
    if (key == logged_key_) return;
    logged_key_ = key;
    if (last_.source != MuxSource::kNone)
      ROS_INFO("deadman_mux: source %s (%s)", toString(last_.source), last_.reason.c_str());
    else if (last_.reason.rfind("disarmed", 0) == 0 || last_.reason.find("ignored") != std::string::npos)
      ROS_WARN("deadman_mux: zero output: %s", last_.reason.c_str());
    else
      ROS_INFO("deadman_mux: zero output: %s", last_.reason.c_str());
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const bool fault = last_.source == MuxSource::kNone && last_.reason.rfind("disarmed", 0) == 0 &&
                       last_.reason.find("released") == std::string::npos;
    stat.summary(fault ? DiagnosticStatus::WARN : DiagnosticStatus::OK,
                 std::string(toString(last_.source)) + ": " + last_.reason);
    stat.add("source", toString(last_.source));
    stat.add("armed", last_.armed);
    stat.add("enable held", last_.enable_held);
    stat.add("reason", last_.reason);
    stat.addf("joy age (s)", "%.3f", last_.joy_age);
    stat.addf("policy age (s)", "%.3f", last_.policy_age);
    stat.addf("linear (m/s)", "%.3f", last_.cmd.linear);
    stat.addf("angular (rad/s)", "%.3f", last_.cmd.angular);
    stat.add("output cycles", cycles_);
    stat.add("zero cycles", zero_cycles_);
    stat.addf("max cycle period (s)", "%.4f", max_period_);
    stat.add("joy messages", joy_count_);
    stat.add("policy messages", policy_count_);
    if (stops_) {
      stat.add("stop input active", inhibit_active_);
      for (std::size_t i = 0; i < stops_->size(); ++i) stat.add("stop input " + stops_->name(i), stops_->active(i));
    }
  }

  DeadmanMux mux_;
  MuxOutput last_;
  ros::Publisher cmd_pub_, state_pub_;
  ros::Subscriber joy_sub_, policy_sub_;
  std::vector<ros::Subscriber> stop_subs_;
  std::unique_ptr<StopInputs> stops_;
  bool inhibit_active_ = false;
  ros::Timer timer_;
  diagnostic_updater::Updater updater_;
  std::string logged_key_;
  uint64_t cycles_ = 0, zero_cycles_ = 0, joy_count_ = 0, policy_count_ = 0;
  bool have_cycle_ = false;
  ros::Time last_cycle_;
  double max_period_ = 0.0;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "deadman_mux", ros::init_options::NoSigintHandler);
  ros::NodeHandle nh, pnh("~");
  uni_nav::DeadmanMuxOptions o;
  bool policy_stamped = false;
  uni_nav::ParamReader params(pnh);
  params.get("rate", o.rate);
  params.get("joy_timeout", o.joy_timeout);
  params.get("policy_timeout", o.policy_timeout);
  params.get("enable_button", o.enable_button);
  params.get("teleop_enable_button", o.teleop_enable_button);
  params.get("teleop_axis_linear", o.teleop_axis_linear);
  params.get("teleop_axis_angular", o.teleop_axis_angular);
  params.get("teleop_scale_linear", o.teleop_scale_linear);
  params.get("teleop_scale_angular", o.teleop_scale_angular);
  params.get("teleop_deadzone", o.teleop_deadzone);
  params.get("max_linear", o.max_linear);
  params.get("max_reverse", o.max_reverse);
  params.get("max_angular", o.max_angular);
  params.get("max_linear_accel", o.max_linear_accel);
  params.get("max_linear_decel", o.max_linear_decel);
  params.get("max_angular_accel", o.max_angular_accel);
  params.get("max_angular_decel", o.max_angular_decel);
  params.get("actuation_threshold", o.actuation_threshold);
  params.get("policy_stamped", policy_stamped);
  std::string inhibit_topic;
  std::vector<std::string> inhibit_topics, stop_topics;
  params.get("inhibit_topic", inhibit_topic);
  params.get("inhibit_topics", inhibit_topics);
  params.get("inhibit_timeout", o.inhibit_timeout);
  // ~inhibit_topic and ~inhibit_topics together: every named topic is a stop input (duplicates once).
  if (!inhibit_topic.empty()) stop_topics.push_back(inhibit_topic);
  for (const auto& t : inhibit_topics) {
    if (!t.empty() && std::find(stop_topics.begin(), stop_topics.end(), t) == stop_topics.end())
      stop_topics.push_back(t);
  }
  o.use_inhibit = !stop_topics.empty();
  params.allow("diagnostic_period");
  auto problems = params.problems();
  for (const auto& t : inhibit_topics)
    if (t.empty()) problems.push_back("~inhibit_topics: an empty topic name");
  const auto invalid = o.validate();
  problems.insert(problems.end(), invalid.begin(), invalid.end());
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::DeadmanMuxNode node(nh, pnh, o, policy_stamped, stop_topics);
  uni_nav::spinWithSafeShutdown([&node] { node.publishZero(); });
  return 0;
}
