#include "uni_nav/stop_inputs.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace uni_nav {
namespace {

TEST(StopInputs, BlocksUntilEveryInputIsHeardAndClear) {
  StopInputs s({"/camera/stale", "/waypoint_controller/stale"}, 1.0);
  EXPECT_EQ(s.problem(0.0), "no message on /camera/stale yet; no message on /waypoint_controller/stale yet");
  s.on(0, 0.1, false);
  EXPECT_EQ(s.problem(0.2), "no message on /waypoint_controller/stale yet");
  s.on(1, 0.3, true);
  EXPECT_EQ(s.problem(0.4), "/waypoint_controller/stale true");
  s.on(1, 0.5, false);
  EXPECT_EQ(s.problem(0.6), "");
  s.on(0, 0.7, true);
  s.on(1, 0.7, true);
  EXPECT_EQ(s.problem(0.8), "/camera/stale true; /waypoint_controller/stale true");
  EXPECT_TRUE(s.active(0));
}

TEST(StopInputs, SilenceBlocksAfterTheTimeoutNotBefore) {
  StopInputs s({"a"}, 0.5);
  s.on(0, 10.0, false);
  EXPECT_EQ(s.problem(10.5), "");  // exactly the timeout: still fresh
  EXPECT_EQ(s.problem(10.6), "a silent (0.600 s > 0.500 s)");
  s.on(0, 10.7, false);
  EXPECT_EQ(s.problem(10.7), "");
}

TEST(StopInputs, RefusesABadTimeout) {
  EXPECT_THROW(StopInputs({"a"}, 0.0), std::invalid_argument);
  EXPECT_THROW(StopInputs({"a"}, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace uni_nav
