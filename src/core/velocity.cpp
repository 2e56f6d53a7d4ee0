#include "uni_nav/velocity.h"

#include <algorithm>
#include <cmath>

namespace uni_nav {

bool Twist2D::isFinite() const { return std::isfinite(linear) && std::isfinite(angular); }

double clampAxis(double target, const AxisLimits& limits) {
  if (!std::isfinite(target)) return 0.0;
  return std::clamp(target, -limits.max_negative, limits.max_positive);
}

double rateLimitAxis(double target, double previous, double dt, const AxisLimits& limits) {
  target = clampAxis(target, limits);
  previous = clampAxis(previous, limits);
  if (!(dt > 0.0) || !std::isfinite(dt)) return previous;
  const bool same_direction = (target >= 0.0) == (previous >= 0.0) || previous == 0.0;
  if (!same_direction) {
    // Reversal: decelerate toward zero first; never overshoot through zero within one step.
    const double step = limits.max_decel * dt;
    if (std::abs(previous) <= step) return 0.0;
    return previous > 0.0 ? previous - step : previous + step;
  }
  const double delta = target - previous;
  const bool growing = std::abs(target) > std::abs(previous);
  const double step = (growing ? limits.max_accel : limits.max_decel) * dt;
  if (std::abs(delta) <= step) return target;
  return previous + (delta > 0.0 ? step : -step);
}

double applyActuationThreshold(double limited, double target, double threshold) {
  if (!(threshold > 0.0)) return limited;
  if (std::abs(limited) >= threshold) return limited;
  // `limited` is inside the dead band. Ramping up toward a target beyond it: emit the smallest command that moves the
  // platform. Otherwise (target inside the dead band, or decelerating before a reversal): an explicit zero.
  const bool ramping_up = std::abs(target) >= threshold && (limited == 0.0 || (limited > 0.0) == (target > 0.0));
  if (ramping_up) return target > 0.0 ? threshold : -threshold;
  return 0.0;
}

}  // namespace uni_nav
