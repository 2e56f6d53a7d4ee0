// The synthetic street as sim_chair_node's ground (sim_street.h), on uni_nav_synth.
#include "sim_street.h"

#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/synth/view.h"

namespace uni_nav {
namespace {

class SynthStreet : public SimStreet {
 public:
  SynthStreet(uint64_t seed, double length) : scene_(seed, length), terrain_(scene_) {}
  const Terrain& terrain() const override { return terrain_; }
  double curbHeight() const override { return scene_.layout().curb_height; }
  visualization_msgs::MarkerArray markers(double x0, double radius, const std::string& frame,
                                          const ros::Time& stamp) const override {
    synth::FrameScene fs;
    scene_.frame(Eigen::Vector3d(x0, 0.0, 0.0), radius, &fs);
    visualization_msgs::MarkerArray array;
        auto base = [&](const std::string& ns, int id, int type) {
      visualization_msgs::Marker m;
      m.header.frame_id = frame;
      m.header.stamp = stamp;
      m.ns = ns;
      m.id = id;
      m.type = type;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.orientation.w = 1.0;
      m.frame_locked = true;
      return m;
    };
    auto colour = [](visualization_msgs::Marker* m, double r, double g, double b, double a) {
      m->color.r = static_cast<float>(r);
      m->color.g = static_cast<float>(g);
      m->color.b = static_cast<float>(b);
      m->color.a = static_cast<float>(a);
    };
    {
      visualization_msgs::Marker road = base("road", 0, visualization_msgs::Marker::CUBE);
      road.pose.position.x = x0;
      road.pose.position.z = fs.layout.road_z() - 0.005;
      road.scale.x = 2.0 * radius;
      road.scale.y = 2.0 * fs.layout.far_y;
      road.scale.z = 0.01;
      colour(&road, 0.22, 0.22, 0.24, 1.0);
      array.markers.push_back(road);
    }
    int id = 0;
    for (const synth::Primitive& p : fs.primitives) {
      const std::string ns = synth::materialName(p.material);
      if (p.has_plane) {  // a ramp: its top surface z = (d - n.x x - n.y y) / n.z
        visualization_msgs::Marker m = base(ns, id++, visualization_msgs::Marker::TRIANGLE_LIST);
        m.scale.x = m.scale.y = m.scale.z = 1.0;
        auto corner = [&](double x, double y) {
          geometry_msgs::Point pt;
          pt.x = x;
          pt.y = y;
          pt.z = (p.plane_d - p.plane_n.x() * x - p.plane_n.y() * y) / p.plane_n.z() + 0.005;
          return pt;
        };
        const auto a = corner(p.lo.x(), p.lo.y()), b = corner(p.hi.x(), p.lo.y()), c = corner(p.hi.x(), p.hi.y()),
                   d = corner(p.lo.x(), p.hi.y());
        m.points = {a, b, c, a, c, d};
        colour(&m, 0.85, 0.75, 0.2, 1.0);
        array.markers.push_back(m);
        continue;
      }
      visualization_msgs::Marker m = base(ns, id++, visualization_msgs::Marker::CUBE);
      m.pose.position.x = 0.5 * (p.lo.x() + p.hi.x());
      m.pose.position.y = 0.5 * (p.lo.y() + p.hi.y());
      m.pose.position.z = 0.5 * (p.lo.z() + p.hi.z());
      m.scale.x = p.hi.x() - p.lo.x();
      m.scale.y = p.hi.y() - p.lo.y();
      m.scale.z = p.hi.z() - p.lo.z();
      switch (p.material) {
        case synth::Material::kSidewalk: colour(&m, 0.62, 0.62, 0.60, 1.0); break;
        case synth::Material::kCurb: colour(&m, 0.85, 0.85, 0.85, 1.0); break;
        case synth::Material::kStairs: colour(&m, 0.9, 0.35, 0.1, 1.0); break;
        case synth::Material::kPole: colour(&m, 0.15, 0.15, 0.15, 1.0); break;
        case synth::Material::kFacade: colour(&m, 0.55, 0.45, 0.40, 0.35); break;
        default: colour(&m, 0.5, 0.5, 0.5, 1.0); break;
      }
      array.markers.push_back(m);
    }
    for (const synth::CrossStreet& cs : fs.cross_streets) {  // the zebra crossings
      for (double y0 : cs.crosswalk.stripe_y0) {
        visualization_msgs::Marker m = base("crosswalk", id++, visualization_msgs::Marker::CUBE);
        m.pose.position.x = 0.5 * (cs.crosswalk.x0 + cs.crosswalk.x1);
        m.pose.position.y = y0 + 0.5 * cs.crosswalk.stripe_width;
        m.pose.position.z = cs.crosswalk.z + 0.003;
        m.scale.x = cs.crosswalk.x1 - cs.crosswalk.x0;
        m.scale.y = cs.crosswalk.stripe_width;
        m.scale.z = 0.006;
        colour(&m, 0.95, 0.95, 0.95, 1.0);
        array.markers.push_back(m);
      }
    }
    return array;
  }

 private:
  synth::StreetScene scene_;
  synth::StreetTerrain terrain_;
};

}  // namespace

std::unique_ptr<SimStreet> SimStreet::create(int seed, double length, std::string* why) {
  if (seed < 0) {
    *why = "no street seed";
    return nullptr;
  }
  return std::make_unique<SynthStreet>(static_cast<uint64_t>(seed), length);
}

}  // namespace uni_nav
