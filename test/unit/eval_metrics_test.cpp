// uni_nav::eval metrics against hand-computed windows: ADE / FDE, ADE_shape with a known scale, heading, the
// stationary split, equal weighting across trajectories with unequal window counts, windows and goals, baselines,
// bootstrap and the paired Wilcoxon test (against brute-force enumeration).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "uni_nav/eval/metrics.h"

using namespace uni_nav::eval;

namespace {

Path line(double dx, double dy, int n = 5, double ox = 0.0, double oy = 0.0) {
  Path p;
  for (int k = 1; k <= n; ++k) p.push_back({ox + k * dx, oy + k * dy});
  return p;
}

Window window(int traj, Path truth) {
  Window w;
  w.traj = traj;
  w.truth = std::move(truth);
  w.path_m = pathLength(w.truth);
  w.stationary = w.path_m < 0.25;
  return w;
}

MetricOptions noBootstrap() {
  MetricOptions o;
  o.bootstrap_samples = 0;
  return o;
}

}  // namespace

TEST(EvalMetrics, AdeFdeOfAnOffsetPrediction) {
  const Path truth = line(1, 0);
  const Path pred = line(1, 0, 5, 0, 1);  // one metre to the left everywhere
  EXPECT_DOUBLE_EQ(ade(pred, truth, 5), 1.0);
  EXPECT_DOUBLE_EQ(fde(pred, truth, 5), 1.0);
  // Only the first H points count (NoMaD predicts 8).
  Path longer = pred;
  longer.push_back({100, 100});
  EXPECT_DOUBLE_EQ(ade(longer, truth, 5), 1.0);
  // a linearly growing error: |e_k| = k * 0.1 -> ADE = 0.3, FDE = 0.5
  EXPECT_NEAR(ade(line(1, 0.1), truth, 5), 0.3, 1e-12);
  EXPECT_NEAR(fde(line(1, 0.1), truth, 5), 0.5, 1e-12);
  EXPECT_THROW(ade(line(1, 0, 3), truth, 5), std::invalid_argument);
}

TEST(EvalMetrics, ShapeScaleIsTheLeastSquaresFactorPerTrajectory) {
  // Trajectory 0: predictions half the true length -> scale 2, shape errors 0.
  // Trajectory 1: predictions three times the truth -> scale 1/3.
  std::vector<Window> w = {window(0, line(0.2, 0)), window(0, line(0.3, 0.1)), window(1, line(0.25, -0.05))};
  std::vector<Path> p;
  for (const Path& t : {w[0].truth, w[1].truth}) {
    Path q;
    for (const auto& pt : t) q.push_back({0.5 * pt.x, 0.5 * pt.y});
    p.push_back(q);
  }
  {
    Path q;
    for (const auto& pt : w[2].truth) q.push_back({3 * pt.x, 3 * pt.y});
    p.push_back(q);
  }
  const ModelScores s = scoreModel(w, p, 2, noBootstrap());
  EXPECT_NEAR(s.trajectories[0].scale, 2.0, 1e-12);
  EXPECT_NEAR(s.trajectories[1].scale, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.stat(Metric::kAdeShape, Category::kAll).mean, 0.0, 1e-12);
  EXPECT_NEAR(s.stat(Metric::kFdeShape, Category::kAll).mean, 0.0, 1e-12);
  // Plain ADE of trajectory 0: mean over its windows of mean_k |0.5 p_k| = 0.5 * mean_k |p_k|.
  const double a0 = 0.5 * 0.2 * 3.0, a1 = 0.5 * std::hypot(0.3, 0.1) * 3.0;
  const double a2 = 2 * std::hypot(0.25, 0.05) * 3.0;  // |3p - p| = 2|p|, mean of k = 3
  EXPECT_NEAR(s.trajectories[0].mean[0][static_cast<int>(Metric::kAde)], (a0 + a1) / 2, 1e-12);
  EXPECT_NEAR(s.stat(Metric::kAde, Category::kAll).mean, ((a0 + a1) / 2 + a2) / 2, 1e-12);
}

TEST(EvalMetrics, ShapeScaleWithAResidual) {
  // truth (k, 0), prediction (k, 1): a = sum k^2 / sum (k^2 + 1) = 55 / 60.
  std::vector<Window> w = {window(0, line(1, 0))};
  std::vector<Path> p = {line(1, 0, 5, 0, 1)};
  const ModelScores s = scoreModel(w, p, 1, noBootstrap());
  const double a = 55.0 / 60.0;
  EXPECT_NEAR(s.trajectories[0].scale, a, 1e-12);
  double sum = 0.0;
  for (int k = 1; k <= 5; ++k) sum += std::hypot(a * k - k, a);
  EXPECT_NEAR(s.stat(Metric::kAdeShape, Category::kAll).mean, sum / 5, 1e-12);
  EXPECT_NEAR(s.stat(Metric::kFdeShape, Category::kAll).mean, std::hypot(5 * a - 5, a), 1e-12);
  // A prediction pointing backwards: the scale is clamped at 0 (unless negative scales are allowed).
  std::vector<Path> back = {line(-1, 0)};
  EXPECT_DOUBLE_EQ(scoreModel(w, back, 1, noBootstrap()).trajectories[0].scale, 0.0);
  MetricOptions neg = noBootstrap();
  neg.nonnegative_scale = false;
  EXPECT_NEAR(scoreModel(w, back, 1, neg).trajectories[0].scale, -1.0, 1e-12);
  // All-zero predictions: scale 1.
  std::vector<Path> still = {standStill(5)};
  EXPECT_DOUBLE_EQ(scoreModel(w, still, 1, noBootstrap()).trajectories[0].scale, 1.0);
}

TEST(EvalMetrics, HeadingOfTheFinalWaypoint) {
  const Path truth = line(1, 0);
  EXPECT_NEAR(headingErrorDeg(line(1, 1), truth, 5, 0.25), 45.0, 1e-9);
  EXPECT_NEAR(headingErrorDeg(line(-1, 0), truth, 5, 0.25), 180.0, 1e-9);
  EXPECT_NEAR(headingErrorDeg(line(0.2, -0.2), truth, 5, 0.25), 45.0, 1e-9);
  // wrap-around: -170 deg vs +170 deg is 20 deg
  const double a = 170.0 * M_PI / 180.0;
  EXPECT_NEAR(headingErrorDeg(line(std::cos(-a), std::sin(-a)), line(std::cos(a), std::sin(a)), 5, 0.25), 20.0, 1e-9);
  // zero prediction points straight ahead; truth to the left: 90 deg
  EXPECT_NEAR(headingErrorDeg(standStill(5), line(0, 0.5), 5, 0.25), 90.0, 1e-9);
  // true final waypoint too close: undefined, and left out of the averages
  EXPECT_TRUE(std::isnan(headingErrorDeg(line(1, 1), line(0.01, 0), 5, 0.25)));
  std::vector<Window> w = {window(0, line(1, 0)), window(0, line(0.01, 0))};
  std::vector<Path> p = {line(1, 1), line(0, 1)};
  const ModelScores s = scoreModel(w, p, 1, noBootstrap());
  EXPECT_NEAR(s.stat(Metric::kHeading, Category::kAll).mean, 45.0, 1e-9);
  EXPECT_EQ(s.stat(Metric::kHeading, Category::kAll).windows, 1);
}

TEST(EvalMetrics, EqualWeightAcrossTrajectoriesWithUnequalWindowCounts) {
  // Trajectory 0: one window with ADE 1; trajectory 1: three windows with ADE 3 -> 2 (a window average gives 2.5).
  std::vector<Window> w = {window(0, line(1, 0)), window(1, line(1, 0)), window(1, line(1, 0)),
                           window(1, line(1, 0))};
  std::vector<Path> p = {line(1, 0, 5, 0, 1), line(1, 0, 5, 0, 3), line(1, 0, 5, 0, -3), line(1, 0, 5, 3, 0)};
  const ModelScores s = scoreModel(w, p, 3, noBootstrap());  // trajectory 2 has no window
  EXPECT_NEAR(s.stat(Metric::kAde, Category::kAll).mean, 2.0, 1e-12);
  EXPECT_EQ(s.stat(Metric::kAde, Category::kAll).trajectories, 2);
  EXPECT_EQ(s.stat(Metric::kAde, Category::kAll).windows, 4);
  EXPECT_EQ(s.trajectories[2].windows[0], 0);
  EXPECT_TRUE(std::isnan(s.trajectories[2].mean[0][0]));
}

TEST(EvalMetrics, MovingAndStationaryCategories) {
  // Trajectory 0: a moving window (ADE 1) and a stationary one (path 0.2 m, ADE 0.5).
  // Trajectory 1: only moving windows (ADE 2 and 4).
  std::vector<Window> w = {window(0, line(1, 0)), window(0, line(0.04, 0)), window(1, line(1, 0)),
                           window(1, line(1, 0))};
  ASSERT_FALSE(w[0].stationary);
  ASSERT_TRUE(w[1].stationary);
  std::vector<Path> p = {line(1, 0, 5, 0, 1), line(0.04, 0, 5, 0, 0.5), line(1, 0, 5, 0, 2), line(1, 0, 5, 0, 4)};
  const ModelScores s = scoreModel(w, p, 2, noBootstrap());
  EXPECT_NEAR(s.stat(Metric::kAde, Category::kMoving).mean, (1.0 + 3.0) / 2, 1e-12);
  EXPECT_EQ(s.stat(Metric::kAde, Category::kMoving).trajectories, 2);
  EXPECT_EQ(s.stat(Metric::kAde, Category::kMoving).windows, 3);
  EXPECT_NEAR(s.stat(Metric::kAde, Category::kStationary).mean, 0.5, 1e-12);
  EXPECT_EQ(s.stat(Metric::kAde, Category::kStationary).trajectories, 1);
  EXPECT_NEAR(s.stat(Metric::kAde, Category::kAll).mean, ((1.0 + 0.5) / 2 + 3.0) / 2, 1e-12);
}

TEST(EvalMetrics, WindowsGoalsAndTheStationaryRule) {
  DatasetSplit split;
  split.name = "d";
  Trajectory tr;
  tr.name = "o_seg0";
  // 0.2 m per frame along a heading of 90 deg (y); the steps from frames 20..28 do not move.
  double y = 0.0;
  for (int i = 0; i < 40; ++i) {
    tr.position.push_back({1.0, y});
    tr.yaw.push_back(M_PI / 2);
    if (i < 20 || i >= 29) y += 0.2;
  }
  split.trajectories = {tr};
  WindowOptions o;
  o.context_steps = 5;
  o.horizon = 5;
  o.goal_min = 5;
  o.goal_max = 9;
  const std::vector<Window> w = selectWindows(split, o);
  ASSERT_EQ(w.front().t, 5);
  ASSERT_EQ(w.back().t, 39 - 5);
  ASSERT_EQ(static_cast<int>(w.size()), 30);
  for (const Window& x : w) {
    // truth in the local frame: forward is +y of the world
    ASSERT_EQ(x.truth.size(), 5u);
    ASSERT_EQ(x.past.size(), 6u);
    EXPECT_NEAR(x.past.back().x, 0.0, 1e-12);
    EXPECT_GE(x.goal_offset, 5);
    EXPECT_LE(x.goal_offset, 9);
    EXPECT_LE(x.goal_t, 39);
    EXPECT_EQ(x.goal_t, x.t + x.goal_offset);
    double path = 0.0;
    for (int k = 1; k <= 5; ++k) path += std::fabs(tr.position[x.t + k][1] - tr.position[x.t + k - 1][1]);
    EXPECT_NEAR(x.path_m, path, 1e-12);
    EXPECT_EQ(x.stationary, path < 0.25) << x.t;
  }
  EXPECT_NEAR(w[0].truth[0].x, 0.2, 1e-12);  // forward
  EXPECT_NEAR(w[0].truth[0].y, 0.0, 1e-12);
  // The steps 20..28 do not move: windows t = 19..25 see at most one 0.2 m step in their 5 (< 0.25 m).
  int stationary = 0;
  for (const Window& x : w) stationary += x.stationary;
  EXPECT_EQ(stationary, 7);
  EXPECT_FALSE(w[18 - 5].stationary);
  EXPECT_TRUE(w[19 - 5].stationary);
  EXPECT_TRUE(w[25 - 5].stationary);
  EXPECT_FALSE(w[26 - 5].stationary);
  // Goals: deterministic for a seed, another seed draws differently somewhere, all offsets reachable.
  EXPECT_EQ(selectWindows(split, o)[7].goal_offset, w[7].goal_offset);
  WindowOptions o2 = o;
  o2.seed = 99;
  const std::vector<Window> w2 = selectWindows(split, o2);
  bool differ = false;
  for (size_t i = 0; i < w.size(); ++i) differ |= w[i].goal_offset != w2[i].goal_offset;
  EXPECT_TRUE(differ);
  // The last windows cannot reach goal_max: the offset is capped by the trajectory's end.
  EXPECT_EQ(w.back().goal_t, 39);
  // Stride and the per-trajectory cap.
  o.stride = 3;
  EXPECT_EQ(selectWindows(split, o).size(), 10u);
  o.stride = 1;
  o.max_windows_per_trajectory = 4;
  const std::vector<Window> sub = selectWindows(split, o);
  ASSERT_EQ(sub.size(), 4u);
  EXPECT_EQ(sub.front().t, 5);
  EXPECT_EQ(sub.back().t, 34);
  o.goal_current = true;
  o.max_windows_per_trajectory = 0;
  for (const Window& x : selectWindows(split, o)) EXPECT_EQ(x.goal_t, x.t);
}

TEST(EvalMetrics, StationaryThresholdIsAPathBelowAQuarterMetre) {
  // Slow walks of 5 steps: 0.049 m per step (0.245 m) is near-stationary, 0.051 (0.255 m) is not.
  for (double step : {0.049, 0.051, 0.03, 0.2}) {
    DatasetSplit split;
    Trajectory tr;
    tr.name = "slow";
    for (int i = 0; i < 12; ++i) {
      tr.position.push_back({i * step, 0.0});
      tr.yaw.push_back(0.0);
    }
    split.trajectories = {tr};
    WindowOptions o;
    o.goal_min = 1;
    for (const Window& w : selectWindows(split, o)) {
      EXPECT_NEAR(w.path_m, 5 * step, 1e-12);
      EXPECT_EQ(w.stationary, 5 * step < 0.25) << step;
    }
  }
}

TEST(EvalMetrics, Baselines) {
  const Path past = {{-4, 0.5}, {-3, 0.4}, {-2, 0.3}, {-1, 0.2}, {-0.5, 0.1}, {0, 0}};
  const Path cv = constantVelocity(past, 5, 5);
  ASSERT_EQ(cv.size(), 5u);
  // mean velocity over the last 5 steps: ((0, 0) - (-4, 0.5)) / 5
  EXPECT_NEAR(cv[0].x, 0.8, 1e-12);
  EXPECT_NEAR(cv[0].y, -0.1, 1e-12);
  EXPECT_NEAR(cv[4].x, 4.0, 1e-12);
  EXPECT_NEAR(cv[4].y, -0.5, 1e-12);
  const Path cv1 = constantVelocity(past, 1, 2);
  EXPECT_NEAR(cv1[1].x, 1.0, 1e-12);
  EXPECT_NEAR(cv1[1].y, -0.2, 1e-12);
  for (const Point2& p : standStill(5)) EXPECT_EQ(p.x * p.x + p.y * p.y, 0.0);
  EXPECT_EQ(standStill(5).size(), 5u);
}

TEST(EvalMetrics, BootstrapInterval) {
  const std::vector<double> v = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, NAN};
  const Stat a = bootstrapMean(v, 2000, 0.95, 3);
  EXPECT_DOUBLE_EQ(a.mean, 5.5);
  EXPECT_EQ(a.trajectories, 10);
  EXPECT_LT(a.lo, a.mean);
  EXPECT_GT(a.hi, a.mean);
  EXPECT_GT(a.lo, 3.0);  // the standard error is ~0.9
  EXPECT_LT(a.hi, 8.0);
  const Stat b = bootstrapMean(v, 2000, 0.95, 3);
  EXPECT_EQ(a.lo, b.lo);
  const Stat one = bootstrapMean({2.5}, 2000, 0.95, 3);
  EXPECT_DOUBLE_EQ(one.lo, 2.5);
  EXPECT_DOUBLE_EQ(one.hi, 2.5);
  EXPECT_FALSE(bootstrapMean({NAN}, 100, 0.95, 3).valid());
}

TEST(EvalMetrics, WilcoxonAgainstEnumeration) {
  double w = 0.0;
  // all five differences positive: W+ = 15, p = 2 / 32
  EXPECT_NEAR(wilcoxonSignedRank({1, 2, 3, 4, 5}, &w), 2.0 / 32, 1e-12);
  EXPECT_DOUBLE_EQ(w, 15.0);
  EXPECT_DOUBLE_EQ(wilcoxonSignedRank({}, &w), 1.0);
  EXPECT_DOUBLE_EQ(wilcoxonSignedRank({0, 0}, &w), 1.0);
  // random vectors with ties and zeros against brute force over the 2^n sign patterns
  std::mt19937 rng(5);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 9);
    std::vector<double> d;
    for (int i = 0; i < n; ++i) d.push_back(static_cast<int>(rng() % 7) - 3);  // ties and zeros
    std::vector<double> nz;
    for (double x : d)
      if (x != 0) nz.push_back(x);
    const int m = static_cast<int>(nz.size());
    // average ranks of |nz|
    std::vector<double> r(m);
    for (int i = 0; i < m; ++i) {
      int less = 0, equal = 0;
      for (int j = 0; j < m; ++j) {
        less += std::fabs(nz[j]) < std::fabs(nz[i]);
        equal += std::fabs(nz[j]) == std::fabs(nz[i]);
      }
      r[i] = less + (equal + 1) / 2.0;
    }
    double obs = 0.0, total = 0.0;
    for (int i = 0; i < m; ++i) {
      total += r[i];
      if (nz[i] > 0) obs += r[i];
    }
    double p = 0.0;
    for (int mask = 0; mask < (1 << m); ++mask) {
      double s = 0.0;
      for (int i = 0; i < m; ++i)
        if (mask & (1 << i)) s += r[i];
      if (std::fabs(s - total / 2) >= std::fabs(obs - total / 2) - 1e-9) p += 1.0 / (1 << m);
    }
    if (m == 0) p = 1.0;
    EXPECT_NEAR(wilcoxonSignedRank(d, &w), p, 1e-12) << "trial " << trial;
    if (m) {
      EXPECT_DOUBLE_EQ(w, obs);
    }
  }
}

TEST(EvalMetrics, PairedComparison) {
  // Model a is better than b on every one of 8 trajectories by 0.1 m; then one trajectory reversed.
  std::vector<Window> w;
  std::vector<Path> pa, pb;
  for (int t = 0; t < 8; ++t)
    for (int k = 0; k < 2 + t % 3; ++k) {
      w.push_back(window(t, line(1, 0)));
      pa.push_back(line(1, 0, 5, 0, 0.2 + 0.01 * t));
      pb.push_back(line(1, 0, 5, 0, 0.3 + 0.01 * t));
    }
  MetricOptions o;
  o.bootstrap_samples = 500;
  const ModelScores a = scoreModel(w, pa, 8, o), b = scoreModel(w, pb, 8, o);
  const PairedComparison c = comparePaired(a, b, Metric::kAde, Category::kAll, o);
  EXPECT_EQ(c.trajectories, 8);
  EXPECT_NEAR(c.mean_diff, -0.1, 1e-12);
  EXPECT_NEAR(c.lo, -0.1, 1e-9);
  EXPECT_NEAR(c.hi, -0.1, 1e-9);
  EXPECT_EQ(c.a_lower, 8);
  EXPECT_EQ(c.b_lower, 0);
  EXPECT_NEAR(c.p_value, 2.0 / 256, 1e-12);
  const PairedComparison r = comparePaired(b, a, Metric::kAde, Category::kAll, o);
  EXPECT_NEAR(r.mean_diff, 0.1, 1e-12);
  EXPECT_EQ(r.b_lower, 8);
  // no stationary windows: nothing to compare
  EXPECT_EQ(comparePaired(a, b, Metric::kAde, Category::kStationary, o).trajectories, 0);
  EXPECT_THROW(scoreModel(w, std::vector<Path>(pa.begin(), pa.end() - 1), 8, o), std::invalid_argument);
}
