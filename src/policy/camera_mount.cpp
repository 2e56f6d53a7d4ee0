#include "uni_nav/policy/camera_mount.h"

#include <cmath>

namespace uni_nav {
namespace policy {

CameraMount cameraMountFromTransform(double tx, double ty, double /*tz*/, double qx, double qy, double qz, double qw) {
  // Third column of the rotation matrix of q (normalised): the camera's z axis in the base frame.
  const double n = qx * qx + qy * qy + qz * qz + qw * qw;
  const double s = n > 0.0 ? 2.0 / n : 0.0;
  const double zx = s * (qx * qz + qw * qy);
  const double zy = s * (qy * qz - qw * qx);
  CameraMount m;
  m.x = tx;
  m.y = ty;
  m.yaw = std::atan2(zy, zx);
  return m;
}

BaseWaypoint toBase(double x, double y, double yaw, bool has_yaw, const CameraMount& mount) {
  const double c = std::cos(mount.yaw), s = std::sin(mount.yaw);
  BaseWaypoint b;
  b.x = mount.x + c * x - s * y;
  b.y = mount.y + s * x + c * y;
  b.has_yaw = has_yaw;
  if (has_yaw) {
    b.yaw = yaw + mount.yaw;
    // tf2's setRPY(0, 0, yaw): x = y = 0, z = sin(yaw / 2), w = cos(yaw / 2).
    b.qz = std::sin(b.yaw * 0.5);
    b.qw = std::cos(b.yaw * 0.5);
  }
  return b;
}

}  // namespace policy
}  // namespace uni_nav
