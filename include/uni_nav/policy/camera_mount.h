// From the policy's camera ground frame to the robot's base frame: a pure function, the one conversion policy_node
// (live) and uni_predict (offline) apply. ROS-free, LibTorch-free (uni_nav_policy_core).
//
// The policy predicts waypoints in the camera's ground frame: x along the optical axis projected on the ground, y to
// its left, z up (REP-103), origin below the camera. The mount places that frame in the base frame: the camera's
// position (x, y) and the heading of its optical axis (yaw), both taken from base_from_camera (tf).
#pragma once

namespace uni_nav {
namespace policy {

struct CameraMount {
  double x = 0.0, y = 0.0;  ///< the camera's position in the base frame (m)
  double yaw = 0.0;         ///< the heading of its optical axis in the base frame (rad, CCW from +x)
};

/// The mount of a camera whose pose in the base frame is (t, q) (base_from_camera; q = x y z w, any norm > 0). The
/// optical axis is the camera frame's +z (an optical frame, REP-103 "_optical"); yaw is where it points, projected
/// on the base frame's xy plane.
CameraMount cameraMountFromTransform(double tx, double ty, double tz, double qx, double qy, double qz, double qw);

/// A waypoint in the base frame. The orientation as a quaternion about z (x = y = 0), or all zero without a heading
/// (NoMaD: the message convention of uni_nav/Waypoints).
struct BaseWaypoint {
  double x = 0.0, y = 0.0;
  bool has_yaw = false;
  double yaw = 0.0;
  double qz = 0.0, qw = 0.0;
};

/// Camera ground frame (x, y, heading if has_yaw) -> base frame: rotate by mount.yaw, shift by (mount.x, mount.y).
BaseWaypoint toBase(double x, double y, double yaw, bool has_yaw, const CameraMount& mount);

}  // namespace policy
}  // namespace uni_nav
