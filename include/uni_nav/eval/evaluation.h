// One offline evaluation of navigation policies and baselines (the library of uni_eval_policy; docs/training.md):
// inputs -> identical windows and goals for every model -> predictions, scores, paired comparisons -> the output
// folder (report.md, metrics.json, windows.csv, predictions.csv, tables/*.csv, plots/*.png). ROS-free; inference
// through uni_nav::policy::Policy (policy_runner.h), LibTorch stays inside the policy library.
//
// Inputs, each one dataset (one block of the cross-dataset table):
//   * a model-ready folder ROOT/<dataset> and its split (DatasetOptions, dataset.h);
//   * recordings with their recovered trajectories (RecordingsInput): the export library itself (uni_export, the
//     tool that writes model-ready folders: its 4 Hz frame selection, poses of the accepted segments, frame
//     processing, trajectory cutting and names) writes them as a model-ready folder in the output's scratch space,
//     which is then read exactly as a folder input. Every recording given is held out (the split "test" of that
//     export holds them all), so the same recordings give the same windows, goals and metrics either way.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "uni_nav/eval/dataset.h"
#include "uni_nav/eval/metrics.h"
#include "uni_nav/eval/report.h"

namespace uni_nav {
namespace eval {

/// A policy file and the name of its variant (the column of the comparison table).
struct ModelSpec {
  std::string variant;
  std::string file;
};
/// "[VARIANT=]FILE" (VARIANT defaults to the file name without its extension); false when a part is empty.
bool parseModelSpec(const std::string& text, ModelSpec* out);
/// "A:B" (both non-empty); false otherwise.
bool parseComparison(const std::string& text, std::pair<std::string, std::string>* out);

/// Recordings with their recovered trajectories, evaluated as one dataset.
struct RecordingsInput {
  /// uni_export INPUTs: REC.mcap (its trajectory beside it: the uni_recover PREFIX REC.report.json +
  /// REC.seg<N>.tum, else REC.tum), REC.mcap=TRAJECTORY, a folder of recordings, or a manifest (.txt / .list).
  std::vector<std::string> inputs;
  std::string name = "recordings";       ///< the dataset name (uni_export --name)
  std::vector<std::string> export_args;  ///< more uni_export options (e.g. --image-size=160x120, --min-frames=11)
  std::string export_tool;               ///< uni_export; empty: beside the running program, then on PATH
  bool keep_export = false;              ///< keep the exported folder as OUT/export
  bool empty() const { return inputs.empty(); }
  std::vector<std::string> validate() const;
};

struct EvaluationOptions {
  std::vector<std::string> data;  ///< model-ready dataset folders ROOT/<dataset>
  RecordingsInput recordings;
  std::vector<ModelSpec> models;
  std::vector<std::pair<std::string, std::string>> compare;  ///< model keys: <type>/<variant>, still, cv
  std::string out;
  std::string split = "test";  ///< of the folders (the recordings are all held out)
  std::string splits_root, data_config;
  std::string conversion = "dataset";  ///< "dataset" or "model": whose metric_waypoint_spacing
  std::string baselines = "still,cv";  ///< still,cv | cv,still | still | cv | none
  double spacing_override = 0.0;       ///< > 0: metres per step for every folder
  double heading_min = 0.25;
  int waypoint_spacing = 1, horizon = 5, stride = 1, max_windows = 0, goal_min = 5, goal_max = 9, cv_steps = 5;
  int bootstrap = 2000, num_samples = 8, threads = 2, plots = 6;
  bool goal_current = false, allow_negative = false, center_crop = true, force = false, quiet = false;
  int64_t seed = 0;

  /// Every problem of the options (the window and metric options included), empty when valid.
  std::vector<std::string> validate() const;
  bool hasBaseline(const std::string& name) const;  ///< "still" or "cv"
  /// The windows of every model: context_steps is the largest context among the models and the baseline.
  WindowOptions windowOptions(int context_steps) const;
  MetricOptions metricOptions() const;
};

/// A problem as a value, with the exit status class it maps to (uni_nav::cli::Exit in the tool).
struct EvalStatus {
  enum class Kind { kOk, kFailure, kBadInput, kUsage };
  Kind kind = Kind::kOk;
  std::string message;
  bool ok() const { return kind == Kind::kOk; }
  static EvalStatus success() { return {}; }
  static EvalStatus failure(std::string m) { return {Kind::kFailure, std::move(m)}; }
  static EvalStatus badInput(std::string m) { return {Kind::kBadInput, std::move(m)}; }
  static EvalStatus usage(std::string m) { return {Kind::kUsage, std::move(m)}; }
};

/// Progress lines ("[eval] ...") for stderr; empty: none.
using LogFn = std::function<void(const std::string& line)>;

/// The export tool's command line for `recordings` into `folder` (the program first): every recording held out
/// (--test-fraction 1), the dataset name, the user's export_args, --quiet when quiet.
std::vector<std::string> exportCommand(const RecordingsInput& recordings, const std::string& tool,
                                       const std::string& folder, bool quiet);
/// Runs the export tool (its stdout goes to stderr) and points *out at the exported dataset and its test split.
/// uni_export's bad-input exit (2) is kBadInput, anything else that fails kFailure.
EvalStatus exportRecordings(const RecordingsInput& recordings, const std::string& folder, bool quiet,
                            DatasetOptions* out);
/// The datasets in order: each folder of options.data, then the recordings (exported into scratch_dir/export).
EvalStatus loadDatasets(const EvaluationOptions& options, const std::string& scratch_dir,
                        std::vector<EvaluatedDataset>* out);

/// Everything an output folder is written from.
struct Evaluation {
  std::vector<EvaluatedDataset> data;
  std::vector<EvaluatedModel> models;  ///< policies in the order given, then the baselines
  std::vector<NamedComparison> comparisons;
  int context_steps = 0;
};

/// Loads the models, selects the windows of every dataset (identical for every model), predicts, scores, adds the
/// baselines and the paired comparisons.
EvalStatus evaluate(const EvaluationOptions& options, std::vector<EvaluatedDataset> data, Evaluation* out,
                    const LogFn& log = {});
/// The report.md text (with the sample windows chosen by pickPlotWindows when options.plots > 0).
std::string reportMarkdown(const EvaluationOptions& options, const Evaluation& evaluation);
/// Sample windows of dataset `d` to plot: up to plots / 2 near-stationary ones, the rest moving; seeded, sorted.
std::vector<size_t> pickPlotWindows(const std::vector<Window>& windows, int plots, int64_t seed, size_t d);
/// Writes every output into `dir` (which must exist). `argv` is stored in metrics.json.
EvalStatus writeOutputs(const EvaluationOptions& options, const Evaluation& evaluation,
                        const std::vector<std::string>& argv, const std::string& dir);
/// The whole run: refuses an existing options.out without force, works in OUT.partial (removed after a failure),
/// loads, evaluates, writes, renames. *markdown (optional) receives report.md.
EvalStatus runEvaluation(const EvaluationOptions& options, const std::vector<std::string>& argv,
                         std::string* markdown = nullptr, const LogFn& log = {});

}  // namespace eval
}  // namespace uni_nav
