// policy_node's camera overlay (uni_nav/policy/overlay.h): the waypoints' dots are drawn where the pinhole projection
// through the camera's pose puts them (computed here independently), those below the frame in the band, every one in
// the top-down inset, also when the policy says the goal is reached.
#include "uni_nav/policy/overlay.h"

#include <gtest/gtest.h>

#include <cmath>

namespace uni_nav {
namespace policy {
namespace {

// The wheelchair's camera: 0.45 m ahead of base_link, 0.80 m up, tilted `pitch` down; optical frame x right, y down,
// z forward. camera_optical_from_base, written out by hand.
OverlayInput wheelchairCamera(double pitch) {
  OverlayInput in;
  in.fx = in.fy = 455.0;
  in.cx = 319.5;
  in.cy = 179.5;
  in.have_intrinsics = true;
  // body_from_base: rotation about y by pitch (x forward tilts down), origin at (0.45, 0, 0.80).
  // optical_from_body: x_o = -y_b, y_o = -z_b, z_o = x_b.
  const double c = std::cos(pitch), s = std::sin(pitch);
  // R_base_body = Ry(pitch) = [[c,0,s],[0,1,0],[-s,0,c]]; R_body_base = its transpose.
  const double Rbb[3][3] = {{c, 0, -s}, {0, 1, 0}, {s, 0, c}};
  const double Rob[3][3] = {{0, -1, 0}, {0, 0, -1}, {1, 0, 0}};
  double R[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R[i][j] = Rob[i][0] * Rbb[0][j] + Rob[i][1] * Rbb[1][j] + Rob[i][2] * Rbb[2][j];
  const double o[3] = {0.45, 0.0, 0.80};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) in.R[static_cast<size_t>(i * 3 + j)] = R[i][j];
    in.t[static_cast<size_t>(i)] = -(R[i][0] * o[0] + R[i][1] * o[1] + R[i][2] * o[2]);
  }
  in.have_pose = true;
  in.camera_x = 0.45;
  return in;
}

// Where a ground point of the base frame lands in the image (u, v), or false behind the camera.
bool project(const OverlayInput& in, double x, double y, double* u, double* v) {
  const double pc = std::cos(0.14), ps = std::sin(0.14);  // the pitch used below
  // In the camera body frame: translate, then rotate by -pitch about y.
  const double bx = x - 0.45, by = y, bz = -0.80;
  const double cxb = pc * bx - ps * bz, czb = ps * bx + pc * bz;  // body x (forward), body z (up)
  if (!(cxb > 0.05)) return false;
  *u = in.cx + in.fx * (-by) / cxb;
  *v = in.cy + in.fy * (-czb) / cxb;
  return true;
}

cv::Vec3b at(const cv::Mat& img, double u, double v) {
  return img.at<cv::Vec3b>(static_cast<int>(std::lround(v)), static_cast<int>(std::lround(u)));
}
bool is(const cv::Vec3b& px, const std::array<int, 3>& c) { return px[0] == c[0] && px[1] == c[1] && px[2] == c[2]; }

TEST(PolicyOverlay, WaypointsAreDrawnWhereTheProjectionPutsThem) {
  for (bool reached : {false, true}) {
    OverlayInput in = wheelchairCamera(0.14);
    in.reached_goal = reached;
    // In view (3-5 m ahead), below the frame (1.5 m), behind the camera (0.25 m: the base is behind the camera).
    in.waypoints = {{0.25, 0.0}, {1.5, 0.1}, {3.0, -0.4}, {4.0, 0.3}, {5.0, 0.6}};
    in.track_index = 2;
    in.text = "test";
    const cv::Mat frame(360, 640, CV_8UC3, cv::Scalar(0, 0, 0));
    std::vector<OverlayPoint> where;
    const cv::Mat canvas = drawWaypointOverlay(frame, in, &where);
    ASSERT_EQ(canvas.cols, 640);
    ASSERT_EQ(canvas.rows, 360 + 180);
    ASSERT_EQ(where.size(), 5u);
    int in_view = 0, in_band = 0;
    for (size_t i = 0; i < in.waypoints.size(); ++i) {
      double u, v;
      const bool front = project(in, in.waypoints[i][0], in.waypoints[i][1], &u, &v);
      EXPECT_EQ(where[i].projected, front) << i;
      if (!front) continue;
      EXPECT_NEAR(where[i].u, u, 1e-6) << i;
      EXPECT_NEAR(where[i].v, v, 1e-6) << i;
      if (!where[i].on_canvas) continue;
      const bool tracked = static_cast<int>(i) == in.track_index;
      EXPECT_TRUE(is(at(canvas, u, v), tracked ? kOverlayTracked : kOverlayWaypoint))
          << "waypoint " << i << " at (" << u << ", " << v << "): " << at(canvas, u, v);
      // The dot's size: a pixel a radius + 2 away (along the row) is not of its colour.
      const double off = overlayDotRadius(tracked) + 2;
      if (u + off < canvas.cols) EXPECT_FALSE(is(at(canvas, u + off, v), tracked ? kOverlayTracked : kOverlayWaypoint));
      (where[i].in_frame ? in_view : in_band)++;
    }
    EXPECT_EQ(in_view, 3) << "the 3, 4 and 5 m waypoints are in view";
    EXPECT_EQ(in_band, 1) << "the 1.5 m waypoint is below the frame, in the band";
    EXPECT_FALSE(where[0].projected) << "0.25 m ahead of the base is behind the camera";
    // Every waypoint, the one behind the camera too, in the inset (which lies in the band, below the frame).
    for (size_t i = 0; i < where.size(); ++i) {
      const bool tracked = static_cast<int>(i) == in.track_index;
      EXPECT_GE(where[i].inset_v, 360);
      EXPECT_TRUE(is(canvas.at<cv::Vec3b>(where[i].inset_v, where[i].inset_u),
                     tracked ? kOverlayTracked : kOverlayWaypoint))
          << "inset " << i;
    }
    // Nearer waypoints are lower in the inset (forward is up).
    EXPECT_GT(where[1].inset_v, where[4].inset_v);
    // The frame above the dots is the camera image (black here), not covered by text.
    EXPECT_EQ(canvas.at<cv::Vec3b>(10, 10), cv::Vec3b(0, 0, 0));
  }
}

TEST(PolicyOverlay, WithoutIntrinsicsOnlyTheInsetShowsThem) {
  OverlayInput in = wheelchairCamera(0.14);
  in.have_intrinsics = false;
  in.waypoints = {{3.0, 0.0}, {4.0, 0.0}};
  const cv::Mat frame(360, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  std::vector<OverlayPoint> where;
  const cv::Mat canvas = drawWaypointOverlay(frame, in, &where);
  double u, v;
  ASSERT_TRUE(project(in, 3.0, 0.0, &u, &v));
  EXPECT_FALSE(where[0].projected);
  EXPECT_EQ(at(canvas, u, v), cv::Vec3b(0, 0, 0));
  EXPECT_TRUE(is(canvas.at<cv::Vec3b>(where[0].inset_v, where[0].inset_u), kOverlayWaypoint));
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
