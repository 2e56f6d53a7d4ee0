#include "uni_nav/waypoint_controller.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "format.h"

namespace uni_nav {

using detail::format;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kReferenceEps = 1e-8;  // EPS of the reference pd_controller

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

double signOf(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

bool finiteWaypoint(const Waypoint2D& w) {
  return std::isfinite(w.x) && std::isfinite(w.y) && (!w.has_yaw || std::isfinite(w.yaw));
}

}  // namespace

const char* toString(ControllerMode mode) {
  return mode == ControllerMode::kReference ? "reference" : "geometric";
}

bool parseControllerMode(const std::string& text, ControllerMode* mode) {
  if (text == "geometric") {
    *mode = ControllerMode::kGeometric;
    return true;
  }
  if (text == "reference") {
    *mode = ControllerMode::kReference;
    return true;
  }
  return false;
}

std::vector<std::string> WaypointControllerOptions::validate() const {
  std::vector<std::string> problems;
  auto positive = [&problems](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v))
      problems.push_back(format("~%s must be a finite number > 0 (got %g)", name, v));
  };
  positive("rate", rate);
  positive("waypoint_period", waypoint_period);
  positive("max_linear_speed", max_linear_speed);
  positive("max_angular_speed", max_angular_speed);
  positive("rotate_gain", rotate_gain);
  positive("max_linear_accel", max_linear_accel);
  positive("max_linear_decel", max_linear_decel);
  positive("max_angular_accel", max_angular_accel);
  positive("max_angular_decel", max_angular_decel);
  positive("waypoint_timeout", waypoint_timeout);
  positive("reference_dt", reference_dt);
  if (!(actuation_threshold >= 0.0) || !(actuation_threshold <= max_linear_speed))
    problems.push_back(format("~actuation_threshold must be in [0, ~max_linear_speed=%g] (got %g)", max_linear_speed,
                              actuation_threshold));
  if (!(rotate_in_place_threshold > 0.0 && rotate_in_place_threshold <= kPi))
    problems.push_back(format("~rotate_in_place_threshold must be in (0, pi] rad (got %g)", rotate_in_place_threshold));
  if (rate > 0.0 && waypoint_timeout > 0.0 && waypoint_timeout < 1.0 / rate)
    problems.push_back(format("~waypoint_timeout (%g s) is shorter than one control cycle (1/~rate = %g s)",
                              waypoint_timeout, 1.0 / rate));
  return problems;
}

ControlLawResult geometricLaw(const Waypoint2D& target, int track_index, const WaypointControllerOptions& o) {
  ControlLawResult r;
  const double d = std::hypot(target.x, target.y);
  const double horizon = (track_index + 1) * o.waypoint_period;
  r.speed_demand = d / horizon;
  r.heading_error = std::atan2(target.y, target.x);
  if (r.speed_demand < o.actuation_threshold || d <= 0.0) {
    r.reason = format("prediction: stand still (%.3f m/s < actuation threshold %.3f m/s)", r.speed_demand,
                      o.actuation_threshold);
    return r;
  }
  const double curvature = 2.0 * target.y / (d * d);  // circle through the robot, tangent to its heading
  auto rotate_in_place = [&](const char* why) {
    r.cmd.linear = 0.0;
    r.cmd.angular = std::clamp(o.rotate_gain * r.heading_error, -o.max_angular_speed, o.max_angular_speed);
    r.reason = format("%s: rotating in place (heading error %.2f rad)", why, r.heading_error);
  };
  const double rear_error = kPi - std::abs(r.heading_error);
  if (o.allow_reverse && target.x < 0.0 && rear_error <= o.rotate_in_place_threshold) {
    double v = -std::min(r.speed_demand, o.max_linear_speed);
    double w = v * curvature;
    if (std::abs(w) > o.max_angular_speed) {
      v = -o.max_angular_speed / std::abs(curvature);
      w = signOf(v * curvature) * o.max_angular_speed;
    }
    if (-v < o.actuation_threshold) {
      rotate_in_place("turn too sharp");
      return r;
    }
    r.cmd = Twist2D{v, w};
    r.reason = "reversing";
    return r;
  }
  if (std::abs(r.heading_error) > o.rotate_in_place_threshold) {
    rotate_in_place(target.x < 0.0 ? "waypoint behind" : "waypoint beside");
    return r;
  }
  double v = std::min(r.speed_demand, o.max_linear_speed);
  double w = v * curvature;
  if (std::abs(w) > o.max_angular_speed) {
    // Keep the curvature: slow down so that the turn rate fits.
    v = o.max_angular_speed / std::abs(curvature);
    w = signOf(curvature) * o.max_angular_speed;
  }
  if (v < o.actuation_threshold) {
    rotate_in_place("turn too sharp");
    return r;
  }
  r.cmd = Twist2D{v, w};
  r.reason = "tracking";
  return r;
}

ControlLawResult referenceLaw(const Waypoint2D& target, const WaypointControllerOptions& o) {
  ControlLawResult r;
  const double dx = target.x, dy = target.y, dt = o.reference_dt;
  double v = 0.0, w = 0.0;
  if (std::abs(dx) < kReferenceEps && std::abs(dy) < kReferenceEps) {
    w = target.has_yaw ? wrapAngle(target.yaw) / dt : 0.0;
  } else if (std::abs(dx) < kReferenceEps) {
    w = signOf(dy) * kPi / (2.0 * dt);
  } else {
    v = dx / dt;
    w = std::atan(dy / dx) / dt;  // atan, as the reference: a waypoint behind turns the wrong way
  }
  r.speed_demand = v;
  r.heading_error = std::atan2(dy, dx);
  v = std::clamp(v, 0.0, o.max_linear_speed);
  w = std::clamp(w, -o.max_angular_speed, o.max_angular_speed);
  if (v < o.actuation_threshold) v = 0.0;
  r.cmd = Twist2D{v, w};
  r.reason = "tracking (reference law)";
  return r;
}

WaypointController::WaypointController(const WaypointControllerOptions& options) : options_(options) {
  const auto problems = options_.validate();
  if (!problems.empty()) throw std::invalid_argument("invalid WaypointControllerOptions: " + problems.front());
  linear_limits_ = AxisLimits{options_.max_linear_speed, options_.allow_reverse ? options_.max_linear_speed : 0.0,
                              options_.max_linear_accel, options_.max_linear_decel};
  angular_limits_ = AxisLimits{options_.max_angular_speed, options_.max_angular_speed, options_.max_angular_accel,
                               options_.max_angular_decel};
}

void WaypointController::setWaypoints(double t, const WaypointsInput& waypoints) {
  have_waypoints_ = true;
  waypoints_ = waypoints;
  arrival_t_ = t;
  fault_.clear();
  const int n = static_cast<int>(waypoints.poses.size());
  if (!std::isfinite(waypoints.stamp)) {
    fault_ = "waypoints with a non-finite stamp";
  } else if (waypoints.reached_goal) {
    // Usable: reached_goal is handled in update(), the poses do not matter.
  } else if (n == 0) {
    fault_ = "waypoints message without poses";
  } else if (waypoints.track_index < 0 || waypoints.track_index >= n) {
    fault_ = format("track_index %d out of range (%d poses)", waypoints.track_index, n);
  } else if (!finiteWaypoint(waypoints.poses[static_cast<size_t>(waypoints.track_index)])) {
    fault_ = format("tracked waypoint %d is not finite", waypoints.track_index);
  }
}

void WaypointController::rejectWaypoints(double t, const std::string& why) {
  have_waypoints_ = true;
  arrival_t_ = t;
  fault_ = why.empty() ? std::string("waypoints rejected") : why;
}

ControllerOutput WaypointController::stop(ControllerOutput out, const std::string& why) {
  out.cmd = Twist2D{};
  out.tracking = false;
  out.fault = true;
  out.reason = why;
  last_output_ = Twist2D{};
  return out;
}

ControllerOutput WaypointController::update(double t) {
  ControllerOutput out;
  const double nominal = 1.0 / options_.rate;
  const double dt = have_output_ ? std::clamp(t - last_output_t_, 0.0, 2.0 * nominal) : nominal;
  const bool clock_backwards = have_output_ && t < last_output_t_;
  have_output_ = true;
  last_output_t_ = t;

  if (!std::isfinite(t)) return stop(out, "non-finite time");
  if (clock_backwards) {
    have_waypoints_ = false;
    return stop(out, "clock jumped backwards: waypoints discarded");
  }
  if (!have_waypoints_) return stop(out, "no waypoints received");
  out.arrival_age = t - arrival_t_;
  if (!fault_.empty()) return stop(out, fault_);
  out.stamp_age = t - waypoints_.stamp;
  if (out.arrival_age > options_.waypoint_timeout)
    return stop(out, format("stale waypoints (arrived %.3f s ago > %.3f s)", out.arrival_age,
                            options_.waypoint_timeout));
  if (out.stamp_age > options_.waypoint_timeout)
    return stop(out, format("stale waypoints (stamp %.3f s old > %.3f s)", out.stamp_age, options_.waypoint_timeout));
  if (out.stamp_age < -options_.waypoint_timeout)
    return stop(out, format("waypoint stamp %.3f s in the future", -out.stamp_age));
  if (waypoints_.reached_goal) {
    out = stop(out, "goal reached");
    out.fault = false;  // the policy's decision, not a failure to deliver
    return out;
  }

  const Waypoint2D& target = waypoints_.poses[static_cast<size_t>(waypoints_.track_index)];
  out.target = target;
  out.has_target = true;
  const ControlLawResult law = options_.mode == ControllerMode::kReference
                                   ? referenceLaw(target, options_)
                                   : geometricLaw(target, waypoints_.track_index, options_);
  out.speed_demand = law.speed_demand;
  out.heading_error = law.heading_error;
  out.reason = law.reason;
  out.tracking = true;

  Twist2D next;
  next.linear = rateLimitAxis(law.cmd.linear, last_output_.linear, dt, linear_limits_);
  next.linear = applyActuationThreshold(next.linear, law.cmd.linear, options_.actuation_threshold);
  next.angular = rateLimitAxis(law.cmd.angular, last_output_.angular, dt, angular_limits_);
  last_output_ = next;
  out.cmd = next;
  return out;
}

}  // namespace uni_nav
