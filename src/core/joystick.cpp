#include "uni_nav/joystick.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace uni_nav {

namespace {

JsEvent decodeRecord(const uint8_t* p) {
  // struct js_event is host byte order; this build targets little-endian Linux hosts (x86_64, aarch64).
  JsEvent e;
  std::memcpy(&e.time_ms, p, 4);
  std::memcpy(&e.value, p + 4, 2);
  e.type = p[6];
  e.number = p[7];
  return e;
}

}  // namespace

std::vector<JsEvent> JsEventDecoder::feed(const uint8_t* data, size_t n) {
  std::vector<JsEvent> events;
  events.reserve((pending_size_ + n) / JsEvent::kSize);
  size_t i = 0;
  if (pending_size_ > 0) {
    const size_t take = std::min(n, JsEvent::kSize - pending_size_);
    std::memcpy(pending_ + pending_size_, data, take);
    pending_size_ += take;
    i = take;
    if (pending_size_ < JsEvent::kSize) return events;
    events.push_back(decodeRecord(pending_));
    pending_size_ = 0;
  }
  for (; i + JsEvent::kSize <= n; i += JsEvent::kSize) events.push_back(decodeRecord(data + i));
  pending_size_ = n - i;
  if (pending_size_ > 0) std::memcpy(pending_, data + i, pending_size_);
  return events;
}

float JoystickState::scaleAxis(int16_t value, double deadzone) {
  double v = -static_cast<double>(value) / 32767.0;
  v = std::clamp(v, -1.0, 1.0);
  if (std::abs(v) < deadzone) return 0.0f;
  if (deadzone > 0.0 && deadzone < 1.0) v = (v > 0 ? 1.0 : -1.0) * (std::abs(v) - deadzone) / (1.0 - deadzone);
  return static_cast<float>(v);
}

bool JoystickState::apply(const JsEvent& event) {
  const uint8_t type = event.type & static_cast<uint8_t>(~JsEvent::kInit);
  const size_t n = event.number;
  if (type == JsEvent::kAxis) {
    if (axes_.size() <= n) axes_.resize(n + 1, std::numeric_limits<float>::quiet_NaN());
    axes_[n] = scaleAxis(event.value, options_.deadzone);
  } else if (type == JsEvent::kButton) {
    if (buttons_.size() <= n) buttons_.resize(n + 1, 0);
    buttons_[n] = event.value != 0 ? 1 : 0;
  } else {
    return false;
  }
  has_state_ = true;
  return true;
}

void JoystickState::setCounts(size_t axes, size_t buttons) {
  if (axes_.size() < axes) axes_.resize(axes, std::numeric_limits<float>::quiet_NaN());
  if (buttons_.size() < buttons) buttons_.resize(buttons, 0);
}

void JoystickState::reset() {
  axes_.clear();
  buttons_.clear();
  has_state_ = false;
}

}  // namespace uni_nav
