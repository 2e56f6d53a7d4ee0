// joystick_node: Linux joystick (js_event API) to sensor_msgs/Joy. See README.md, "ROS API".
//
// A reader thread owns the device (uni_nav::JoystickDevice): it opens it (non-blocking), polls, decodes js_event
// records, and the node publishes a Joy after every batch of events. A steady timer republishes the current state at
// ~autorepeat_rate while the device is open. On device loss (read error, hang-up, end of stream) publishing stops, the
// loss is logged and reported in diagnostics, and the device is reopened with exponential backoff.
#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <sensor_msgs/Joy.h>

#include <atomic>
#include <memory>

#include "uni_nav/joystick_device.h"
#include "uni_nav/node_options.h"
#include "uni_nav/ros/joy.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

class JoystickNode {
 public:
  JoystickNode(ros::NodeHandle& nh, const JoystickNodeOptions& o) : options_(o) {
    pub_ = nh.advertise<sensor_msgs::Joy>("joy", 10);
    updater_.setHardwareID(o.device.device);
    updater_.add("joystick", this, &JoystickNode::diagnose);
    JoystickDevice::Callbacks cb;
    const std::string device = o.device.device;
    cb.on_events = [this](const JoystickState& state) { publish(state); };
    cb.on_open = [](const std::string& d) { ROS_INFO("joystick_node: opened %s", d.c_str()); };
    cb.on_lost = [device](const std::string& why) {
      ROS_ERROR("joystick_node: lost %s: %s; Joy publishing stopped, reopening with backoff", device.c_str(),
                why.c_str());
    };
    cb.on_back = [device] { ROS_INFO("joystick_node: %s is back", device.c_str()); };
    const double backoff_max = o.device.reopen_backoff_max;
    cb.on_open_failed = [device, backoff_max](const std::string& why, bool first) {
      if (first)
        ROS_ERROR("joystick_node: cannot open %s (%s); retrying with backoff up to %.1f s", device.c_str(),
                  why.c_str(), backoff_max);
    };
    device_ = std::make_unique<JoystickDevice>(o.device, std::move(cb));
    repeat_timer_ = nh.createSteadyTimer(ros::WallDuration(1.0 / o.autorepeat_rate), &JoystickNode::onRepeat, this);
    diag_timer_ = nh.createSteadyTimer(ros::WallDuration(0.5), [this](const ros::SteadyTimerEvent&) {
      updater_.update();
    });
  }

  ~JoystickNode() { device_->stop(); }

 private:
  void publish(const JoystickState& state) {
    pub_.publish(joyMessage(state, options_.frame_id));
    ++published_;
  }

  void onRepeat(const ros::SteadyTimerEvent&) {
    JoystickState state;
    if (device_->current(&state)) publish(state);
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const JoystickDeviceStatus s = device_->status();
    const std::string& device = options_.device.device;
    // Lost stays an error until events flow again: a reopened FIFO or device that sends nothing is not a joystick.
    if (s.lost)
      stat.summary(DiagnosticStatus::ERROR, "joystick lost (" + s.last_error + "); Joy not published");
    else if (!s.connected)
      stat.summary(DiagnosticStatus::ERROR, "joystick absent (" + s.last_error + "); Joy not published");
    else if (!s.has_state)
      stat.summary(DiagnosticStatus::WARN, "open, no events yet: " + device);
    else
      stat.summary(DiagnosticStatus::OK, "open: " + device);
    stat.add("device", device);
    stat.add("connected", s.connected);
    stat.add("lost", s.lost);
    stat.add("last error", s.last_error);
    stat.add("axes", s.axes);
    stat.add("buttons", s.buttons);
    stat.add("events", s.events);
    stat.add("unknown events", s.unknown_events);
    stat.add("Joy published", published_.load());
    stat.add("opens", s.opens);
    stat.add("losses", s.losses);
    stat.add("open failures", s.open_failures);
    stat.addf("last event age (s)", "%.3f", s.last_event_age);
  }

  JoystickNodeOptions options_;
  ros::Publisher pub_;
  ros::SteadyTimer repeat_timer_, diag_timer_;
  diagnostic_updater::Updater updater_;
  std::atomic<uint64_t> published_{0};
  std::unique_ptr<JoystickDevice> device_;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "joystick");
  ros::NodeHandle nh, pnh("~");
  uni_nav::JoystickNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::JoystickNode node(nh, o);
  ros::spin();
  return 0;
}
