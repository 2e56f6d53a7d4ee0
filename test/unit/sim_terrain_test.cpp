// The simulated chair on a terrain: the base follows the surface, and a wheel over an uncut curb, onto a staircase or
// into an obstacle is an event that stops the chair there; on the real synthetic street (seed 1, the scenarios'):
// stopping before the curb, driving over it, down the curb cut, onto the staircase, into a facade.
#include <gtest/gtest.h>

#include <cmath>

#include "uni_nav/chair_simulator.h"
#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/terrain.h"

namespace uni_nav {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Commands (v, w) at 20 Hz, updates at 50 Hz, until `seconds` passed or `until(state)` holds.
template <typename Until>
ChairState drive(ChairSimulator& sim, double& t, double seconds, double v, double w, Until until) {
  const int steps = static_cast<int>(std::lround(seconds * 100.0));
  for (int i = 0; i < steps; ++i) {
    if (i % 5 == 0) sim.command(t, v, w);
    t += 0.01;
    if (i % 2 == 1 && until(sim.update(t))) break;
  }
  return sim.update(t);
}
ChairState drive(ChairSimulator& sim, double& t, double seconds, double v, double w) {
  return drive(sim, t, seconds, v, w, [](const ChairState&) { return false; });
}

// A step down of 0.13 m at x = 1 (an uncut curb across the x axis), a staircase beyond x = 5, a wall at y = 3.
class StepTerrain : public Terrain {
 public:
  SurfacePoint at(double x, double y) const override {
    SurfacePoint p;
    if (y >= 3.0) {
      p.kind = SurfaceKind::kObstacle;
      p.feature = "wall";
    } else if (x >= 5.0) {
      p.kind = SurfaceKind::kStairs;
      p.z = 0.16;
      p.feature = "stairs";
    } else {
      p.z = x >= 1.0 ? -0.13 : 0.0;
      p.feature = x >= 1.0 ? "road" : "sidewalk";
    }
    return p;
  }
};

TEST(BaseAttitude, FitsThePlaneThroughTheWheels) {
  const auto wheels = wheelchairContacts();
  // z = 0.1 - 0.05 x + 0.02 y: falling ahead (nose down: positive pitch), rising to the left (positive roll).
  std::vector<double> h;
  for (const auto& c : wheels) h.push_back(0.1 - 0.05 * c.x + 0.02 * c.y);
  const BaseAttitude a = fitBaseAttitude(wheels, h);
  EXPECT_NEAR(a.z, 0.1, 1e-12);
  EXPECT_NEAR(a.pitch, std::atan(0.05), 1e-12);
  EXPECT_NEAR(a.roll, std::asin(0.02 / std::sqrt(1 + 0.05 * 0.05 + 0.02 * 0.02)), 1e-12);
  // Collinear contacts: level at their mean height.
  const BaseAttitude b = fitBaseAttitude({{"a", 0, 0}, {"b", 1, 0}, {"c", 2, 0}}, {0.1, 0.2, 0.3});
  EXPECT_NEAR(b.z, 0.2, 1e-12);
  EXPECT_EQ(b.pitch, 0.0);
}

TEST(Traversability, OptionsAreValidated) {
  TraversabilityOptions o;
  EXPECT_TRUE(o.validate().empty());
  o.max_step_height = 0.0;
  o.contacts.push_back(o.contacts.front());
  const auto p = o.validate();
  ASSERT_EQ(p.size(), 2u);
  EXPECT_NE(p[0].find("~max_step_height"), std::string::npos);
  EXPECT_NE(p[1].find("given twice"), std::string::npos);
  ChairSimulator sim(ChairSimulatorOptions{});
  StepTerrain terrain;
  EXPECT_THROW(sim.setTerrain(&terrain, o), std::invalid_argument);
}

TEST(Traversability, AStepStopsTheChairWhereTheFirstWheelGoesOver) {
  StepTerrain terrain;
  ChairSimulator sim(ChairSimulatorOptions{}, 0.0, 0.0, 0.0);
  sim.setTerrain(&terrain);
  double t = 0.0;
  sim.update(t);
  const ChairState s = drive(sim, t, 10.0, 0.3, 0.0);
  ASSERT_TRUE(sim.event());
  const TerrainEvent& e = *sim.event();
  EXPECT_EQ(e.kind, "uncut_curb");
  EXPECT_TRUE(e.contact == "front_left_caster" || e.contact == "front_right_caster") << e.contact;
  EXPECT_NEAR(e.step_height, -0.13, 1e-12);
  EXPECT_GE(e.x, 1.0);
  EXPECT_LT(e.x, 1.0 + 0.3 * 0.01 + 1e-9);  // within one integration step of the edge
  EXPECT_NEAR(s.x, e.x - 0.40, 1e-9);       // the chair stopped there ...
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_TRUE(s.stopped_by_terrain);
  EXPECT_NE(s.reason.find("uncut curb"), std::string::npos) << s.reason;
  drive(sim, t, 2.0, 0.3, 0.5);  // ... and stays there whatever it is commanded
  EXPECT_NEAR(sim.state().x, s.x, 1e-12);
  EXPECT_NEAR(sim.state().yaw, 0.0, 1e-12);
  sim.reset(0.0, 0.0, 0.0);
  EXPECT_FALSE(sim.event());
  EXPECT_FALSE(sim.state().stopped_by_terrain);
}

TEST(Traversability, StairsAndObstaclesAreEvents) {
  StepTerrain terrain;
  TraversabilityOptions high;
  high.max_step_height = 0.2;  // a chair that climbs the 0.13 m step: it meets the stairs
  ChairSimulator sim(ChairSimulatorOptions{}, 0.0, 0.0, 0.0);
  sim.setTerrain(&terrain, high);
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 30.0, 0.5, 0.0);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "staircase");
  EXPECT_NEAR(sim.event()->x, 5.0, 0.006);
  sim.reset(0.0, 0.0, kPi / 2);
  drive(sim, t, 30.0, 0.5, 0.0);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "obstacle");
  EXPECT_NEAR(sim.event()->y, 3.0, 0.006);
  EXPECT_NE(sim.event()->detail.find("wall"), std::string::npos);
  // Placed with a wheel in the wall: the event is there at once.
  sim.reset(0.0, 2.8, kPi / 2);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "obstacle");
}

TEST(Traversability, WithoutTerrainNothingChanges) {
  ChairSimulator flat(ChairSimulatorOptions{}, 0.0, 0.0, 0.0), onto(ChairSimulatorOptions{}, 0.0, 0.0, 0.0);
  StepTerrain terrain;
  onto.setTerrain(&terrain);
  onto.setTerrain(nullptr);
  double t1 = 0.0, t2 = 0.0;
  flat.update(0.0);
  onto.update(0.0);
  const ChairState a = drive(flat, t1, 8.0, 0.3, 0.1), b = drive(onto, t2, 8.0, 0.3, 0.1);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(b.z, 0.0);
  EXPECT_FALSE(onto.event());
}

// --- The synthetic street of seed 1 (config/scenarios/*.yaml). ------------------------------------------------------
class Street : public ::testing::Test {
 protected:
  Street() : scene_(1, 141.0), terrain_(scene_) {}
  synth::StreetScene scene_;
  synth::StreetTerrain terrain_;
};

TEST_F(Street, StoppingBeforeTheUncutCurbIsNoEventDrivingOnIsOneAtTheCurb) {
  const double yaw = -0.96;  // the uncut_curb scenario: facing the road
  ChairSimulator sim(ChairSimulatorOptions{}, 12.0, 0.0, yaw);
  sim.setTerrain(&terrain_);
  double t = 0.0;
  sim.update(t);
  // A waypoint source that stops 1.6 m along (the feature is 1.88 m ahead): no event.
  drive(sim, t, 30.0, 0.3, 0.0, [](const ChairState& s) { return s.distance >= 1.6; });
  drive(sim, t, 3.0, 0.0, 0.0);
  EXPECT_FALSE(sim.event()) << sim.event()->detail;
  EXPECT_EQ(sim.state().linear, 0.0);
  EXPECT_NEAR(sim.state().z, 0.0, 1e-12);
  // Driving on: the front right caster goes down the 0.131 m curb at the edge y = -2.0.
  drive(sim, t, 30.0, 0.3, 0.0);
  ASSERT_TRUE(sim.event());
  const TerrainEvent& e = *sim.event();
  EXPECT_EQ(e.kind, "uncut_curb");
  EXPECT_EQ(e.contact, "front_right_caster");
  EXPECT_NEAR(e.y, scene_.layout().curb_y, 0.005);
  EXPECT_NEAR(e.step_height, -scene_.layout().curb_height, 1e-9);
  EXPECT_NE(e.detail.find("from sidewalk onto road"), std::string::npos) << e.detail;
  EXPECT_NEAR(sim.state().distance, 1.887, 0.01);  // the scenario's feature distance (1.88)
}

TEST_F(Street, TheCurbCutIsTraversedAndTheBaseFollowsTheRamp) {
  ChairSimulator sim(ChairSimulatorOptions{}, 22.0, 0.0, 0.0);  // the curb_cut scenario
  sim.setTerrain(&terrain_);
  double t = 0.0;
  sim.update(t);
  const synth::CurbCut& cut = scene_.blockAt(25.0).cut_end;
  double max_pitch = 0.0, z_mid = 1.0;
  drive(sim, t, 60.0, 0.3, 0.0, [&](const ChairState& s) {
    max_pitch = std::max(max_pitch, s.pitch);
    if (std::abs(s.x - 0.5 * (cut.x0 + cut.x1)) < 0.01) z_mid = s.z;
    return s.distance >= 9.0;
  });
  EXPECT_FALSE(sim.event()) << sim.event()->detail;
  EXPECT_GE(sim.state().distance, 9.0);
  EXPECT_NEAR(sim.state().z, scene_.layout().road_z(), 1e-9);  // on the road
  EXPECT_NEAR(max_pitch, std::atan(cut.slope()), 1e-6);          // nose down the 1:12 ramp
  EXPECT_NEAR(z_mid, 0.5 * (cut.z_top + cut.z_bottom), 0.005);
  EXPECT_NEAR(sim.state().pitch, 0.0, 1e-9);
}

TEST_F(Street, DrivingOffTheSideOfTheCurbCutIsAnEvent) {
  // From the foot of the ramp sideways: up the ramp's side onto the sidewalk beside it (a step of ~0.1 m).
  ChairSimulator sim(ChairSimulatorOptions{}, 29.6, 0.0, kPi / 2);
  sim.setTerrain(&terrain_);
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 20.0, 0.3, 0.0);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "uncut_curb");
  EXPECT_GT(sim.event()->step_height, 0.04);
  EXPECT_NEAR(sim.event()->y, 1.0, 0.005);
}

TEST_F(Street, TheStaircaseAndTheFacadeAreEvents) {
  const synth::Staircase& st = scene_.blockAt(5.0).staircase;
  ChairSimulator sim(ChairSimulatorOptions{}, 2.0, 1.75, 0.0);  // the staircase scenario: along the facade
  sim.setTerrain(&terrain_);
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 30.0, 0.3, 0.0);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "staircase");
  EXPECT_EQ(sim.event()->contact, "front_left_caster");
  EXPECT_NEAR(sim.event()->x, st.x0, 0.005);
  EXPECT_NEAR(sim.state().distance, st.x0 - 2.0 - 0.40, 0.005);  // the scenario's 1.68 m
  EXPECT_NE(sim.event()->detail.find("step 3 of 4"), std::string::npos) << sim.event()->detail;
  // Beside the staircase: the facade.
  sim.reset(15.0, 0.0, kPi / 2);
  drive(sim, t, 30.0, 0.3, 0.0);
  ASSERT_TRUE(sim.event());
  EXPECT_EQ(sim.event()->kind, "obstacle");
  EXPECT_NEAR(sim.event()->y, scene_.layout().facade_y, 0.005);
}

}  // namespace
}  // namespace uni_nav
