// TopomapBuilder (node choice by travelled path or capture time; odometer robust to VIO jumps, noise, stops) and
// PoseTrack (pose interpolation at image stamps).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "uni_nav/policy/topomap_builder.h"

namespace uni_nav {
namespace policy {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Frame k of a 30 Hz stream, stamped from integer nanoseconds like a recording (start 123456 s).
double stampOf(int64_t k, double fps = 30.0) {
  return 123456.0 + static_cast<double>(std::llround(static_cast<double>(k) * 1e9 / fps)) * 1e-9;
}

// Deterministic noise in [-1, 1] (a hash of the frame number).
double noise(uint64_t k, uint64_t salt) {
  uint64_t z = k * 0x9E3779B97F4A7C15ull + salt * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) / static_cast<double>(1ull << 52) - 1.0;
}

CandidateFrame frameAt(int64_t k, std::optional<Pose2D> pose) {
  CandidateFrame f;
  f.stamp = stampOf(k);
  f.pose = pose;
  f.index = static_cast<uint64_t>(k);
  return f;
}

TopomapBuilderOptions metres(double spacing) {
  TopomapBuilderOptions o;
  o.mode = SpacingMode::kMetres;
  o.spacing = spacing;
  return o;
}

TopomapBuilderOptions seconds(double spacing) {
  TopomapBuilderOptions o;
  o.mode = SpacingMode::kSeconds;
  o.spacing = spacing;
  return o;
}

// A route sampled at 30 Hz: position along x as a function of time (speed profile), optional lateral noise.
struct Route {
  std::vector<double> x;  ///< per frame
  void walk(double seconds, double speed) {
    const int n = static_cast<int>(std::lround(seconds * 30.0));
    double p = x.empty() ? 0.0 : x.back();
    for (int i = 0; i < n; ++i) x.push_back(p += speed / 30.0);
  }
  void stand(double seconds) { walk(seconds, 0.0); }
};

std::vector<TopomapNode> run(TopomapBuilder& b, const Route& r, double jitter = 0.0, double y = 0.0) {
  for (size_t k = 0; k < r.x.size(); ++k) {
    Pose2D p{r.x[k] + jitter * noise(k, 1), y + jitter * noise(k, 2), 0.0};
    b.add(frameAt(static_cast<int64_t>(k), p));
  }
  b.finish();
  return b.nodes();
}

TEST(TopomapBuilder, RejectsInvalidOptions) {
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(TopomapBuilder b(metres(bad)), std::invalid_argument) << bad;
    EXPECT_THROW(TopomapBuilder b(seconds(bad)), std::invalid_argument) << bad;
  }
  TopomapBuilderOptions o = metres(1.0);
  o.smoothing_s = -0.1;
  o.min_step_m = -1;
  o.max_speed_mps = 0;
  o.jump_min_m = 0;
  EXPECT_EQ(o.validate().size(), 4u);
  try {
    TopomapBuilder b(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("smoothing_s"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("jump_min_m"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(metres(0.5).validate().empty());
  EXPECT_STREQ(toString(SpacingMode::kMetres), "metres");
  EXPECT_STREQ(toString(SpacingMode::kSeconds), "seconds");
}

TEST(TopomapBuilder, SecondsModeSpacesByCaptureTimeWithoutPoses) {
  TopomapBuilder b(seconds(1.0));
  for (int64_t k = 0; k <= 300; ++k)  // 0 .. 10 s
    b.add(frameAt(k, std::nullopt));
  EXPECT_EQ(b.finish(), nullptr);
  ASSERT_EQ(b.nodes().size(), 11u);
  for (size_t i = 0; i < b.nodes().size(); ++i) {
    const TopomapNode& n = b.nodes()[i];
    EXPECT_EQ(n.node, i);
    EXPECT_EQ(n.frame.index, 30 * i);  // exactly every second: the spacing is reached within rounding
    EXPECT_NEAR(n.elapsed_s, static_cast<double>(i), 1e-6);
    EXPECT_EQ(n.distance_m, 0.0);
    EXPECT_FALSE(n.final_frame);
  }
  EXPECT_EQ(b.stats().frames, 301u);
  EXPECT_EQ(b.stats().frames_without_pose, 301u);
  EXPECT_NEAR(b.stats().duration_s(), 10.0, 1e-6);
}

TEST(TopomapBuilder, SecondsModeSpacingNotAMultipleOfTheFramePeriod) {
  TopomapBuilder b(seconds(0.7));
  for (int64_t k = 0; k < 600; ++k) b.add(frameAt(k, std::nullopt));
  const auto& n = b.nodes();
  ASSERT_GT(n.size(), 20u);
  for (size_t i = 1; i < n.size(); ++i) {
    const double gap = n[i].frame.stamp - n[i - 1].frame.stamp;
    EXPECT_GE(gap, 0.7 - 1e-6);
    EXPECT_LT(gap, 0.7 + 1.0 / 30.0);
  }
}

TEST(TopomapBuilder, FirstFrameIsNodeZeroAndEqualStampsAreAllowed) {
  TopomapBuilder b(seconds(5.0));
  CandidateFrame f = frameAt(0, std::nullopt);
  f.index = 77;
  EXPECT_EQ(b.add(f), TopomapBuilder::Result::kNode);
  f.index = 78;
  EXPECT_EQ(b.add(f), TopomapBuilder::Result::kSkipped);  // same stamp
  ASSERT_EQ(b.nodes().size(), 1u);
  EXPECT_EQ(b.nodes()[0].frame.index, 77u);
}

TEST(TopomapBuilder, BackwardsTimeIsAnErrorNamingTheStamp) {
  TopomapBuilder b(seconds(1.0));
  CandidateFrame f;
  f.stamp = 12.5;
  b.add(f);
  f.stamp = 12.3;
  try {
    b.add(f);
    FAIL() << "no error";
  } catch (const TopomapError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("12.300000000"), std::string::npos) << what;
    EXPECT_NE(what.find("12.500000000"), std::string::npos) << what;
    EXPECT_NE(what.find("backwards"), std::string::npos) << what;
  }
  f.stamp = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(b.add(f), TopomapError);
  f.stamp = 13.5;
  EXPECT_EQ(b.add(f), TopomapBuilder::Result::kNode);  // the stream goes on after a refused frame
}

TEST(TopomapBuilder, MetresModeConstantSpeed) {
  Route r;
  r.walk(20.0, 1.1);  // 22 m
  TopomapBuilder b(metres(2.0));
  const auto nodes = run(b, r);
  // The smoothing lags by smoothing_s / 2 of travel; the last ~0.14 m are not counted yet.
  EXPECT_NEAR(b.stats().path_length_m, 22.0, 0.2);
  ASSERT_EQ(nodes.size(), 11u);  // 0, 2, ..., 20 m (22 m - lag - overshoot > 20 m)
  for (size_t i = 1; i < nodes.size(); ++i) {
    const double gap = nodes[i].distance_m - nodes[i - 1].distance_m;
    EXPECT_GE(gap, 2.0 - 1e-9);
    EXPECT_LT(gap, 2.0 + 1.1 / 30.0 + 1e-9);  // exceeded by less than one frame's travel
    // True travel between the frames (the same lag at both ends).
    EXPECT_NEAR(r.x[nodes[i].frame.index] - r.x[nodes[i - 1].frame.index], gap, i == 1 ? 0.15 : 0.01);
  }
  EXPECT_TRUE(b.stats().jumps.empty());
}

TEST(TopomapBuilder, MetresModeIntegratesAPathNotTheDisplacement) {
  // A circle of radius 2 m, walked twice at 1 m/s: 25.1 m of path, no net displacement.
  TopomapBuilder b(metres(1.0));
  const double circumference = 2.0 * kPi * 2.0;
  const int n = static_cast<int>(2.0 * circumference * 30.0);
  for (int k = 0; k <= n; ++k) {
    const double a = (k / 30.0) / 2.0;
    b.add(frameAt(k, Pose2D{2.0 * std::sin(a), 2.0 - 2.0 * std::cos(a), a}));
  }
  EXPECT_NEAR(b.stats().path_length_m, 2.0 * circumference, 0.25);
  EXPECT_EQ(b.nodes().size(), 25u);
}

TEST(TopomapBuilder, StationaryPeriodsAddNoNodes) {
  Route r;
  r.stand(1.0);
  r.walk(5.0, 1.0);
  r.stand(10.0);  // frames 180 .. 479
  r.walk(5.0, 1.0);
  TopomapBuilder b(metres(0.5));
  const auto nodes = run(b, r, 0.0005);  // VIO jitter of 0.5 mm on every pose, standing too
  size_t during_stop = 0;
  for (const auto& n : nodes) {
    const double t = n.frame.stamp - stampOf(0);
    if (t > 6.0 + b.options().smoothing_s && t < 16.0) ++during_stop;
    if (n.node > 0) {
      EXPECT_GT(t, 1.0) << "a node while standing at the start";
    }
  }
  EXPECT_EQ(during_stop, 0u);
  EXPECT_NEAR(b.stats().path_length_m, 10.0, 0.2);
  EXPECT_GE(nodes.size(), 19u);
  EXPECT_LE(nodes.size(), 21u);

  TopomapBuilder by_time(seconds(0.5));
  const auto timed = run(by_time, r, 0.0005);
  EXPECT_EQ(timed.size(), 42u);  // 0 .. 20.97 s every 0.5 s: the stops are covered
}

TEST(TopomapBuilder, MetresModeNeedsPoses) {
  TopomapBuilder b(metres(1.0));
  for (int k = 0; k < 10; ++k) EXPECT_EQ(b.add(frameAt(k, std::nullopt)), TopomapBuilder::Result::kNoPose);
  EXPECT_TRUE(b.nodes().empty());
  try {
    b.finish();
    FAIL() << "no error";
  } catch (const TopomapError& e) {
    EXPECT_NE(std::string(e.what()).find("poses"), std::string::npos) << e.what();
  }
}

TEST(TopomapBuilder, FramesBeforeThePosesStartAreNotEligible) {
  TopomapBuilder b(metres(1.0));
  for (int k = 0; k < 30; ++k) b.add(frameAt(k, std::nullopt));
  for (int k = 30; k < 120; ++k) b.add(frameAt(k, Pose2D{(k - 30) / 30.0, 0.0, 0.0}));
  ASSERT_GE(b.nodes().size(), 2u);
  EXPECT_EQ(b.nodes()[0].frame.index, 30u);
  EXPECT_EQ(b.nodes()[0].distance_m, 0.0);
  EXPECT_EQ(b.stats().frames_without_pose, 30u);
  // A pose with NaN counts as none.
  EXPECT_EQ(b.add(frameAt(120, Pose2D{std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0})),
            TopomapBuilder::Result::kNoPose);
}

// A VIO relocalisation: the estimate steps by 1 m sideways and stays offset, noisy for a while (as uni_synth's
// "jump" failure); and a frozen estimate that catches up (its "frozen" failure).
TEST(TopomapBuilder, PoseJumpsAreReportedAndNotCounted) {
  auto feed = [](TopomapBuilder& b) {
    for (int k = 0; k < 600; ++k) {  // 20 s at 1 m/s
      Pose2D p{k / 30.0, 0.0, 0.0};
      if (k >= 200) p.y += 1.0;
      if (k >= 200 && k < 290) {  // noisy relocalisation, 5 cm per axis
        p.x += 0.05 * noise(k, 3);
        p.y += 0.05 * noise(k, 4);
      }
      b.add(frameAt(k, p));
    }
  };
  TopomapBuilder b(metres(1.0));
  feed(b);
  ASSERT_EQ(b.stats().jumps.size(), 1u);
  EXPECT_NEAR(b.stats().jumps[0].stamp, stampOf(200), 1e-9);
  EXPECT_NEAR(b.stats().jumps[0].distance_m, 1.0, 0.1);
  EXPECT_FALSE(b.stats().jumps[0].counted);
  EXPECT_NEAR(b.stats().jumped_m, b.stats().jumps[0].distance_m, 1e-12);
  EXPECT_NEAR(b.stats().path_length_m, 20.0, 0.3);
  EXPECT_EQ(b.nodes().size(), 20u);

  TopomapBuilderOptions counting = metres(1.0);
  counting.count_jumps = true;
  TopomapBuilder c(counting);
  feed(c);
  ASSERT_EQ(c.stats().jumps.size(), 1u);
  EXPECT_TRUE(c.stats().jumps[0].counted);
  EXPECT_GT(c.stats().path_length_m, b.stats().path_length_m + 0.5);

  // Without smoothing the 5 cm noise adds metres of path.
  TopomapBuilderOptions raw = metres(1.0);
  raw.smoothing_s = 0.0;
  TopomapBuilder d(raw);
  feed(d);
  EXPECT_GT(d.stats().path_length_m, b.stats().path_length_m + 1.0);
}

TEST(TopomapBuilder, FrozenEstimateCatchingUpIsTravel) {
  TopomapBuilder b(metres(1.0));
  for (int k = 0; k < 600; ++k) {
    const int held = (k >= 200 && k < 290) ? 199 : k;  // 3 s frozen, then back to the estimate (3 m on)
    b.add(frameAt(k, Pose2D{held / 30.0, 0.0, 0.0}));
  }
  EXPECT_TRUE(b.stats().jumps.empty());
  EXPECT_NEAR(b.stats().path_length_m, 20.0, 0.2);
}

TEST(TopomapBuilder, IncludeLast) {
  TopomapBuilderOptions o = seconds(1.0);
  o.include_last = true;
  TopomapBuilder b(o);
  for (int k = 0; k < 50; ++k) b.add(frameAt(k, std::nullopt));  // nodes at 0 and 30
  const TopomapNode* last = b.finish();
  ASSERT_NE(last, nullptr);
  EXPECT_TRUE(last->final_frame);
  EXPECT_EQ(last->frame.index, 49u);
  EXPECT_EQ(last->node, 2u);
  EXPECT_EQ(b.nodes().size(), 3u);
  EXPECT_THROW(b.add(frameAt(50, std::nullopt)), TopomapError);
  EXPECT_EQ(b.finish(), nullptr);

  TopomapBuilder c(o);
  for (int k = 0; k <= 60; ++k) c.add(frameAt(k, std::nullopt));  // the last frame is a node already
  EXPECT_EQ(c.finish(), nullptr);
  EXPECT_EQ(c.nodes().size(), 3u);

  // Metres mode: the last frame with a pose.
  TopomapBuilderOptions m = metres(1.0);
  m.include_last = true;
  TopomapBuilder d(m);
  for (int k = 0; k < 45; ++k) d.add(frameAt(k, Pose2D{k / 30.0, 0.0, 0.0}));
  d.add(frameAt(45, std::nullopt));
  ASSERT_NE(d.finish(), nullptr);
  EXPECT_EQ(d.nodes().back().frame.index, 44u);
  EXPECT_GT(d.nodes().back().distance_m, 1.0);
}

TEST(TopomapBuilder, RejectedNodeIsReplacedByTheNextFrame) {
  TopomapBuilder b(seconds(1.0));
  EXPECT_THROW(b.rejectLastNode(), TopomapError);
  EXPECT_EQ(b.add(frameAt(0, std::nullopt)), TopomapBuilder::Result::kNode);
  b.rejectLastNode();  // node 0 unusable: the next frame is node 0
  EXPECT_EQ(b.add(frameAt(1, std::nullopt)), TopomapBuilder::Result::kNode);
  EXPECT_EQ(b.nodes()[0].frame.index, 1u);
  for (int k = 2; k <= 31; ++k) b.add(frameAt(k, std::nullopt));
  ASSERT_EQ(b.nodes().size(), 2u);
  EXPECT_EQ(b.nodes()[1].frame.index, 31u);
  b.rejectLastNode();
  EXPECT_EQ(b.add(frameAt(32, std::nullopt)), TopomapBuilder::Result::kNode);
  EXPECT_EQ(b.nodes()[1].frame.index, 32u);
  EXPECT_EQ(b.nodes()[1].node, 1u);
  EXPECT_EQ(b.stats().rejected_nodes, 2u);

  // A rejected final frame is not offered again.
  TopomapBuilderOptions o = seconds(1.0);
  o.include_last = true;
  TopomapBuilder c(o);
  for (int k = 0; k < 40; ++k) c.add(frameAt(k, std::nullopt));
  ASSERT_NE(c.finish(), nullptr);
  c.rejectLastNode();
  EXPECT_EQ(c.nodes().size(), 2u);
  EXPECT_EQ(c.finish(), nullptr);
}

TEST(TopomapBuilder, YawOfQuaternions) {
  EXPECT_NEAR(yawOf(0, 0, 0, 1), 0.0, 1e-12);
  const double h = std::sqrt(0.5);
  EXPECT_NEAR(yawOf(0, 0, h, h), kPi / 2, 1e-12);
  EXPECT_NEAR(yawOf(0, 0, 3 * h, 3 * h), kPi / 2, 1e-12);  // not normalised
  EXPECT_NEAR(std::abs(yawOf(0, 0, 1, 0)), kPi, 1e-12);
  EXPECT_NEAR(yawOf(0, 0, -h, h), -kPi / 2, 1e-12);
  // Pitched down 10 degrees, then turned 30 degrees left: the heading is 30 degrees.
  const double y = 30 * kPi / 180, p = 10 * kPi / 180;
  const double qz[4] = {0, 0, std::sin(y / 2), std::cos(y / 2)}, qy[4] = {0, std::sin(p / 2), 0, std::cos(p / 2)};
  // q = qz * qy
  const double x = qz[3] * qy[0] + qz[0] * qy[3] + qz[1] * qy[2] - qz[2] * qy[1];
  const double yy = qz[3] * qy[1] - qz[0] * qy[2] + qz[1] * qy[3] + qz[2] * qy[0];
  const double z = qz[3] * qy[2] + qz[0] * qy[1] - qz[1] * qy[0] + qz[2] * qy[3];
  const double w = qz[3] * qy[3] - qz[0] * qy[0] - qz[1] * qy[1] - qz[2] * qy[2];
  EXPECT_NEAR(yawOf(x, yy, z, w), y, 1e-12);
}

TEST(PoseTrack, InterpolatesAndLooksUpNearest) {
  PoseTrack t(1.5, 0.1);
  EXPECT_FALSE(t.at(0.0).has_value());
  t.add(2.0, {2.0, 0.0, 170 * kPi / 180});
  t.add(1.0, {0.0, 2.0, 0.0});  // out of order
  t.add(3.0, {4.0, 0.0, -170 * kPi / 180});
  t.add(10.0, {9.0, 9.0, 0.0});
  t.add(std::numeric_limits<double>::quiet_NaN(), {});
  EXPECT_EQ(t.size(), 4u);
  EXPECT_DOUBLE_EQ(t.firstStamp(), 1.0);
  EXPECT_DOUBLE_EQ(t.lastStamp(), 10.0);
  // Between 1 and 2: linear.
  auto p = t.at(1.25);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 0.5, 1e-12);
  EXPECT_NEAR(p->y, 1.5, 1e-12);
  // Yaw the short way round: 170 -> -170 passes 180.
  p = t.at(2.5);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 3.0, 1e-12);
  EXPECT_NEAR(std::abs(p->yaw), kPi, 1e-9);
  // Exact stamp.
  p = t.at(3.0);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 4.0, 1e-12);
  // A gap of 7 s (> max_gap): only within the tolerance of either end.
  EXPECT_TRUE(t.at(3.05).has_value());
  EXPECT_NEAR(t.at(3.05)->x, 4.0, 1e-12);
  EXPECT_TRUE(t.at(9.95).has_value());
  EXPECT_NEAR(t.at(9.95)->x, 9.0, 1e-12);
  EXPECT_FALSE(t.at(6.0).has_value());
  // Outside the track.
  EXPECT_TRUE(t.at(0.95).has_value());
  EXPECT_FALSE(t.at(0.8).has_value());
  EXPECT_TRUE(t.at(10.1).has_value());
  EXPECT_FALSE(t.at(10.2).has_value());
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
