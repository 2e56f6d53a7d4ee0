// A Linux joystick device (js_event API) read by a thread of its own. ROS-free; used by joystick_node and, with
// ~joy_device, by deadman_mux_node (which then reads the enable button itself, never over the network).
//
// The thread opens the device (non-blocking), polls it, decodes js_event records into a JoystickState and calls
// on_events after every batch. On loss (read error, hang-up, end of stream) it calls on_lost and reopens the device
// with exponential backoff (reopen_backoff_min doubling up to reopen_backoff_max; reset once events flow again).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "uni_nav/joystick.h"
#include "uni_nav/node_options.h"

namespace uni_nav {

/// What the reader has seen, for diagnostics.
struct JoystickDeviceStatus {
  bool connected = false;  ///< the device is open
  bool lost = false;       ///< lost since the last event (stays true until events flow again)
  std::string last_error = "not opened yet";
  std::size_t axes = 0, buttons = 0;
  bool has_state = false;  ///< any axis or button event since the last open
  uint64_t events = 0, unknown_events = 0, opens = 0, losses = 0, open_failures = 0;
  double last_event_age = -1.0;  ///< s since the last event (steady clock); -1 before the first
};

class JoystickDevice {
 public:
  struct Callbacks {
    /// After every batch of events, with the updated state. Every callback runs on the reader thread, without the
    /// reader's lock held.
    std::function<void(const JoystickState& state)> on_events;
    /// The device was opened.
    std::function<void(const std::string& device)> on_open;
    /// An open device was lost (why: "end of stream", "hang-up", "read: ...").
    std::function<void(const std::string& why)> on_lost;
    /// Events flow again after a loss.
    std::function<void()> on_back;
    /// The device could not be opened; `first`: the first failure since it last worked.
    std::function<void(const std::string& why, bool first)> on_open_failed;
  };

  /// Starts the reader thread. `options` must be valid (validate() empty).
  JoystickDevice(const JoystickDeviceOptions& options, Callbacks callbacks);
  ~JoystickDevice();  ///< stops and joins the reader
  JoystickDevice(const JoystickDevice&) = delete;
  JoystickDevice& operator=(const JoystickDevice&) = delete;

  void stop();
  /// The current state if the device is open and has reported any event; false otherwise.
  bool current(JoystickState* state) const;
  JoystickDeviceStatus status() const;
  const JoystickDeviceOptions& options() const { return options_; }

 private:
  void readLoop();
  bool serve(int fd);  ///< reads one open device until it is lost or stop(); true if any event arrived
  void setLost(const std::string& why);
  void sleepFor(double seconds);

  JoystickDeviceOptions options_;
  Callbacks callbacks_;
  mutable std::mutex mutex_;  ///< guards what follows
  JoystickState state_;
  JoystickDeviceStatus status_;
  std::chrono::steady_clock::time_point last_event_;
  std::atomic<bool> stop_{false};
  std::thread reader_;
};

}  // namespace uni_nav
