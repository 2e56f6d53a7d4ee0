// joystick_node: Linux joystick (js_event API) to sensor_msgs/Joy. See README.md, "ROS API".
//
// A reader thread owns the device: it opens it (non-blocking), polls, decodes js_event records and publishes a Joy
// after every batch of events. A steady timer republishes the current state at ~autorepeat_rate while the device is
// open. On device loss (read error, hang-up, end of stream) publishing stops, the loss is logged and reported in
// diagnostics, and the device is reopened with exponential backoff.
#include <diagnostic_updater/diagnostic_updater.h>
#include <fcntl.h>
#include <linux/joystick.h>
#include <poll.h>
#include <ros/ros.h>
#include <sensor_msgs/Joy.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <thread>

#include "uni_nav/joystick.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

struct JoystickNodeOptions {
  std::string device = "/dev/input/js0";
  double autorepeat_rate = 20.0;
  double deadzone = 0.05;
  std::string frame_id = "joy";
  double reopen_backoff_min = 0.1;
  double reopen_backoff_max = 2.0;

  std::vector<std::string> validate() const {
    std::vector<std::string> p;
    if (device.empty()) p.push_back("~device must not be empty");
    if (!(autorepeat_rate > 0.0) || !std::isfinite(autorepeat_rate))
      p.push_back("~autorepeat_rate must be a finite number > 0 (got " + std::to_string(autorepeat_rate) + ")");
    if (!(deadzone >= 0.0 && deadzone < 1.0)) p.push_back("~deadzone must be in [0, 1)");
    if (!(reopen_backoff_min > 0.0)) p.push_back("~reopen_backoff_min must be > 0");
    if (!(reopen_backoff_max >= reopen_backoff_min)) p.push_back("~reopen_backoff_max must be >= ~reopen_backoff_min");
    return p;
  }
};

class JoystickNode {
 public:
  JoystickNode(ros::NodeHandle& nh, const JoystickNodeOptions& o)
      : options_(o), state_(JoystickOptions{o.deadzone}) {
    pub_ = nh.advertise<sensor_msgs::Joy>("joy", 10);
    updater_.setHardwareID(o.device);
    updater_.add("joystick", this, &JoystickNode::diagnose);
    repeat_timer_ = nh.createSteadyTimer(ros::WallDuration(1.0 / o.autorepeat_rate), &JoystickNode::onRepeat, this);
    diag_timer_ = nh.createSteadyTimer(ros::WallDuration(0.5), [this](const ros::SteadyTimerEvent&) {
      updater_.update();
    });
    reader_ = std::thread(&JoystickNode::readLoop, this);
  }

  ~JoystickNode() {
    stop_ = true;
    if (reader_.joinable()) reader_.join();
  }

 private:
  void publishLocked() {
    if (!connected_ || !state_.hasState()) return;
    sensor_msgs::Joy msg;
    msg.header.stamp = ros::Time::now();
    msg.header.frame_id = options_.frame_id;
    msg.axes = state_.axes();
    msg.buttons = state_.buttons();
    pub_.publish(msg);
    ++published_;
  }

  void onRepeat(const ros::SteadyTimerEvent&) {
    std::lock_guard<std::mutex> lock(mutex_);
    publishLocked();
  }

  void setLost(const std::string& why) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (connected_) {
      ROS_ERROR("joystick_node: lost %s: %s; Joy publishing stopped, reopening with backoff", options_.device.c_str(),
                why.c_str());
      ++losses_;
    }
    connected_ = false;
    lost_ = true;
    last_error_ = why;
  }

  void readLoop() {
    double backoff = options_.reopen_backoff_min;
    bool first_failure_logged = false;
    while (!stop_ && ros::ok()) {
      const int fd = ::open(options_.device.c_str(), O_RDONLY | O_NONBLOCK);
      if (fd < 0) {
        const std::string why = std::string("open: ") + std::strerror(errno);
        {
          std::lock_guard<std::mutex> lock(mutex_);
          last_error_ = why;
          ++open_failures_;
        }
        if (!first_failure_logged) {
          ROS_ERROR("joystick_node: cannot open %s (%s); retrying with backoff up to %.1f s", options_.device.c_str(),
                    why.c_str(), options_.reopen_backoff_max);
          first_failure_logged = true;
        }
        sleepFor(backoff);
        backoff = std::min(backoff * 2.0, options_.reopen_backoff_max);
        continue;
      }
      const bool had_data = serve(fd);
      ::close(fd);
      if (had_data) {
        backoff = options_.reopen_backoff_min;
        first_failure_logged = false;
      }
      if (!stop_) {
        sleepFor(backoff);
        backoff = std::min(backoff * 2.0, options_.reopen_backoff_max);
      }
    }
  }

  // Reads one open device until it is lost or the node stops. Returns true if any event arrived.
  bool serve(int fd) {
    JsEventDecoder decoder;
    bool any = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      state_.reset();
      uint8_t n_axes = 0, n_buttons = 0;
      if (::ioctl(fd, JSIOCGAXES, &n_axes) == 0 && ::ioctl(fd, JSIOCGBUTTONS, &n_buttons) == 0)
        state_.setCounts(n_axes, n_buttons);
      connected_ = true;
      ++opens_;
    }
    ROS_INFO("joystick_node: opened %s", options_.device.c_str());
    uint8_t buf[64 * JsEvent::kSize];
    while (!stop_ && ros::ok()) {
      pollfd pfd{fd, POLLIN, 0};
      const int r = ::poll(&pfd, 1, 50);
      if (r < 0) {
        if (errno == EINTR) continue;
        setLost(std::string("poll: ") + std::strerror(errno));
        return any;
      }
      if (r == 0) continue;
      if (pfd.revents & POLLIN) {
        const ssize_t n = ::read(fd, buf, sizeof(buf));
        if (n > 0) {
          const auto events = decoder.feed(buf, static_cast<size_t>(n));
          std::lock_guard<std::mutex> lock(mutex_);
          for (const auto& e : events) {
            if (!state_.apply(e)) ++unknown_events_;
            ++events_;
            last_event_ = ros::WallTime::now();
          }
          if (!events.empty()) {
            if (lost_) ROS_INFO("joystick_node: %s is back", options_.device.c_str());
            lost_ = false;
            publishLocked();
          }
          any = any || !events.empty();
          continue;
        }
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
        setLost(n == 0 ? std::string("end of stream") : std::string("read: ") + std::strerror(errno));
        return any;
      }
      if (pfd.revents & (POLLHUP | POLLERR | POLLNVAL)) {
        setLost(pfd.revents & POLLHUP ? "hang-up" : "poll error");
        return any;
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    connected_ = false;
    return any;
  }

  void sleepFor(double seconds) {
    const auto until = ros::WallTime::now() + ros::WallDuration(seconds);
    while (!stop_ && ros::ok() && ros::WallTime::now() < until) ros::WallDuration(0.02).sleep();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    std::lock_guard<std::mutex> lock(mutex_);
    // Lost stays an error until events flow again: a reopened FIFO or device that sends nothing is not a joystick.
    if (lost_)
      stat.summary(DiagnosticStatus::ERROR, "joystick lost (" + last_error_ + "); Joy not published");
    else if (!connected_)
      stat.summary(DiagnosticStatus::ERROR, "joystick absent (" + last_error_ + "); Joy not published");
    else if (!state_.hasState())
      stat.summary(DiagnosticStatus::WARN, "open, no events yet: " + options_.device);
    else
      stat.summary(DiagnosticStatus::OK, "open: " + options_.device);
    stat.add("device", options_.device);
    stat.add("connected", connected_);
    stat.add("lost", lost_);
    stat.add("last error", last_error_);
    stat.add("axes", state_.axes().size());
    stat.add("buttons", state_.buttons().size());
    stat.add("events", events_);
    stat.add("unknown events", unknown_events_);
    stat.add("Joy published", published_);
    stat.add("opens", opens_);
    stat.add("losses", losses_);
    stat.add("open failures", open_failures_);
    stat.addf("last event age (s)", "%.3f", events_ ? (ros::WallTime::now() - last_event_).toSec() : -1.0);
  }

  JoystickNodeOptions options_;
  ros::Publisher pub_;
  ros::SteadyTimer repeat_timer_, diag_timer_;
  diagnostic_updater::Updater updater_;
  std::mutex mutex_;
  JoystickState state_;
  bool connected_ = false;
  bool lost_ = false;  ///< lost since the last event
  std::string last_error_ = "not opened yet";
  uint64_t events_ = 0, unknown_events_ = 0, published_ = 0, opens_ = 0, losses_ = 0, open_failures_ = 0;
  ros::WallTime last_event_;
  std::atomic<bool> stop_{false};
  std::thread reader_;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "joystick");
  ros::NodeHandle nh, pnh("~");
  uni_nav::JoystickNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.get("device", o.device);
  params.get("autorepeat_rate", o.autorepeat_rate);
  params.get("deadzone", o.deadzone);
  params.get("frame_id", o.frame_id);
  params.get("reopen_backoff_min", o.reopen_backoff_min);
  params.get("reopen_backoff_max", o.reopen_backoff_max);
  params.allow("diagnostic_period");
  auto problems = params.problems();
  const auto invalid = o.validate();
  problems.insert(problems.end(), invalid.begin(), invalid.end());
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::JoystickNode node(nh, o);
  ros::spin();
  return 0;
}
