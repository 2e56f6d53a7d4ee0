// Waypoint-to-Twist controller: turns a policy's predicted waypoints (base frame, metres) into velocity commands at a
// fixed control rate, decoupled from the ~4 Hz policy. ROS-free; time is passed in.
//
// The speed follows the predicted motion: the tracked waypoint's distance over its time horizon
// ((track_index + 1) * waypoint_period), so a prediction of standing still stops the chair. The result is capped,
// rate-limited and passed through the platform's actuation threshold (a command below it would not move the chair, so
// it becomes an explicit zero). Stale waypoints (by arrival time or by header stamp), reached_goal, invalid input:
// zero, with the reason.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "uni_nav/velocity.h"

namespace uni_nav {

enum class ControllerMode {
  kGeometric,  ///< pure pursuit on atan2 geometry, rotate in place above a heading error threshold
  kReference,  ///< the visualnav-transformer pd_controller law, for A/B comparison with published results
};
const char* toString(ControllerMode mode);
/// Parses "geometric" / "reference"; false on anything else.
bool parseControllerMode(const std::string& text, ControllerMode* mode);

/// Options of the controller; every field is the ROS private parameter of the same name (~name).
struct WaypointControllerOptions {
  double rate = 20.0;                      ///< control rate (Hz), > 0
  ControllerMode mode = ControllerMode::kGeometric;  ///< ~mode: "geometric" or "reference"
  double waypoint_period = 0.25;           ///< s between consecutive predicted waypoints (the 4 Hz training rate), > 0
  double max_linear_speed = 0.30;          ///< m/s, > 0
  double actuation_threshold = 0.05;       ///< m/s, in [0, max_linear_speed]
  double max_angular_speed = 0.6;          ///< rad/s, > 0
  double rotate_in_place_threshold = 0.785;  ///< rad, heading error above which the chair turns on the spot, (0, pi]
  double rotate_gain = 1.5;                ///< rad/s per rad of heading error when turning on the spot, > 0
  double max_linear_accel = 0.5;           ///< m/s^2, > 0
  double max_linear_decel = 1.0;           ///< m/s^2, > 0
  double max_angular_accel = 2.0;          ///< rad/s^2, > 0
  double max_angular_decel = 3.0;          ///< rad/s^2, > 0
  bool allow_reverse = false;              ///< drive backwards toward waypoints behind (geometric mode only)
  double waypoint_timeout = 1.0;           ///< s; by arrival time and by header stamp, > 0
  double reference_dt = 0.25;              ///< DT of the reference law (s), > 0

  std::vector<std::string> validate() const;
};

/// A waypoint in the base frame. has_yaw is false when the model predicts no heading.
struct Waypoint2D {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  bool has_yaw = false;
};

/// The content of a uni_nav/Waypoints message, already in the base frame.
struct WaypointsInput {
  double stamp = 0.0;  ///< capture time of the observation (s, same clock as the control time)
  std::vector<Waypoint2D> poses;
  int track_index = 0;
  bool reached_goal = false;
};

/// The control law's view of one tracked waypoint, before rate limits.
struct ControlLawResult {
  Twist2D cmd;
  double speed_demand = std::numeric_limits<double>::quiet_NaN();  ///< m/s the prediction asks for
  double heading_error = std::numeric_limits<double>::quiet_NaN();
  std::string reason;
};

/// Geometric law on the tracked waypoint (caps and actuation threshold applied, no rate limits).
ControlLawResult geometricLaw(const Waypoint2D& target, int track_index, const WaypointControllerOptions& options);
/// The reference pd_controller law: v = dx/DT, w = atan(dy/dx)/DT (and its special cases), clipped to
/// v in [0, max_linear_speed], |w| <= max_angular_speed; linear below the actuation threshold becomes zero.
ControlLawResult referenceLaw(const Waypoint2D& target, const WaypointControllerOptions& options);

struct ControllerOutput {
  Twist2D cmd;
  bool tracking = false;  ///< a valid waypoint is being tracked (cmd may still be zero: stand-still prediction)
  /// No valid waypoints to act on (none yet, stale, rejected, bad clock): the policy is not delivering. Not set for a
  /// reached goal or a stand-still prediction, which are the policy's decisions.
  bool fault = false;
  std::string reason;
  Waypoint2D target;
  bool has_target = false;
  double speed_demand = std::numeric_limits<double>::quiet_NaN();
  double heading_error = std::numeric_limits<double>::quiet_NaN();
  double arrival_age = std::numeric_limits<double>::quiet_NaN();
  double stamp_age = std::numeric_limits<double>::quiet_NaN();
};

class WaypointController {
 public:
  /// `options` must be valid (validate() empty); throws std::invalid_argument otherwise.
  explicit WaypointController(const WaypointControllerOptions& options);

  /// New waypoints arrived at time t (s). Invalid content is remembered as a fault until valid waypoints arrive.
  void setWaypoints(double t, const WaypointsInput& waypoints);
  /// Waypoints that could not be used (e.g. no transform to the base frame): zero until valid waypoints arrive.
  void rejectWaypoints(double t, const std::string& why);
  /// One control cycle at time t (s).
  ControllerOutput update(double t);

  const WaypointControllerOptions& options() const { return options_; }

 private:
  ControllerOutput stop(ControllerOutput out, const std::string& why);

  WaypointControllerOptions options_;
  AxisLimits linear_limits_;
  AxisLimits angular_limits_;
  bool have_waypoints_ = false;
  WaypointsInput waypoints_;
  double arrival_t_ = 0.0;
  std::string fault_;  ///< why the last waypoints cannot be used; empty if usable
  bool have_output_ = false;
  double last_output_t_ = 0.0;
  Twist2D last_output_;
};

}  // namespace uni_nav
