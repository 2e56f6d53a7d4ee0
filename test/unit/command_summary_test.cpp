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

}  // namespace
}  // namespace uni_nav
