#include "uni_nav/chain_latency.h"

#include <gtest/gtest.h>

#include <cmath>

namespace uni_nav {
namespace {

TEST(Percentile, InterpolatesLikeNumpy) {
  // numpy.percentile([1, 2, 3, 4], 50) == 2.5; 99 -> 3.97
  EXPECT_DOUBLE_EQ(percentile({4, 1, 3, 2}, 0.5), 2.5);
  EXPECT_NEAR(percentile({4, 1, 3, 2}, 0.99), 3.97, 1e-12);
  EXPECT_DOUBLE_EQ(percentile({7}, 0.99), 7.0);
  EXPECT_TRUE(std::isnan(percentile({}, 0.5)));  // no data is not 0 ms
  EXPECT_DOUBLE_EQ(percentile({3, 1, 2}, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(percentile({3, 1, 2}, 1.0), 3.0);
  EXPECT_DOUBLE_EQ(percentile({1, 2, 3, 4, 5, 6, 7, 8, 9, 10}, 0.9), 9.1);  // numpy: 9.1 (nearest rank would give 9)
  const Percentiles p = percentiles({5, 1, 9});
  EXPECT_EQ(p.n, 3u);
  EXPECT_DOUBLE_EQ(p.p50, 5.0);
  EXPECT_DOUBLE_EQ(p.max, 9.0);
}

TEST(ChainLatency, SplitsOneFrameIntoStages) {
  ChainLatencyTracker t;
  t.frame(100.000, 100.020);       // receiver: 20 ms
  t.frame(100.033, 100.050);
  t.controllerCommand(100.060);    // before any waypoints: ignored
  t.waypoints(100.000, 100.150);   // policy: 130 ms (waited for its step, then inference)
  t.muxCommand(100.155);           // no controller command yet for these waypoints: ignored
  t.controllerCommand(100.140);    // (out of order, earlier than the waypoints) ignored
  t.controllerCommand(100.180);    // controller: 30 ms
  t.muxCommand(100.170);           // earlier than the controller command: ignored
  t.muxCommand(100.200);           // mux: 20 ms
  ASSERT_EQ(t.samples().size(), 1u);
  const ChainLatencySample& s = t.samples()[0];
  EXPECT_NEAR(s.receiver(), 0.020, 1e-9);
  EXPECT_NEAR(s.policy(), 0.130, 1e-9);
  EXPECT_NEAR(s.controller(), 0.030, 1e-9);
  EXPECT_NEAR(s.mux(), 0.020, 1e-9);
  EXPECT_NEAR(s.total(), 0.200, 1e-9);
  EXPECT_EQ(t.unmatchedWaypoints(), 0);
}

TEST(ChainLatency, MatchesTheFrameByStampNotTheNewest) {
  ChainLatencyTracker t;
  for (int i = 0; i < 10; ++i) t.frame(1.0 + 0.1 * i, 1.01 + 0.1 * i);
  t.waypoints(1.3, 2.0);  // computed from an older frame (arrived 1.31)
  t.controllerCommand(2.01);
  t.muxCommand(2.02);
  ASSERT_EQ(t.samples().size(), 1u);
  EXPECT_NEAR(t.samples()[0].frame_arrival, 1.31, 1e-9);
  EXPECT_NEAR(t.samples()[0].policy(), 0.69, 1e-9);
}

TEST(ChainLatency, CountsUnmatchedAndSupersededWaypoints) {
  ChainLatencyTracker t(4);
  for (int i = 0; i < 10; ++i) t.frame(i, i + 0.01);
  t.waypoints(2.0, 10.0);  // frame 2 fell out of the 4-frame history
  EXPECT_EQ(t.unmatchedWaypoints(), 1);
  t.waypoints(8.0, 10.1);
  t.waypoints(9.0, 10.2);  // supersedes 8.0 before any controller cycle
  EXPECT_EQ(t.supersededWaypoints(), 1);
  t.controllerCommand(10.25);
  t.muxCommand(10.3);
  ASSERT_EQ(t.samples().size(), 1u);
  EXPECT_DOUBLE_EQ(t.samples()[0].capture, 9.0);
  // Nothing awaits: further commands add nothing.
  t.controllerCommand(10.35);
  t.muxCommand(10.4);
  EXPECT_EQ(t.samples().size(), 1u);
}

TEST(ChainLatency, StatsOverSamples) {
  ChainLatencyTracker t;
  for (int i = 0; i < 100; ++i) {
    const double c = i;  // each frame 10 ms receiver, i ms policy, 5 ms controller, 1 ms mux
    t.frame(c, c + 0.010);
    t.waypoints(c, c + 0.010 + 0.001 * i);
    t.controllerCommand(c + 0.015 + 0.001 * i);
    t.muxCommand(c + 0.016 + 0.001 * i);
  }
  const ChainLatencyStats s = t.stats();
  EXPECT_EQ(s.total.n, 100u);
  EXPECT_NEAR(s.receiver.p50, 0.010, 1e-9);
  EXPECT_NEAR(s.policy.p50, 0.0495, 1e-9);
  EXPECT_NEAR(s.policy.p99, 0.09801, 1e-9);
  EXPECT_NEAR(s.policy.max, 0.099, 1e-9);
  EXPECT_NEAR(s.total.p50, 0.0655, 1e-9);
}

// The loop's last stage: the first chair pose (odometry) after the cmd_vel; poses before it do not count, and samples
// without one are left out of the chair and loop statistics only.
TEST(ChainLatency, ChairPoseCloseTheLoop) {
  ChainLatencyTracker t;
  t.chairPose(0.5);  // nothing awaits a pose yet
  t.frame(1.0, 1.02);
  t.waypoints(1.0, 1.10);
  t.controllerCommand(1.12);
  t.chairPose(1.125);  // before the cmd_vel: not this sample's
  t.muxCommand(1.13);
  t.chairPose(1.145);
  t.chairPose(1.165);  // the first one after the cmd_vel counted
  t.frame(2.0, 2.02);
  t.waypoints(2.0, 2.10);
  t.controllerCommand(2.12);
  t.muxCommand(2.13);  // no pose after this one
  ASSERT_EQ(t.samples().size(), 2u);
  EXPECT_TRUE(t.samples()[0].hasPose());
  EXPECT_NEAR(t.samples()[0].chair(), 0.015, 1e-9);
  EXPECT_NEAR(t.samples()[0].loop(), 0.145, 1e-9);
  EXPECT_FALSE(t.samples()[1].hasPose());
  const ChainLatencyStats st = t.stats();
  EXPECT_EQ(st.total.n, 2u);
  EXPECT_EQ(st.chair.n, 1u);
  EXPECT_NEAR(st.loop.p50, 0.145, 1e-9);
}

}  // namespace
}  // namespace uni_nav
