#include "uni_nav/chair_simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace uni_nav {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Commands (v, w) at 20 Hz for `seconds` from t, updating at 50 Hz; returns the last state.
ChairState drive(ChairSimulator& sim, double& t, double seconds, double v, double w) {
  const int steps = static_cast<int>(std::lround(seconds * 100.0));
  for (int i = 0; i < steps; ++i) {
    if (i % 5 == 0) sim.command(t, v, w);
    t += 0.01;
    if (i % 2 == 1) sim.update(t);
  }
  return sim.update(t);
}

ChairSimulatorOptions fastRamps() {
  ChairSimulatorOptions o;
  o.max_linear_accel = o.max_linear_decel = 1000.0;
  o.max_angular_accel = o.max_angular_decel = 1000.0;
  return o;
}

TEST(ChairSimulator, StartsAtRestAtTheGivenPose) {
  ChairSimulator sim(ChairSimulatorOptions{}, 1.0, -2.0, 0.5);
  const ChairState& s = sim.update(10.0);
  EXPECT_DOUBLE_EQ(s.x, 1.0);
  EXPECT_DOUBLE_EQ(s.y, -2.0);
  EXPECT_DOUBLE_EQ(s.yaw, 0.5);
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_FALSE(s.commanded);
  sim.update(20.0);
  EXPECT_DOUBLE_EQ(sim.state().x, 1.0);  // no command: stays
}

TEST(ChairSimulator, StraightLineDistanceWithInstantRamps) {
  ChairSimulator sim(fastRamps());
  double t = 0.0;
  sim.update(t);
  const ChairState s = drive(sim, t, 2.0, 0.3, 0.0);
  EXPECT_NEAR(s.x, 0.6, 1e-3);
  EXPECT_NEAR(s.y, 0.0, 1e-12);
  EXPECT_NEAR(s.linear, 0.3, 1e-12);
  EXPECT_NEAR(s.distance, s.x, 1e-9);
  EXPECT_TRUE(s.commanded);
}

TEST(ChairSimulator, StraightLineDistanceLosesTheRamp) {
  ChairSimulatorOptions o;  // 0.8 m/s^2 up: 0.375 s to 0.3 m/s, 0.5 * 0.3 * 0.375 m lost
  ChairSimulator sim(o);
  double t = 0.0;
  sim.update(t);
  ChairState s = drive(sim, t, 2.0, 0.3, 0.0);
  const double ramp = 0.3 / o.max_linear_accel;
  EXPECT_NEAR(s.x, 0.6 - 0.5 * 0.3 * ramp, 1e-6);
  EXPECT_NEAR(s.linear, 0.3, 1e-12);
}

TEST(ChairSimulator, HeadingIsFollowed) {
  ChairSimulator sim(fastRamps(), 0.0, 0.0, kPi / 2);
  double t = 0.0;
  sim.update(t);
  const ChairState s = drive(sim, t, 1.0, 0.5, 0.0);
  EXPECT_NEAR(s.x, 0.0, 1e-9);
  EXPECT_NEAR(s.y, 0.5, 1e-3);  // less the 0.5 ms ramp
}

TEST(ChairSimulator, TurningCircleRadiusIsVOverW) {
  ChairSimulator sim(fastRamps());
  double t = 0.0;
  sim.update(t);
  const double v = 0.3, w = 0.5, r = v / w;
  // A quarter turn, then a half turn: the centre is (0, r) throughout.
  ChairState s = drive(sim, t, (kPi / 2) / w, v, w);
  EXPECT_NEAR(std::hypot(s.x, s.y - r), r, 1e-3);
  EXPECT_NEAR(s.x, r, 2e-3);
  EXPECT_NEAR(s.y, r, 2e-3);
  EXPECT_NEAR(s.yaw, kPi / 2, 2e-3);
  s = drive(sim, t, kPi / w, v, w);
  EXPECT_NEAR(std::hypot(s.x, s.y - r), r, 1e-3);
  EXPECT_NEAR(s.x, -r, 3e-3);
  EXPECT_NEAR(s.y, r, 3e-3);
  EXPECT_NEAR(std::abs(s.yaw), kPi / 2, 3e-3);  // wrapped into (-pi, pi]
}

TEST(ChairSimulator, TurnOnTheSpot) {
  ChairSimulator sim(fastRamps());
  double t = 0.0;
  sim.update(t);
  const ChairState s = drive(sim, t, 1.0, 0.0, 1.0);
  EXPECT_NEAR(s.x, 0.0, 1e-12);
  EXPECT_NEAR(s.y, 0.0, 1e-12);
  EXPECT_NEAR(s.yaw, 1.0, 1e-3);
}

TEST(ChairSimulator, AccelerationLimits) {
  ChairSimulatorOptions o;
  ChairSimulator sim(o);
  sim.update(0.0);
  sim.command(0.0, 1.0, 0.0);
  ChairState s = sim.update(0.5);
  EXPECT_NEAR(s.linear, o.max_linear_accel * 0.5, 1e-9);
  EXPECT_NEAR(s.x, 0.5 * o.max_linear_accel * 0.25, 1e-9);  // exact on a ramp
  sim.command(0.5, 0.0, 1.5);
  s = sim.update(0.9);
  EXPECT_NEAR(s.angular, o.max_angular_accel * 0.4, 1e-9);
  // Caps: linear and angular.
  double t = 0.9;
  s = drive(sim, t, 3.0, 10.0, -10.0);
  EXPECT_DOUBLE_EQ(s.linear, o.max_linear_speed);
  EXPECT_DOUBLE_EQ(s.angular, -o.max_angular_speed);
  EXPECT_DOUBLE_EQ(s.target_linear, o.max_linear_speed);
  // Deceleration limits.
  sim.command(t, 0.0, 0.0);
  s = sim.update(t + 0.25);
  EXPECT_NEAR(s.linear, o.max_linear_speed - o.max_linear_decel * 0.25, 1e-9);
  EXPECT_NEAR(s.angular, -(o.max_angular_speed - o.max_angular_decel * 0.25), 1e-9);
}

TEST(ChairSimulator, ReversalStopsFirstAndRespectsReverseCap) {
  ChairSimulatorOptions o;
  o.max_reverse_speed = 0.2;
  ChairSimulator sim(o);
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 1.0, 0.5, 0.0);
  ChairState s = drive(sim, t, 0.3, -1.0, 0.0);
  EXPECT_GT(s.linear, 0.0);  // 0.5 m/s at 1.2 m/s^2: still stopping
  s = drive(sim, t, 1.0, -1.0, 0.0);
  EXPECT_DOUBLE_EQ(s.linear, -0.2);
  o.max_reverse_speed = 0.0;
  ChairSimulator never(o);
  never.update(0.0);
  never.command(0.0, -0.5, 0.0);
  EXPECT_EQ(never.update(1.0).linear, 0.0);
}

TEST(ChairSimulator, TimeoutDeceleratesToZero) {
  ChairSimulatorOptions o;
  ChairSimulator sim(o);
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 2.0, 0.3, 0.2);
  const double last_command = t - 0.05;  // drive() commands every 5th centisecond
  // Until the timeout the command holds.
  ChairState s = sim.update(last_command + o.cmd_timeout - 0.01);
  EXPECT_TRUE(s.commanded);
  EXPECT_NEAR(s.linear, 0.3, 1e-12);
  // Then it decelerates at max_linear_decel...
  s = sim.update(last_command + o.cmd_timeout + 0.1);
  EXPECT_FALSE(s.commanded);
  EXPECT_NEAR(s.linear, 0.3 - o.max_linear_decel * 0.1, 1e-9);
  EXPECT_NE(s.reason.find("cmd_timeout"), std::string::npos) << s.reason;
  // ... to rest, and stays there.
  s = sim.update(last_command + o.cmd_timeout + 0.3 / o.max_linear_decel + 1e-6);
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_EQ(s.angular, 0.0);
  const double x = s.x, y = s.y;
  s = sim.update(t + 10.0);
  EXPECT_EQ(s.x, x);
  EXPECT_EQ(s.y, y);
  EXPECT_NE(s.reason.find("at rest"), std::string::npos) << s.reason;
}

TEST(ChairSimulator, TimeoutInsideOneLongUpdate) {
  ChairSimulatorOptions o = fastRamps();
  ChairSimulator sim(o);
  sim.command(0.0, 0.4, 0.0);
  const ChairState& s = sim.update(10.0);  // one call: follows for cmd_timeout, then stops (almost at once)
  EXPECT_NEAR(s.x, 0.4 * o.cmd_timeout, 1e-3);
  EXPECT_EQ(s.linear, 0.0);
}

TEST(ChairSimulator, DeadBand) {
  ChairSimulatorOptions o = fastRamps();
  o.linear_dead_band = 0.05;
  o.angular_dead_band = 0.1;
  ChairSimulator sim(o);
  double t = 0.0;
  sim.update(t);
  ChairState s = drive(sim, t, 1.0, 0.04, 0.09);
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_EQ(s.angular, 0.0);
  EXPECT_EQ(s.x, 0.0);
  s = drive(sim, t, 1.0, 0.06, -0.11);
  EXPECT_NEAR(s.linear, 0.06, 1e-12);
  EXPECT_NEAR(s.angular, -0.11, 1e-12);
}

TEST(ChairSimulator, BackwardsTimeIntegratesNothingAndDropsTheCommand) {
  ChairSimulator sim(fastRamps());
  double t = 100.0;
  sim.update(t);
  drive(sim, t, 1.0, 0.3, 0.0);
  const ChairState before = sim.state();
  ChairState s = sim.update(5.0);  // clock reset
  EXPECT_EQ(sim.clock_jumps(), 1u);
  EXPECT_EQ(s.x, before.x);
  EXPECT_EQ(s.linear, before.linear);
  EXPECT_FALSE(s.commanded);
  EXPECT_NE(s.reason.find("backwards"), std::string::npos) << s.reason;
  // No command on the new clock: the chair stops (fast ramps) and does not jump ahead by the old clock's 100 s.
  s = sim.update(6.0);
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_LT(s.x - before.x, 0.01);
  // Commands on the new clock are followed.
  t = 6.0;
  s = drive(sim, t, 1.0, 0.3, 0.0);
  EXPECT_NEAR(s.linear, 0.3, 1e-12);
  // A command stamped before the last update is a backwards jump too, then followed from there.
  sim.command(1.0, 0.2, 0.0);
  EXPECT_EQ(sim.clock_jumps(), 2u);
  EXPECT_TRUE(sim.update(1.1).commanded);
}

TEST(ChairSimulator, NonFiniteInputs) {
  ChairSimulator sim(fastRamps());
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 1.0, 0.3, 0.0);
  sim.command(t, std::numeric_limits<double>::quiet_NaN(), 0.0);
  EXPECT_EQ(sim.rejected_commands(), 1u);
  ChairState s = sim.update(t + 0.1);
  EXPECT_EQ(s.linear, 0.0);  // a stop command
  EXPECT_TRUE(std::isfinite(s.x));
  const double x = s.x;
  s = sim.update(std::numeric_limits<double>::infinity());
  EXPECT_EQ(s.x, x);
  EXPECT_TRUE(std::isfinite(s.t));
}

TEST(ChairSimulator, Reset) {
  ChairSimulator sim(fastRamps());
  double t = 0.0;
  sim.update(t);
  drive(sim, t, 1.0, 0.3, 0.0);
  sim.reset(1.0, 1.0, 0.0);
  const ChairState& s = sim.update(t + 1.0);
  EXPECT_EQ(s.x, 1.0);
  EXPECT_EQ(s.linear, 0.0);
  EXPECT_EQ(s.distance, 0.0);
}

TEST(ChairSimulatorOptions, DefaultsAreValid) { EXPECT_TRUE(ChairSimulatorOptions{}.validate().empty()); }

TEST(ChairSimulatorOptions, InvalidOptionsNameTheParameter) {
  struct Case {
    void (*set)(ChairSimulatorOptions&);
    const char* name;
  };
  const Case cases[] = {
      {[](ChairSimulatorOptions& o) { o.max_linear_speed = 0.0; }, "~max_linear_speed"},
      {[](ChairSimulatorOptions& o) { o.max_reverse_speed = -0.1; }, "~max_reverse_speed"},
      {[](ChairSimulatorOptions& o) { o.max_angular_speed = -1.0; }, "~max_angular_speed"},
      {[](ChairSimulatorOptions& o) { o.max_linear_accel = 0.0; }, "~max_linear_accel"},
      {[](ChairSimulatorOptions& o) { o.max_linear_decel = std::nan(""); }, "~max_linear_decel"},
      {[](ChairSimulatorOptions& o) { o.max_angular_accel = -2.0; }, "~max_angular_accel"},
      {[](ChairSimulatorOptions& o) { o.max_angular_decel = INFINITY; }, "~max_angular_decel"},
      {[](ChairSimulatorOptions& o) { o.cmd_timeout = 0.0; }, "~cmd_timeout"},
      {[](ChairSimulatorOptions& o) { o.max_step = 0.0; }, "~max_step"},
      {[](ChairSimulatorOptions& o) { o.linear_dead_band = -0.01; }, "~linear_dead_band"},
      {[](ChairSimulatorOptions& o) { o.linear_dead_band = o.max_linear_speed; }, "~linear_dead_band"},
      {[](ChairSimulatorOptions& o) { o.angular_dead_band = 5.0; }, "~angular_dead_band"},
  };
  for (const Case& c : cases) {
    ChairSimulatorOptions o;
    c.set(o);
    const auto problems = o.validate();
    ASSERT_FALSE(problems.empty()) << c.name;
    EXPECT_NE(problems[0].find(c.name), std::string::npos) << problems[0];
    EXPECT_THROW(ChairSimulator{o}, std::invalid_argument) << c.name;
  }
}

}  // namespace
}  // namespace uni_nav
