#include "uni_nav/chair_simulator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "format.h"
#include "uni_nav/velocity.h"

namespace uni_nav {

using detail::format;

namespace {

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Time average over a step of dt of an axis that ramps from v0 to v1 at its limit and then holds v1 (the ramp may end
// inside the step): exact for the rate-limited axis.
double stepMean(double v0, double v1, double dt, const AxisLimits& limits) {
  if (v0 == v1) return v0;
  const bool growing = std::abs(v1) > std::abs(v0) && (v0 == 0.0 || (v0 > 0.0) == (v1 > 0.0));
  const double rate = growing ? limits.max_accel : limits.max_decel;
  const double ramp = std::min(dt, std::abs(v1 - v0) / rate);
  return (0.5 * (v0 + v1) * ramp + v1 * (dt - ramp)) / dt;
}

}  // namespace

std::vector<std::string> ChairSimulatorOptions::validate() const {
  std::vector<std::string> problems;
  auto positive = [&problems](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v))
      problems.push_back(format("~%s must be a finite number > 0 (got %g)", name, v));
  };
  positive("max_linear_speed", max_linear_speed);
  positive("max_angular_speed", max_angular_speed);
  positive("max_linear_accel", max_linear_accel);
  positive("max_linear_decel", max_linear_decel);
  positive("max_angular_accel", max_angular_accel);
  positive("max_angular_decel", max_angular_decel);
  positive("cmd_timeout", cmd_timeout);
  positive("max_step", max_step);
  if (!(max_reverse_speed >= 0.0) || !std::isfinite(max_reverse_speed))
    problems.push_back(format("~max_reverse_speed must be a finite number >= 0 (got %g)", max_reverse_speed));
  if (!(linear_dead_band >= 0.0) || (max_linear_speed > 0.0 && !(linear_dead_band < max_linear_speed)))
    problems.push_back(format("~linear_dead_band must be in [0, ~max_linear_speed=%g) (got %g)", max_linear_speed,
                              linear_dead_band));
  if (!(angular_dead_band >= 0.0) || (max_angular_speed > 0.0 && !(angular_dead_band < max_angular_speed)))
    problems.push_back(format("~angular_dead_band must be in [0, ~max_angular_speed=%g) (got %g)", max_angular_speed,
                              angular_dead_band));
  return problems;
}

ChairSimulator::ChairSimulator(const ChairSimulatorOptions& options, double x, double y, double yaw)
    : options_(options) {
  const auto problems = options_.validate();
  if (!problems.empty()) throw std::invalid_argument("ChairSimulatorOptions: " + problems.front());
  reset(x, y, yaw);
}

void ChairSimulator::reset(double x, double y, double yaw) {
  state_ = ChairState{};
  state_.x = std::isfinite(x) ? x : 0.0;
  state_.y = std::isfinite(y) ? y : 0.0;
  state_.yaw = std::isfinite(yaw) ? wrapAngle(yaw) : 0.0;
  state_.reason = "at rest, no command yet";
  started_ = false;
  have_command_ = false;
  command_linear_ = command_angular_ = 0.0;
  event_.reset();
  if (terrain_) evaluateTerrain(true);
}

void ChairSimulator::setTerrain(const Terrain* terrain, const TraversabilityOptions& options) {
  const auto problems = options.validate();
  if (!problems.empty()) throw std::invalid_argument("TraversabilityOptions: " + problems.front());
  terrain_ = terrain;
  traversability_ = options;
  event_.reset();
  state_.stopped_by_terrain = false;
  state_.z = state_.roll = state_.pitch = 0.0;
  if (terrain_) evaluateTerrain(true);
}

bool ChairSimulator::evaluateTerrain(bool first) {
  const auto& contacts = traversability_.contacts;
  const double c = std::cos(state_.yaw), s = std::sin(state_.yaw);
  std::vector<double> z(contacts.size());
  std::vector<SurfacePoint> surface(contacts.size());
  std::optional<TerrainEvent> ev;
  for (size_t i = 0; i < contacts.size(); ++i) {
    const double wx = state_.x + c * contacts[i].x - s * contacts[i].y;
    const double wy = state_.y + s * contacts[i].x + c * contacts[i].y;
    surface[i] = terrain_->at(wx, wy);
    z[i] = surface[i].z;
    if (ev) continue;  // the first wheel in trouble is the event
    TerrainEvent e;
    e.t = state_.t;
    e.contact = contacts[i].name;
    e.x = wx;
    e.y = wy;
    e.chair_x = state_.x;
    e.chair_y = state_.y;
    e.chair_yaw = state_.yaw;
    if (surface[i].kind == SurfaceKind::kStairs) {
      e.kind = "staircase";
      e.detail = format("%s is on a staircase (%s) at (%.3f, %.3f)", e.contact.c_str(), surface[i].feature.c_str(),
                        wx, wy);
      ev = e;
    } else if (surface[i].kind == SurfaceKind::kObstacle) {
      e.kind = "obstacle";
      e.detail = format("%s ran into an obstacle (%s) at (%.3f, %.3f)", e.contact.c_str(), surface[i].feature.c_str(),
                        wx, wy);
      ev = e;
    } else if (!first && i < contact_z_.size() && std::abs(z[i] - contact_z_[i]) > traversability_.max_step_height) {
      e.kind = "uncut_curb";
      e.step_height = z[i] - contact_z_[i];
      e.detail = format("%s went %s a %.3f m step (over %g m: an uncut curb edge) from %s onto %s at (%.3f, %.3f)",
                        e.contact.c_str(), e.step_height < 0 ? "down" : "up", std::abs(e.step_height),
                        traversability_.max_step_height, contact_surface_[i].feature.c_str(),
                        surface[i].feature.c_str(), wx, wy);
      ev = e;
    }
  }
  const BaseAttitude a = fitBaseAttitude(contacts, z);
  state_.z = a.z;
  state_.roll = a.roll;
  state_.pitch = a.pitch;
  contact_z_ = std::move(z);
  contact_surface_ = std::move(surface);
  if (!ev) return false;
  event_ = ev;
  state_.linear = state_.angular = 0.0;
  state_.target_linear = state_.target_angular = 0.0;
  state_.commanded = false;
  state_.stopped_by_terrain = true;
  state_.reason = "stopped by the terrain: " + event_->detail;
  return true;
}

void ChairSimulator::command(double now, double linear, double angular) {
  if (!std::isfinite(now)) return;
  advance(now);
  ++commands_;
  if (event_) return;  // stopped where the terrain event happened
  if (!std::isfinite(linear) || !std::isfinite(angular)) {
    ++rejected_commands_;
    linear = angular = 0.0;
  }
  // The dead band of the chair's input: a deflection too small to move it.
  if (std::abs(linear) < options_.linear_dead_band) linear = 0.0;
  if (std::abs(angular) < options_.angular_dead_band) angular = 0.0;
  have_command_ = true;
  command_t_ = state_.t;
  command_linear_ = linear;
  command_angular_ = angular;
}

const ChairState& ChairSimulator::update(double now) {
  if (std::isfinite(now)) advance(now);
  return state_;
}

void ChairSimulator::advance(double now) {
  if (!started_) {
    started_ = true;
    state_.t = now;
    if (event_) event_->t = now;  // placed in trouble: the event is at the start
    return;
  }
  if (event_) {  // the chair stays where the terrain stopped it
    state_.t = std::max(state_.t, now);
    return;
  }
  if (now < state_.t) {
    // The clock went backwards: nothing to integrate; the command in force belongs to the old clock.
    ++clock_jumps_;
    state_.t = now;
    have_command_ = false;
    state_.commanded = false;
    state_.reason = format("clock jumped backwards (%llu times): command dropped, stopping",
                           static_cast<unsigned long long>(clock_jumps_));
    return;
  }
  const double timeout_at = command_t_ + options_.cmd_timeout;
  while (state_.t < now) {
    double end = std::min(now, state_.t + options_.max_step);
    const bool fresh = have_command_ && state_.t < timeout_at;
    if (fresh && end > timeout_at) end = timeout_at;  // switch to the stop at the exact timeout moment
    const double dt = end - state_.t;
    if (!(dt > 0.0)) {  // rounding at large times: no progress possible
      state_.t = now;
      break;
    }
    step(dt, fresh ? command_linear_ : 0.0, fresh ? command_angular_ : 0.0);
    state_.t = end;
    state_.commanded = fresh;
    if (terrain_ && evaluateTerrain(false)) return;
  }
  state_.commanded = have_command_ && state_.t < timeout_at;
  if (state_.commanded) {
    state_.reason = format("following command (%.3f m/s, %.3f rad/s)", command_linear_, command_angular_);
  } else if (have_command_) {
    const bool moving = state_.linear != 0.0 || state_.angular != 0.0;
    state_.reason = format("no command for %.3f s (> cmd_timeout %.3f s): %s", state_.t - command_t_,
                           options_.cmd_timeout, moving ? "decelerating" : "at rest");
  } else if (clock_jumps_ == 0) {
    state_.reason = "at rest, no command yet";
  }
}

void ChairSimulator::step(double dt, double target_linear, double target_angular) {
  const AxisLimits lin{options_.max_linear_speed, options_.max_reverse_speed, options_.max_linear_accel,
                       options_.max_linear_decel};
  const AxisLimits ang{options_.max_angular_speed, options_.max_angular_speed, options_.max_angular_accel,
                       options_.max_angular_decel};
  state_.target_linear = clampAxis(target_linear, lin);
  state_.target_angular = clampAxis(target_angular, ang);
  const double v0 = clampAxis(state_.linear, lin), w0 = clampAxis(state_.angular, ang);
  const double v1 = rateLimitAxis(target_linear, v0, dt, lin);
  const double w1 = rateLimitAxis(target_angular, w0, dt, ang);
  // Mean velocities over the step (exact for each axis), integrated along the arc they describe.
  const double v = stepMean(v0, v1, dt, lin), w = stepMean(w0, w1, dt, ang);
  const double yaw0 = state_.yaw, dyaw = w * dt;
  if (std::abs(dyaw) < 1e-9) {
    state_.x += v * dt * std::cos(yaw0 + 0.5 * dyaw);
    state_.y += v * dt * std::sin(yaw0 + 0.5 * dyaw);
  } else {
    const double r = v / w;
    state_.x += r * (std::sin(yaw0 + dyaw) - std::sin(yaw0));
    state_.y -= r * (std::cos(yaw0 + dyaw) - std::cos(yaw0));
  }
  state_.yaw = wrapAngle(yaw0 + dyaw);
  // Path length; a sign change inside one step cannot happen (rateLimitAxis stops at zero first).
  state_.distance += std::abs(v) * dt;
  state_.linear = v1;
  state_.angular = w1;
}

}  // namespace uni_nav
