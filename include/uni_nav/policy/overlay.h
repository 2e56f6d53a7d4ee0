// The policy's camera overlay (policy_node's ~overlay): the predicted waypoints over the camera frame, wherever they
// are. A phone 0.8 m up on a chair sees the ground only from about 2 m ahead (1.4 m with the phone tilted 8 degrees
// down), and the waypoints of a slow or stopping prediction lie nearer, some behind the camera: so below the frame a
// band continues the image plane (waypoints projecting below the frame's lower edge are drawn there, where they would
// be on a taller sensor), and a top-down inset in the band shows every waypoint around the chair. The text (model,
// distance, goal reached) is in the band too, so nothing of the camera image is covered. ROS-free; OpenCV.
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

struct OverlayInput {
  /// Pinhole intrinsics of the image as given (scaled to its size).
  double fx = 0, fy = 0, cx = 0, cy = 0;
  bool have_intrinsics = false;
  /// camera_optical_from_base: p_cam = R p_base + t (row-major R). Without it (have_pose false) nothing is projected.
  std::array<double, 9> R{{1, 0, 0, 0, 1, 0, 0, 0, 1}};
  std::array<double, 3> t{{0, 0, 0}};
  bool have_pose = false;
  /// The camera's position in the base frame (for the inset), and the waypoints in the base frame (x, y; m).
  double camera_x = 0, camera_y = 0;
  std::vector<std::array<double, 2>> waypoints;
  int track_index = -1;
  std::string text;     ///< first text line (model, random init, distance ...)
  bool reached_goal = false;
};

/// Where one waypoint went.
struct OverlayPoint {
  bool projected = false;     ///< in front of the camera (z > 0.05 m) and projected
  bool in_frame = false;      ///< inside the camera frame (else in the band below, or off the canvas)
  bool on_canvas = false;     ///< drawn on the canvas (frame + band)
  double u = 0, v = 0;        ///< its projection (pixels of the frame; v > rows: in the band)
  int inset_u = 0, inset_v = 0;  ///< where the inset draws it (canvas pixels)
};

/// Colours (BGR) of what the overlay draws, so that tests can look for them.
constexpr std::array<int, 3> kOverlayWaypoint{{0, 255, 255}};  ///< yellow
constexpr std::array<int, 3> kOverlayTracked{{0, 0, 255}};     ///< red: the waypoint the controller tracks

/// The overlay of `bgr` (8-bit BGR): the frame on top, the band (half its height) below. `where` (optional) receives
/// one OverlayPoint per waypoint.
cv::Mat drawWaypointOverlay(const cv::Mat& bgr, const OverlayInput& in, std::vector<OverlayPoint>* where = nullptr);

/// Radius (px) of a drawn waypoint (the tracked one is larger), for tests.
int overlayDotRadius(bool tracked);

}  // namespace policy
}  // namespace uni_nav
