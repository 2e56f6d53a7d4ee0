// The synthetic street (scene.h) as the ground of a simulated chair (uni_nav/terrain.h): the walkable surface's height
// (sidewalk, curb-cut ramps, road), the staircases and the obstacles (buildings, lamp posts). The street's world frame
// is the chair's odometry frame. ROS-free.
#pragma once

#include "uni_nav/synth/scene.h"
#include "uni_nav/terrain.h"

namespace uni_nav {
namespace synth {

class StreetTerrain : public Terrain {
 public:
  /// `scene` is not owned and must outlive this.
  explicit StreetTerrain(const StreetScene& scene) : scene_(scene) {}

  /// Height: StreetScene::groundHeight, except on a staircase (the top of the step there). Kind: stairs inside a
  /// staircase's footprint, obstacle inside a building's or a lamp post's, ground elsewhere. feature: "sidewalk",
  /// "curb cut (block k)", "road", "far sidewalk", "staircase (block k, step i of n)", "building (block k)",
  /// "lamp post (block k)".
  SurfacePoint at(double x, double y) const override;

 private:
  const StreetScene& scene_;
};

}  // namespace synth
}  // namespace uni_nav
