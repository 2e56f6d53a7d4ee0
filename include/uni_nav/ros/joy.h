// sensor_msgs/Joy from a joystick's state (joystick_node, and deadman_mux_node with ~joy_device).
#pragma once

#include <ros/time.h>
#include <sensor_msgs/Joy.h>

#include <string>

#include "uni_nav/joystick.h"

namespace uni_nav {

/// The state's axes (ROS sign convention, NaN until their first event) and buttons, stamped now.
inline sensor_msgs::Joy joyMessage(const JoystickState& state, const std::string& frame_id) {
  sensor_msgs::Joy msg;
  msg.header.stamp = ros::Time::now();
  msg.header.frame_id = frame_id;
  msg.axes = state.axes();
  msg.buttons = state.buttons();
  return msg;
}

}  // namespace uni_nav
