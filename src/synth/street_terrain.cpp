#include "uni_nav/synth/street_terrain.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace uni_nav {
namespace synth {

namespace {

bool inside(double x, double y, double x0, double x1, double y0, double y1) {
  return x >= x0 && x <= x1 && y >= y0 && y <= y1;
}

}  // namespace

SurfacePoint StreetTerrain::at(double x, double y) const {
  const StreetLayout& L = scene_.layout();
  const std::vector<Block>& blocks = scene_.blocks();
  const Block& b = scene_.blockAt(x);
  const size_t bi = static_cast<size_t>(&b - blocks.data());
  SurfacePoint p;
  // Staircases and obstacles of this block and its neighbours (the buildings closing a cross street reach 6 m into
  // the next block).
  for (size_t k = bi == 0 ? 0 : bi - 1; k < std::min(blocks.size(), bi + 2); ++k) {
    const Block& nb = blocks[k];
    const std::string block = "block " + std::to_string(nb.index);
    if (nb.has_staircase) {
      const Staircase& s = nb.staircase;
      if (inside(x, y, s.x0, s.x1, s.y_front, s.y_back)) {
        const int step = std::clamp(static_cast<int>(std::floor((y - s.y_front) / s.tread)), 0, s.steps - 1);
        p.kind = SurfaceKind::kStairs;
        p.z = s.z_base + (step + 1) * s.rise;
        p.feature = "staircase (" + block + ", step " + std::to_string(step + 1) + " of " + std::to_string(s.steps) +
                    ")";
        return p;
      }
    }
    for (const Building& bd : nb.buildings) {
      if (inside(x, y, bd.lo.x(), bd.hi.x(), bd.lo.y(), bd.hi.y())) {
        p.kind = SurfaceKind::kObstacle;
        p.z = scene_.groundHeight(x, y);
        p.feature = "building (" + block + ")";
        return p;
      }
    }
    for (const Eigen::Vector2d& lp : nb.lamp_posts) {
      if (inside(x, y, lp.x() - 0.07, lp.x() + 0.07, lp.y() - 0.07, lp.y() + 0.07)) {
        p.kind = SurfaceKind::kObstacle;
        p.z = 0.0;
        p.feature = "lamp post (" + block + ")";
        return p;
      }
    }
  }
  p.z = scene_.groundHeight(x, y);
  const bool on_block = x >= b.x_start && x <= b.x_end;
  if (on_block && y >= L.curb_y) {
    bool ramp = false;
    for (const CurbCut* c : {&b.cut_start, &b.cut_end}) ramp = ramp || inside(x, y, c->x0, c->x1, c->y0, c->y1);
    p.feature = ramp ? "curb cut (block " + std::to_string(b.index) + ")" : "sidewalk";
  } else if (on_block && y <= L.far_curb_y()) {
    p.feature = "far sidewalk";
  } else {
    p.feature = "road";
  }
  return p;
}

}  // namespace synth
}  // namespace uni_nav
