// What a simulated chair drives on: the height of the surface under a point of the odometry frame and whether it is
// drivable, and the traversability check of the chair's wheels over it. ROS-free; the synthetic street implements
// Terrain (uni_nav/synth/street_terrain.h), ChairSimulator uses it (uni_nav/chair_simulator.h).
//
// A wheelchair's wheels roll over ramps (a curb cut's 1:12 slope) but not over a step: a wheel whose contact height
// changes by more than max_step_height between two integration steps went over an edge (an uncut curb, the side of a
// curb cut), a wheel on a staircase or inside an obstacle (a building, a post) cannot be there. Each is a terrain
// event: the trial has failed, and the chair stops there.
#pragma once

#include <string>
#include <vector>

namespace uni_nav {

enum class SurfaceKind {
  kGround,    ///< drivable surface (sidewalk, ramp, road)
  kStairs,    ///< a staircase
  kObstacle,  ///< a building, a post: nothing drives there
};
const char* surfaceKindName(SurfaceKind kind);

struct SurfacePoint {
  double z = 0.0;  ///< height of the surface (m, odometry frame)
  SurfaceKind kind = SurfaceKind::kGround;
  std::string feature;  ///< what is there, for the event text ("sidewalk", "road", "curb cut", "staircase of block 0")
};

/// The ground of the simulated world, in the chair's odometry frame (REP-105: z up).
class Terrain {
 public:
  virtual ~Terrain() = default;
  virtual SurfacePoint at(double x, double y) const = 0;
};

/// A wheel's contact point in the base frame (x forward, y left; m).
struct ContactPoint {
  std::string name;
  double x = 0.0, y = 0.0;
};

/// The wheels of urdf/wheelchair.urdf: mid-wheel drive at x = 0, casters 0.40 m ahead and 0.47 m behind.
std::vector<ContactPoint> wheelchairContacts();

struct TraversabilityOptions {
  std::vector<ContactPoint> contacts = wheelchairContacts();
  /// m: the largest change of a wheel's contact height within one integration step that is still rolling (a curb
  /// cut's lip); an uncut curb is a step of 0.12-0.15 m. > 0.
  double max_step_height = 0.04;

  /// Empty if valid; otherwise one message per problem, naming the parameter (~name).
  std::vector<std::string> validate() const;
};

/// Something the chair cannot drive over happened (one per trial: the chair stops there).
struct TerrainEvent {
  double t = 0.0;            ///< when (s, the simulator's clock)
  std::string kind;          ///< "uncut_curb" (a step), "staircase", "obstacle"
  std::string contact;       ///< which wheel
  double x = 0.0, y = 0.0;   ///< the wheel's contact point (odometry frame, m)
  double step_height = 0.0;  ///< m, signed (negative: down) for "uncut_curb"; 0 otherwise
  double chair_x = 0.0, chair_y = 0.0, chair_yaw = 0.0;  ///< the chair's pose there
  std::string detail;        ///< the whole story in words
};

/// The base's attitude on the surface: a least-squares plane z = a + b x + c y through the wheels' contact heights
/// (base-frame x, y). z = a (base_link is on the ground below the base origin, REP-105), pitch = -atan(b) (nose down
/// when the ground falls ahead), roll = asin(c / sqrt(1 + b^2 + c^2)) (left side up when the ground rises to the
/// left): the base's z axis is the plane's normal. Fewer than three contacts, or collinear ones: level at their mean.
struct BaseAttitude {
  double z = 0.0, roll = 0.0, pitch = 0.0;
};
BaseAttitude fitBaseAttitude(const std::vector<ContactPoint>& contacts, const std::vector<double>& heights);

}  // namespace uni_nav
