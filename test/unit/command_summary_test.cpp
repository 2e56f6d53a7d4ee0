#include "uni_nav/command_summary.h"

#include <gtest/gtest.h>

namespace uni_nav {
namespace {

TEST(ReasonKey, StripsVaryingNumbers) {
  EXPECT_EQ(reasonKey("disarmed: joystick timeout (no Joy for 0.30 s > 0.25 s)"), "disarmed: joystick timeout");
  EXPECT_EQ(reasonKey("forwarding policy"), "forwarding policy");
}

TEST(CommandSummary, RowsPerIntervalAndTotals) {
  CommandSummary s(1.0);
  std::vector<IntervalRow> rows;
  for (int i = 0; i < 60; ++i) {
    CommandSample c;
    c.t = i * 0.05;
    const bool moving = i >= 20 && i < 40;
    c.cmd = moving ? Twist2D{0.2, -0.1} : Twist2D{};
    c.source = moving ? "policy" : "none";
    c.reason = moving ? "forwarding policy" : "disarmed: enable button released";
    if (auto r = s.add(c)) rows.push_back(*r);
  }
  if (auto r = s.flush()) rows.push_back(*r);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].zero_cycles, 20);
  EXPECT_EQ(rows[1].cycles, 20);
  EXPECT_EQ(rows[1].zero_cycles, 0);
  EXPECT_NEAR(rows[1].mean_linear, 0.2, 1e-12);
  EXPECT_NEAR(rows[1].max_abs_angular, 0.1, 1e-12);
  EXPECT_EQ(rows[1].source, "policy");
  EXPECT_DOUBLE_EQ(rows[2].start, 2.0);
  const auto& t = s.totals();
  EXPECT_EQ(t.cycles, 60);
  EXPECT_EQ(t.zero_cycles, 40);
  EXPECT_EQ(t.policy_cycles, 20);
  EXPECT_EQ(t.zero_reasons.at("disarmed: enable button released"), 40);
  EXPECT_NEAR(t.max_gap, 0.05, 1e-9);
}

// The policy's own zeros (the controller stopping) are forwarded policy cycles but did not move the chair: the moving
// cycles and the zero cycles add up to the total.
TEST(CommandSummary, MovingCyclesExcludeThePolicysZeros) {
  CommandSummary s(1.0);
  for (int i = 0; i < 100; ++i) {
    CommandSample c;
    c.t = i * 0.05;
    if (i < 10) {
      c.source = "none";  // disarmed
    } else if (i < 50) {
      c.source = "policy";
      c.cmd = Twist2D{0.25, 0.0};
    } else if (i < 80) {
      c.source = "policy";  // forwarded, but the controller says stop
    } else if (i < 90) {
      c.source = "teleop";
      c.cmd = Twist2D{0.0, 0.3};  // turning on the spot moves the chair too
    } else {
      c.source = "teleop";
    }
    s.add(c);
  }
  const auto& t = s.totals();
  EXPECT_EQ(t.cycles, 100);
  EXPECT_EQ(t.policy_cycles, 70);
  EXPECT_EQ(t.policy_moving_cycles, 40);
  EXPECT_EQ(t.policy_zero_cycles, 30);
  EXPECT_EQ(t.teleop_moving_cycles, 10);
  EXPECT_EQ(t.moving_cycles, 50);
  EXPECT_EQ(t.zero_cycles, 50);
  EXPECT_EQ(t.moving_cycles + t.zero_cycles, t.cycles);
}

}  // namespace
}  // namespace uni_nav
