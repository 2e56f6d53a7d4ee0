// Helpers shared by the deadman mux tests.
#pragma once

#include "uni_nav/deadman_mux.h"

namespace uni_nav {
namespace testing {

/// A Joy of a gamepad with 8 axes and 11 buttons (Xbox layout), sticks at (lin, ang), the listed buttons held.
inline JoyInput makeJoy(bool enable, bool teleop = false, float lin = 0.0f, float ang = 0.0f,
                        const DeadmanMuxOptions& o = DeadmanMuxOptions{}) {
  JoyInput j;
  j.axes.assign(8, 0.0f);
  j.buttons.assign(11, 0);
  j.axes[static_cast<size_t>(o.teleop_axis_linear)] = lin;
  j.axes[static_cast<size_t>(o.teleop_axis_angular)] = ang;
  j.buttons[static_cast<size_t>(o.enable_button)] = enable ? 1 : 0;
  if (o.teleop_enable_button >= 0) j.buttons[static_cast<size_t>(o.teleop_enable_button)] = teleop ? 1 : 0;
  return j;
}

}  // namespace testing
}  // namespace uni_nav
