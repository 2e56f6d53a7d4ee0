// uni_eval_policy: offline evaluation of navigation policies (GNM / ViNT / NoMaD policy files) and non-learned
// baselines on identical windows and goals of model-ready folders: ADE, FDE, ADE_shape, FDE_shape, heading error,
// moving / near-stationary, bootstrap intervals, paired comparisons; tables in the paper's layouts. `--help`.
// Logic: uni_nav::eval (metrics.h, dataset.h, report.h, policy_runner.h); inference: uni_nav::policy::Policy.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "uni_nav/eval/dataset.h"
#include "uni_nav/eval/metrics.h"
#include "uni_nav/eval/policy_runner.h"
#include "uni_nav/eval/report.h"
#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/topomap_io.h"

namespace fs = std::filesystem;
using namespace uni_nav;
using eval::Category;
using eval::Metric;

namespace {

const char* kUsage =
    R"(uni_eval_policy: evaluate navigation policies and baselines on identical windows of model-ready folders

usage: uni_eval_policy --data ROOT/DATASET [--data ...] --model [VARIANT=]FILE.pt [--model ...] --out DIR [options]

  --data DIR            a dataset folder of the model-ready format (ROOT/<dataset>/<traj>/{0..N-1}.jpg +
                        traj_data.pkl; splits in ROOT/data_splits/<dataset>/<split>/traj_names.txt; the metric
                        spacing in ROOT/data_config.yaml). Several: the cross-dataset table has one block each.
  --model [V=]FILE      a policy file (scripts/export_policy.py); V names its variant, the column of the
                        comparison table (e.g. released, scratch, fine-tuned; default: the file name). Several.
  --out DIR             results (built as DIR.partial, renamed when complete): report.md, metrics.json,
                        windows.csv, predictions.csv, tables/*.csv, plots/*.png
options:
  --split NAME          the evaluated split (default test)
  --splits-root DIR     default ROOT/data_splits
  --data-config FILE    default ROOT/data_config.yaml (else ROOT/<dataset>/data_config.yaml)
  --metric-waypoint-spacing M   metres per 4 Hz step, overriding data_config.yaml
  --metric-conversion dataset|model   metres per normalised unit: the dataset's spacing x the waypoint spacing
                        (default: one conversion per corpus for every model) or each model file's own
  --waypoint-spacing S  frames per step (default 1)
  --horizon H           waypoints evaluated per window (default 5; NoMaD's first 5 of 8)
  --stride K            frames between windows (default 1)
  --max-windows-per-trajectory N   evenly spaced subset (default: all)
  --goal-min K --goal-max K   goal offset range in steps (defaults 5 and 9: beyond the horizon and inside every
                        model's action range); the offset of each window is drawn with --seed and stored
  --goal-current        the goal is the current frame (the paper's pause illustration)
  --seed N              goal draws, NoMaD noise, bootstrap (default 0)
  --baselines LIST      still,cv (default), still, cv or none: standing still; constant velocity (the mean velocity
                        of the last --cv-steps context steps, from the true past poses)
  --cv-steps N          default 5
  --compare A:B         a paired comparison (repeatable); names: <type>/<variant> (e.g. vint/trained), still, cv
  --bootstrap N         bootstrap resamples over trajectories (default 2000)
  --heading-min M       heading error only where the true final waypoint is at least M away (default 0.25)
  --allow-negative-scale   let the ADE_shape scale go below 0
  --num-samples N       NoMaD samples per step (default 8; the first is evaluated, as the robot does)
  --no-center-crop      skip the 4:3 centre crop (on by default: training crops)
  --threads T           batch workers, one torch thread each (default 2)
  --plots N             sample windows to plot (default 6; 0: none)
  --force               replace an existing DIR
  --quiet               no progress on stderr
Windows are frames with enough history for the largest context (and the baseline) and H future poses; every model
sees the same windows and goals. Errors are averaged within each trajectory, then equally across trajectories;
near-stationary windows: 2-D path over the H true steps < 0.25 m. docs/training.md has the definitions.
Exit status: 0 done, 1 failure (a model produced no prediction, cannot write), 2 bad input (dataset, model file),
64 usage.
)";

[[noreturn]] void usage(const std::string& what) {
  std::cerr << "uni_eval_policy: " << what << " (--help)\n";
  std::exit(64);
}
[[noreturn]] void failInput(const std::string& what) {
  std::cerr << "uni_eval_policy: " << what << "\n";
  std::exit(2);
}
[[noreturn]] void failRun(const std::string& what) {
  std::cerr << "uni_eval_policy: " << what << "\n";
  std::exit(1);
}

struct ModelArg {
  std::string variant, file;
};

struct Args {
  std::vector<std::string> data;
  std::vector<ModelArg> models;
  std::vector<std::pair<std::string, std::string>> compare;
  std::string out, split = "test", splits_root, data_config, conversion = "dataset", baselines = "still,cv";
  double spacing_override = 0.0, heading_min = 0.25;
  int waypoint_spacing = 1, horizon = 5, stride = 1, max_windows = 0, goal_min = 5, goal_max = 9, cv_steps = 5;
  int bootstrap = 2000, num_samples = 8, threads = 2, plots = 6;
  bool goal_current = false, allow_negative = false, center_crop = true, force = false, quiet = false;
  long seed = 0;
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto v = [&]() -> std::string {
      if (i + 1 >= argc) usage(k + " needs a value");
      return argv[++i];
    };
    auto num = [&]() {
      const std::string s = v();
      char* end = nullptr;
      const double d = std::strtod(s.c_str(), &end);
      if (end == s.c_str() || *end || !std::isfinite(d)) usage(k + ": '" + s + "' is not a number");
      return d;
    };
    auto integer = [&]() {
      const double d = num();
      if (d != std::floor(d) || std::fabs(d) > 1e9) usage(k + " needs an integer");
      return static_cast<int>(d);
    };
    if (k == "-h" || k == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (k == "--data") a.data.push_back(v());
    else if (k == "--model") {
      const std::string s = v();
      const size_t eq = s.find('=');
      ModelArg m;
      m.file = eq == std::string::npos ? s : s.substr(eq + 1);
      m.variant = eq == std::string::npos ? fs::path(s).stem().string() : s.substr(0, eq);
      if (m.file.empty() || m.variant.empty()) usage("--model [VARIANT=]FILE");
      a.models.push_back(m);
    } else if (k == "--out") a.out = v();
    else if (k == "--split") a.split = v();
    else if (k == "--splits-root") a.splits_root = v();
    else if (k == "--data-config") a.data_config = v();
    else if (k == "--metric-waypoint-spacing") a.spacing_override = num();
    else if (k == "--metric-conversion") a.conversion = v();
    else if (k == "--waypoint-spacing") a.waypoint_spacing = integer();
    else if (k == "--horizon") a.horizon = integer();
    else if (k == "--stride") a.stride = integer();
    else if (k == "--max-windows-per-trajectory") a.max_windows = integer();
    else if (k == "--goal-min") a.goal_min = integer();
    else if (k == "--goal-max") a.goal_max = integer();
    else if (k == "--goal-current") a.goal_current = true;
    else if (k == "--seed") a.seed = static_cast<long>(num());
    else if (k == "--baselines") a.baselines = v();
    else if (k == "--cv-steps") a.cv_steps = integer();
    else if (k == "--compare") {
      const std::string s = v();
      const size_t c = s.find(':');
      if (c == std::string::npos || c == 0 || c + 1 == s.size()) usage("--compare A:B");
      a.compare.emplace_back(s.substr(0, c), s.substr(c + 1));
    } else if (k == "--bootstrap") a.bootstrap = integer();
    else if (k == "--heading-min") a.heading_min = num();
    else if (k == "--allow-negative-scale") a.allow_negative = true;
    else if (k == "--num-samples") a.num_samples = integer();
    else if (k == "--no-center-crop") a.center_crop = false;
    else if (k == "--threads") a.threads = integer();
    else if (k == "--plots") a.plots = integer();
    else if (k == "--force") a.force = true;
    else if (k == "--quiet") a.quiet = true;
    else usage("unknown argument '" + k + "'");
  }
  std::vector<std::string> p;
  if (a.data.empty()) p.push_back("at least one --data");
  if (a.out.empty()) p.push_back("--out");
  if (a.conversion != "dataset" && a.conversion != "model") p.push_back("--metric-conversion dataset|model");
  if (a.baselines != "still,cv" && a.baselines != "cv,still" && a.baselines != "still" && a.baselines != "cv" &&
      a.baselines != "none")
    p.push_back("--baselines still,cv|still|cv|none");
  if (a.models.empty() && a.baselines == "none") p.push_back("nothing to evaluate (no --model, --baselines none)");
  if (a.cv_steps < 1) p.push_back("--cv-steps must be >= 1");
  if (a.num_samples < 1) p.push_back("--num-samples must be >= 1");
  if (a.threads < 1) p.push_back("--threads must be >= 1");
  if (a.plots < 0) p.push_back("--plots must be >= 0");
  if (a.seed < 0) p.push_back("--seed must be >= 0");
  if (!(a.spacing_override >= 0.0)) p.push_back("--metric-waypoint-spacing must be > 0");
  if (a.goal_current && (a.goal_min != 5 || a.goal_max != 9)) p.push_back("--goal-current excludes --goal-min/max");
  if (!p.empty()) {
    std::string all;
    for (const auto& s : p) all += (all.empty() ? "" : "; ") + s;
    usage(all);
  }
  return a;
}

std::string archName(policy::ModelType t) {
  switch (t) {
    case policy::ModelType::kGnm: return "GNM";
    case policy::ModelType::kVint: return "ViNT";
    case policy::ModelType::kNomad: return "NoMaD";
  }
  return "?";
}

class Progress {
 public:
  Progress(std::string what, bool quiet) : what_(std::move(what)), quiet_(quiet), t0_(Clock::now()) {}
  void operator()(size_t done, size_t total) {
    if (quiet_) return;
    const auto now = Clock::now();
    if (done < total && std::chrono::duration<double>(now - last_).count() < 2.0) return;
    last_ = now;
    const double el = std::chrono::duration<double>(now - t0_).count();
    std::fprintf(stderr, "[eval] %s: %zu/%zu windows, %.1f windows/s, %.0f s\n", what_.c_str(), done, total,
                 el > 0 ? done / el : 0.0, el);
  }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  std::string what_;
  bool quiet_;
  Clock::time_point t0_, last_{};
};

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  if (!f) failRun("cannot write " + path.string());
}

std::string suffix(const std::vector<eval::EvaluatedDataset>& data, size_t d) {
  return data.size() > 1 ? "_" + data[d].split.name : "";
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  const fs::path out(a.out);
  if (fs::exists(out) && !a.force) failInput(out.string() + " exists (--force replaces it)");
  const fs::path partial = out.string() + ".partial";

  // Datasets.
  std::vector<eval::EvaluatedDataset> data;
  for (const std::string& d : a.data) {
    eval::DatasetOptions o;
    o.data_folder = d;
    o.splits_root = a.splits_root;
    o.data_config = a.data_config;
    o.split = a.split;
    o.metric_waypoint_spacing = a.spacing_override;
    eval::EvaluatedDataset ed;
    const eval::Status s = eval::loadDatasetSplit(o, &ed.split);
    if (!s.ok()) failInput(s.message);
    data.push_back(std::move(ed));
  }
  std::set<std::string> names;
  for (const auto& d : data)
    if (!names.insert(d.split.name).second) failInput("dataset " + d.split.name + " given twice");

  // Models: loaded once to learn their contexts (reloaded per dataset below, as a Policy owns its model).
  struct Loaded {
    ModelArg arg;
    policy::ModelInfo info;
  };
  std::vector<Loaded> loaded;
  policy::LoadOptions lo;
  lo.intra_op_threads = 1;
  lo.batch_workers = a.threads;
  int context_steps = a.baselines.find("cv") != std::string::npos ? a.cv_steps : 0;
  for (const ModelArg& m : a.models) {
    try {
      auto model = policy::PolicyModel::load(m.file, lo);
      loaded.push_back({m, model->info()});
    } catch (const std::exception& e) {
      failInput(e.what());
    }
    const policy::ModelInfo& info = loaded.back().info;
    if (info.len_traj_pred < a.horizon)
      failInput(m.file + ": predicts " + std::to_string(info.len_traj_pred) + " waypoints, fewer than --horizon " +
                std::to_string(a.horizon));
    context_steps = std::max(context_steps, info.context_size);
  }
  std::set<std::string> keys;
  for (const auto& l : loaded) {
    const std::string key = std::string(policy::toString(l.info.type)) + "/" + l.arg.variant;
    if (!keys.insert(key).second) failInput("two models named " + key + " (give distinct VARIANT= names)");
  }

  // Windows, identical for every model.
  eval::WindowOptions wo;
  wo.context_steps = context_steps;
  wo.waypoint_spacing = a.waypoint_spacing;
  wo.horizon = a.horizon;
  wo.stride = a.stride;
  wo.goal_min = a.goal_min;
  wo.goal_max = a.goal_max;
  wo.goal_current = a.goal_current;
  wo.seed = static_cast<uint64_t>(a.seed);
  wo.max_windows_per_trajectory = a.max_windows;
  {
    const auto p = wo.validate();
    if (!p.empty()) usage(p.front());
  }
  size_t total_windows = 0;
  for (auto& d : data) {
    d.windows = eval::selectWindows(d.split, wo);
    total_windows += d.windows.size();
    int st = 0;
    for (const auto& w : d.windows) st += w.stationary;
    if (!a.quiet)
      std::fprintf(stderr, "[eval] %s/%s: %zu trajectories, %d frames, %zu windows (%d near-stationary), %.3f m per "
                   "step\n", d.split.name.c_str(), d.split.split.c_str(), d.split.trajectories.size(), d.split.frames(),
                   d.windows.size(), st, d.split.metric_waypoint_spacing);
  }
  if (total_windows == 0) failInput("no window to evaluate (trajectories shorter than the context + horizon)");

  eval::MetricOptions mo;
  mo.horizon = a.horizon;
  mo.heading_min_m = a.heading_min;
  mo.nonnegative_scale = !a.allow_negative;
  mo.bootstrap_samples = a.bootstrap;
  mo.seed = static_cast<uint64_t>(a.seed) + 1;
  {
    const auto p = mo.validate();
    if (!p.empty()) usage(p.front());
  }

  std::vector<eval::EvaluatedModel> models;
  // Policies.
  for (const Loaded& l : loaded) {
    eval::EvaluatedModel em;
    em.architecture = archName(l.info.type);
    em.variant = l.arg.variant;
    em.key = std::string(policy::toString(l.info.type)) + "/" + l.arg.variant;
    em.label = em.architecture + " " + em.variant;
    em.file = l.arg.file;
    Progress progress(em.label, a.quiet);
    for (const auto& d : data) {
      eval::RunnerOptions ro;
      ro.horizon = a.horizon;
      ro.waypoint_spacing = a.waypoint_spacing;
      policy::PolicyOptions po;
      po.center_crop = a.center_crop;
      po.num_samples = a.num_samples;
      po.seed = static_cast<uint64_t>(a.seed);
      std::unique_ptr<policy::Policy> pol;
      try {
        pol = std::make_unique<policy::Policy>(policy::PolicyModel::load(l.arg.file, lo),
                                               eval::runnerPolicyOptions(po, ro));
      } catch (const std::exception& e) {
        failInput(e.what());
      }
      std::vector<eval::Path> pred;
      const eval::Status s = eval::predictWindows(*pol, d.split, d.windows, ro, &pred,
                                                  [&](size_t done, size_t total) { progress(done, total); });
      if (!s.ok()) failRun(l.arg.file + ": " + s.message);
      const double conv = a.conversion == "model" ? l.info.metric_waypoint_spacing
                                                  : d.split.metric_waypoint_spacing * a.waypoint_spacing;
      eval::scalePaths(&pred, conv);
      em.scores.push_back(eval::scoreModel(d.windows, pred, static_cast<int>(d.split.trajectories.size()), mo));
      em.predictions.push_back(std::move(pred));
    }
    em.seconds = progress.seconds();
    models.push_back(std::move(em));
  }
  // Baselines.
  for (const std::string& b : {std::string("still"), std::string("cv")}) {
    if (a.baselines.find(b) == std::string::npos) continue;
    eval::EvaluatedModel em;
    em.key = b;
    em.baseline = true;
    em.label = b == "still" ? "Standing still" : "Const. velocity";
    for (const auto& d : data) {
      std::vector<eval::Path> pred;
      for (const auto& w : d.windows)
        pred.push_back(b == "still" ? eval::standStill(a.horizon) : eval::constantVelocity(w.past, a.cv_steps,
                                                                                            a.horizon));
      em.scores.push_back(eval::scoreModel(d.windows, pred, static_cast<int>(d.split.trajectories.size()), mo));
      em.predictions.push_back(std::move(pred));
    }
    models.push_back(std::move(em));
  }

  // Paired comparisons.
  std::vector<eval::NamedComparison> comparisons;
  auto find = [&](const std::string& key) -> const eval::EvaluatedModel* {
    for (const auto& m : models)
      if (m.key == key) return &m;
    return nullptr;
  };
  for (const auto& c : a.compare) {
    const eval::EvaluatedModel* ma = find(c.first);
    const eval::EvaluatedModel* mb = find(c.second);
    if (!ma || !mb) {
      std::string known;
      for (const auto& m : models) known += (known.empty() ? "" : ", ") + m.key;
      usage("--compare " + c.first + ":" + c.second + ": unknown model (known: " + known + ")");
    }
    for (size_t d = 0; d < data.size(); ++d)
      for (Metric m : {Metric::kAde, Metric::kFde, Metric::kAdeShape, Metric::kFdeShape, Metric::kHeading})
        for (Category cat : {Category::kAll, Category::kMoving, Category::kStationary}) {
          if ((m == Metric::kFdeShape || m == Metric::kHeading) && cat != Category::kAll) continue;
          eval::NamedComparison nc;
          nc.a = c.first;
          nc.b = c.second;
          nc.dataset = d;
          nc.result = eval::comparePaired(ma->scores[d], mb->scores[d], m, cat, mo);
          comparisons.push_back(nc);
        }
  }

  // Outputs.
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial / "tables", ec);
  fs::create_directories(partial / "plots", ec);
  if (ec) failRun("cannot create " + partial.string() + ": " + ec.message());
  nlohmann::json opts;
  opts["argv"] = std::vector<std::string>(argv, argv + argc);
  opts["split"] = a.split;
  opts["waypoint_spacing"] = a.waypoint_spacing;
  opts["horizon"] = a.horizon;
  opts["stride"] = a.stride;
  opts["context_steps"] = context_steps;
  opts["goal"] = a.goal_current ? nlohmann::json("current frame")
                                : nlohmann::json({{"min", a.goal_min}, {"max", a.goal_max}, {"seed", a.seed}});
  opts["metric_conversion"] = a.conversion;
  opts["center_crop"] = a.center_crop;
  opts["nomad_num_samples"] = a.num_samples;
  opts["baselines"] = a.baselines;
  opts["cv_steps"] = a.cv_steps;
  opts["bootstrap"] = a.bootstrap;
  opts["heading_min_m"] = a.heading_min;
  opts["nonnegative_scale"] = !a.allow_negative;
  opts["stationary_path_m"] = wo.stationary_path_m;
  writeText(partial / "metrics.json", eval::reportJson(data, models, comparisons, opts.dump()));
  {
    std::ofstream w(partial / "windows.csv"), p(partial / "predictions.csv");
    w << "dataset,trajectory,outing,t,goal_t,goal_offset,path_m,stationary";
    p << "dataset,trajectory,t,model";
    for (int k = 1; k <= a.horizon; ++k) {
      w << ",x" << k << ",y" << k;
      p << ",x" << k << ",y" << k;
    }
    w << "\n";
    p << "\n";
    char buf[64];
    for (size_t d = 0; d < data.size(); ++d)
      for (size_t i = 0; i < data[d].windows.size(); ++i) {
        const eval::Window& win = data[d].windows[i];
        const eval::Trajectory& tr = data[d].split.trajectories[static_cast<size_t>(win.traj)];
        std::snprintf(buf, sizeof buf, "%.4f", win.path_m);
        w << data[d].split.name << "," << tr.name << "," << tr.outing << "," << win.t << "," << win.goal_t << ","
          << win.goal_offset << "," << buf << "," << (win.stationary ? 1 : 0);
        for (const auto& q : win.truth) {
          std::snprintf(buf, sizeof buf, ",%.4f,%.4f", q.x, q.y);
          w << buf;
        }
        w << "\n";
        for (const auto& m : models) {
          p << data[d].split.name << "," << tr.name << "," << win.t << "," << m.key;
          for (const auto& q : m.predictions[d][i]) {
            std::snprintf(buf, sizeof buf, ",%.4f,%.4f", q.x, q.y);
            p << buf;
          }
          p << "\n";
        }
      }
    if (!w || !p) failRun("cannot write the CSV files in " + partial.string());
  }
  using eval::TableFormat;
  std::string md = "# Policy evaluation\n\n";
  md += "Windows: every " + std::to_string(a.stride) + " frame(s) with " + std::to_string(context_steps) +
        " context steps and " + std::to_string(a.horizon) + " future waypoints; goals " +
        (a.goal_current ? std::string("= the current frame")
                        : "drawn in [" + std::to_string(a.goal_min) + ", " + std::to_string(a.goal_max) +
                              "] steps ahead (seed " + std::to_string(a.seed) + ")") +
        "; errors averaged per trajectory, then across trajectories; metres (" +
        (a.conversion == "dataset" ? "the dataset's metric_waypoint_spacing" : "each model's metric_waypoint_spacing") +
        " x the waypoint spacing).\n\n";
  for (size_t d = 0; d < data.size(); ++d) {
    const auto& ds = data[d];
    int st = 0;
    for (const auto& w : ds.windows) st += w.stationary;
    md += "## " + ds.split.name + " (" + ds.split.split + ": " + std::to_string(ds.split.trajectories.size()) +
          " trajectories, " + std::to_string(ds.windows.size()) + " windows, " + std::to_string(st) +
          " near-stationary)\n\n";
    md += "### Model comparison (ADE, ADE_shape; m)\n\n" + eval::tableComparison(data, models, d, TableFormat::kMarkdown);
    md += "\n### Moving vs near-stationary (ADE; m)\n\n" +
          eval::tableStationary(data, models, d, TableFormat::kMarkdown);
    md += "\n### Shape and heading\n\n" + eval::tableShape(data, models, d, TableFormat::kMarkdown);
    md += "\n### Per outing (ADE; m)\n\n" + eval::tablePerOuting(data, models, d, TableFormat::kMarkdown);
    md += "\n![summary](plots/summary" + suffix(data, d) + ".png)\n\n";
    const std::string sfx = suffix(data, d);
    writeText(partial / "tables" / ("comparison" + sfx + ".csv"), eval::tableComparison(data, models, d, TableFormat::kCsv));
    writeText(partial / "tables" / ("stationary" + sfx + ".csv"), eval::tableStationary(data, models, d, TableFormat::kCsv));
    writeText(partial / "tables" / ("shape" + sfx + ".csv"), eval::tableShape(data, models, d, TableFormat::kCsv));
    writeText(partial / "tables" / ("per_outing" + sfx + ".csv"), eval::tablePerOuting(data, models, d, TableFormat::kCsv));
    const cv::Mat summary = eval::plotSummary(models, d, Metric::kAde, ds.split.name + ": ADE, moving vs near-stationary");
    if (!cv::imwrite((partial / "plots" / ("summary" + sfx + ".png")).string(), summary))
      failRun("cannot write the summary plot");
  }
  md += "## Cross-dataset (ADE, FDE, direction)\n\n" + eval::tableCrossDataset(data, models, TableFormat::kMarkdown);
  md += "\n## All metrics with 95% bootstrap intervals over trajectories\n\n" +
        eval::tableFull(data, models, TableFormat::kMarkdown);
  if (!comparisons.empty())
    md += "\n## Paired comparisons (per-trajectory differences A - B)\n\n" +
          eval::tablePaired(data, models, comparisons, TableFormat::kMarkdown);
  writeText(partial / "tables" / "cross_dataset.csv", eval::tableCrossDataset(data, models, TableFormat::kCsv));
  writeText(partial / "tables" / "full.csv", eval::tableFull(data, models, TableFormat::kCsv));
  writeText(partial / "tables" / "paired.csv", eval::tablePaired(data, models, comparisons, TableFormat::kCsv));

  // Sample windows: half near-stationary (when there are), seeded.
  if (a.plots > 0) {
    md += "\n## Sample windows\n\n";
    for (size_t d = 0; d < data.size(); ++d) {
      const auto& ds = data[d];
      std::vector<size_t> st, mv;
      for (size_t i = 0; i < ds.windows.size(); ++i) (ds.windows[i].stationary ? st : mv).push_back(i);
      std::mt19937_64 rng(static_cast<uint64_t>(a.seed) * 7919 + d);
      std::shuffle(st.begin(), st.end(), rng);
      std::shuffle(mv.begin(), mv.end(), rng);
      std::vector<size_t> pick;
      const size_t want_st = std::min(st.size(), static_cast<size_t>(a.plots / 2));
      pick.insert(pick.end(), st.begin(), st.begin() + static_cast<std::ptrdiff_t>(want_st));
      const size_t want_mv = std::min(mv.size(), static_cast<size_t>(a.plots) - want_st);
      pick.insert(pick.end(), mv.begin(), mv.begin() + static_cast<std::ptrdiff_t>(want_mv));
      std::sort(pick.begin(), pick.end());
      for (size_t i : pick) {
        const eval::Window& w = ds.windows[i];
        const eval::Trajectory& tr = ds.split.trajectories[static_cast<size_t>(w.traj)];
        std::vector<eval::PlotSeries> series;
        for (const auto& m : models) series.push_back({m.label, m.predictions[d][i], m.baseline});
        char title[256];
        std::snprintf(title, sizeof title, "%s/%s frame %d, goal +%d steps, path %.2f m%s", ds.split.name.c_str(),
                      tr.name.c_str(), w.t, w.goal_offset, w.path_m, w.stationary ? " (near-stationary)" : "");
        cv::Mat cur, goal;
        try {
          cur = policy::readRgb(tr.imagePath(w.t));
          goal = policy::readRgb(tr.imagePath(w.goal_t));
        } catch (const std::exception& e) {
          failRun(e.what());
        }
        const std::string name = "window_" + ds.split.name + "_" + tr.name + "_" + std::to_string(w.t) + ".png";
        if (!cv::imwrite((partial / "plots" / name).string(), eval::plotWindow(cur, goal, w.past, w.truth, series,
                                                                               title)))
          failRun("cannot write " + name);
        md += "![" + name + "](plots/" + name + ")\n";
      }
    }
  }
  writeText(partial / "report.md", md);
  if (fs::exists(out)) fs::remove_all(out, ec);
  fs::rename(partial, out, ec);
  if (ec) failRun("cannot rename " + partial.string() + " to " + out.string() + ": " + ec.message());
  if (!a.quiet) {
    std::fprintf(stderr, "[eval] wrote %s (report.md, metrics.json, windows.csv, predictions.csv, tables/, plots/)\n",
                 out.string().c_str());
    std::cout << md.substr(0, md.find("## Sample windows"));
  }
  return 0;
}
