// Kinematic model of a powered wheelchair for closed-loop tests and the demo: a unicycle (REP-105 base frame, x
// forward, z up) that follows velocity commands the way a real chair controller does. ROS-free; time is passed in.
//
// The chair's own controller caps each axis, ramps toward the commanded velocity with its own acceleration and
// deceleration limits (a change of direction first stops), ignores commands inside an optional dead band (a joystick
// deflection too small to move the chair) and, when no command has arrived for cmd_timeout seconds, decelerates to a
// stop. The pose is integrated exactly along the arc of each integration step.
//
// Optionally the chair drives on a Terrain (uni_nav/terrain.h; none: flat ground, the default): the base then follows
// the surface (height, pitch and roll from its wheels' contact heights, e.g. down a curb cut), and a wheel going over
// a step higher than max_step_height (an uncut curb), onto a staircase or into an obstacle is a terrain event: the
// chair stops there and ignores further commands until reset().
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/terrain.h"

namespace uni_nav {

/// Options of the simulated chair; every field is the ROS private parameter of the same name (~name) of
/// sim_chair_node. Defaults: a mid-wheel-drive power wheelchair's controller.
struct ChairSimulatorOptions {
  double max_linear_speed = 1.5;    ///< m/s, forward cap of the chair, > 0
  double max_reverse_speed = 0.6;   ///< m/s, reverse cap (magnitude), >= 0 (0: never reverses)
  double max_angular_speed = 1.5;   ///< rad/s, turn cap (both directions), > 0
  double max_linear_accel = 0.8;    ///< m/s^2, increase of |linear|, > 0
  double max_linear_decel = 1.2;    ///< m/s^2, decrease of |linear| (also after a timeout), > 0
  double max_angular_accel = 2.5;   ///< rad/s^2, > 0
  double max_angular_decel = 3.0;   ///< rad/s^2, > 0
  double cmd_timeout = 0.5;         ///< s without a command after which the chair decelerates to zero, > 0
  double linear_dead_band = 0.0;    ///< m/s; |commanded linear| below it is taken as zero, in [0, max_linear_speed)
  double angular_dead_band = 0.0;   ///< rad/s; |commanded angular| below it is taken as zero, in [0, max_angular_speed)
  double max_step = 0.01;           ///< s, longest integration step (longer updates are subdivided), > 0

  /// Empty if valid; otherwise one message per problem, naming the parameter (~name).
  std::vector<std::string> validate() const;
};

/// The chair at one instant: pose in the odometry frame, velocity in the base frame.
struct ChairState {
  double t = 0.0;        ///< time of this state (s); meaningless before the first update
  double x = 0.0;        ///< m, odometry frame
  double y = 0.0;        ///< m
  double yaw = 0.0;      ///< rad, in (-pi, pi]
  double linear = 0.0;   ///< m/s, base frame x
  double angular = 0.0;  ///< rad/s, about base frame z
  double distance = 0.0;  ///< m travelled (path length, either direction) since construction / reset
  double z = 0.0;         ///< m, height of the base on the terrain (0 without one)
  double roll = 0.0;      ///< rad, the base's attitude on the terrain (0 without one)
  double pitch = 0.0;     ///< rad, positive: nose down
  double target_linear = 0.0;   ///< what the chair is ramping toward (after caps, dead band, timeout)
  double target_angular = 0.0;
  bool commanded = false;  ///< a command younger than cmd_timeout is being followed
  bool stopped_by_terrain = false;  ///< a terrain event stopped the chair (event() says which)
  std::string reason;      ///< what the chair is doing, for logs and diagnostics
};

class ChairSimulator {
 public:
  /// `options` must be valid (validate() empty); throws std::invalid_argument otherwise. The chair stands at
  /// (x, y, yaw); its clock starts at the first update() or command().
  explicit ChairSimulator(const ChairSimulatorOptions& options, double x = 0.0, double y = 0.0, double yaw = 0.0);

  /// A velocity command (linear m/s, angular rad/s) received at time `now` (s). The chair follows it from `now`
  /// (motion up to `now` is integrated first). A non-finite value is a stop command (counted in rejected_commands()).
  void command(double now, double linear, double angular);

  /// Integrates up to `now` and returns the state there. A time before the last one (a clock reset, e.g. a looped bag
  /// with use_sim_time) integrates nothing, keeps pose and velocity, restarts the clock at `now` and drops the
  /// command in force (the chair then stops unless commanded again); counted in clock_jumps(). Non-finite `now` is
  /// ignored.
  const ChairState& update(double now);

  /// Puts the chair at rest at (x, y, yaw), forgets the command, the clock and a terrain event; distance starts again
  /// at 0.
  void reset(double x = 0.0, double y = 0.0, double yaw = 0.0);

  /// Drives on `terrain` (not owned: it must outlive the simulator; nullptr: flat ground without events) with the
  /// given wheels. `options` must be valid; throws std::invalid_argument otherwise. The attitude is evaluated at once;
  /// a chair placed with a wheel on a staircase or in an obstacle has that event at once.
  void setTerrain(const Terrain* terrain, const TraversabilityOptions& options = TraversabilityOptions());
  /// The terrain event that stopped the chair, if one happened since construction / reset().
  const std::optional<TerrainEvent>& event() const { return event_; }

  const ChairState& state() const { return state_; }
  const ChairSimulatorOptions& options() const { return options_; }
  uint64_t clock_jumps() const { return clock_jumps_; }
  uint64_t rejected_commands() const { return rejected_commands_; }
  uint64_t commands() const { return commands_; }

 private:
  void advance(double now);
  void step(double dt, double target_linear, double target_angular);
  /// Contact heights and attitude at the current pose; checks for a terrain event against the previous heights
  /// (first: only the surface kinds). Returns true if an event happened.
  bool evaluateTerrain(bool first);

  ChairSimulatorOptions options_;
  ChairState state_;
  bool started_ = false;
  bool have_command_ = false;
  double command_t_ = 0.0;
  double command_linear_ = 0.0;
  double command_angular_ = 0.0;
  uint64_t clock_jumps_ = 0;
  uint64_t rejected_commands_ = 0;
  uint64_t commands_ = 0;
  const Terrain* terrain_ = nullptr;
  TraversabilityOptions traversability_;
  std::vector<double> contact_z_;
  std::vector<SurfacePoint> contact_surface_;
  std::optional<TerrainEvent> event_;
};

}  // namespace uni_nav
