// The camera-to-base conversion policy_node and uni_predict share (camera_mount.h): the optical axis' heading from a
// base_from_camera transform, and waypoints rotated and shifted into the base frame.
#include <gtest/gtest.h>

#include <cmath>

#include "uni_nav/policy/camera_mount.h"

namespace uni_nav {
namespace policy {
namespace {

struct Quat {
  double x, y, z, w;
};

Quat mul(const Quat& a, const Quat& b) {
  return {a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y, a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w, a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
}

Quat aboutZ(double a) { return {0, 0, std::sin(a / 2), std::cos(a / 2)}; }
Quat aboutY(double a) { return {0, std::sin(a / 2), 0, std::cos(a / 2)}; }

// base_from_optical of a camera looking along the base's +x: optical z = base x, optical x = -base y, y = -base z.
const Quat kOpticalLookingForward = {-0.5, 0.5, -0.5, 0.5};

TEST(CameraMount, ForwardCameraHasZeroYaw) {
  const CameraMount m = cameraMountFromTransform(0.3, -0.1, 0.9, kOpticalLookingForward.x, kOpticalLookingForward.y,
                                                 kOpticalLookingForward.z, kOpticalLookingForward.w);
  EXPECT_DOUBLE_EQ(m.x, 0.3);
  EXPECT_DOUBLE_EQ(m.y, -0.1);
  EXPECT_NEAR(m.yaw, 0.0, 1e-12);
}

TEST(CameraMount, YawOfTheOpticalAxisWhateverThePitchAndScale) {
  for (double yaw : {-2.5, -0.4, 0.0, 0.35, 1.2, 3.0}) {
    for (double pitch : {0.0, 0.3, -0.2}) {  // tilted down / up about the camera's own x axis
      // Rotate the forward optical frame about the base z by yaw, and tilt it (about the base's y, before the yaw).
      const Quat q = mul(aboutZ(yaw), mul(aboutY(pitch), kOpticalLookingForward));
      const double scale = 3.0;  // a quaternion of any norm
      const CameraMount m = cameraMountFromTransform(1, 2, 3, q.x * scale, q.y * scale, q.z * scale, q.w * scale);
      EXPECT_NEAR(m.yaw, yaw, 1e-9) << "yaw " << yaw << " pitch " << pitch;
    }
  }
}

TEST(CameraMount, ToBaseRotatesThenShifts) {
  CameraMount m;
  m.x = 1.0;
  m.y = -0.5;
  m.yaw = M_PI / 2;  // the camera looks along the base's +y
  const BaseWaypoint a = toBase(2.0, 0.0, 0.0, false, m);  // 2 m ahead of the camera
  EXPECT_NEAR(a.x, 1.0, 1e-12);
  EXPECT_NEAR(a.y, 1.5, 1e-12);
  EXPECT_FALSE(a.has_yaw);
  EXPECT_EQ(a.qz, 0.0);
  EXPECT_EQ(a.qw, 0.0);  // no heading: all-zero orientation (uni_nav/Waypoints)
  const BaseWaypoint b = toBase(0.0, 1.0, 0.25, true, m);  // 1 m to the camera's left, heading 0.25 rad
  EXPECT_NEAR(b.x, 0.0, 1e-12);
  EXPECT_NEAR(b.y, -0.5, 1e-12);
  EXPECT_NEAR(b.yaw, 0.25 + M_PI / 2, 1e-12);
  EXPECT_NEAR(b.qz, std::sin(b.yaw / 2), 1e-15);
  EXPECT_NEAR(b.qw, std::cos(b.yaw / 2), 1e-15);
  // The identity mount changes nothing.
  const BaseWaypoint c = toBase(0.7, -0.2, 0.1, true, CameraMount());
  EXPECT_EQ(c.x, 0.7);
  EXPECT_EQ(c.y, -0.2);
  EXPECT_EQ(c.yaw, 0.1);
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
