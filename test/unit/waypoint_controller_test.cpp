#include "uni_nav/waypoint_controller.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace uni_nav {
namespace {

// Five waypoints along a straight line or an arc, spaced for a constant speed v (m/s) at 4 Hz.
WaypointsInput line(double stamp, double v, double heading = 0.0, int n = 5) {
  WaypointsInput w;
  w.stamp = stamp;
  w.track_index = 2;
  for (int k = 1; k <= n; ++k) {
    const double d = v * 0.25 * k;
    w.poses.push_back(Waypoint2D{d * std::cos(heading), d * std::sin(heading), heading, true});
  }
  return w;
}

// Runs the controller at 20 Hz for `seconds`, refreshing the waypoints at 4 Hz; returns the last output.
ControllerOutput run(WaypointController& c, double& t, double seconds, const WaypointsInput& w,
                     double latency = 0.08) {
  ControllerOutput out;
  const int cycles = static_cast<int>(std::lround(seconds * 20.0));
  for (int i = 0; i < cycles; ++i) {
    if (i % 5 == 0) {
      WaypointsInput fresh = w;
      fresh.stamp = t - latency;  // capture time, before arrival
      c.setWaypoints(t, fresh);
    }
    t += 0.05;
    out = c.update(t);
  }
  return out;
}

TEST(WaypointControllerOptions, DefaultsAreValidAndMatchTheIssue) {
  WaypointControllerOptions o;
  EXPECT_TRUE(o.validate().empty());
  EXPECT_DOUBLE_EQ(o.rate, 20.0);
  EXPECT_DOUBLE_EQ(o.max_linear_speed, 0.30);
  EXPECT_DOUBLE_EQ(o.actuation_threshold, 0.05);
  EXPECT_DOUBLE_EQ(o.waypoint_timeout, 1.0);
  EXPECT_FALSE(o.allow_reverse);
}

TEST(WaypointControllerOptions, InvalidValuesAreNamed) {
  WaypointControllerOptions o;
  o.waypoint_timeout = 0.0;
  ASSERT_FALSE(o.validate().empty());
  EXPECT_NE(o.validate().front().find("~waypoint_timeout"), std::string::npos);
  EXPECT_THROW(WaypointController{o}, std::invalid_argument);
  o = {};
  o.actuation_threshold = 0.5;
  ASSERT_FALSE(o.validate().empty());
  EXPECT_NE(o.validate().front().find("~actuation_threshold"), std::string::npos);
  o = {};
  o.max_linear_speed = -1.0;
  EXPECT_FALSE(o.validate().empty());
  o = {};
  o.rotate_in_place_threshold = 4.0;
  EXPECT_FALSE(o.validate().empty());
  ControllerMode m;
  EXPECT_TRUE(parseControllerMode("reference", &m));
  EXPECT_EQ(m, ControllerMode::kReference);
  EXPECT_FALSE(parseControllerMode("pd", &m));
}

TEST(GeometricLaw, SpeedFollowsThePredictedMotion) {
  WaypointControllerOptions o;
  // Tracked waypoint 2 is 0.75 s ahead: 0.15 m there is a prediction of 0.2 m/s.
  auto r = geometricLaw(Waypoint2D{0.15, 0.0}, 2, o);
  EXPECT_NEAR(r.speed_demand, 0.2, 1e-12);
  EXPECT_NEAR(r.cmd.linear, 0.2, 1e-12);
  EXPECT_NEAR(r.cmd.angular, 0.0, 1e-12);
  // Faster than the cap: capped.
  r = geometricLaw(Waypoint2D{1.5, 0.0}, 2, o);
  EXPECT_DOUBLE_EQ(r.cmd.linear, 0.30);
  // Standing still (waiting at a crossing): explicit zero.
  r = geometricLaw(Waypoint2D{0.02, 0.01}, 2, o);
  EXPECT_TRUE(r.cmd.isZero());
  EXPECT_NE(r.reason.find("stand still"), std::string::npos);
}

TEST(GeometricLaw, CurvatureTurnsTowardTheWaypoint) {
  WaypointControllerOptions o;
  auto left = geometricLaw(Waypoint2D{0.6, 0.2}, 2, o);
  auto right = geometricLaw(Waypoint2D{0.6, -0.2}, 2, o);
  EXPECT_GT(left.cmd.angular, 0.0);
  EXPECT_LT(right.cmd.angular, 0.0);
  EXPECT_NEAR(left.cmd.angular, -right.cmd.angular, 1e-12);
  // Pure pursuit: w = v * 2y / d^2.
  const double d2 = 0.6 * 0.6 + 0.2 * 0.2;
  EXPECT_NEAR(left.cmd.angular, left.cmd.linear * 2 * 0.2 / d2, 1e-12);
}

TEST(GeometricLaw, WaypointBesideOrBehindRotatesInPlaceTheRightWay) {
  WaypointControllerOptions o;
  auto behind_left = geometricLaw(Waypoint2D{-0.5, 0.1}, 2, o);
  EXPECT_EQ(behind_left.cmd.linear, 0.0);
  EXPECT_GT(behind_left.cmd.angular, 0.0);  // atan would say right (negative): the reference's bug
  EXPECT_LE(behind_left.cmd.angular, o.max_angular_speed);
  auto behind_right = geometricLaw(Waypoint2D{-0.5, -0.1}, 2, o);
  EXPECT_LT(behind_right.cmd.angular, 0.0);
  auto beside = geometricLaw(Waypoint2D{0.0, 0.5}, 2, o);
  EXPECT_EQ(beside.cmd.linear, 0.0);
  EXPECT_GT(beside.cmd.angular, 0.0);
  EXPECT_NEAR(behind_left.heading_error, std::atan2(0.1, -0.5), 1e-12);
}

TEST(GeometricLaw, RotationSlowsNearTheTargetHeading) {
  WaypointControllerOptions o;
  o.rotate_in_place_threshold = 0.3;
  const double a = 0.35;
  auto r = geometricLaw(Waypoint2D{0.5 * std::cos(a), 0.5 * std::sin(a)}, 2, o);
  EXPECT_EQ(r.cmd.linear, 0.0);
  EXPECT_NEAR(r.cmd.angular, o.rotate_gain * a, 1e-9);
  EXPECT_LT(r.cmd.angular, o.max_angular_speed);
}

TEST(GeometricLaw, SharpTurnKeepsCurvatureBySlowingDown) {
  WaypointControllerOptions o;
  const Waypoint2D w{0.4, 0.3};  // heading error 0.64 rad < 0.785
  auto r = geometricLaw(w, 2, o);
  const double kappa = 2 * w.y / (w.x * w.x + w.y * w.y);
  EXPECT_LE(std::abs(r.cmd.angular), o.max_angular_speed + 1e-12);
  EXPECT_NEAR(r.cmd.angular / r.cmd.linear, kappa, 1e-9);
}

TEST(GeometricLaw, ReverseOnlyWhenAllowed) {
  WaypointControllerOptions o;
  o.allow_reverse = true;
  auto r = geometricLaw(Waypoint2D{-0.6, 0.05}, 2, o);
  EXPECT_LT(r.cmd.linear, 0.0);
  EXPECT_LT(r.cmd.angular, 0.0);  // reversing toward the left: turn clockwise
}

TEST(ReferenceLaw, ReproducesThePdController) {
  WaypointControllerOptions o;
  o.max_linear_speed = 0.2;
  o.max_angular_speed = 0.4;
  o.actuation_threshold = 0.0;
  // v = dx/DT, w = atan(dy/dx)/DT, clipped.
  auto r = referenceLaw(Waypoint2D{0.03, 0.001}, o);
  EXPECT_NEAR(r.cmd.linear, 0.03 / 0.25, 1e-12);
  EXPECT_NEAR(r.cmd.angular, std::atan(0.001 / 0.03) / 0.25, 1e-12);
  r = referenceLaw(Waypoint2D{0.3, 0.1}, o);
  EXPECT_DOUBLE_EQ(r.cmd.linear, 0.2);
  EXPECT_DOUBLE_EQ(r.cmd.angular, 0.4);
  // A waypoint behind-left turns right (atan), and v is clipped to 0.
  r = referenceLaw(Waypoint2D{-0.5, 0.1}, o);
  EXPECT_EQ(r.cmd.linear, 0.0);
  EXPECT_LT(r.cmd.angular, 0.0);
  // dx ~ 0: w = sign(dy) * pi / (2 DT), clipped.
  r = referenceLaw(Waypoint2D{0.0, -0.2}, o);
  EXPECT_DOUBLE_EQ(r.cmd.angular, -0.4);
  // dx, dy ~ 0 with a heading: w = yaw / DT.
  r = referenceLaw(Waypoint2D{0.0, 0.0, 0.05, true}, o);
  EXPECT_EQ(r.cmd.linear, 0.0);
  EXPECT_NEAR(r.cmd.angular, 0.2, 1e-12);
  o.actuation_threshold = 0.05;
  r = referenceLaw(Waypoint2D{0.01, 0.0}, o);  // v = 0.04 < threshold
  EXPECT_EQ(r.cmd.linear, 0.0);
}

TEST(WaypointController, TracksRampsAndRespectsTheCap) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  double prev = 0.0;
  ControllerOutput out;
  for (int i = 0; i < 60; ++i) {
    if (i % 5 == 0) c.setWaypoints(t, line(t - 0.08, 0.5));
    t += 0.05;
    out = c.update(t);
    EXPECT_LE(out.cmd.linear, 0.30);
    if (out.cmd.linear > 0.05) {
      EXPECT_LE(out.cmd.linear - prev, 0.5 * 0.05 + 1e-12);
    }
    EXPECT_TRUE(out.cmd.linear == 0.0 || out.cmd.linear >= 0.05) << out.cmd.linear;
    prev = out.cmd.linear;
  }
  EXPECT_DOUBLE_EQ(out.cmd.linear, 0.30);
  EXPECT_TRUE(out.tracking);
}

TEST(WaypointController, StandStillPredictionStopsWithExplicitZero) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  run(c, t, 3.0, line(0, 0.3));
  const auto out = run(c, t, 1.0, line(0, 0.01));
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_TRUE(out.tracking);
  EXPECT_FALSE(out.fault) << "a stand-still prediction is the policy's decision, not a fault";
  EXPECT_NE(out.reason.find("stand still"), std::string::npos);
}

TEST(WaypointController, StaleByArrivalGivesZero) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  run(c, t, 2.0, line(0, 0.3), /*latency=*/0.0);
  ControllerOutput out;
  int cycles = 0;
  do {
    t += 0.05;
    out = c.update(t);
    ++cycles;
  } while (!out.cmd.isZero() && cycles < 100);
  EXPECT_GT(out.arrival_age, 1.0);
  EXPECT_LE(out.arrival_age, 1.0 + 0.05 + 1e-9);
  EXPECT_NE(out.reason.find("stale waypoints (arrived"), std::string::npos) << out.reason;
  EXPECT_TRUE(out.fault);
}

TEST(WaypointController, FaultFlagFollowsTheWaypointsNotTheCommand) {
  WaypointController c{WaypointControllerOptions{}};
  EXPECT_TRUE(c.update(1.0).fault) << "no waypoints yet";
  double t = 10.0;
  const auto tracking = run(c, t, 1.0, line(0, 0.3));
  EXPECT_FALSE(tracking.fault);
  c.rejectWaypoints(t, "no transform");
  EXPECT_TRUE(c.update(t + 0.05).fault);
}

TEST(WaypointController, StaleByStampGivesZero) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  c.setWaypoints(t, line(t - 1.5, 0.3));
  const auto out = c.update(t + 0.05);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("stamp"), std::string::npos) << out.reason;
  c.setWaypoints(t, line(t + 5.0, 0.3));
  EXPECT_NE(c.update(t + 0.1).reason.find("future"), std::string::npos);
}

TEST(WaypointController, ReachedGoalGivesZeroAndKeepsRunning) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  run(c, t, 2.0, line(0, 0.3));
  WaypointsInput goal = line(t, 0.3);
  goal.reached_goal = true;
  c.setWaypoints(t, goal);
  const auto out = c.update(t + 0.05);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_EQ(out.reason, "goal reached");
  EXPECT_FALSE(out.fault);
  EXPECT_FALSE(run(c, t, 2.0, line(0, 0.3)).cmd.isZero());
}

TEST(WaypointController, InvalidInputGivesZero) {
  WaypointController c{WaypointControllerOptions{}};
  EXPECT_EQ(c.update(1.0).reason, "no waypoints received");
  WaypointsInput w = line(1.0, 0.3);
  w.track_index = 9;
  c.setWaypoints(1.0, w);
  EXPECT_NE(c.update(1.05).reason.find("track_index 9 out of range"), std::string::npos);
  w = line(1.0, 0.3);
  w.poses[2].x = std::numeric_limits<double>::quiet_NaN();
  c.setWaypoints(1.1, w);
  EXPECT_TRUE(c.update(1.15).cmd.isZero());
  c.setWaypoints(1.2, WaypointsInput{1.2, {}, 0, false});
  EXPECT_NE(c.update(1.25).reason.find("without poses"), std::string::npos);
  c.rejectWaypoints(1.3, "no transform");
  EXPECT_EQ(c.update(1.35).reason, "no transform");
}

TEST(WaypointController, FaultIsAnImmediateZeroWithoutRamp) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  ASSERT_DOUBLE_EQ(run(c, t, 3.0, line(0, 0.5)).cmd.linear, 0.30);
  c.setWaypoints(t, line(t - 3.0, 0.5));
  EXPECT_TRUE(c.update(t + 0.05).cmd.isZero());
}

TEST(WaypointController, ReferenceModeUsesTheReferenceLaw) {
  WaypointControllerOptions o;
  o.mode = ControllerMode::kReference;
  o.max_linear_accel = 100.0;
  o.max_angular_accel = 100.0;
  WaypointController c(o);
  double t = 10.0;
  WaypointsInput w = line(0, 0.1, 0.0);
  w.poses[2] = Waypoint2D{-0.5, 0.1, 0.0, true};
  const auto out = run(c, t, 1.0, w);
  EXPECT_EQ(out.cmd.linear, 0.0);
  EXPECT_LT(out.cmd.angular, 0.0);
}

TEST(WaypointController, ClockJumpBackwardsDiscardsWaypoints) {
  WaypointController c{WaypointControllerOptions{}};
  double t = 10.0;
  run(c, t, 2.0, line(0, 0.3));
  const auto out = c.update(t - 5.0);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("backwards"), std::string::npos);
  EXPECT_EQ(c.update(t - 4.95).reason, "no waypoints received");
}

}  // namespace
}  // namespace uni_nav
