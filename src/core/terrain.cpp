#include "uni_nav/terrain.h"

#include <cmath>
#include <set>

#include "format.h"

namespace uni_nav {

using detail::format;

const char* surfaceKindName(SurfaceKind kind) {
  switch (kind) {
    case SurfaceKind::kGround: return "ground";
    case SurfaceKind::kStairs: return "stairs";
    case SurfaceKind::kObstacle: return "obstacle";
  }
  return "?";
}

std::vector<ContactPoint> wheelchairContacts() {
  // urdf/wheelchair.urdf: drive wheels (0, +-0.29), casters (0.40, +-0.22) and (-0.47, +-0.22).
  return {{"left_drive_wheel", 0.0, 0.29},     {"right_drive_wheel", 0.0, -0.29},
          {"front_left_caster", 0.40, 0.22},   {"front_right_caster", 0.40, -0.22},
          {"rear_left_caster", -0.47, 0.22},   {"rear_right_caster", -0.47, -0.22}};
}

std::vector<std::string> TraversabilityOptions::validate() const {
  std::vector<std::string> problems;
  if (!(max_step_height > 0.0) || !std::isfinite(max_step_height))
    problems.push_back(format("~max_step_height must be a finite number > 0 (got %g)", max_step_height));
  if (contacts.empty()) problems.push_back("the chair needs at least one wheel contact point");
  std::set<std::string> names;
  for (const ContactPoint& c : contacts) {
    if (!std::isfinite(c.x) || !std::isfinite(c.y))
      problems.push_back("wheel contact '" + c.name + "' has a non-finite position");
    if (c.name.empty()) problems.push_back("a wheel contact point has no name");
    if (!names.insert(c.name).second) problems.push_back("wheel contact '" + c.name + "' is given twice");
  }
  return problems;
}

BaseAttitude fitBaseAttitude(const std::vector<ContactPoint>& contacts, const std::vector<double>& heights) {
  BaseAttitude a;
  const size_t n = std::min(contacts.size(), heights.size());
  if (n == 0) return a;
  double mz = 0.0;
  for (size_t i = 0; i < n; ++i) mz += heights[i];
  mz /= static_cast<double>(n);
  a.z = mz;
  if (n < 3) return a;
  // Normal equations of z = a + b x + c y, centred on the contacts' mean (x, y).
  double mx = 0.0, my = 0.0;
  for (size_t i = 0; i < n; ++i) {
    mx += contacts[i].x;
    my += contacts[i].y;
  }
  mx /= static_cast<double>(n);
  my /= static_cast<double>(n);
  double sxx = 0.0, sxy = 0.0, syy = 0.0, sxz = 0.0, syz = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double dx = contacts[i].x - mx, dy = contacts[i].y - my, dz = heights[i] - mz;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
    sxz += dx * dz;
    syz += dy * dz;
  }
  const double det = sxx * syy - sxy * sxy;
  if (!(std::abs(det) > 1e-12 * std::max(1.0, sxx * syy))) return a;  // collinear contacts: level
  const double b = (sxz * syy - syz * sxy) / det;
  const double c = (syz * sxx - sxz * sxy) / det;
  a.z = mz - b * mx - c * my;  // the plane at the base origin
  a.pitch = -std::atan(b);
  a.roll = std::asin(c / std::sqrt(1.0 + b * b + c * c));
  return a;
}

}  // namespace uni_nav
