#include "uni_nav/deadman_mux.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "mux_test_util.h"

namespace uni_nav {
namespace {

using testing::makeJoy;

constexpr double kDt = 0.05;  // 20 Hz

// Steps a mux in simulated time: Joy and policy at 20 Hz, then one output cycle, like the node's timer.
class MuxSim {
 public:
  explicit MuxSim(const DeadmanMuxOptions& o = {}) : mux(o), options(o) {}

  MuxOutput step(bool enable, bool send_joy = true, bool send_policy = true, Twist2D policy = {0.3, 0.1},
                 float lin = 0.0f, bool teleop = false) {
    t += kDt;
    if (send_joy) mux.onJoy(t, makeJoy(enable, teleop, lin, 0.0f, options));
    if (send_policy) mux.onPolicy(t, policy);
    return mux.update(t + 0.001);
  }

  DeadmanMux mux;
  DeadmanMuxOptions options;
  double t = 100.0;
};

TEST(DeadmanMuxOptions, DefaultsAreValidAndMatchTheIssue) {
  DeadmanMuxOptions o;
  EXPECT_TRUE(o.validate().empty());
  EXPECT_DOUBLE_EQ(o.rate, 20.0);
  EXPECT_DOUBLE_EQ(o.joy_timeout, 0.25);
  EXPECT_DOUBLE_EQ(o.policy_timeout, 0.5);
  EXPECT_DOUBLE_EQ(o.max_linear, 0.30);
  EXPECT_DOUBLE_EQ(o.max_reverse, 0.0);
}

TEST(DeadmanMuxOptions, InvalidValuesAreNamed) {
  auto expect_problem = [](DeadmanMuxOptions o, const std::string& name) {
    const auto p = o.validate();
    ASSERT_FALSE(p.empty()) << name;
    bool found = false;
    for (const auto& s : p) found = found || s.find(name) != std::string::npos;
    EXPECT_TRUE(found) << name << ": " << p.front();
    EXPECT_THROW(DeadmanMux{o}, std::invalid_argument);
  };
  DeadmanMuxOptions o;
  o.joy_timeout = 0.0;
  expect_problem(o, "~joy_timeout");
  o = {};
  o.inhibit_timeout = 0.0;
  expect_problem(o, "~inhibit_timeout");
  o = {};
  o.policy_timeout = -1.0;
  expect_problem(o, "~policy_timeout");
  o = {};
  o.rate = 0.0;
  expect_problem(o, "~rate");
  o = {};
  o.max_linear = -0.1;
  expect_problem(o, "~max_linear");
  o = {};
  o.max_reverse = -0.1;
  expect_problem(o, "~max_reverse");
  o = {};
  o.max_angular = std::numeric_limits<double>::quiet_NaN();
  expect_problem(o, "~max_angular");
  o = {};
  o.enable_button = -1;
  expect_problem(o, "~enable_button");
  o = {};
  o.teleop_enable_button = o.enable_button;
  expect_problem(o, "~teleop_enable_button");
  o = {};
  o.teleop_deadzone = 1.0;
  expect_problem(o, "~teleop_deadzone");
  o = {};
  o.max_linear_decel = 0.0;
  expect_problem(o, "~max_linear_decel");
  o = {};
  o.joy_timeout = 0.01;  // shorter than a cycle: it could never be fresh at output time
  expect_problem(o, "~joy_timeout");
}

TEST(DeadmanMux, ZeroUntilPressedAndPassesWhileHeld) {
  MuxSim sim;
  for (int i = 0; i < 10; ++i) {
    const auto out = sim.step(false);
    EXPECT_TRUE(out.cmd.isZero());
    EXPECT_EQ(out.source, MuxSource::kNone);
    EXPECT_FALSE(out.armed);
  }
  auto out = sim.step(true);
  EXPECT_TRUE(out.armed);
  EXPECT_EQ(out.source, MuxSource::kPolicy);
  EXPECT_GT(out.cmd.linear, 0.0);
  for (int i = 0; i < 40; ++i) out = sim.step(true);
  EXPECT_DOUBLE_EQ(out.cmd.linear, 0.3);
  EXPECT_DOUBLE_EQ(out.cmd.angular, 0.1);
  EXPECT_EQ(out.reason, "forwarding policy");
}

TEST(DeadmanMux, ButtonHeldAtStartDoesNotArm) {
  MuxSim sim;
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
  sim.step(false);
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, ReleaseGivesZeroOnTheNextCycleWithoutRamp) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 40; ++i) sim.step(true);
  ASSERT_DOUBLE_EQ(sim.step(true).cmd.linear, 0.3);
  const auto out = sim.step(false);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_FALSE(out.armed);
  EXPECT_EQ(out.reason, "disarmed: enable button released");
}

TEST(DeadmanMux, JoyTimeoutGivesZeroOnTheFirstCycleAfterIt) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 40; ++i) sim.step(true);
  const double last_joy = sim.t;
  // Joy stops (joystick unplugged, with the button held). Policy keeps coming.
  double t = last_joy;
  MuxOutput out;
  for (;;) {
    t += kDt / 5;
    sim.mux.onPolicy(t, Twist2D{0.3, 0.0});
    out = sim.mux.update(t);
    if (t - last_joy > sim.options.joy_timeout) break;
    EXPECT_FALSE(out.cmd.isZero()) << t - last_joy;
  }
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("joystick timeout"), std::string::npos) << out.reason;
}

TEST(DeadmanMux, ReArmNeedsReleaseAndNewPressAfterJoyTimeout) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 10; ++i) sim.step(true);
  for (int i = 1; i <= 10; ++i) {
    const auto out = sim.step(true, /*send_joy=*/false);
    if (i * kDt > sim.options.joy_timeout + 1e-9) {
      EXPECT_TRUE(out.cmd.isZero()) << i;
    }
  }
  // Joy comes back with the button still held (a dongle back in range): no motion.
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
  sim.step(false);
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, PolicyTimeoutDisarmsAndANewPressIsNeeded) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 10; ++i) sim.step(true);
  MuxOutput out;
  int cycles = 0;
  do {
    out = sim.step(true, true, /*send_policy=*/false);
    ++cycles;
  } while (!out.cmd.isZero() && cycles < 100);
  EXPECT_GE(cycles, 10);  // 0.5 s at 20 Hz (the boundary cycle is within rounding)
  EXPECT_LE(cycles, 11);
  EXPECT_NE(out.reason.find("policy command timeout"), std::string::npos) << out.reason;
  // The policy comes back (node restarted): still zero while the button stays held.
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
  sim.step(false);
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

DeadmanMuxOptions withInhibit() {
  DeadmanMuxOptions o;
  o.use_inhibit = true;
  o.inhibit_timeout = 0.5;
  return o;
}

TEST(DeadmanMux, StopInputNeverHeardBlocksThePolicy) {
  MuxSim sim(withInhibit());
  sim.step(false);
  const auto out = sim.step(true);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("no message on the stop input"), std::string::npos) << out.reason;
  // It starts reporting clear: the consumed press does not count, a new one arms.
  for (int i = 0; i < 5; ++i) {
    sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true");
    EXPECT_TRUE(sim.step(true).cmd.isZero());
  }
  sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true");
  sim.step(false);
  sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true");
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, StopInputActiveDisarmsOnTheNextCycleAndNeedsANewPress) {
  MuxSim sim(withInhibit());
  auto clear = [&sim] { sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true"); };
  clear();
  sim.step(false);
  for (int i = 0; i < 5; ++i) {
    clear();
    EXPECT_FALSE(sim.step(true).cmd.isZero());
  }
  sim.mux.onInhibit(sim.t + 0.002, true, "camera/stale true");
  auto out = sim.step(true);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_EQ(out.source, MuxSource::kNone);
  EXPECT_NE(out.reason.find("camera/stale true"), std::string::npos) << out.reason;
  // Clear again while the button stays held: still zero until released and pressed.
  for (int i = 0; i < 5; ++i) {
    clear();
    EXPECT_TRUE(sim.step(true).cmd.isZero());
  }
  clear();
  sim.step(false);
  clear();
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, SilentStopInputTimesOut) {
  MuxSim sim(withInhibit());
  sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true");
  sim.step(false);
  sim.mux.onInhibit(sim.t + 0.002, false, "camera/stale true");
  EXPECT_FALSE(sim.step(true).cmd.isZero());
  // The receiver dies: no more messages. Zero once 0.5 s have passed, not before.
  int cycles = 0;
  MuxOutput out;
  do {
    out = sim.step(true);
    ++cycles;
  } while (!out.cmd.isZero() && cycles < 100);
  EXPECT_GE(cycles, 9);
  EXPECT_LE(cycles, 11);
  EXPECT_NE(out.reason.find("stop input timeout"), std::string::npos) << out.reason;
}

TEST(DeadmanMux, PressWithoutFreshPolicyIsConsumed) {
  MuxSim sim;
  sim.step(false, true, false);
  auto out = sim.step(true, true, false);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("no fresh policy"), std::string::npos) << out.reason;
  // Policy starts while the button is still held: the earlier press does not count.
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
  sim.step(false);
  EXPECT_FALSE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, PressWithStickDeflectedDoesNotArm) {
  MuxSim sim;
  sim.step(false);
  auto out = sim.step(true, true, true, {0.3, 0.0}, /*lin=*/0.8f);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_FALSE(out.armed);
  EXPECT_TRUE(sim.step(true).cmd.isZero());  // stick back to neutral: the press was consumed
}

TEST(DeadmanMux, TeleopPreemptsThePolicyAndDisarmsIt) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 40; ++i) sim.step(true, true, true, {0.3, 0.0}, 0.0f, /*teleop=*/true);
  auto out = sim.step(true, true, true, {0.3, 0.0}, 0.0f, true);
  EXPECT_EQ(out.source, MuxSource::kPolicy);
  // The person pushes the stick a little: the policy is pre-empted (one zero cycle marks the disarm), then teleop
  // at 0.5 * 0.3 = 0.15 m/s.
  out = sim.step(true, true, true, {0.3, 0.0}, 0.5f, true);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_FALSE(out.armed);
  out = sim.step(true, true, true, {0.3, 0.0}, 0.5f, true);
  EXPECT_EQ(out.source, MuxSource::kTeleop);
  for (int i = 0; i < 20; ++i) out = sim.step(true, true, true, {0.3, 0.0}, 0.5f, true);
  EXPECT_NEAR(out.cmd.linear, 0.15, 1e-6);
  // Stick back to neutral: the policy stays off until a new press.
  out = sim.step(true, true, true, {0.3, 0.0}, 0.0f, true);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_EQ(out.source, MuxSource::kNone);
}

TEST(DeadmanMux, StickMovedWithoutTeleopButtonStopsThePolicy) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 10; ++i) sim.step(true);
  const auto out = sim.step(true, true, true, {0.3, 0.0}, -0.9f);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("pre-empts"), std::string::npos) << out.reason;
}

TEST(DeadmanMux, TeleopReleaseGivesZeroImmediately) {
  MuxSim sim;
  sim.step(false, true, false);
  for (int i = 0; i < 5; ++i) sim.step(false, true, false, {}, 0.0f, true);  // teleop pressed, stick neutral
  MuxOutput out;
  for (int i = 0; i < 20; ++i) out = sim.step(false, true, false, {}, 1.0f, true);
  EXPECT_EQ(out.source, MuxSource::kTeleop);
  EXPECT_DOUBLE_EQ(out.cmd.linear, 0.3);
  out = sim.step(false, true, false, {}, 1.0f, false);
  EXPECT_TRUE(out.cmd.isZero());
  // Teleop also needs a new press: holding the button again with the stick deflected does nothing.
  EXPECT_TRUE(sim.step(false, true, false, {}, 1.0f, true).cmd.isZero());
}

TEST(DeadmanMux, CapsAndAccelerationLimitsApplyToThePolicy) {
  DeadmanMuxOptions o;
  MuxSim sim(o);
  sim.step(false);
  double prev = 0.0;
  MuxOutput out;
  for (int i = 0; i < 60; ++i) {
    out = sim.step(true, true, true, {5.0, -9.0});
    EXPECT_LE(out.cmd.linear - prev, std::max(o.max_linear_accel * kDt, o.actuation_threshold) + 1e-12);
    EXPECT_TRUE(out.cmd.linear == 0.0 || out.cmd.linear >= o.actuation_threshold);
    EXPECT_LE(out.cmd.linear, o.max_linear);
    EXPECT_GE(out.cmd.angular, -o.max_angular);
    prev = out.cmd.linear;
  }
  EXPECT_DOUBLE_EQ(out.cmd.linear, o.max_linear);
  EXPECT_DOUBLE_EQ(out.cmd.angular, -o.max_angular);
  out = sim.step(true, true, true, {-1.0, 0.0});  // reverse asked, max_reverse = 0
  EXPECT_GE(out.cmd.linear, 0.0);
  for (int i = 0; i < 20; ++i) out = sim.step(true, true, true, {-1.0, 0.0});
  EXPECT_EQ(out.cmd.linear, 0.0);
}

TEST(DeadmanMux, QuickReleaseAndPressWithinOneCycleStillGivesAZeroCycle) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 40; ++i) sim.step(true);
  sim.t += kDt;
  sim.mux.onJoy(sim.t, makeJoy(false));
  sim.mux.onJoy(sim.t + 0.01, makeJoy(true));
  sim.mux.onPolicy(sim.t + 0.01, {0.3, 0.1});
  auto out = sim.mux.update(sim.t + 0.02);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_TRUE(out.armed);  // the new press counts; motion resumes on the next cycle, from rest
  sim.t += 0.02;
  out = sim.step(true);
  EXPECT_GT(out.cmd.linear, 0.0);
  EXPECT_LE(out.cmd.linear, sim.options.max_linear_accel * 2 * kDt);
}

TEST(DeadmanMux, NonFinitePolicyCommandDisarms) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 10; ++i) sim.step(true);
  const auto out = sim.step(true, true, true, {std::numeric_limits<double>::quiet_NaN(), 0.0});
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_FALSE(out.armed);
  EXPECT_NE(out.reason.find("non-finite"), std::string::npos);
}

TEST(DeadmanMux, ButtonIndexOutOfRangeOfTheJoyDisarmsNamingTheParameter) {
  DeadmanMuxOptions o;
  o.enable_button = 7;
  o.teleop_enable_button = 6;
  DeadmanMux mux(o);
  JoyInput small;
  small.axes.assign(2, 0.0f);
  small.buttons.assign(6, 1);
  mux.onPolicy(1.0, {0.3, 0.0});
  mux.onJoy(1.0, small);
  const auto out = mux.update(1.01);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("~enable_button=7"), std::string::npos) << out.reason;
  EXPECT_NE(out.reason.find("6 buttons"), std::string::npos) << out.reason;
}

TEST(DeadmanMux, UninitialisedAxisIsInvalid) {
  MuxSim sim;
  sim.step(false);
  JoyInput j = makeJoy(true);
  j.axes[1] = std::numeric_limits<float>::quiet_NaN();
  sim.mux.onPolicy(sim.t + 0.01, {0.3, 0.0});
  sim.mux.onJoy(sim.t + 0.01, j);
  const auto out = sim.mux.update(sim.t + 0.02);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("not initialised"), std::string::npos) << out.reason;
}

TEST(DeadmanMux, ClockJumpingBackwardsDisarms) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 10; ++i) sim.step(true);
  sim.t -= 10.0;
  const auto out = sim.step(true);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("backwards"), std::string::npos) << out.reason;
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
}

TEST(DeadmanMux, ReportsAges) {
  DeadmanMux mux{DeadmanMuxOptions{}};
  auto out = mux.update(1.0);
  EXPECT_TRUE(std::isnan(out.joy_age));
  EXPECT_TRUE(std::isnan(out.policy_age));
  mux.onJoy(1.0, makeJoy(false));
  mux.onPolicy(1.1, {0.1, 0.0});
  out = mux.update(1.2);
  EXPECT_NEAR(out.joy_age, 0.2, 1e-9);
  EXPECT_NEAR(out.policy_age, 0.1, 1e-9);
}

// The node sends a zero from the Joy callback when onJoy says a source was disarmed: a release must say so, and only
// an actual disarm (not a press, not a release while nothing was armed).
TEST(DeadmanMux, OnJoyReportsTheDisarmsThatNeedAZeroAtOnce) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 5; ++i) sim.step(true);
  ASSERT_TRUE(sim.mux.armed());
  sim.t += kDt;
  EXPECT_FALSE(sim.mux.onJoy(sim.t, makeJoy(true)));   // still held
  EXPECT_TRUE(sim.mux.onJoy(sim.t + 0.01, makeJoy(false)));  // released
  EXPECT_FALSE(sim.mux.armed());
  EXPECT_TRUE(sim.mux.update(sim.t + 0.02).cmd.isZero());  // and the next cycle is zero too
  EXPECT_FALSE(sim.mux.onJoy(sim.t + 0.03, makeJoy(false)));  // nothing armed: nothing to report
  EXPECT_FALSE(sim.mux.onJoy(sim.t + 0.04, makeJoy(true)));   // a press is not a disarm
  // The stick pre-empting the policy, and teleop's own release.
  sim.t += 0.05;
  for (int i = 0; i < 3; ++i) sim.step(false);
  for (int i = 0; i < 3; ++i) sim.step(true);
  ASSERT_TRUE(sim.mux.armed());
  EXPECT_TRUE(sim.mux.onJoy(sim.t + 0.01, makeJoy(true, false, 0.8f)));
  MuxSim teleop;
  teleop.step(false);
  for (int i = 0; i < 3; ++i) teleop.step(false, true, true, {}, 0.0f, true);  // pressed with the stick neutral
  EXPECT_EQ(teleop.step(false, true, true, {}, 0.5f, true).source, MuxSource::kTeleop);
  EXPECT_TRUE(teleop.mux.onJoy(teleop.t + 0.01, makeJoy(false, false, 0.5f)));
}

TEST(DeadmanMux, JoystickLostDisarmsAtOnceAndNeedsAFreshPress) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 5; ++i) sim.step(true);
  ASSERT_TRUE(sim.mux.armed());
  EXPECT_TRUE(sim.mux.onJoyLost(sim.t + 0.01, "end of stream"));
  EXPECT_FALSE(sim.mux.armed());
  auto out = sim.mux.update(sim.t + 0.02);
  EXPECT_TRUE(out.cmd.isZero());
  EXPECT_NE(out.reason.find("joystick lost: end of stream"), std::string::npos) << out.reason;
  EXPECT_FALSE(out.enable_held);
  EXPECT_FALSE(sim.mux.onJoyLost(sim.t + 0.03, "end of stream"));  // nothing armed any more
  // Back with the button still held: no arming until released and pressed anew.
  sim.t += 0.05;
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(sim.step(true).cmd.isZero());
  sim.step(false);
  bool moved = false;
  for (int i = 0; i < 5; ++i) moved = moved || !sim.step(true).cmd.isZero();
  EXPECT_TRUE(moved);
}

TEST(DeadmanMux, NonFinitePolicyReportsTheDisarm) {
  MuxSim sim;
  sim.step(false);
  for (int i = 0; i < 5; ++i) sim.step(true);
  ASSERT_TRUE(sim.mux.armed());
  EXPECT_FALSE(sim.mux.onPolicy(sim.t + 0.01, {0.2, 0.0}));  // after the last cycle (t + 0.001): time runs forward
  EXPECT_TRUE(sim.mux.onPolicy(sim.t + 0.02, {std::numeric_limits<double>::quiet_NaN(), 0.0}));
  EXPECT_FALSE(sim.mux.onPolicy(sim.t + 0.03, {std::numeric_limits<double>::quiet_NaN(), 0.0}));
}

}  // namespace
}  // namespace uni_nav
