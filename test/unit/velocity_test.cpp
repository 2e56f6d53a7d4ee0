#include "uni_nav/velocity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace uni_nav {
namespace {

const AxisLimits kLin{0.30, 0.10, 0.5, 1.0};

TEST(ClampAxis, CapsBothDirectionsAndRejectsNonFinite) {
  EXPECT_DOUBLE_EQ(clampAxis(0.2, kLin), 0.2);
  EXPECT_DOUBLE_EQ(clampAxis(5.0, kLin), 0.30);
  EXPECT_DOUBLE_EQ(clampAxis(-5.0, kLin), -0.10);
  EXPECT_EQ(clampAxis(std::numeric_limits<double>::quiet_NaN(), kLin), 0.0);
  EXPECT_EQ(clampAxis(std::numeric_limits<double>::infinity(), kLin), 0.0);
  EXPECT_DOUBLE_EQ(clampAxis(-0.5, AxisLimits{0.3, 0.0, 1, 1}), 0.0);
}

TEST(RateLimitAxis, AcceleratesAtMostAccelTimesDt) {
  double v = 0.0;
  for (int i = 0; i < 5; ++i) v = rateLimitAxis(0.30, v, 0.05, kLin);
  EXPECT_NEAR(v, 5 * 0.5 * 0.05, 1e-12);
  for (int i = 0; i < 100; ++i) v = rateLimitAxis(0.30, v, 0.05, kLin);
  EXPECT_DOUBLE_EQ(v, 0.30);
}

TEST(RateLimitAxis, DeceleratesAtMostDecelTimesDt) {
  EXPECT_NEAR(rateLimitAxis(0.0, 0.30, 0.05, kLin), 0.25, 1e-12);
  EXPECT_NEAR(rateLimitAxis(0.1, 0.30, 0.05, kLin), 0.25, 1e-12);
  EXPECT_DOUBLE_EQ(rateLimitAxis(0.0, 0.04, 0.05, kLin), 0.0);
}

TEST(RateLimitAxis, ReversalStopsAtZeroFirst) {
  EXPECT_NEAR(rateLimitAxis(-0.1, 0.2, 0.05, kLin), 0.15, 1e-12);
  EXPECT_DOUBLE_EQ(rateLimitAxis(-0.1, 0.03, 0.05, kLin), 0.0);
  EXPECT_NEAR(rateLimitAxis(-0.1, 0.0, 0.05, kLin), -0.025, 1e-12);
}

TEST(RateLimitAxis, NoTimeNoChangeAndPreviousOutsideCapsIsClamped) {
  EXPECT_DOUBLE_EQ(rateLimitAxis(0.3, 0.1, 0.0, kLin), 0.1);
  EXPECT_DOUBLE_EQ(rateLimitAxis(0.3, 0.1, -1.0, kLin), 0.1);
  EXPECT_DOUBLE_EQ(rateLimitAxis(0.3, 0.1, std::numeric_limits<double>::quiet_NaN(), kLin), 0.1);
  EXPECT_DOUBLE_EQ(rateLimitAxis(0.3, 9.0, 0.0, kLin), 0.30);
  EXPECT_DOUBLE_EQ(rateLimitAxis(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.05, kLin), 0.0);
}

TEST(ActuationThreshold, TargetInsideDeadBandIsExplicitZero) {
  EXPECT_EQ(applyActuationThreshold(0.0, 0.03, 0.05), 0.0);
  EXPECT_EQ(applyActuationThreshold(0.03, 0.03, 0.05), 0.0);
  EXPECT_EQ(applyActuationThreshold(-0.04, -0.04, 0.05), 0.0);
}

TEST(ActuationThreshold, RampFromRestJumpsToThreshold) {
  EXPECT_DOUBLE_EQ(applyActuationThreshold(0.0, 0.2, 0.05), 0.05);
  EXPECT_DOUBLE_EQ(applyActuationThreshold(0.025, 0.2, 0.05), 0.05);
  EXPECT_DOUBLE_EQ(applyActuationThreshold(-0.025, -0.2, 0.05), -0.05);
  EXPECT_DOUBLE_EQ(applyActuationThreshold(0.12, 0.2, 0.05), 0.12);
}

TEST(ActuationThreshold, DecelerationRampEndsInZero) {
  double v = 0.30, out = 0.30;
  int cycles = 0;
  while (out != 0.0 && cycles < 100) {
    v = rateLimitAxis(0.0, out, 0.05, kLin);
    out = applyActuationThreshold(v, 0.0, 0.05);
    if (out != 0.0) {
      EXPECT_GE(out, 0.05);
    }
    ++cycles;
  }
  EXPECT_EQ(out, 0.0);
  EXPECT_GE(cycles, 5);  // 0.30 -> 0.25 ... 0.05 -> 0 at 1.0 m/s^2, 20 Hz (the last step is within rounding)
  EXPECT_LE(cycles, 6);
  EXPECT_EQ(applyActuationThreshold(0.02, -0.2, 0.05), 0.0);  // slowing down before a reversal
}

TEST(ActuationThreshold, DisabledWithZeroThreshold) {
  EXPECT_DOUBLE_EQ(applyActuationThreshold(0.01, 0.02, 0.0), 0.01);
}

}  // namespace
}  // namespace uni_nav
