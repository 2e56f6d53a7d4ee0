#include "uni_nav/trajectory/vio_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "uni_nav/trajectory/geometry.h"

namespace uni_nav {
namespace trajectory {

std::vector<std::string> VioCheckOptions::validate() const {
  std::vector<std::string> p;
  auto pos = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string("vio_check.") + name + " must be positive");
  };
  pos(max_speed_mps, "max_speed_mps");
  pos(max_vertical_speed_mps, "max_vertical_speed_mps");
  pos(max_accel_mps2, "max_accel_mps2");
  pos(max_jump_m, "max_jump_m");
  pos(max_rotation_rate_dps, "max_rotation_rate_dps");
  if (!(jump_factor > 1.0)) p.push_back("vio_check.jump_factor must be > 1");
  if (frozen_frames < 2) p.push_back("vio_check.frozen_frames must be >= 2");
  if (!(frozen_epsilon_m >= 0.0)) p.push_back("vio_check.frozen_epsilon_m must be >= 0");
  return p;
}

VioCheck checkVio(const std::vector<Frame>& frames, const VioCheckOptions& o) {
  VioCheck c;
  std::vector<const Frame*> f;
  for (const Frame& x : frames)
    if (x.has_vio) f.push_back(&x);
  c.frames = static_cast<int>(f.size());
  if (f.size() < 2) return c;
  c.checked = true;
  auto fail = [&](const char* check, const std::string& what, double t) {
    if (std::find(c.failures.begin(), c.failures.end(), check) == c.failures.end()) c.failures.push_back(check);
    if (c.plausible) {
      char buf[160];
      std::snprintf(buf, sizeof(buf), "%s at t=%.2f s", what.c_str(), t);
      c.reason = buf;
    }
    c.plausible = false;
  };
  auto p = [&](size_t i) { return f[i]->vio_world_from_camera.translation(); };
  auto sec = [&](size_t i) { return static_cast<double>(f[i]->stamp_ns) * 1e-9; };
  std::vector<double> steps;
  for (size_t i = 0; i + 1 < f.size(); ++i) steps.push_back((p(i + 1) - p(i)).norm());
  const double med_step = median(steps);
  char buf[128];
  int frozen = 1;
  for (size_t i = 0; i + 1 < f.size(); ++i) {
    const double dt = sec(i + 1) - sec(i);
    if (!(dt > 0.0)) continue;
    const Eigen::Vector3d d = p(i + 1) - p(i);
    const double v = d.norm() / dt, vz = std::fabs(d.z()) / dt;
    const double rot = rotationAngle(f[i]->vio_world_from_camera.linear().transpose() *
                                     f[i + 1]->vio_world_from_camera.linear()) * 180.0 / M_PI / dt;
    c.max_speed = std::max(c.max_speed, v);
    c.max_vertical_speed = std::max(c.max_vertical_speed, vz);
    c.max_step = std::max(c.max_step, d.norm());
    c.max_rotation_rate = std::max(c.max_rotation_rate, rot);
    if (v > o.max_speed_mps) {
      std::snprintf(buf, sizeof(buf), "speed %.2f m/s (max %.2f)", v, o.max_speed_mps);
      fail("speed", buf, sec(i + 1));
    }
    if (vz > o.max_vertical_speed_mps) {
      std::snprintf(buf, sizeof(buf), "vertical speed %.2f m/s (max %.2f)", vz, o.max_vertical_speed_mps);
      fail("vertical", buf, sec(i + 1));
    }
    if (d.norm() > o.max_jump_m && d.norm() > o.jump_factor * med_step) {
      std::snprintf(buf, sizeof(buf), "jump of %.2f m in one step (median step %.3f m)", d.norm(), med_step);
      fail("jump", buf, sec(i + 1));
    }
    if (rot > o.max_rotation_rate_dps) {
      std::snprintf(buf, sizeof(buf), "rotation rate %.0f deg/s (max %.0f)", rot, o.max_rotation_rate_dps);
      fail("rotation", buf, sec(i + 1));
    }
    const bool same = d.norm() <= o.frozen_epsilon_m &&
                      rotationAngle(f[i]->vio_world_from_camera.linear().transpose() *
                                    f[i + 1]->vio_world_from_camera.linear()) <= o.frozen_epsilon_m;
    frozen = same ? frozen + 1 : 1;
    c.longest_frozen = std::max(c.longest_frozen, frozen);
    if (same && frozen == o.frozen_frames) {
      std::snprintf(buf, sizeof(buf), "frozen: %d identical poses", frozen);
      fail("frozen", buf, sec(i + 1));
    }
    if (i >= 1) {
      const double dt0 = sec(i) - sec(i - 1);
      if (dt0 > 0.0) {
        const Eigen::Vector3d v1 = d / dt, v0 = (p(i) - p(i - 1)) / dt0;
        const double a = (v1 - v0).norm() / (0.5 * (dt + dt0));
        c.max_accel = std::max(c.max_accel, a);
        if (a > o.max_accel_mps2) {
          std::snprintf(buf, sizeof(buf), "acceleration %.1f m/s^2 (max %.1f)", a, o.max_accel_mps2);
          fail("acceleration", buf, sec(i));
        }
      }
    }
  }
  return c;
}

}  // namespace trajectory
}  // namespace uni_nav
