// Velocity commands and the limits applied to them. ROS-free.
#pragma once

#include <string>

namespace uni_nav {

/// A planar velocity command in the robot base frame (REP-103): linear.x in m/s, angular.z in rad/s.
struct Twist2D {
  double linear = 0.0;
  double angular = 0.0;

  bool isZero() const { return linear == 0.0 && angular == 0.0; }
  bool isFinite() const;
};

/// Limits of one velocity axis. All values are magnitudes (>= 0).
struct AxisLimits {
  double max_positive = 0.0;  ///< largest positive value (forward m/s, or left turn rad/s)
  double max_negative = 0.0;  ///< largest magnitude of a negative value (reverse m/s, or right turn rad/s)
  double max_accel = 0.0;     ///< largest increase of |value| per second, within one sign
  double max_decel = 0.0;     ///< largest decrease of |value| per second (toward zero)
};

/// Clamps `target` into [-max_negative, max_positive]. A non-finite target gives 0.
double clampAxis(double target, const AxisLimits& limits);

/// One step of a rate-limited axis: clamps `target`, then moves from `previous` toward it by at most
/// max_accel*dt (when |value| grows in the same direction) or max_decel*dt (toward zero). A change of sign first
/// stops at zero. dt <= 0 (or non-finite) allows no change; `previous` outside the caps is brought inside them.
double rateLimitAxis(double target, double previous, double dt, const AxisLimits& limits);

/// Applies a platform actuation threshold (dead band) to the output of a rate-limited axis. A value at or above the
/// threshold passes. A value inside the dead band becomes an explicit zero, except while ramping up toward a target
/// beyond the threshold, where it becomes +-threshold (the platform would not move in between, and a ramp that is
/// zeroed every cycle would never leave rest). A deceleration ramp therefore runs down to the threshold, then stops.
/// threshold <= 0 disables it.
double applyActuationThreshold(double limited, double target, double threshold);

}  // namespace uni_nav
