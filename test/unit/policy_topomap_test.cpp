#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "uni_nav/policy/topomap_navigator.h"

namespace uni_nav {
namespace policy {
namespace {

// navigate.py (visualnav-transformer after commit 7b5b24c), transliterated line by line.
struct RefStep {
  int start, end_inclusive, closest, track;
  bool reached_goal;
};
int npArgmin(const std::vector<float>& v) {
  return static_cast<int>(std::min_element(v.begin(), v.end()) - v.begin());  // the first minimum
}
RefStep referenceGnmVint(int closest_node, int goal_node, int radius, double close_threshold,
                         const std::vector<float>& distances) {
  RefStep r{};
  r.start = std::max(closest_node - radius, 0);
  r.end_inclusive = std::min(closest_node + radius + 1, goal_node);
  const int n = static_cast<int>(distances.size());  // len(waypoints) == end - start + 1
  const int min_dist_idx = npArgmin(distances);
  if (distances[static_cast<size_t>(min_dist_idx)] > close_threshold) {
    r.track = r.start + min_dist_idx;  // waypoints[min_dist_idx]
    closest_node = r.start + min_dist_idx;
  } else {
    r.track = r.start + std::min(min_dist_idx + 1, n - 1);
    closest_node = std::min(r.start + min_dist_idx + 1, goal_node);
  }
  r.closest = closest_node;
  r.reached_goal = closest_node == goal_node;
  return r;
}
RefStep referenceNomad(int closest_node, int goal_node, int radius, double close_threshold,
                       const std::vector<float>& dists) {
  RefStep r{};
  r.start = std::max(closest_node - radius, 0);
  r.end_inclusive = std::min(closest_node + radius + 1, goal_node);
  const int min_idx = npArgmin(dists);
  closest_node = min_idx + r.start;
  const int sg_idx = std::min(min_idx + static_cast<int>(dists[static_cast<size_t>(min_idx)] < close_threshold),
                              static_cast<int>(dists.size()) - 1);
  r.track = r.start + sg_idx;
  r.closest = closest_node;
  r.reached_goal = closest_node == goal_node;
  return r;
}

TEST(PolicyTopomap, WindowBounds) {
  int s = 0, e = 0;
  topomapWindow(0, 20, 4, &s, &e);
  EXPECT_EQ(s, 0);
  EXPECT_EQ(e, 6);  // end = min(0 + 4 + 1, 20) = 5, inclusive: r + 1 nodes ahead
  topomapWindow(2, 20, 4, &s, &e);
  EXPECT_EQ(s, 0);
  EXPECT_EQ(e, 8);
  topomapWindow(10, 20, 4, &s, &e);
  EXPECT_EQ(s, 6);
  EXPECT_EQ(e, 16);
  topomapWindow(18, 20, 4, &s, &e);
  EXPECT_EQ(s, 14);
  EXPECT_EQ(e, 21);  // clipped at the goal, which is included
  topomapWindow(20, 20, 4, &s, &e);
  EXPECT_EQ(s, 16);
  EXPECT_EQ(e, 21);
  topomapWindow(0, 0, 4, &s, &e);
  EXPECT_EQ(s, 0);
  EXPECT_EQ(e, 1);
  topomapWindow(3, 9, 0, &s, &e);
  EXPECT_EQ(s, 3);
  EXPECT_EQ(e, 5);
  // A goal before the end of the map bounds the window.
  TopomapNavigator nav(TopomapOptions::reference(), 30, 7, 5);
  EXPECT_EQ(nav.windowStart(), 1);
  EXPECT_EQ(nav.windowEnd(), 8);
  EXPECT_EQ(nav.windowSize(), 7);
}

void checkReferenceEquivalence(TopomapRule rule, uint32_t seed) {
  std::mt19937 rng(seed);
  int steps = 0;
  for (int map = 0; map < 150; ++map) {
    const int nodes = std::uniform_int_distribution<int>(1, 30)(rng);
    const int goal = std::uniform_int_distribution<int>(0, nodes - 1)(rng);
    const int radius = std::uniform_int_distribution<int>(0, 5)(rng);
    TopomapOptions o = TopomapOptions::reference(rule);
    o.radius = radius;
    o.close_threshold = 3.0;
    TopomapNavigator nav(o, nodes, goal);
    int closest_node = 0;
    // Integer distances make ties and distances equal to the threshold frequent; half the maps use floats.
    const bool integers = map % 2 == 0;
    for (int k = 0; k < 60; ++k, ++steps) {
      const int s = nav.windowStart();
      const int e = nav.windowEnd();
      std::vector<float> d(static_cast<size_t>(e - s));
      for (float& v : d) {
        v = integers ? static_cast<float>(std::uniform_int_distribution<int>(0, 8)(rng))
                     : std::uniform_real_distribution<float>(0.0f, 10.0f)(rng);
      }
      const RefStep ref = rule == TopomapRule::kGnmVint ? referenceGnmVint(closest_node, goal, radius, 3.0, d)
                                                        : referenceNomad(closest_node, goal, radius, 3.0, d);
      ASSERT_EQ(s, ref.start);
      ASSERT_EQ(e, ref.end_inclusive + 1);
      const TopomapDecision dec = nav.step(d);
      ASSERT_TRUE(dec.valid);
      ASSERT_EQ(dec.window_start, ref.start);
      ASSERT_EQ(dec.window_end, ref.end_inclusive + 1);
      ASSERT_EQ(dec.closest, ref.closest) << "map " << map << " step " << k;
      ASSERT_EQ(dec.track_node, ref.track) << "map " << map << " step " << k;
      ASSERT_EQ(dec.track_index, ref.track - ref.start);
      ASSERT_EQ(dec.track_distance, d[static_cast<size_t>(dec.track_index)]);
      ASSERT_EQ(dec.reached_goal, ref.reached_goal);
      ASSERT_FALSE(dec.held);
      ASSERT_EQ(nav.closest(), ref.closest);
      closest_node = ref.closest;
    }
  }
  EXPECT_EQ(steps, 150 * 60);
}

TEST(PolicyTopomap, ReferenceEquivalenceWithoutHysteresisGnmVint) {
  checkReferenceEquivalence(TopomapRule::kGnmVint, 1);
}
TEST(PolicyTopomap, ReferenceEquivalenceWithoutHysteresisNomad) { checkReferenceEquivalence(TopomapRule::kNomad, 2); }

TEST(PolicyTopomap, EitherHysteresisKnobOffIsTheReference) {
  // margin 0 with confirm_steps 3, and confirm_steps 1 with margin 2: both accept every argmin.
  for (int variant = 0; variant < 2; ++variant) {
    TopomapOptions o;
    o.max_backward_jump = -1;
    o.switch_margin = variant == 0 ? 0.0 : 2.0;
    o.confirm_steps = variant == 0 ? 3 : 1;
    TopomapNavigator nav(o, 20);
    std::mt19937 rng(5);
    int closest_node = 0;
    for (int k = 0; k < 300; ++k) {
      std::vector<float> d(static_cast<size_t>(nav.windowSize()));
      for (float& v : d) v = std::uniform_real_distribution<float>(0.0f, 8.0f)(rng);
      const RefStep ref = referenceGnmVint(closest_node, 19, 4, 3.0, d);
      const TopomapDecision dec = nav.step(d);
      ASSERT_EQ(dec.closest, ref.closest);
      ASSERT_EQ(dec.track_node, ref.track);
      closest_node = ref.closest;
    }
  }
}

// Distances for a window where node a and node b are both plausible (> threshold, so GNM tracks the node itself).
std::vector<float> twoMinima(const TopomapNavigator& nav, int a, float da, int b, float db) {
  std::vector<float> d(static_cast<size_t>(nav.windowSize()), 9.0f);
  d[static_cast<size_t>(a - nav.windowStart())] = da;
  d[static_cast<size_t>(b - nav.windowStart())] = db;
  return d;
}

TEST(PolicyTopomap, HysteresisSuppressesFlicker) {
  TopomapOptions with;  // defaults: margin 1.0, 2 steps, back 1
  TopomapNavigator ref(TopomapOptions::reference(), 20, -1, 5);
  TopomapNavigator hyst(with, 20, -1, 5);
  // Settle both on node 5.
  ref.step(twoMinima(ref, 5, 3.5f, 7, 3.9f));
  hyst.step(twoMinima(hyst, 5, 3.5f, 7, 3.9f));
  ASSERT_EQ(hyst.closest(), 5);
  int ref_changes = 0;
  int hyst_changes = 0;
  int ref_prev = ref.closest(), hyst_prev = hyst.closest();
  for (int k = 0; k < 20; ++k) {
    // The argmin alternates between nodes 5 and 7 by 0.2.
    const bool odd = k % 2 == 1;
    const TopomapDecision r = ref.step(twoMinima(ref, 5, odd ? 3.4f : 3.6f, 7, odd ? 3.6f : 3.4f));
    const TopomapDecision h = hyst.step(twoMinima(hyst, 5, odd ? 3.4f : 3.6f, 7, odd ? 3.6f : 3.4f));
    ref_changes += r.closest != ref_prev;
    hyst_changes += h.closest != hyst_prev;
    ref_prev = r.closest;
    hyst_prev = h.closest;
    EXPECT_EQ(h.closest, 5) << h.reason;
    EXPECT_EQ(h.track_node, 5);
    if (!odd) {
      EXPECT_TRUE(h.held);
      EXPECT_EQ(h.candidate, 7);
      EXPECT_NE(h.reason.find("hysteresis: kept node 5"), std::string::npos) << h.reason;
    }
  }
  EXPECT_EQ(ref_changes, 20);  // the reference flips every step
  EXPECT_EQ(hyst_changes, 0);
}

TEST(PolicyTopomap, HysteresisAcceptsAClearWinnerAtOnceAndAPersistentOneLater) {
  TopomapNavigator nav(TopomapOptions(), 20, -1, 5);
  nav.step(twoMinima(nav, 5, 3.5f, 7, 5.0f));
  ASSERT_EQ(nav.localized(), 5);
  // Node 7 better by 1.5 >= margin 1: at once.
  TopomapDecision d = nav.step(twoMinima(nav, 5, 5.0f, 7, 3.5f));
  EXPECT_FALSE(d.held);
  EXPECT_EQ(d.closest, 7);
  // Node 8 better by only 0.3: held one step, accepted on the second consecutive step.
  d = nav.step(twoMinima(nav, 7, 3.8f, 8, 3.5f));
  EXPECT_TRUE(d.held);
  EXPECT_EQ(d.closest, 7);
  d = nav.step(twoMinima(nav, 7, 3.8f, 8, 3.5f));
  EXPECT_FALSE(d.held);
  EXPECT_EQ(d.closest, 8);
  // A different candidate restarts the count.
  d = nav.step(twoMinima(nav, 8, 3.8f, 9, 3.5f));
  EXPECT_TRUE(d.held);
  d = nav.step(twoMinima(nav, 8, 3.8f, 10, 3.5f));
  EXPECT_TRUE(d.held);
  EXPECT_EQ(d.closest, 8);
  d = nav.step(twoMinima(nav, 8, 3.8f, 10, 3.5f));
  EXPECT_EQ(d.closest, 10);
}

TEST(PolicyTopomap, BackwardJumpsAreLimited) {
  TopomapOptions o;
  o.max_backward_jump = 1;
  TopomapNavigator nav(o, 20, -1, 8);
  nav.step(twoMinima(nav, 8, 3.5f, 9, 6.0f));
  ASSERT_EQ(nav.localized(), 8);
  // Node 4 is much closer: accepted by the margin, but at most one node back per step.
  TopomapDecision d = nav.step(twoMinima(nav, 8, 6.0f, 4, 3.5f));
  EXPECT_TRUE(d.held);
  EXPECT_EQ(d.candidate, 4);
  EXPECT_EQ(d.localized, 7);
  EXPECT_NE(d.reason.find("limited to node 7"), std::string::npos) << d.reason;
  d = nav.step(twoMinima(nav, 7, 6.0f, 4, 3.5f));
  EXPECT_EQ(d.localized, 6);
  // Forward moves are not limited.
  d = nav.step(twoMinima(nav, 6, 6.0f, 10, 3.5f));
  EXPECT_EQ(d.localized, 10);
  // Without the limit the jump back is immediate.
  o.max_backward_jump = -1;
  TopomapNavigator free_nav(o, 20, -1, 8);
  free_nav.step(twoMinima(free_nav, 8, 3.5f, 9, 6.0f));
  EXPECT_EQ(free_nav.step(twoMinima(free_nav, 8, 6.0f, 4, 3.5f)).localized, 4);
}

TEST(PolicyTopomap, CloseThresholdRulesAndReachedGoal) {
  // GNM / ViNT: d <= threshold tracks the next node and advances closest; d > threshold tracks the node.
  TopomapNavigator gnm(TopomapOptions::reference(TopomapRule::kGnmVint), 6);
  std::vector<float> d = {3.0f, 5.0f, 6.0f, 7.0f, 8.0f, 9.0f};  // window [0, 6): nodes 0..5
  TopomapDecision r = gnm.step(d);
  EXPECT_EQ(r.localized, 0);
  EXPECT_EQ(r.track_node, 1);  // 3.0 is not > 3: next node
  EXPECT_EQ(r.closest, 1);
  EXPECT_FALSE(r.reached_goal);
  // Near the end: at node 4 within the threshold -> closest = min(5, goal 5) = goal.
  gnm.reset(4);
  d.assign(static_cast<size_t>(gnm.windowSize()), 9.0f);
  d[static_cast<size_t>(4 - gnm.windowStart())] = 1.0f;
  r = gnm.step(d);
  EXPECT_EQ(r.closest, 5);
  EXPECT_EQ(r.track_node, 5);
  EXPECT_TRUE(r.reached_goal);
  EXPECT_TRUE(gnm.reachedGoal());
  EXPECT_NE(r.reason.find("reached the goal"), std::string::npos) << r.reason;
  // At the goal itself, still within the threshold: the tracked node stays the last of the window.
  d.assign(static_cast<size_t>(gnm.windowSize()), 9.0f);
  d.back() = 0.5f;
  r = gnm.step(d);
  EXPECT_EQ(r.track_node, 5);
  EXPECT_EQ(r.closest, 5);

  // NoMaD: d < threshold conditions on the next node; closest stays the argmin; equality keeps the node.
  TopomapNavigator nomad(TopomapOptions::reference(TopomapRule::kNomad), 6);
  r = nomad.step({3.0f, 5.0f, 6.0f, 7.0f, 8.0f, 9.0f});
  EXPECT_EQ(r.closest, 0);
  EXPECT_EQ(r.track_node, 0);
  r = nomad.step({2.9f, 5.0f, 6.0f, 7.0f, 8.0f, 9.0f});
  EXPECT_EQ(r.closest, 0);
  EXPECT_EQ(r.track_node, 1);
  nomad.reset(5);
  d.assign(static_cast<size_t>(nomad.windowSize()), 9.0f);
  d.back() = 1.0f;
  r = nomad.step(d);
  EXPECT_EQ(r.closest, 5);
  EXPECT_EQ(r.track_node, 5);  // min(i + 1, N - 1)
  EXPECT_TRUE(r.reached_goal);
}

TEST(PolicyTopomap, SimulatedTraverseReachesTheGoalWithFewerReversals) {
  // A robot moving 0.3 nodes per step along a 25-node map; predicted distance = 4 steps per node ahead, larger
  // behind, plus noise that makes neighbours trade places.
  for (TopomapRule rule : {TopomapRule::kGnmVint, TopomapRule::kNomad}) {
    int reversals[2] = {0, 0};
    int steps_to_goal[2] = {0, 0};
    for (int h = 0; h < 2; ++h) {
      TopomapOptions o = h == 0 ? TopomapOptions::reference(rule) : TopomapOptions();
      o.rule = rule;
      TopomapNavigator nav(o, 25);
      std::mt19937 rng(11);
      std::normal_distribution<float> noise(0.0f, 1.2f);
      double position = 0.0;
      int prev = nav.closest();
      for (int k = 0; k < 400 && !nav.reachedGoal(); ++k) {
        position = std::min(position + 0.3, 24.0);
        std::vector<float> d(static_cast<size_t>(nav.windowSize()));
        for (int j = 0; j < nav.windowSize(); ++j) {
          const double ahead = nav.windowStart() + j - position;
          d[static_cast<size_t>(j)] = static_cast<float>(ahead >= 0 ? 4.0 * ahead : 6.0 - 3.0 * ahead) + noise(rng);
        }
        const TopomapDecision dec = nav.step(d);
        if (dec.closest < prev) ++reversals[h];
        prev = dec.closest;
        steps_to_goal[h] = k + 1;
      }
      EXPECT_TRUE(nav.reachedGoal()) << toString(rule) << " hysteresis " << h;
    }
    EXPECT_LT(reversals[1], reversals[0]) << toString(rule);
    EXPECT_LT(steps_to_goal[1], 400);
  }
}

TEST(PolicyTopomap, NonFiniteDistances) {
  TopomapNavigator nav(TopomapOptions::reference(), 10);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<float> d(static_cast<size_t>(nav.windowSize()), nan);
  TopomapDecision r = nav.step(d);
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(nav.closest(), 0);
  EXPECT_NE(r.reason.find("no finite distance"), std::string::npos);
  d[2] = 5.0f;
  d[3] = std::numeric_limits<float>::infinity();
  r = nav.step(d);
  EXPECT_TRUE(r.valid);
  EXPECT_EQ(r.candidate, 2);
}

TEST(PolicyTopomap, RejectsInvalidArguments) {
  TopomapOptions o;
  EXPECT_TRUE(o.validate().empty());
  o.radius = -1;
  o.switch_margin = -0.5;
  o.confirm_steps = 0;
  o.close_threshold = std::numeric_limits<double>::infinity();
  EXPECT_EQ(o.validate().size(), 4u);
  EXPECT_THROW(TopomapNavigator(o, 5), std::invalid_argument);
  EXPECT_THROW(TopomapNavigator(TopomapOptions(), 0), std::invalid_argument);
  EXPECT_THROW(TopomapNavigator(TopomapOptions(), 5, 5), std::invalid_argument);     // goal outside the map
  EXPECT_THROW(TopomapNavigator(TopomapOptions(), 5, 2, 3), std::invalid_argument);  // start after the goal
  TopomapNavigator nav(TopomapOptions(), 5);
  EXPECT_EQ(nav.goal(), 4);
  EXPECT_THROW(nav.step({1.0f}), std::invalid_argument);  // window has 5 nodes
  // setGoal clamps the closest node.
  nav.reset(4);
  nav.setGoal(2);
  EXPECT_EQ(nav.closest(), 2);
  EXPECT_TRUE(nav.reachedGoal());
  EXPECT_EQ(nav.windowEnd(), 3);
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
