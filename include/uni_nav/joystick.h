// Linux joystick (js_event API, <linux/joystick.h>) decoding and state. ROS-free.
//
// The kernel delivers 8-byte records {u32 time_ms, s16 value, u8 type, u8 number} in host byte order; type bit 0x80
// marks the synthetic events sent on open with the initial state. Any byte stream of such records works (a device
// node, or a FIFO in tests).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace uni_nav {

struct JsEvent {
  uint32_t time_ms = 0;
  int16_t value = 0;
  uint8_t type = 0;
  uint8_t number = 0;

  static constexpr uint8_t kButton = 0x01;
  static constexpr uint8_t kAxis = 0x02;
  static constexpr uint8_t kInit = 0x80;
  static constexpr size_t kSize = 8;
};

/// Splits a byte stream into js_event records; keeps a partial record until the rest arrives.
class JsEventDecoder {
 public:
  /// Appends `n` bytes and returns the complete events they finish, in order.
  std::vector<JsEvent> feed(const uint8_t* data, size_t n);
  /// Bytes of an incomplete record held back.
  size_t pending() const { return pending_size_; }
  void reset() { pending_size_ = 0; }

 private:
  uint8_t pending_[JsEvent::kSize] = {};
  size_t pending_size_ = 0;
};

struct JoystickOptions {
  /// Axis values with |v| below it read 0; the rest is rescaled to keep the full range, as the ROS joy driver does.
  double deadzone = 0.05;
};

/// Current axes and buttons of a joystick, built from its events.
class JoystickState {
 public:
  explicit JoystickState(const JoystickOptions& options = {}) : options_(options) {}

  /// Applies one event. Returns false for events of an unknown type (ignored).
  bool apply(const JsEvent& event);
  /// Forget everything (a newly opened device).
  void reset();
  /// Sizes the state for a device that reports its axis and button counts (JSIOCGAXES / JSIOCGBUTTONS); axes stay
  /// NaN and buttons 0 until their first event.
  void setCounts(size_t axes, size_t buttons);

  /// Axes in [-1, 1] with the ROS sign convention (stick up / left = +1, the negated kernel value);
  /// NaN for an axis that had no event yet.
  const std::vector<float>& axes() const { return axes_; }
  /// Buttons, 0 or 1; a button without an event yet reads 0.
  const std::vector<int>& buttons() const { return buttons_; }
  /// True once any axis or button event arrived.
  bool hasState() const { return has_state_; }

  /// Kernel value (-32767..32767) to a ROS axis value with the dead zone applied.
  static float scaleAxis(int16_t value, double deadzone);

 private:
  JoystickOptions options_;
  std::vector<float> axes_;
  std::vector<int> buttons_;
  bool has_state_ = false;
};

}  // namespace uni_nav
