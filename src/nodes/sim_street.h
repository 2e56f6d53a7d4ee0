// The synthetic street as sim_chair_node's ground (docs/closed-loop-simulation.md): uni_nav_synth's StreetScene
// as a Terrain, and the street as rviz markers. A separate unit so that the chair-side build (-DUNI_NAV_CHAIR_SIDE=ON,
// without OpenCV and uni_nav_synth) links sim_chair_node with sim_street_none.cpp instead: flat ground only.
#pragma once

#include <ros/time.h>
#include <visualization_msgs/MarkerArray.h>

#include <memory>
#include <string>

#include "uni_nav/terrain.h"

namespace uni_nav {

class SimStreet {
 public:
  virtual ~SimStreet() = default;
  /// The street of uni_synth's `seed`, laid out over `length` m along x; nullptr with *why when this build has none.
  static std::unique_ptr<SimStreet> create(int seed, double length, std::string* why);

  virtual const Terrain& terrain() const = 0;
  virtual double curbHeight() const = 0;  ///< m, the street's uncut curbs
  /// The street within `radius` m (in x) of x0 as markers in `frame` (latched by the node): one box per primitive of
  /// the renderer's scene, the curb-cut ramps as their sloped top surface, the road as a plane; colours by material.
  virtual visualization_msgs::MarkerArray markers(double x0, double radius, const std::string& frame,
                                                  const ros::Time& stamp) const = 0;
};

}  // namespace uni_nav
