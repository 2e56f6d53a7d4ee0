#include "uni_nav/deadman_mux.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "format.h"

namespace uni_nav {

using detail::format;

const char* toString(MuxSource source) {
  switch (source) {
    case MuxSource::kPolicy:
      return "policy";
    case MuxSource::kTeleop:
      return "teleop";
    case MuxSource::kNone:
    default:
      return "none";
  }
}

std::vector<std::string> DeadmanMuxOptions::validate() const {
  std::vector<std::string> problems;
  auto positive = [&problems](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v))
      problems.push_back(format("~%s must be a finite number > 0 (got %g)", name, v));
  };
  auto non_negative = [&problems](const char* name, double v) {
    if (!(v >= 0.0) || !std::isfinite(v))
      problems.push_back(format("~%s must be a finite number >= 0 (got %g)", name, v));
  };
  positive("rate", rate);
  positive("joy_timeout", joy_timeout);
  positive("policy_timeout", policy_timeout);
  non_negative("max_linear", max_linear);
  non_negative("max_reverse", max_reverse);
  non_negative("max_angular", max_angular);
  positive("max_linear_accel", max_linear_accel);
  positive("max_linear_decel", max_linear_decel);
  positive("max_angular_accel", max_angular_accel);
  positive("max_angular_decel", max_angular_decel);
  non_negative("actuation_threshold", actuation_threshold);
  positive("inhibit_timeout", inhibit_timeout);
  if (rate > 0.0 && joy_timeout > 0.0 && joy_timeout < 1.0 / rate)
    problems.push_back(format("~joy_timeout (%g s) is shorter than one output cycle (1/~rate = %g s)", joy_timeout,
                              1.0 / rate));
  if (rate > 0.0 && policy_timeout > 0.0 && policy_timeout < 1.0 / rate)
    problems.push_back(format("~policy_timeout (%g s) is shorter than one output cycle (1/~rate = %g s)",
                              policy_timeout, 1.0 / rate));
  if (enable_button < 0) problems.push_back(format("~enable_button must be >= 0 (got %d)", enable_button));
  if (teleop_enable_button < -1)
    problems.push_back(format("~teleop_enable_button must be >= 0, or -1 to disable teleop (got %d)",
                              teleop_enable_button));
  if (teleop_enable_button >= 0 && teleop_enable_button == enable_button)
    problems.push_back(format("~teleop_enable_button must differ from ~enable_button (both %d)", enable_button));
  if (teleop_axis_linear < 0)
    problems.push_back(format("~teleop_axis_linear must be >= 0 (got %d)", teleop_axis_linear));
  if (teleop_axis_angular < 0)
    problems.push_back(format("~teleop_axis_angular must be >= 0 (got %d)", teleop_axis_angular));
  if (teleop_axis_linear >= 0 && teleop_axis_linear == teleop_axis_angular)
    problems.push_back(format("~teleop_axis_linear and ~teleop_axis_angular must differ (both %d)",
                              teleop_axis_linear));
  if (!std::isfinite(teleop_scale_linear))
    problems.push_back(format("~teleop_scale_linear must be finite (got %g)", teleop_scale_linear));
  if (!std::isfinite(teleop_scale_angular))
    problems.push_back(format("~teleop_scale_angular must be finite (got %g)", teleop_scale_angular));
  if (!(teleop_deadzone >= 0.0 && teleop_deadzone < 1.0))
    problems.push_back(format("~teleop_deadzone must be in [0, 1) (got %g)", teleop_deadzone));
  return problems;
}

AxisLimits DeadmanMuxOptions::linearLimits() const {
  return AxisLimits{max_linear, max_reverse, max_linear_accel, max_linear_decel};
}

AxisLimits DeadmanMuxOptions::angularLimits() const {
  return AxisLimits{max_angular, max_angular, max_angular_accel, max_angular_decel};
}

DeadmanMux::DeadmanMux(const DeadmanMuxOptions& options) : options_(options) {
  const auto problems = options_.validate();
  if (!problems.empty()) throw std::invalid_argument("invalid DeadmanMuxOptions: " + problems.front());
  linear_limits_ = options_.linearLimits();
  angular_limits_ = options_.angularLimits();
}

bool DeadmanMux::checkClock(double t) {
  if (!std::isfinite(t)) {
    disarmAll("non-finite time");
    return false;
  }
  if (t < last_event_t_) {
    // A clock that runs backwards (bag loop, sim time reset) makes every age meaningless: forget all inputs.
    disarmAll(format("clock jumped backwards by %.3f s", last_event_t_ - t));
    have_joy_ = false;
    joy_valid_ = false;
    have_policy_ = false;
    have_output_ = false;
  }
  last_event_t_ = t;
  return true;
}

void DeadmanMux::disarm(Latch& latch, const std::string& why) {
  if (latch.armed) {
    reason_ = "disarmed: " + why;
    zero_pending_ = true;
  }
  latch.armed = false;
  latch.released_seen = false;
}

void DeadmanMux::disarmAll(const std::string& why) {
  if (policy_.armed || teleop_.armed) zero_pending_ = true;
  reason_ = "disarmed: " + why;
  policy_ = Latch{};
  teleop_ = Latch{};
}

std::string DeadmanMux::joyProblem(const JoyInput& joy) const {
  const int nb = static_cast<int>(joy.buttons.size());
  const int na = static_cast<int>(joy.axes.size());
  if (options_.enable_button >= nb)
    return format("~enable_button=%d is out of range: Joy has %d buttons", options_.enable_button, nb);
  if (options_.teleop_enable_button >= nb)
    return format("~teleop_enable_button=%d is out of range: Joy has %d buttons", options_.teleop_enable_button, nb);
  if (options_.teleop_axis_linear >= na)
    return format("~teleop_axis_linear=%d is out of range: Joy has %d axes", options_.teleop_axis_linear, na);
  if (options_.teleop_axis_angular >= na)
    return format("~teleop_axis_angular=%d is out of range: Joy has %d axes", options_.teleop_axis_angular, na);
  if (!std::isfinite(joy.axes[static_cast<size_t>(options_.teleop_axis_linear)]))
    return format("axis %d (~teleop_axis_linear) is not initialised", options_.teleop_axis_linear);
  if (!std::isfinite(joy.axes[static_cast<size_t>(options_.teleop_axis_angular)]))
    return format("axis %d (~teleop_axis_angular) is not initialised", options_.teleop_axis_angular);
  return {};
}

bool DeadmanMux::stickNeutral() const {
  if (!joy_valid_) return false;
  const float lin = last_joy_.axes[static_cast<size_t>(options_.teleop_axis_linear)];
  const float ang = last_joy_.axes[static_cast<size_t>(options_.teleop_axis_angular)];
  return std::abs(lin) <= options_.teleop_deadzone && std::abs(ang) <= options_.teleop_deadzone;
}

bool DeadmanMux::policyFresh(double t) const {
  return have_policy_ && t - last_policy_t_ <= options_.policy_timeout;
}

std::string DeadmanMux::inhibitProblem(double t) const {
  if (!options_.use_inhibit) return {};
  if (!have_inhibit_) return "no message on the stop input yet";
  if (t - last_inhibit_t_ > options_.inhibit_timeout)
    return format("stop input timeout (%.3f s > %.3f s)", t - last_inhibit_t_, options_.inhibit_timeout);
  if (inhibit_active_) return inhibit_what_.empty() ? std::string("stop input active") : inhibit_what_;
  return {};
}

void DeadmanMux::handlePress(Latch& latch, bool held, bool needs_policy, double t, const char* name) {
  if (!held) {
    if (latch.armed) disarm(latch, format("%s released", name));
    latch.released_seen = true;
    return;
  }
  if (latch.armed || !latch.released_seen) return;
  // A new press. It is consumed whether or not it arms: a press refused now never arms later.
  latch.released_seen = false;
  if (!stickNeutral()) {
    if (needs_policy) reason_ = format("press of %s ignored: stick not neutral", name);
    return;
  }
  if (needs_policy && !policyFresh(t)) {
    reason_ = format("press of %s ignored: no fresh policy command (release and press again)", name);
    return;
  }
  if (needs_policy) {
    const std::string blocked = inhibitProblem(t);
    if (!blocked.empty()) {
      reason_ = format("press of %s ignored: %s (release and press again)", name, blocked.c_str());
      return;
    }
  }
  latch.armed = true;
}

bool DeadmanMux::onJoy(double t, const JoyInput& joy) {
  const bool was_policy = policy_.armed, was_teleop = teleop_.armed;
  auto disarmed = [&] { return (was_policy && !policy_.armed) || (was_teleop && !teleop_.armed); };
  if (!checkClock(t)) return disarmed();
  const std::string problem = joyProblem(joy);
  have_joy_ = true;
  last_joy_t_ = t;
  if (!problem.empty()) {
    joy_valid_ = false;
    disarmAll("invalid Joy: " + problem);
    return disarmed();
  }
  joy_valid_ = true;
  last_joy_ = joy;
  const bool enable_held = joy.buttons[static_cast<size_t>(options_.enable_button)] != 0;
  handlePress(policy_, enable_held, true, t, "enable button");
  if (options_.teleop_enable_button >= 0) {
    const bool teleop_held = joy.buttons[static_cast<size_t>(options_.teleop_enable_button)] != 0;
    handlePress(teleop_, teleop_held, false, t, "teleop button");
  }
  if (policy_.armed && !stickNeutral()) disarm(policy_, "joystick stick moved: teleop pre-empts the policy");
  return disarmed();
}

bool DeadmanMux::onJoyLost(double t, const std::string& why) {
  const bool was_armed = anyArmed();
  if (!checkClock(t)) return was_armed;
  disarmAll("joystick lost: " + why);
  joy_valid_ = false;
  have_joy_ = false;  // no Joy timeout to report: the loss is the reason
  return was_armed;
}

void DeadmanMux::onInhibit(double t, bool active, const std::string& what) {
  if (!checkClock(t)) return;
  have_inhibit_ = true;
  inhibit_active_ = active;
  last_inhibit_t_ = t;
  inhibit_what_ = what;
}

bool DeadmanMux::onPolicy(double t, const Twist2D& cmd) {
  const bool was_armed = anyArmed();
  if (!checkClock(t)) return was_armed && !anyArmed();
  if (!cmd.isFinite()) {
    const bool was_policy = policy_.armed;
    disarm(policy_, "non-finite policy command");
    reason_ = "disarmed: non-finite policy command";
    return was_policy;
  }
  have_policy_ = true;
  last_policy_ = cmd;
  last_policy_t_ = t;
  return false;
}

MuxOutput DeadmanMux::update(double t) {
  MuxOutput out;
  if (!checkClock(t)) {
    out.reason = reason_;
    return out;
  }
  out.joy_age = have_joy_ ? t - last_joy_t_ : std::numeric_limits<double>::quiet_NaN();
  out.policy_age = have_policy_ ? t - last_policy_t_ : std::numeric_limits<double>::quiet_NaN();

  if (have_joy_ && out.joy_age > options_.joy_timeout) {
    disarmAll(format("joystick timeout (no Joy for %.3f s > %.3f s)", out.joy_age, options_.joy_timeout));
    joy_valid_ = false;
  }
  if (policy_.armed && !policyFresh(t)) {
    disarm(policy_, have_policy_ ? format("policy command timeout (%.3f s > %.3f s)", out.policy_age,
                                          options_.policy_timeout)
                                 : std::string("no policy command"));
  }
  if (policy_.armed) {
    const std::string blocked = inhibitProblem(t);
    if (!blocked.empty()) disarm(policy_, blocked);
  }
  out.enable_held = joy_valid_ && last_joy_.buttons[static_cast<size_t>(options_.enable_button)] != 0;

  Twist2D target;
  if (zero_pending_) {
    // Every disarm is followed by at least one zero cycle, even if a new press re-armed within the same cycle.
    zero_pending_ = false;
    out.reason = reason_;
  } else if (teleop_.armed && !stickNeutral()) {
    out.source = MuxSource::kTeleop;
    target.linear = options_.teleop_scale_linear * last_joy_.axes[static_cast<size_t>(options_.teleop_axis_linear)];
    target.angular =
        options_.teleop_scale_angular * last_joy_.axes[static_cast<size_t>(options_.teleop_axis_angular)];
    out.reason = "teleop";
  } else if (policy_.armed) {
    out.source = MuxSource::kPolicy;
    target = last_policy_;
    out.reason = "forwarding policy";
  } else {
    out.reason = reason_;
  }
  out.armed = policy_.armed;

  if (out.source == MuxSource::kNone) {
    // Disarmed: an exact zero now, no deceleration ramp, and the next ramp starts from rest.
    last_output_ = Twist2D{};
  } else {
    const double nominal = 1.0 / options_.rate;
    const double dt = have_output_ ? std::clamp(t - last_output_t_, 0.0, 2.0 * nominal) : nominal;
    const double linear = rateLimitAxis(target.linear, last_output_.linear, dt, linear_limits_);
    last_output_.linear =
        applyActuationThreshold(linear, clampAxis(target.linear, linear_limits_), options_.actuation_threshold);
    last_output_.angular = rateLimitAxis(target.angular, last_output_.angular, dt, angular_limits_);
  }
  have_output_ = true;
  last_output_t_ = t;
  out.cmd = last_output_;
  return out;
}

}  // namespace uni_nav
