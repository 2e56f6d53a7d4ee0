// deadman_mux_node: ROS adapter of uni_nav::DeadmanMux. See README.md, "ROS API".
//
// Joy comes from the joy topic (from the publishers in ~joy_publishers only, when set: the callerid of each message's
// connection header) or, with ~joy_device, from the joystick device read here (the enable button then never crosses
// the network). A Joy that disarms (a release) sends a zero at once from its callback, and the next output cycle sends
// one too. One mutex serialises the mux between the ROS callbacks and the device reader's thread.
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/Twist.h>
#include <geometry_msgs/TwistStamped.h>
#include <ros/ros.h>
#include <sensor_msgs/Joy.h>
#include <std_msgs/Bool.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <set>
#include <vector>

#include "uni_nav/MuxState.h"
#include "uni_nav/command_summary.h"
#include "uni_nav/deadman_mux.h"
#include "uni_nav/joystick_device.h"
#include "uni_nav/node_options.h"
#include "uni_nav/stop_inputs.h"
#include "uni_nav/ros/joy.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/ros/safe_spin.h"

namespace uni_nav {

class DeadmanMuxNode {
 public:
  DeadmanMuxNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const DeadmanMuxNodeOptions& o,
                 const std::vector<std::string>& inhibit_topics)
      : mux_(o.mux) {
    const DeadmanMuxOptions& options = o.mux;
    const bool policy_stamped = o.policy_stamped;
    cmd_pub_ = nh.advertise<geometry_msgs::Twist>("cmd_vel", 1, /*latch=*/false);
    state_pub_ = pnh.advertise<MuxState>("state", 10);
    if (o.joy_device.empty()) {
      joy_sub_ = nh.subscribe("joy", 10, &DeadmanMuxNode::onJoyEvent, this, ros::TransportHints().tcpNoDelay());
      for (const auto& name : o.joy_publishers)
        joy_publishers_.insert(name[0] == '/' ? name : ros::names::append(ros::this_node::getNamespace(), name));
      if (joy_publishers_.empty())
        ROS_WARN("deadman_mux: Joy accepted from any publisher on %s (ROS 1 has no authentication): set "
                 "~joy_publishers to the joystick driver's node name, or read the device with ~joy_device",
                 nh.resolveName("joy").c_str());
      else
        ROS_INFO("deadman_mux: Joy accepted only from %s", joinNames(joy_publishers_).c_str());
    } else {
      joy_pub_ = nh.advertise<sensor_msgs::Joy>("joy", 10);
      startDevice(o.deviceOptions());
    }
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
          std::lock_guard<std::mutex> lock(mutex_);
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

  ~DeadmanMuxNode() {
    if (device_) device_->stop();
  }

  void publishZero() {
    for (int i = 0; i < 3; ++i) {
      cmd_pub_.publish(geometry_msgs::Twist());
      ros::WallDuration(0.01).sleep();
    }
    ROS_INFO("deadman_mux: shutting down, sent zero");
  }

 private:
  static std::string joinNames(const std::set<std::string>& names) {
    std::string out;
    for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
    return out;
  }

  static JoyInput toJoy(const std::vector<float>& axes, const std::vector<int>& buttons) {
    JoyInput joy;
    joy.axes.assign(axes.begin(), axes.end());
    joy.buttons.assign(buttons.begin(), buttons.end());
    return joy;
  }

  // Called with mutex_ held, right after a Joy (or policy command, or joystick loss) disarmed an armed source: the
  // zero goes out now, not at the next cycle.
  void publishImmediateZero() {
    cmd_pub_.publish(geometry_msgs::Twist());
    ++immediate_zeros_;
  }

  void onJoyEvent(const ros::MessageEvent<sensor_msgs::Joy const>& event) {
    const std::string& from = event.getPublisherName();
    std::lock_guard<std::mutex> lock(mutex_);
    if (!joy_publishers_.empty() && joy_publishers_.count(from) == 0) {
      ++joy_rejected_;
      last_rejected_ = from;
      last_rejected_time_ = ros::WallTime::now();
      ROS_WARN_THROTTLE(5.0, "deadman_mux: ignoring Joy from %s: not in ~joy_publishers (%s)", from.c_str(),
                        joinNames(joy_publishers_).c_str());
      return;
    }
    const sensor_msgs::Joy& msg = *event.getConstMessage();
    if (mux_.onJoy(ros::Time::now().toSec(), toJoy(msg.axes, msg.buttons))) publishImmediateZero();
    ++joy_count_;
  }

  void startDevice(const JoystickDeviceOptions& d) {
    JoystickDevice::Callbacks cb;
    const std::string device = d.device;
    cb.on_events = [this](const JoystickState& state) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (mux_.onJoy(ros::Time::now().toSec(), toJoy(state.axes(), state.buttons()))) publishImmediateZero();
        ++joy_count_;
      }
      publishJoy(state);
    };
    cb.on_lost = [this, device](const std::string& why) {
      ROS_ERROR("deadman_mux: lost the joystick %s: %s; zero, reopening with backoff", device.c_str(), why.c_str());
      std::lock_guard<std::mutex> lock(mutex_);
      if (mux_.onJoyLost(ros::Time::now().toSec(), why)) publishImmediateZero();
    };
    cb.on_open = [](const std::string& dev) { ROS_INFO("deadman_mux: reading the joystick %s itself", dev.c_str()); };
    cb.on_back = [device] { ROS_INFO("deadman_mux: joystick %s is back", device.c_str()); };
    cb.on_open_failed = [device](const std::string& why, bool first) {
      if (first) ROS_ERROR("deadman_mux: cannot open the joystick %s (%s); retrying", device.c_str(), why.c_str());
    };
    device_ = std::make_unique<JoystickDevice>(d, std::move(cb));
  }

  void publishJoy(const JoystickState& state) { joy_pub_.publish(joyMessage(state, "joy")); }

  void onTwist(const geometry_msgs::Twist::ConstPtr& msg) { onPolicy(msg->linear.x, msg->angular.z); }

  void onTwistStamped(const geometry_msgs::TwistStamped::ConstPtr& msg) {
    onPolicy(msg->twist.linear.x, msg->twist.angular.z);
  }

  void onPolicy(double linear, double angular) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (mux_.onPolicy(ros::Time::now().toSec(), Twist2D{linear, angular})) publishImmediateZero();
    ++policy_count_;
  }

  void feedStops(double now) {
    const std::string problem = stops_->problem(now);
    mux_.onInhibit(now, !problem.empty(), problem);
    inhibit_active_ = !problem.empty();
  }

  void onTimer(const ros::TimerEvent&) {
    // ~joy_device: the device's current state counts as a fresh Joy every cycle while it is open (events come only on
    // change), as joystick_node's autorepeat does; read before taking the lock.
    JoystickState device_state;
    const bool have_device_state = device_ && device_->current(&device_state);
    std::lock_guard<std::mutex> lock(mutex_);
    const ros::Time now = ros::Time::now();
    if (have_device_state) {
      mux_.onJoy(now.toSec(), toJoy(device_state.axes(), device_state.buttons()));
      publishJoy(device_state);
    }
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
    stat.add("immediate zeros (disarm between cycles)", immediate_zeros_);
    if (device_) {
      const JoystickDeviceStatus d = device_->status();
      stat.add("joystick device", device_->options().device);
      stat.add("joystick connected", d.connected);
      stat.add("joystick last error", d.last_error);
      if (!d.connected)
        stat.mergeSummary(DiagnosticStatus::ERROR, "joystick " + device_->options().device + " absent: " +
                                                       d.last_error);
    } else {
      stat.add("joy publishers", joy_publishers_.empty() ? std::string("any") : joinNames(joy_publishers_));
      stat.add("joy rejected (foreign publishers)", joy_rejected_);
      if (joy_rejected_ > 0) {
        stat.add("last foreign joy publisher", last_rejected_);
        if ((ros::WallTime::now() - last_rejected_time_).toSec() < 5.0)
          stat.mergeSummary(DiagnosticStatus::WARN, "Joy from a foreign publisher ignored: " + last_rejected_);
      }
    }
    if (stops_) {
      stat.add("stop input active", inhibit_active_);
      for (std::size_t i = 0; i < stops_->size(); ++i) stat.add("stop input " + stops_->name(i), stops_->active(i));
    }
  }

  std::mutex mutex_;  ///< guards the mux and what follows (ROS callbacks vs the joystick device's thread)
  DeadmanMux mux_;
  MuxOutput last_;
  ros::Publisher cmd_pub_, state_pub_, joy_pub_;
  std::set<std::string> joy_publishers_;  ///< resolved node names; empty: any
  uint64_t joy_rejected_ = 0, immediate_zeros_ = 0;
  std::string last_rejected_;
  ros::WallTime last_rejected_time_;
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
  std::unique_ptr<JoystickDevice> device_;  ///< ~joy_device only; last, so that it stops first
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "deadman_mux", ros::init_options::NoSigintHandler);
  ros::NodeHandle nh, pnh("~");
  uni_nav::DeadmanMuxNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.read(o);
  // Deprecated: the single stop input of earlier versions, now one entry of ~inhibit_topics.
  std::string inhibit_topic;
  params.get("inhibit_topic", inhibit_topic);
  if (!inhibit_topic.empty())
    ROS_WARN("deadman_mux: ~inhibit_topic is deprecated: use ~inhibit_topics: [%s] (taken as one of them)",
             inhibit_topic.c_str());
  const std::vector<std::string> stop_topics = o.stopTopics(inhibit_topic);
  o.mux.use_inhibit = !stop_topics.empty();
  params.allow("diagnostic_period");
  auto problems = params.problems();
  const auto invalid = o.validate();
  problems.insert(problems.end(), invalid.begin(), invalid.end());
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::DeadmanMuxNode node(nh, pnh, o, stop_topics);
  uni_nav::spinWithSafeShutdown([&node] { node.publishZero(); });
  return 0;
}
