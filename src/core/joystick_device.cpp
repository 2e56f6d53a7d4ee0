#include "uni_nav/joystick_device.h"

#include <fcntl.h>
#include <linux/joystick.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace uni_nav {

JoystickDevice::JoystickDevice(const JoystickDeviceOptions& options, Callbacks callbacks)
    : options_(options), callbacks_(std::move(callbacks)), state_(JoystickOptions{options.deadzone}) {
  reader_ = std::thread(&JoystickDevice::readLoop, this);
}

JoystickDevice::~JoystickDevice() { stop(); }

void JoystickDevice::stop() {
  stop_ = true;
  if (reader_.joinable()) reader_.join();
}

bool JoystickDevice::current(JoystickState* state) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!status_.connected || !state_.hasState()) return false;
  *state = state_;
  return true;
}

JoystickDeviceStatus JoystickDevice::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  JoystickDeviceStatus s = status_;
  s.axes = state_.axes().size();
  s.buttons = state_.buttons().size();
  s.has_state = state_.hasState();
  s.last_event_age =
      s.events ? std::chrono::duration<double>(std::chrono::steady_clock::now() - last_event_).count() : -1.0;
  return s;
}

void JoystickDevice::setLost(const std::string& why) {
  bool was_connected;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    was_connected = status_.connected;
    if (was_connected) ++status_.losses;
    status_.connected = false;
    status_.lost = true;
    status_.last_error = why;
  }
  if (was_connected && callbacks_.on_lost) callbacks_.on_lost(why);
}

void JoystickDevice::sleepFor(double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!stop_ && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

void JoystickDevice::readLoop() {
  double backoff = options_.reopen_backoff_min;
  bool first_failure = true;
  while (!stop_) {
    const int fd = ::open(options_.device.c_str(), O_RDONLY | O_NONBLOCK);
    if (fd < 0) {
      const std::string why = std::string("open: ") + std::strerror(errno);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        status_.last_error = why;
        ++status_.open_failures;
      }
      if (callbacks_.on_open_failed) callbacks_.on_open_failed(why, first_failure);
      first_failure = false;
      sleepFor(backoff);
      backoff = std::min(backoff * 2.0, options_.reopen_backoff_max);
      continue;
    }
    const bool had_data = serve(fd);
    ::close(fd);
    if (had_data) {
      backoff = options_.reopen_backoff_min;
      first_failure = true;
    }
    if (!stop_) {
      sleepFor(backoff);
      backoff = std::min(backoff * 2.0, options_.reopen_backoff_max);
    }
  }
}

bool JoystickDevice::serve(int fd) {
  JsEventDecoder decoder;
  bool any = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.reset();
    uint8_t n_axes = 0, n_buttons = 0;
    if (::ioctl(fd, JSIOCGAXES, &n_axes) == 0 && ::ioctl(fd, JSIOCGBUTTONS, &n_buttons) == 0)
      state_.setCounts(n_axes, n_buttons);
    status_.connected = true;
    ++status_.opens;
  }
  if (callbacks_.on_open) callbacks_.on_open(options_.device);
  uint8_t buf[64 * JsEvent::kSize];
  while (!stop_) {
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
        if (events.empty()) continue;
        JoystickState now;
        bool back;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          for (const auto& e : events) {
            if (!state_.apply(e)) ++status_.unknown_events;
            ++status_.events;
          }
          last_event_ = std::chrono::steady_clock::now();
          back = status_.lost;
          status_.lost = false;
          now = state_;
        }
        // Callbacks run without the lock held: they may call current() or status().
        if (back && callbacks_.on_back) callbacks_.on_back();
        if (callbacks_.on_events) callbacks_.on_events(now);
        any = true;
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
  status_.connected = false;
  return any;
}

}  // namespace uni_nav
