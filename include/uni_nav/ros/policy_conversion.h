// The policy's output as ROS messages: one conversion for policy_node (live) and uni_predict (offline), so that a
// replay writes exactly what the node publishes. Header-only (uni_nav/Waypoints, geometry_msgs).
#pragma once

#include <geometry_msgs/Pose.h>

#include <string>
#include <vector>

#include "uni_nav/Waypoints.h"
#include "uni_nav/policy/camera_mount.h"
#include "uni_nav/policy/policy.h"

namespace uni_nav {

/// A base-frame waypoint as a pose; without a heading the orientation is all zero (uni_nav/Waypoints convention).
inline geometry_msgs::Pose toPose(const policy::BaseWaypoint& w) {
  geometry_msgs::Pose p;
  p.position.x = w.x;
  p.position.y = w.y;
  p.orientation.x = p.orientation.y = 0.0;
  p.orientation.z = w.qz;
  p.orientation.w = w.qw;
  return p;
}

/// The uni_nav/Waypoints message of a step whose waypoints are `base` (policy::toBase): stamped with the capture
/// time of the newest context frame, in `frame_id`.
inline Waypoints toWaypointsMessage(const policy::PolicyStep& step, const std::vector<policy::BaseWaypoint>& base,
                                    const std::string& frame_id, const std::string& model) {
  Waypoints out;
  out.header.stamp = ros::Time(step.stamp);
  out.header.frame_id = frame_id;
  for (const auto& w : base) out.poses.push_back(toPose(w));
  out.track_index = static_cast<uint8_t>(step.track_index);
  out.distance = step.distance;
  out.model = model;
  out.reached_goal = step.reached_goal;
  return out;
}

}  // namespace uni_nav
