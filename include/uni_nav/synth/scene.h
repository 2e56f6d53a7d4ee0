// The synthetic street: a periodic urban layout along the world x axis, deterministic for a seed, made of analytic
// primitives (axis-aligned boxes, one of them cut by a sloped plane for each curb-cut ramp) that the ray caster in
// render.h draws. ROS-free.
//
// World frame (REP-103): x forward along the route start, y left, z up, metres; z = 0 is the sidewalk surface; the
// origin is the ground point below the camera at the start of the recording.
//
//   y
//   ^      buildings (facades at y = facade_y, windows, a door above each staircase)
//   |  ..........................................................   staircases protrude from the facade
//   |  sidewalk (paving)                  walker's lane y = 0      curb cut (ramp) at each crossing, y in [cut_y0,
//   |  curb stone (uncut, curb_height high) at y = curb_y           cut_y1]; zebra crosswalk over the cross street
//   |  main road (asphalt, z = -curb_height)
//   |  far sidewalk and buildings
//   +---------------------------------------------------------------> x
//   block k: near sidewalk x in [x_start, x_end]; cross street (road) x in [x_end, x_end + cross_width]
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace uni_nav {
namespace synth {

enum class Material : uint8_t {
  kRoad,        ///< asphalt; crosswalk stripes, stop lines and lane markings by position
  kSidewalk,    ///< paving slabs (top), concrete (sides)
  kCurb,        ///< granite curb stones
  kRamp,        ///< curb-cut ramp: concrete with a yellow tactile warning strip at its foot
  kFacade,      ///< building walls with windows; style = index into FrameScene::buildings
  kStairs,      ///< concrete steps with a contrasting nosing
  kPole,        ///< lamp posts
  kPedestrian,  ///< clothes and skin by height; style = index into FrameScene::pedestrians
};
const char* materialName(Material m);

/// An axis-aligned box, optionally cut by the half-space plane_n . p <= plane_d (plane_n: unit, outward).
struct Primitive {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  Eigen::Vector3d hi = Eigen::Vector3d::Zero();
  bool has_plane = false;
  Eigen::Vector3d plane_n = Eigen::Vector3d::UnitZ();
  double plane_d = 0.0;
  Material material = Material::kSidewalk;
  int32_t style = -1;
};

struct BuildingStyle {
  double colour[3] = {0.6, 0.6, 0.6};  ///< RGB albedo, 0..1
  bool brick = false;
  double floor_height = 3.2;
  double window_width = 1.2, window_height = 1.5, window_spacing = 2.6, sill_height = 0.9;
  bool shopfront = false;  ///< large ground-floor windows
  bool has_door = false;
  double door_x0 = 0, door_x1 = 0, door_z0 = 0, door_z1 = 0;  ///< on the street face (x range, z range)
  double u_origin = 0;  ///< facade coordinate origin (x of the building's start)
  uint32_t seed = 0;
};

struct Building {
  Eigen::Vector3d lo, hi;
  BuildingStyle style;
};

struct Staircase {
  double x0 = 0, x1 = 0;          ///< width along the facade
  double y_front = 0, y_back = 0;  ///< y_front: foot of the bottom step (towards the street); y_back: the facade
  int steps = 3;
  double rise = 0.16, tread = 0.30;  ///< metres per step
  double z_base = 0.0;               ///< the sidewalk surface
};

/// A curb-cut ramp: the sidewalk descends from z_top to z_bottom (the road) over x in [x0, x1], y in [y0, y1].
struct CurbCut {
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  double z_top = 0, z_bottom = 0;
  bool descends_towards_positive_x = true;  ///< true: the foot (road side) is at x1
  double warning_strip = 0.6;               ///< tactile strip length at the foot
  double slope() const { return (z_top - z_bottom) / (x1 - x0); }
};

struct Block {
  int index = 0;
  double x_start = 0, x_end = 0;  ///< near sidewalk between the curb lines of the cross streets
  double cross_width = 8.0;       ///< the cross street after this block: road x in [x_end, x_end + cross_width]
  std::vector<Building> buildings;
  bool has_staircase = false;
  Staircase staircase;
  CurbCut cut_start, cut_end;  ///< ramps up from the previous crossing and down to the next one
  std::vector<Eigen::Vector2d> lamp_posts;
  // What the route does here (drawn with the block, used by route.h).
  bool curb_approach = false;  ///< walk up to the uncut curb, pause, turn away
  double approach_x = 0;       ///< x where the approach manoeuvre starts
  double approach_clearance = 0.5;  ///< closest distance of the camera (ground projection) to the curb edge
  double approach_pause_s = 1.5;
  bool crossing_wait = false;  ///< stop at the top of the end ramp before crossing
  double wait_s = 0;
};

/// Crosswalk of a cross street: continental stripes parallel to the walking direction.
struct Crosswalk {
  double x0 = 0, x1 = 0;            ///< stripe extent along x
  std::vector<double> stripe_y0;    ///< each stripe covers y in [y0, y0 + stripe_width]
  double stripe_width = 0.4;
  double z = 0;                     ///< road surface height
};

struct CrossStreet {
  double x0 = 0, x1 = 0;  ///< road between the curbs
  Crosswalk crosswalk;
};

/// Fixed dimensions of the street (seeded where noted).
struct StreetLayout {
  double curb_height = 0.13;  ///< seeded in [0.12, 0.15]: the uncut curb is a step of this height
  double curb_y = -2.0;       ///< near curb edge (road side), y
  double curb_width = 0.15;   ///< curb stone width
  double facade_y = 2.5;      ///< near facades
  double road_width = 8.0;    ///< main road
  double far_sidewalk_width = 4.0;
  double corner_setback = 2.5;  ///< buildings start this far from the cross-street curb
  double far_y = 60.0;          ///< cross streets are closed by buildings at |y| = far_y
  double cut_y0 = -1.0, cut_y1 = 1.0;  ///< curb cuts (y range)
  double ramp_length = 1.6;           ///< 1:12 slope
  double lane_y = 0.0;                ///< the walker's lane
  double road_z() const { return -curb_height; }
  double far_curb_y() const { return curb_y - road_width; }
  double far_facade_y() const { return far_curb_y() - far_sidewalk_width; }
};

struct Sun {
  Eigen::Vector3d direction = Eigen::Vector3d(0.3, 0.5, 0.8).normalized();  ///< towards the sun, unit
  double elevation_deg = 45, azimuth_deg = 60;
};

struct PedestrianStyle {
  double shirt[3] = {0.2, 0.3, 0.6}, trousers[3] = {0.2, 0.2, 0.25}, skin[3] = {0.8, 0.6, 0.5};
  double ground_z = 0.0, height = 1.75;
};

/// What one frame is rendered from: the primitives near the camera and what their materials refer to.
struct FrameScene {
  std::vector<Primitive> primitives;
  std::vector<BuildingStyle> buildings;
  std::vector<PedestrianStyle> pedestrians;
  std::vector<CrossStreet> cross_streets;  ///< sorted by x
  StreetLayout layout;
  Sun sun;
  double max_distance = 260.0;  ///< primitives beyond this are left out; haze hides the cut

  void clear();
};

/// The street, deterministic for a seed: blocks -1 .. n, laid out until `length_m` past the start is covered.
class StreetScene {
 public:
  StreetScene(uint64_t seed, double length_m);

  const StreetLayout& layout() const { return layout_; }
  const Sun& sun() const { return sun_; }
  const std::vector<Block>& blocks() const { return blocks_; }  ///< blocks()[0] is block -1
  /// The block whose [x_start, x_end + cross_width) contains x (the first or last one outside the laid-out range).
  const Block& blockAt(double x) const;
  CrossStreet crossStreet(const Block& block) const;

  /// Height of the walkable surface (sidewalk, ramp or road; not stairs) at (x, y).
  double groundHeight(double x, double y) const;

  /// Static primitives within `radius` (in x) of `camera`, with their styles, into *out (cleared first).
  void frame(const Eigen::Vector3d& camera, double radius, FrameScene* out) const;

  /// Ground-truth description of blocks overlapping [x_min, x_max] (scene.json "street").
  nlohmann::ordered_json describe(double x_min, double x_max) const;

 private:
  void addBlockPrimitives(const Block& b, FrameScene* out) const;

  uint64_t seed_;
  StreetLayout layout_;
  Sun sun_;
  std::vector<Block> blocks_;
};

}  // namespace synth
}  // namespace uni_nav
