// Windowed evaluation of recovered trajectories against ground truth (the paper's metric recovery table): TUM
// association (greedy one-to-one matching of stamps closer than max_dt_s, closest first), windows of the pipeline's
// length over the ground truth's span, per window the estimate file with most associated poses, scored when it
// covers min_coverage of the window's expected frames; per scored window the metric ATE (RMSE after a rigid SE(3)
// alignment, Horn / Umeyama without scale: the TUM benchmark's evaluate_ate) and the scale error (|k - 1| in %, k the
// estimate's scale relative to the truth from a Sim(3) alignment; only where the truth moved at least min_motion_m);
// medians; the coverage. ROS-free.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "uni_nav/trajectory/geometry.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace trajectory {

struct EvalOptions {
  double max_dt_s = 0.02;     ///< association, s, (0, 1]
  double window_s = 12.0;     ///< window length (48 frames at 4 Hz), s, > 0
  double stride_s = 0.0;      ///< between window starts; 0 = window_s (no overlap), s, >= 0
  double rate_hz = 4.0;       ///< the estimate's frame rate: a window expects window_s * rate_hz poses, > 0
  double min_coverage = 0.9;  ///< a window is scored when it has this share of them, (0, 1]
  double min_motion_m = 0.5;  ///< the truth's path length in a window below which no scale error is given, >= 0
  std::vector<std::string> validate() const;
};

struct Association {
  size_t est = 0, gt = 0;
  double dt = 0;
};
/// Greedy one-to-one association (TUM associate.py): pairs with |t_est - t_gt| < max_dt, closest first; sorted by
/// the estimate's index.
std::vector<Association> associate(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt, double max_dt);

/// An interval of the truth's time marked for separate rows ("vio_failure", "occluded", "carried").
struct EvalInterval {
  std::string kind;
  double t_start = 0, t_end = 0;
};
/// The intervals of a uni_synth scene.json (vio.failure / vio.failures, occlusions, carries); empty when none.
std::vector<EvalInterval> sceneIntervals(const nlohmann::ordered_json& scene);

struct WindowScore {
  double t_start = 0, t_end = 0;
  int expected = 0, associated = 0;
  int estimate = -1;  ///< index of the estimate file used, -1 none
  bool scored = false;
  double ate_m = 0;            ///< scored windows
  double scale_error_pct = 0;  ///< scored windows with has_scale
  bool has_scale = false;
  double scale = 0;            ///< k: the estimate's length per true metre
  double gt_motion_m = 0;
  std::vector<std::string> marks;  ///< kinds of the intervals it overlaps
};

struct EvalSummary {
  int windows = 0, scored = 0, with_scale = 0;
  double median_scale_error_pct = 0, median_ate_m = 0;  ///< NaN when nothing scored
  double coverage = 0;  ///< associated poses / expected poses over the truth's span
};

struct EvalResult {
  std::vector<WindowScore> windows;
  EvalSummary all;
  /// Per subset: "clean" (no interval), and each interval kind.
  std::vector<std::pair<std::string, EvalSummary>> subsets;
  nlohmann::ordered_json toJson(const std::vector<std::string>& estimate_names) const;
};

/// Scores the estimates (each one trajectory in its own gauge: segments of one recovery) against the truth.
EvalResult evaluate(const std::vector<std::vector<StampedPose>>& estimates, const std::vector<StampedPose>& gt,
                    const EvalOptions& options, const std::vector<EvalInterval>& intervals = {});

/// Rigid (or with_scale) alignment of the associated positions of est onto gt; false with fewer than 3 pairs.
bool alignTrajectory(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt,
                     const std::vector<Association>& pairs, bool with_scale, Sim3* out);

/// The paper's table (Markdown): | Dataset | Method | Windows scored | Scale err. (%) | Metric ATE (m) |, one row per
/// (method, summary).
struct TableRow {
  std::string dataset, method;
  EvalSummary summary;
};
std::string tableMarkdown(const std::vector<TableRow>& rows);
std::string tableCsv(const std::vector<TableRow>& rows);

/// A PNG of the trajectories from above (x right, y up): the truth in grey, each estimate rigidly aligned to it
/// (SE(3) over its associated poses) in its colour, a legend and a scale bar. False when it cannot be written.
bool plotTopView(const std::string& path, const std::vector<std::vector<StampedPose>>& estimates,
                 const std::vector<std::string>& names, const std::vector<StampedPose>& gt, double max_dt,
                 const std::string& title);

}  // namespace trajectory
}  // namespace uni_nav
