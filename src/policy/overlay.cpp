#include "uni_nav/policy/overlay.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace uni_nav {
namespace policy {

namespace {

cv::Scalar bgr(const std::array<int, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }

}  // namespace

int overlayDotRadius(bool tracked) { return tracked ? 7 : 4; }

cv::Mat drawWaypointOverlay(const cv::Mat& image, const OverlayInput& in, std::vector<OverlayPoint>* where) {
  const int w = image.cols, h = image.rows, band = std::max(60, h / 2);
  cv::Mat canvas(h + band, w, CV_8UC3, cv::Scalar(40, 40, 40));
  image.copyTo(canvas(cv::Rect(0, 0, w, h)));
  cv::line(canvas, cv::Point(0, h), cv::Point(w - 1, h), cv::Scalar(110, 110, 110), 1);
  std::vector<OverlayPoint> pts(in.waypoints.size());

  // The inset: top-down, the chair at its centre-bottom third, forward up; scale to fit every waypoint (>= 2 m).
  const int side = band - 12, ix0 = w - side - 6, iy0 = h + 6;
  const cv::Rect inset(ix0, iy0, side, side);
  cv::rectangle(canvas, inset, cv::Scalar(25, 25, 25), cv::FILLED);
  cv::rectangle(canvas, inset, cv::Scalar(110, 110, 110), 1);
  double range = 2.0;
  for (const auto& p : in.waypoints) range = std::max(range, std::max(std::abs(p[0]), std::abs(p[1])) * 1.15);
  const double scale = side / (2.0 * range);  // px per metre: +-range across the inset's width
  const cv::Point origin(ix0 + side / 2, iy0 + side * 2 / 3);
  auto insetPx = [&](double x, double y) {
    return cv::Point(origin.x - static_cast<int>(std::lround(y * scale)),
                     origin.y - static_cast<int>(std::lround(x * scale)));
  };
  for (int r = 1; r <= static_cast<int>(range); ++r)
    cv::circle(canvas, origin, static_cast<int>(std::lround(r * scale)), cv::Scalar(70, 70, 70), 1);
  cv::rectangle(canvas, insetPx(0.4, 0.3), insetPx(-0.47, -0.3), cv::Scalar(200, 140, 60), 1);  // the chair
  cv::circle(canvas, insetPx(in.camera_x, in.camera_y), 3, cv::Scalar(255, 255, 255), cv::FILLED);

  // Projections into the frame (and the band).
  std::vector<cv::Point> line;
  int behind = 0;
  for (size_t i = 0; i < in.waypoints.size(); ++i) {
    const double bx = in.waypoints[i][0], by = in.waypoints[i][1];
    OverlayPoint& o = pts[i];
    const cv::Point ip = insetPx(bx, by);
    o.inset_u = ip.x;
    o.inset_v = ip.y;
    if (!(in.have_intrinsics && in.have_pose)) continue;
    const double x = in.R[0] * bx + in.R[1] * by + in.t[0];
    const double y = in.R[3] * bx + in.R[4] * by + in.t[1];
    const double z = in.R[6] * bx + in.R[7] * by + in.t[2];
    if (!(z > 0.05)) {
      ++behind;
      continue;
    }
    o.projected = true;
    o.u = in.fx * x / z + in.cx;
    o.v = in.fy * y / z + in.cy;
    o.in_frame = o.u >= -0.5 && o.u < w - 0.5 && o.v >= -0.5 && o.v < h - 0.5;
    o.on_canvas = o.u >= -0.5 && o.u < w - 0.5 && o.v >= -0.5 && o.v < h + band - 0.5;
    if (o.on_canvas) line.emplace_back(static_cast<int>(std::lround(o.u)), static_cast<int>(std::lround(o.v)));
  }
  if (line.size() > 1) cv::polylines(canvas, line, false, bgr(kOverlayWaypoint), 1);
  std::vector<cv::Point> inset_line;
  for (const OverlayPoint& o : pts) inset_line.emplace_back(o.inset_u, o.inset_v);
  if (inset_line.size() > 1) cv::polylines(canvas, inset_line, false, bgr(kOverlayWaypoint), 1);
  // Dots last (the tracked one on top), so that their centres have their colour.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 0; i < pts.size(); ++i) {
      const bool tracked = static_cast<int>(i) == in.track_index;
      if (tracked != (pass == 1)) continue;
      const cv::Scalar c = bgr(tracked ? kOverlayTracked : kOverlayWaypoint);
      if (pts[i].on_canvas)
        cv::circle(canvas, cv::Point(static_cast<int>(std::lround(pts[i].u)), static_cast<int>(std::lround(pts[i].v))),
                   overlayDotRadius(tracked), c, cv::FILLED);
      cv::circle(canvas, cv::Point(pts[i].inset_u, pts[i].inset_v), tracked ? 4 : 3, c, cv::FILLED);
    }
  }

  // Text in the band, left of the inset (a line too long for the room is drawn smaller).
  const double fs = std::max(0.35, std::min(0.6, w / 1100.0));
  const int room = ix0 - 14;
  int y = h + 18;
  auto put = [&](const std::string& s, const cv::Scalar& c) {
    int base = 0;
    const int width = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, fs, 1, &base).width;
    const double f = width > room && room > 0 ? fs * room / width : fs;
    cv::putText(canvas, s, cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX, f, c, 1, cv::LINE_AA);
    y += static_cast<int>(26 * fs + 4);
  };
  put(in.text, cv::Scalar(255, 255, 255));
  if (in.reached_goal) put("GOAL REACHED (the controller stops)", cv::Scalar(80, 220, 80));
  int in_frame = 0, in_band = 0, outside = 0;  // outside: ahead of the camera, projected off the canvas
  for (const OverlayPoint& o : pts) {
    in_frame += o.in_frame ? 1 : 0;
    in_band += (o.on_canvas && !o.in_frame) ? 1 : 0;
    outside += (o.projected && !o.on_canvas) ? 1 : 0;
  }
  char buf[160];
  if (!in.have_intrinsics) {
    put("no camera_info: waypoints not projected (see the inset)", cv::Scalar(0, 200, 255));
  } else if (!in.have_pose) {
    put("no tf for the overlay: waypoints not projected (see the inset)", cv::Scalar(0, 200, 255));
  } else {
    if (outside > 0)
      std::snprintf(buf, sizeof(buf), "%zu waypoints: %d in view, %d below it, %d beside it, %d behind the camera",
                    pts.size(), in_frame, in_band, outside, behind);
    else
      std::snprintf(buf, sizeof(buf), "%zu waypoints: %d in view, %d below it, %d behind the camera (inset: all)",
                    pts.size(), in_frame, in_band, behind);
    put(buf, cv::Scalar(200, 200, 200));
  }
  std::snprintf(buf, sizeof(buf), "inset: top-down, rings 1 m");
  cv::putText(canvas, buf, cv::Point(ix0 + 4, iy0 + side - 6), cv::FONT_HERSHEY_SIMPLEX, fs * 0.7,
              cv::Scalar(150, 150, 150), 1, cv::LINE_AA);
  if (where) *where = pts;
  return canvas;
}

}  // namespace policy
}  // namespace uni_nav
