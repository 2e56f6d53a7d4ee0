// Offline trajectory-prediction metrics of navigation policies on identical windows (the paper's RQ2/RQ3 protocol).
// ROS-free, torch-free; everything in metres in the local frame of the window's current frame (x forward along its
// yaw, y left), as the training labels are.
//
// Windows: frame t of a trajectory with C context steps before it and H true future waypoints after it, at the
// waypoint spacing s (frames per step): t in [C s, N - 1 - max(H, goal_min) s], every `stride` frames. The goal is
// the frame t + k s with k drawn uniformly from [goal_min, min(goal_max, (N - 1 - t) / s)] by a generator keyed on
// (seed, trajectory name, t), so every model sees the same goal whatever else is evaluated; goal_current makes k = 0.
//
// Per window, with predictions p^_1..H and truth p_1..H (the first H predicted waypoints):
//   ADE = mean_k |p^_k - p_k|, FDE = |p^_H - p_H|;
//   ADE_shape, FDE_shape: the same with p^ scaled by one least-squares factor per trajectory,
//     a = sum p^.p / sum p^.p^ over all waypoints of all the trajectory's windows (>= 0 unless allowed negative;
//     1 when every prediction is zero);
//   heading error = |wrap(atan2(p^_H) - atan2(p_H))| in degrees: the direction of the final waypoint, defined when
//     |p_H| >= heading_min_m (a prediction of zero motion points straight ahead);
//   near-stationary: the 2-D path through the H true waypoints from the origin is below 0.25 m (the paper's rule
//     over 5 consecutive steps; H = 5 at 4 Hz).
// Aggregation: the mean over the windows of each trajectory (per category: all, moving, stationary), then the mean
// over trajectories with equal weight, with a percentile bootstrap interval over trajectories. Paired comparison of
// two models on the same windows: per-trajectory differences, a paired bootstrap interval of their mean and the exact
// Wilcoxon signed-rank test (two-sided; zero differences dropped, tied ranks averaged).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/eval/dataset.h"

namespace uni_nav {
namespace eval {

struct Point2 {
  double x = 0.0;
  double y = 0.0;
};
using Path = std::vector<Point2>;

struct WindowOptions {
  int context_steps = 5;    ///< C: steps of history a window needs (the largest model context and the baseline's)
  int waypoint_spacing = 1; ///< s: frames per step
  int horizon = 5;          ///< H: true future waypoints
  int stride = 1;           ///< frames between windows
  int goal_min = 5;         ///< goal offset range in steps (inclusive)
  int goal_max = 9;
  bool goal_current = false;  ///< goal = the current frame
  uint64_t seed = 0;
  double stationary_path_m = 0.25;
  int max_windows_per_trajectory = 0;  ///< > 0: evenly spaced subset
  std::vector<std::string> validate() const;
};

struct Window {
  int traj = 0;          ///< index in the split's trajectories
  int t = 0;             ///< current (newest context) frame
  int goal_t = 0;
  int goal_offset = 0;   ///< steps
  Path truth;            ///< H waypoints
  Path past;             ///< C + 1 past positions, oldest first; the last is (0, 0)
  double path_m = 0.0;   ///< 2-D path through the truth from the origin
  bool stationary = false;
};

/// The windows of a split (see the header comment), in trajectory order then time.
std::vector<Window> selectWindows(const DatasetSplit& split, const WindowOptions& options);
/// R(yaw_t)^T (p_i - p_t) for frame i of a trajectory.
Point2 localPoint(const Trajectory& traj, int t, int i);
double pathLength(const Path& path);  ///< from the origin through the points

enum class Metric { kAde = 0, kFde, kAdeShape, kFdeShape, kHeading };
constexpr int kMetrics = 5;
const char* toString(Metric m);
enum class Category { kAll = 0, kMoving, kStationary };
constexpr int kCategories = 3;
const char* toString(Category c);

struct MetricOptions {
  int horizon = 5;
  double heading_min_m = 0.25;
  bool nonnegative_scale = true;
  int bootstrap_samples = 2000;
  double confidence = 0.95;
  uint64_t seed = 1;
  std::vector<std::string> validate() const;
};

double ade(const Path& prediction, const Path& truth, int horizon, double scale = 1.0);
double fde(const Path& prediction, const Path& truth, int horizon, double scale = 1.0);
/// NaN when |truth_H| < min_m.
double headingErrorDeg(const Path& prediction, const Path& truth, int horizon, double min_m);
/// The least-squares scale of predictions onto truths (first `horizon` points of each pair).
double fitScale(const std::vector<const Path*>& predictions, const std::vector<const Path*>& truths, int horizon,
                bool nonnegative);

/// Baselines: zero motion, and the mean velocity of the last `steps` context steps continued for H steps.
Path standStill(int horizon);
Path constantVelocity(const Path& past, int steps, int horizon);

struct Stat {
  double mean = 0.0;
  double lo = 0.0;  ///< bootstrap interval
  double hi = 0.0;
  int trajectories = 0;  ///< that contribute
  int windows = 0;
  bool valid() const { return trajectories > 0; }
};

struct TrajectoryScore {
  double scale = 1.0;
  std::array<int, kCategories> windows{};
  std::array<int, kCategories> heading_windows{};
  std::array<std::array<double, kMetrics>, kCategories> mean{};  ///< NaN where no window
};

struct WindowScore {
  std::array<double, kMetrics> value{};  ///< heading NaN when undefined
};

struct ModelScores {
  std::vector<WindowScore> windows;
  std::vector<TrajectoryScore> trajectories;  ///< one per trajectory of the split (windows 0 when it has none)
  std::array<std::array<Stat, kMetrics>, kCategories> stats{};
  const Stat& stat(Metric m, Category c) const { return stats[static_cast<int>(c)][static_cast<int>(m)]; }
};

/// Scores predictions (one per window, at least H points each) of one model. Throws std::invalid_argument on a size
/// mismatch.
ModelScores scoreModel(const std::vector<Window>& windows, const std::vector<Path>& predictions, int trajectories,
                       const MetricOptions& options);

/// Mean and percentile bootstrap interval of values (NaNs ignored); seeded, deterministic.
Stat bootstrapMean(const std::vector<double>& values, int samples, double confidence, uint64_t seed);

struct PairedComparison {
  Metric metric = Metric::kAde;
  Category category = Category::kAll;
  int trajectories = 0;        ///< with a value for both
  double mean_a = 0.0, mean_b = 0.0;
  double mean_diff = 0.0;      ///< a - b (negative: a has the lower error)
  double lo = 0.0, hi = 0.0;   ///< paired bootstrap interval of mean_diff
  int a_lower = 0, b_lower = 0;  ///< trajectories where a (b) has the lower error
  double wilcoxon_w_plus = 0.0;  ///< sum of the ranks of the positive differences
  double p_value = 1.0;          ///< exact two-sided Wilcoxon signed-rank p
};
PairedComparison comparePaired(const ModelScores& a, const ModelScores& b, Metric metric, Category category,
                               const MetricOptions& options);
/// Exact two-sided Wilcoxon signed-rank test of differences (zeros dropped, ties given average ranks, the exact
/// conditional null distribution). Returns p (1 when nothing is left); *w_plus receives the statistic.
double wilcoxonSignedRank(const std::vector<double>& differences, double* w_plus);

}  // namespace eval
}  // namespace uni_nav
