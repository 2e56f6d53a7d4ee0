// Tables, JSON and plots of an offline policy evaluation (uni_eval_policy), in the layouts of the paper's tables:
//   comparison      model comparison (Table "Held-out trajectory prediction"): one row per architecture, ADE and
//                   ADE_shape per variant (e.g. released / scratch / fine-tuned), the baselines as extra columns;
//   cross_dataset   external-corpus table: one block per dataset, one row per model: ADE, FDE, direction (deg);
//   stationary      the stationary ablation table: one row per model, ADE on moving and on near-stationary windows
//                   (n windows in the header);
//   shape           ADE_shape, FDE_shape and heading error per model (the EgoWalk comparison table's columns);
//   full            every metric with its 95% bootstrap interval and the counts;
//   per_outing      ADE per outing (the mean of its trajectories) per model;
//   paired          paired comparisons (mean difference, bootstrap interval, Wilcoxon p, trajectories won).
// Markdown for reading, CSV for plotting, JSON with everything (per-trajectory values included). ROS-free,
// torch-free; the plots use OpenCV (core, imgproc).
#pragma once

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "uni_nav/eval/dataset.h"
#include "uni_nav/eval/metrics.h"

namespace uni_nav {
namespace eval {

struct EvaluatedModel {
  std::string key;           ///< "vint:trained", "still", "cv": how --compare names it
  std::string label;         ///< "ViNT trained", "Standing still"
  std::string architecture;  ///< "GNM", "ViNT", "NoMaD"; empty for a baseline
  std::string variant;       ///< column of the comparison table; empty for a baseline
  std::string file;
  bool baseline = false;
  std::vector<ModelScores> scores;                ///< per dataset
  std::vector<std::vector<Path>> predictions;     ///< per dataset, per window (metres)
  double seconds = 0.0;                           ///< inference wall time
};

struct EvaluatedDataset {
  DatasetSplit split;
  std::vector<Window> windows;
};

struct NamedComparison {
  std::string a, b;  ///< model keys
  size_t dataset = 0;
  PairedComparison result;
};

enum class TableFormat { kMarkdown, kCsv };

std::string tableComparison(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                            size_t dataset, TableFormat format);
std::string tableCrossDataset(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                              TableFormat format);
std::string tableStationary(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                            size_t dataset, TableFormat format);
std::string tableShape(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                       size_t dataset, TableFormat format);
std::string tableFull(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                      TableFormat format);
std::string tablePerOuting(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                           size_t dataset, TableFormat format);
std::string tablePaired(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                        const std::vector<NamedComparison>& comparisons, TableFormat format);

/// The whole evaluation as JSON text: options (as given), datasets (counts, stationary share), windows summary,
/// models (stats per dataset and category, per-trajectory means and scales), comparisons.
std::string reportJson(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                       const std::vector<NamedComparison>& comparisons, const std::string& options_json);

/// One window: the current and goal images (RGB, any size) beside a top-down plot (x forward up, y left to the left,
/// metres) of the true waypoints and each model's prediction. Returns a BGR image for cv::imwrite.
struct PlotSeries {
  std::string label;
  Path path;
  bool baseline = false;
};
cv::Mat plotWindow(const cv::Mat& current_rgb, const cv::Mat& goal_rgb, const Path& past, const Path& truth,
                   const std::vector<PlotSeries>& series, const std::string& title);
/// Bar chart of one metric per model on moving and near-stationary windows (BGR).
cv::Mat plotSummary(const std::vector<EvaluatedModel>& models, size_t dataset, Metric metric, const std::string& title);

}  // namespace eval
}  // namespace uni_nav
