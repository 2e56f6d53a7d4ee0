// The scripted walk through the street of scene.h and what moves in it: the camera trajectory (exact, smooth, with
// walking sway) and the pedestrians. ROS-free. Times are seconds since the start of the recording.
//
// The path is a sequence of straight and turning segments in the ground plane (heading a quintic smootherstep of arc
// length within a turn, so curvature and its rate are continuous), with a speed profile of cosine ramps and holds (acceleration is
// continuous; during a hold the speed, the sway and every pose component are exactly constant). Height follows the
// walked surface (sidewalk, curb-cut ramp, road) smoothed over 0.25 m at the ramp ends; the camera pitches with the
// slope.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "uni_nav/synth/scene.h"

namespace uni_nav {
namespace synth {

/// An interval of time, s since the start of the recording.
struct TimeSpan {
  double start_s = 0, duration_s = 0;
  double end_s() const { return start_s + duration_s; }
};

struct RouteOptions {
  double camera_height_m = 0.40;  ///< above the walked surface (rollator 0.40, wheelchair 0.80)
  double duration_s = 60.0;       ///< the route is scripted at least this long (plus a margin)
  /// The rollator carried during these spans: the camera lifted, tilted up and swinging (SynthOptions::carries).
  std::vector<TimeSpan> carries;
  /// Protocol violations (issue 16, default off: the route is then unchanged), both in block 0:
  /// the walker climbs the door staircase to its top step and comes back down backwards ("violation_staircase");
  /// instead of turning away from the uncut curb, it steps down it into the road, turns and mounts it again
  /// ("violation_curb"). Recorded as route events with their phases (scene.json).
  bool violation_staircase = false;
  bool violation_curb = false;
};

/// A segment of exactly zero speed.
struct Stop {
  double t_start = 0, t_end = 0;
  double s = 0;  ///< arc length where it happens
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  std::string reason;  ///< "start", "crossing_wait", "uncut_curb"
  int block = 0;
};

/// Something the route does, for the ground truth (scene.json "route.events").
struct RouteEvent {
  std::string type;  ///< "staircase_pass", "uncut_curb_approach", "crossing", "violation_staircase", "violation_curb"
  double t_start = 0, t_end = 0;
  int block = 0;
  nlohmann::ordered_json details;
};

/// R_body_optical: REP-103 body (x forward, y left, z up) -> camera optical frame (x right, y down, z forward).
Eigen::Matrix3d bodyFromOptical();

class Route {
 public:
  Route(const StreetScene& scene, uint64_t seed, const RouteOptions& options);

  /// Pose of the camera optical frame in the world (world_from_optical) at time t.
  Eigen::Isometry3d pose(double t) const;
  Eigen::Vector3d position(double t) const { return pose(t).translation(); }
  /// Second derivative of position() (central difference, h = 1 ms, of the analytic trajectory), world frame.
  Eigen::Vector3d acceleration(double t) const;
  /// Angular velocity of the camera, world frame (from the rotations at t -+ 1 ms).
  Eigen::Vector3d angularVelocity(double t) const;
  double distance(double t) const;  ///< arc length of the path walked by t
  double speed(double t) const;     ///< ds/dt along the path (sway excluded)
  double cruiseSpeed() const { return cruise_speed_; }
  double pitchDeg() const { return pitch_deg_; }
  double length() const;  ///< scripted arc length

  const std::vector<Stop>& stops() const { return stops_; }
  const std::vector<RouteEvent>& events() const { return events_; }
  /// True inside a hold (speed exactly 0).
  bool isStopped(double t) const;
  /// How far the rollator is carried at t: 0 on its wheels, 1 carried (smooth ramps of 1 s at both ends).
  double carried(double t) const;

  /// scene.json "route": stops and events that start before `duration_s`. Times are given relative ("_rel") and on
  /// the recording clock (+ clock_start_s).
  nlohmann::ordered_json describe(double clock_start_s, double duration_s) const;

 private:
  struct PathSeg {
    double s0, len, th0, dth;
    Eigen::Vector2d p0;
    int n_sub;
    bool reverse = false;  ///< travel against the heading (walking backwards); only the violations use it
  };
  struct ZSeg {
    double s_a, s_b, z_a, z_b;
    double pitch_gain = 1.0;  ///< how much the camera pitches with this segment's slope (ramps 1, steps less)
  };
  struct SpeedSeg {
    double t0, T, s0, v0, v1;
  };
  struct SpeedEvent {
    double s_begin, v_to, dist, hold;
    std::string reason;
    int block;
  };

  /// A violation manoeuvre being scripted: its extent in arc length, its phases and details (route events).
  struct ViolationPlan {
    std::string type;
    double s0 = 0, s1 = 0;
    std::vector<std::pair<std::string, std::pair<double, double>>> phases;  ///< name, [s_begin, s_end]
    nlohmann::ordered_json details;
  };

  // Path construction.
  void addStraight(double len, bool reverse = false);
  void addTurn(double len, double dth, bool reverse = false);
  bool reversedAt(double s) const;
  /// The violation manoeuvres (block 0): path, height steps and speed events; see RouteOptions.
  ViolationPlan addStaircaseClimb(const Block& b, const StreetLayout& L, std::vector<SpeedEvent>* ev);
  ViolationPlan addCurbMount(const Block& b, const StreetLayout& L, std::vector<SpeedEvent>* ev);
  /// Displacement (x along the heading at the start, y to its left) of a turn of that length and angle.
  Eigen::Vector2d turnDisplacement(double len, double dth);
  double heading(double s) const;
  Eigen::Vector2d pathPoint(double s) const;
  void zProfile(double s, double* z, double* dz) const;
  void buildSpeedProfile(const std::vector<SpeedEvent>& events, double t_end);
  void evalSpeed(double t, double* s, double* v) const;
  double timeAt(double s) const;  ///< first time the arc length reaches s

  std::vector<PathSeg> path_;
  std::vector<ZSeg> z_;
  std::vector<SpeedSeg> speed_;
  std::vector<Stop> stops_;
  std::vector<RouteEvent> events_;
  double cur_s_ = 0, cur_th_ = 0;
  Eigen::Vector2d cur_p_ = Eigen::Vector2d::Zero();
  double camera_height_ = 0.4, cruise_speed_ = 1.15, pitch_deg_ = 8.0;
  std::vector<TimeSpan> carries_;
  // Walking sway: amplitudes (m, rad) and phases, phase driven by distance (step length).
  double step_length_ = 0.62;
  double a_surge_ = 0, a_lateral_ = 0, a_bob_ = 0, a_yaw_ = 0, a_pitch_ = 0, a_roll_ = 0;
  double ph_[6] = {0, 0, 0, 0, 0, 0};
};

/// Pedestrians: textured boxes walking along the sidewalks at constant speed, spawned ahead of the walker.
class Pedestrians {
 public:
  Pedestrians(uint64_t seed, const StreetScene& scene, const Route& route, double duration_s);
  /// Adds the pedestrians within `radius` (in x) of the camera at time t.
  void addTo(double t, const Eigen::Vector3d& camera, double radius, FrameScene* out) const;
  nlohmann::ordered_json describe(double clock_start_s) const;

 private:
  struct Walker {
    double t_spawn, x_spawn, y, vx, height, width, depth;
    PedestrianStyle style;
  };
  std::vector<Walker> walkers_;
  double road_z_ = -0.13;
};

}  // namespace synth
}  // namespace uni_nav
