#include "uni_nav/eval/evaluation.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "uni_nav/eval/policy_runner.h"
#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/topomap_io.h"

extern char** environ;

namespace fs = std::filesystem;

namespace uni_nav {
namespace eval {

bool parseModelSpec(const std::string& text, ModelSpec* out) {
  const size_t eq = text.find('=');
  ModelSpec m;
  m.file = eq == std::string::npos ? text : text.substr(eq + 1);
  m.variant = eq == std::string::npos ? fs::path(text).stem().string() : text.substr(0, eq);
  if (m.file.empty() || m.variant.empty()) return false;
  *out = m;
  return true;
}

bool parseComparison(const std::string& text, std::pair<std::string, std::string>* out) {
  const size_t c = text.find(':');
  if (c == std::string::npos || c == 0 || c + 1 == text.size()) return false;
  *out = {text.substr(0, c), text.substr(c + 1)};
  return true;
}

// --- Options ----------------------------------------------------------------------------------------------------------

std::vector<std::string> RecordingsInput::validate() const {
  std::vector<std::string> p;
  if (inputs.empty()) return p;
  if (name.empty() || name.find('/') != std::string::npos)
    p.push_back("--recordings-name must be a non-empty name without '/'");
  for (const std::string& a : export_args)
    for (const char* owned : {"--test-fraction", "--test-outings", "--name", "--split-name", "--overwrite"})
      if (a == owned || a.rfind(std::string(owned) + "=", 0) == 0)
        p.push_back(std::string("--export-option ") + owned +
                    ": set by uni_eval_policy (every recording given is held out; the name is --recordings-name)");
  return p;
}

bool EvaluationOptions::hasBaseline(const std::string& name) const {
  return baselines.find(name) != std::string::npos;
}

WindowOptions EvaluationOptions::windowOptions(int context_steps) const {
  WindowOptions wo;
  wo.context_steps = context_steps;
  wo.waypoint_spacing = waypoint_spacing;
  wo.horizon = horizon;
  wo.stride = stride;
  wo.goal_min = goal_min;
  wo.goal_max = goal_max;
  wo.goal_current = goal_current;
  wo.seed = static_cast<uint64_t>(seed);
  wo.max_windows_per_trajectory = max_windows;
  return wo;
}

MetricOptions EvaluationOptions::metricOptions() const {
  MetricOptions mo;
  mo.horizon = horizon;
  mo.heading_min_m = heading_min;
  mo.nonnegative_scale = !allow_negative;
  mo.bootstrap_samples = bootstrap;
  mo.seed = static_cast<uint64_t>(seed) + 1;
  return mo;
}

std::vector<std::string> EvaluationOptions::validate() const {
  std::vector<std::string> p;
  if (data.empty() && recordings.empty()) p.push_back("at least one --data or --recording");
  if (out.empty()) p.push_back("--out");
  if (conversion != "dataset" && conversion != "model") p.push_back("--metric-conversion dataset|model");
  if (baselines != "still,cv" && baselines != "cv,still" && baselines != "still" && baselines != "cv" &&
      baselines != "none")
    p.push_back("--baselines still,cv|still|cv|none");
  if (models.empty() && baselines == "none") p.push_back("nothing to evaluate (no --model, --baselines none)");
  if (cv_steps < 1) p.push_back("--cv-steps must be >= 1");
  if (num_samples < 1) p.push_back("--num-samples must be >= 1");
  if (threads < 1) p.push_back("--threads must be >= 1");
  if (plots < 0) p.push_back("--plots must be >= 0");
  if (seed < 0) p.push_back("--seed must be >= 0");
  if (!(spacing_override >= 0.0)) p.push_back("--metric-waypoint-spacing must be > 0");
  if (goal_current && (goal_min != 5 || goal_max != 9)) p.push_back("--goal-current excludes --goal-min/max");
  for (const std::string& s : windowOptions(0).validate()) p.push_back(s);
  for (const std::string& s : metricOptions().validate()) p.push_back(s);
  for (const std::string& s : recordings.validate()) p.push_back(s);
  return p;
}

// --- Inputs -----------------------------------------------------------------------------------------------------------

namespace {

/// The export tool: given, else beside the running program (the devel and install spaces put the tools together),
/// else the name (posix_spawnp searches PATH).
std::string exportTool(const RecordingsInput& r) {
  if (!r.export_tool.empty()) return r.export_tool;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path beside = self.parent_path() / "uni_export";
    if (fs::is_regular_file(beside, ec) && ::access(beside.c_str(), X_OK) == 0) return beside.string();
  }
  return "uni_export";
}

/// Runs argv (no shell) with its stdout on our stderr; the exit status, or -1 with *why.
int runTool(const std::vector<std::string>& argv, std::string* why) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, STDERR_FILENO, STDOUT_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    *why = std::string("cannot run ") + argv[0] + ": " + std::strerror(rc);
    return -1;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) {
      *why = std::string("waiting for ") + argv[0] + ": " + std::strerror(errno);
      return -1;
    }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  *why = argv[0] + std::string(" was killed by signal ") + std::to_string(WTERMSIG(status));
  return -1;
}

}  // namespace

std::vector<std::string> exportCommand(const RecordingsInput& r, const std::string& tool, const std::string& folder,
                                       bool quiet) {
  std::vector<std::string> cmd{tool, folder};
  cmd.insert(cmd.end(), r.inputs.begin(), r.inputs.end());
  cmd.insert(cmd.end(), {"--name", r.name, "--test-fraction", "1"});
  cmd.insert(cmd.end(), r.export_args.begin(), r.export_args.end());
  if (quiet) cmd.push_back("--quiet");
  return cmd;
}

EvalStatus exportRecordings(const RecordingsInput& r, const std::string& folder, bool quiet, DatasetOptions* out) {
  const std::vector<std::string> cmd = exportCommand(r, exportTool(r), folder, quiet);
  std::string why;
  const int rc = runTool(cmd, &why);
  if (rc < 0) return EvalStatus::failure(why + " (give --uni-export)");
  if (rc == 2) return EvalStatus::badInput("the recordings cannot be exported (uni_export exit 2, its message above)");
  if (rc != 0)
    return EvalStatus::failure("uni_export failed (exit " + std::to_string(rc) + ", its message above)");
  DatasetOptions o;
  o.data_folder = (fs::path(folder) / r.name).string();
  o.split = "test";
  *out = o;
  return EvalStatus::success();
}

EvalStatus loadDatasets(const EvaluationOptions& a, const std::string& scratch_dir,
                        std::vector<EvaluatedDataset>* out) {
  std::vector<DatasetOptions> inputs;
  for (const std::string& d : a.data) {
    DatasetOptions o;
    o.data_folder = d;
    o.splits_root = a.splits_root;
    o.data_config = a.data_config;
    o.split = a.split;
    o.metric_waypoint_spacing = a.spacing_override;
    inputs.push_back(o);
  }
  if (!a.recordings.empty()) {
    DatasetOptions o;
    const EvalStatus s = exportRecordings(a.recordings, (fs::path(scratch_dir) / "export").string(), a.quiet, &o);
    if (!s.ok()) return s;
    o.metric_waypoint_spacing = a.spacing_override;  // else its data_config.yaml: the spacing uni_export measured
    inputs.push_back(o);
  }
  std::vector<EvaluatedDataset> data;
  std::set<std::string> names;
  for (const DatasetOptions& o : inputs) {
    EvaluatedDataset ed;
    const Status s = loadDatasetSplit(o, &ed.split);
    if (!s.ok()) return EvalStatus::badInput(s.message);
    if (!names.insert(ed.split.name).second) return EvalStatus::badInput("dataset " + ed.split.name + " given twice");
    data.push_back(std::move(ed));
  }
  *out = std::move(data);
  return EvalStatus::success();
}

// --- Evaluation -------------------------------------------------------------------------------------------------------

namespace {

std::string archName(policy::ModelType t) {
  switch (t) {
    case policy::ModelType::kGnm: return "GNM";
    case policy::ModelType::kVint: return "ViNT";
    case policy::ModelType::kNomad: return "NoMaD";
  }
  return "?";
}

std::string modelKey(const policy::ModelInfo& info, const ModelSpec& spec) {
  return std::string(policy::toString(info.type)) + "/" + spec.variant;
}

class Progress {
 public:
  Progress(std::string what, const LogFn& log) : what_(std::move(what)), log_(log), t0_(Clock::now()) {}
  void operator()(size_t done, size_t total) {
    if (!log_) return;
    const auto now = Clock::now();
    if (done < total && std::chrono::duration<double>(now - last_).count() < 2.0) return;
    last_ = now;
    const double el = std::chrono::duration<double>(now - t0_).count();
    char buf[256];
    std::snprintf(buf, sizeof buf, "%s: %zu/%zu windows, %.1f windows/s, %.0f s", what_.c_str(), done, total,
                  el > 0 ? done / el : 0.0, el);
    log_(buf);
  }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  std::string what_;
  const LogFn& log_;
  Clock::time_point t0_, last_{};
};

}  // namespace

EvalStatus evaluate(const EvaluationOptions& a, std::vector<EvaluatedDataset> data, Evaluation* out,
                    const LogFn& log) {
  Evaluation ev;
  ev.data = std::move(data);
  // Models: loaded once to learn their contexts (reloaded per dataset below, as a Policy owns its model).
  struct Loaded {
    ModelSpec spec;
    policy::ModelInfo info;
  };
  std::vector<Loaded> loaded;
  policy::LoadOptions lo;
  lo.intra_op_threads = 1;
  lo.batch_workers = a.threads;
  int context_steps = a.hasBaseline("cv") ? a.cv_steps : 0;
  std::set<std::string> keys;
  for (const ModelSpec& m : a.models) {
    try {
      auto model = policy::PolicyModel::load(m.file, lo);
      loaded.push_back({m, model->info()});
    } catch (const std::exception& e) {
      return EvalStatus::badInput(e.what());
    }
    const policy::ModelInfo& info = loaded.back().info;
    if (info.len_traj_pred < a.horizon)
      return EvalStatus::badInput(m.file + ": predicts " + std::to_string(info.len_traj_pred) +
                                  " waypoints, fewer than --horizon " + std::to_string(a.horizon));
    context_steps = std::max(context_steps, info.context_size);
    if (!keys.insert(modelKey(info, m)).second)
      return EvalStatus::badInput("two models named " + modelKey(info, m) + " (give distinct VARIANT= names)");
  }
  ev.context_steps = context_steps;

  // Windows, identical for every model.
  const WindowOptions wo = a.windowOptions(context_steps);
  size_t total_windows = 0;
  for (auto& d : ev.data) {
    d.windows = selectWindows(d.split, wo);
    total_windows += d.windows.size();
    int st = 0;
    for (const auto& w : d.windows) st += w.stationary;
    if (log) {
      char buf[512];
      std::snprintf(buf, sizeof buf, "%s/%s: %zu trajectories, %d frames, %zu windows (%d near-stationary), %.3f m "
                    "per step", d.split.name.c_str(), d.split.split.c_str(), d.split.trajectories.size(),
                    d.split.frames(), d.windows.size(), st, d.split.metric_waypoint_spacing);
      log(buf);
    }
  }
  if (total_windows == 0)
    return EvalStatus::badInput("no window to evaluate (trajectories shorter than the context + horizon)");
  const MetricOptions mo = a.metricOptions();

  // Policies.
  for (const Loaded& l : loaded) {
    EvaluatedModel em;
    em.architecture = archName(l.info.type);
    em.variant = l.spec.variant;
    em.key = modelKey(l.info, l.spec);
    em.label = em.architecture + " " + em.variant;
    em.file = l.spec.file;
    Progress progress(em.label, log);
    for (const auto& d : ev.data) {
      RunnerOptions ro;
      ro.horizon = a.horizon;
      ro.waypoint_spacing = a.waypoint_spacing;
      policy::PolicyOptions po;
      po.center_crop = a.center_crop;
      po.num_samples = a.num_samples;
      po.seed = static_cast<uint64_t>(a.seed);
      std::unique_ptr<policy::Policy> pol;
      try {
        pol = std::make_unique<policy::Policy>(policy::PolicyModel::load(l.spec.file, lo), runnerPolicyOptions(po, ro));
      } catch (const std::exception& e) {
        return EvalStatus::badInput(e.what());
      }
      std::vector<Path> pred;
      const Status s = predictWindows(*pol, d.split, d.windows, ro, &pred,
                                      [&](size_t done, size_t total) { progress(done, total); });
      if (!s.ok()) return EvalStatus::failure(l.spec.file + ": " + s.message);
      const double conv = a.conversion == "model" ? l.info.metric_waypoint_spacing
                                                  : d.split.metric_waypoint_spacing * a.waypoint_spacing;
      scalePaths(&pred, conv);
      em.scores.push_back(scoreModel(d.windows, pred, static_cast<int>(d.split.trajectories.size()), mo));
      em.predictions.push_back(std::move(pred));
    }
    em.seconds = progress.seconds();
    ev.models.push_back(std::move(em));
  }
  // Baselines.
  for (const std::string& b : {std::string("still"), std::string("cv")}) {
    if (!a.hasBaseline(b)) continue;
    EvaluatedModel em;
    em.key = b;
    em.baseline = true;
    em.label = b == "still" ? "Standing still" : "Const. velocity";
    for (const auto& d : ev.data) {
      std::vector<Path> pred;
      for (const auto& w : d.windows)
        pred.push_back(b == "still" ? standStill(a.horizon) : constantVelocity(w.past, a.cv_steps, a.horizon));
      em.scores.push_back(scoreModel(d.windows, pred, static_cast<int>(d.split.trajectories.size()), mo));
      em.predictions.push_back(std::move(pred));
    }
    ev.models.push_back(std::move(em));
  }

  // Paired comparisons.
  auto find = [&](const std::string& key) -> const EvaluatedModel* {
    for (const auto& m : ev.models)
      if (m.key == key) return &m;
    return nullptr;
  };
  for (const auto& c : a.compare) {
    const EvaluatedModel* ma = find(c.first);
    const EvaluatedModel* mb = find(c.second);
    if (!ma || !mb) {
      std::string known;
      for (const auto& m : ev.models) known += (known.empty() ? "" : ", ") + m.key;
      return EvalStatus::usage("--compare " + c.first + ":" + c.second + ": unknown model (known: " + known + ")");
    }
    for (size_t d = 0; d < ev.data.size(); ++d)
      for (Metric m : {Metric::kAde, Metric::kFde, Metric::kAdeShape, Metric::kFdeShape, Metric::kHeading})
        for (Category cat : {Category::kAll, Category::kMoving, Category::kStationary}) {
          if ((m == Metric::kFdeShape || m == Metric::kHeading) && cat != Category::kAll) continue;
          NamedComparison nc;
          nc.a = c.first;
          nc.b = c.second;
          nc.dataset = d;
          nc.result = comparePaired(ma->scores[d], mb->scores[d], m, cat, mo);
          ev.comparisons.push_back(nc);
        }
  }
  *out = std::move(ev);
  return EvalStatus::success();
}

// --- Outputs ----------------------------------------------------------------------------------------------------------

namespace {

std::string suffix(const std::vector<EvaluatedDataset>& data, size_t d) {
  return data.size() > 1 ? "_" + data[d].split.name : "";
}

std::string plotName(const EvaluatedDataset& ds, const Window& w) {
  const Trajectory& tr = ds.split.trajectories[static_cast<size_t>(w.traj)];
  return "window_" + ds.split.name + "_" + tr.name + "_" + std::to_string(w.t) + ".png";
}

EvalStatus writeText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  if (!f) return EvalStatus::failure("cannot write " + path.string());
  return EvalStatus::success();
}

}  // namespace

std::vector<size_t> pickPlotWindows(const std::vector<Window>& windows, int plots, int64_t seed, size_t d) {
  std::vector<size_t> st, mv;
  for (size_t i = 0; i < windows.size(); ++i) (windows[i].stationary ? st : mv).push_back(i);
  std::mt19937_64 rng(static_cast<uint64_t>(seed) * 7919 + d);
  std::shuffle(st.begin(), st.end(), rng);
  std::shuffle(mv.begin(), mv.end(), rng);
  std::vector<size_t> pick;
  const size_t want_st = std::min(st.size(), static_cast<size_t>(std::max(plots, 0) / 2));
  pick.insert(pick.end(), st.begin(), st.begin() + static_cast<std::ptrdiff_t>(want_st));
  const size_t want_mv = std::min(mv.size(), static_cast<size_t>(std::max(plots, 0)) - want_st);
  pick.insert(pick.end(), mv.begin(), mv.begin() + static_cast<std::ptrdiff_t>(want_mv));
  std::sort(pick.begin(), pick.end());
  return pick;
}

std::string reportMarkdown(const EvaluationOptions& a, const Evaluation& ev) {
  const auto& data = ev.data;
  const auto& models = ev.models;
  std::string md = "# Policy evaluation\n\n";
  md += "Windows: every " + std::to_string(a.stride) + " frame(s) with " + std::to_string(ev.context_steps) +
        " context steps and " + std::to_string(a.horizon) + " future waypoints; goals " +
        (a.goal_current ? std::string("= the current frame")
                        : "drawn in [" + std::to_string(a.goal_min) + ", " + std::to_string(a.goal_max) +
                              "] steps ahead (seed " + std::to_string(a.seed) + ")") +
        "; errors averaged per trajectory, then across trajectories; metres (" +
        (a.conversion == "dataset" ? "the dataset's metric_waypoint_spacing" : "each model's metric_waypoint_spacing") +
        " x the waypoint spacing).\n\n";
  using TF = TableFormat;
  for (size_t d = 0; d < data.size(); ++d) {
    const auto& ds = data[d];
    int st = 0;
    for (const auto& w : ds.windows) st += w.stationary;
    md += "## " + ds.split.name + " (" + ds.split.split + ": " + std::to_string(ds.split.trajectories.size()) +
          " trajectories, " + std::to_string(ds.windows.size()) + " windows, " + std::to_string(st) +
          " near-stationary)\n\n";
    md += "### Model comparison (ADE, ADE_shape; m)\n\n" + tableComparison(data, models, d, TF::kMarkdown);
    md += "\n### Moving vs near-stationary (ADE; m)\n\n" + tableStationary(data, models, d, TF::kMarkdown);
    md += "\n### Shape and heading\n\n" + tableShape(data, models, d, TF::kMarkdown);
    md += "\n### Per outing (ADE; m)\n\n" + tablePerOuting(data, models, d, TF::kMarkdown);
    md += "\n![summary](plots/summary" + suffix(data, d) + ".png)\n\n";
  }
  md += "## Cross-dataset (ADE, FDE, direction)\n\n" + tableCrossDataset(data, models, TF::kMarkdown);
  md += "\n## All metrics with 95% bootstrap intervals over trajectories\n\n" + tableFull(data, models, TF::kMarkdown);
  if (!ev.comparisons.empty())
    md += "\n## Paired comparisons (per-trajectory differences A - B)\n\n" +
          tablePaired(data, models, ev.comparisons, TF::kMarkdown);
  if (a.plots > 0) {
    md += "\n## Sample windows\n\n";
    for (size_t d = 0; d < data.size(); ++d)
      for (size_t i : pickPlotWindows(data[d].windows, a.plots, a.seed, d)) {
        const std::string name = plotName(data[d], data[d].windows[i]);
        md += "![" + name + "](plots/" + name + ")\n";
      }
  }
  return md;
}

EvalStatus writeOutputs(const EvaluationOptions& a, const Evaluation& ev, const std::vector<std::string>& argv,
                        const std::string& dir_name) {
  const fs::path dir(dir_name);
  const auto& data = ev.data;
  const auto& models = ev.models;
  std::error_code ec;
  fs::create_directories(dir / "tables", ec);
  fs::create_directories(dir / "plots", ec);
  if (ec) return EvalStatus::failure("cannot create " + dir.string() + ": " + ec.message());
  nlohmann::json opts;
  opts["argv"] = argv;
  opts["split"] = a.split;
  if (!a.recordings.empty())
    opts["recordings"] = {{"inputs", a.recordings.inputs}, {"name", a.recordings.name},
                          {"export_options", a.recordings.export_args},
                          {"split", "every recording given is held out (uni_export --test-fraction 1)"}};
  opts["waypoint_spacing"] = a.waypoint_spacing;
  opts["horizon"] = a.horizon;
  opts["stride"] = a.stride;
  opts["context_steps"] = ev.context_steps;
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
  opts["stationary_path_m"] = a.windowOptions(ev.context_steps).stationary_path_m;
  // The exported recordings end up as OUT/export (--keep-export) or nowhere: metrics.json says so, not the scratch path.
  std::vector<EvaluatedDataset> shown = data;
  if (!a.recordings.empty() && !shown.empty()) {
    DatasetSplit& r = shown.back().split;
    const fs::path kept = fs::path(a.out) / "export";
    r.folder = a.recordings.keep_export ? (kept / r.name).string() : "";
    r.split_file = a.recordings.keep_export ? (kept / "data_splits" / r.name / "test" / "traj_names.txt").string() : "";
  }
  EvalStatus s = writeText(dir / "metrics.json", reportJson(shown, models, ev.comparisons, opts.dump()));
  if (!s.ok()) return s;
  {
    std::ofstream w(dir / "windows.csv"), p(dir / "predictions.csv");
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
        const Window& win = data[d].windows[i];
        const Trajectory& tr = data[d].split.trajectories[static_cast<size_t>(win.traj)];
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
    if (!w || !p) return EvalStatus::failure("cannot write the CSV files in " + dir.string());
  }
  using TF = TableFormat;
  for (size_t d = 0; d < data.size(); ++d) {
    const std::string sfx = suffix(data, d);
    const fs::path t = dir / "tables";
    for (const auto& [file, text] : std::vector<std::pair<std::string, std::string>>{
             {"comparison", tableComparison(data, models, d, TF::kCsv)},
             {"stationary", tableStationary(data, models, d, TF::kCsv)},
             {"shape", tableShape(data, models, d, TF::kCsv)},
             {"per_outing", tablePerOuting(data, models, d, TF::kCsv)}})
      if (!(s = writeText(t / (file + sfx + ".csv"), text)).ok()) return s;
    const cv::Mat summary = plotSummary(models, d, Metric::kAde, data[d].split.name + ": ADE, moving vs near-stationary");
    if (!cv::imwrite((dir / "plots" / ("summary" + sfx + ".png")).string(), summary))
      return EvalStatus::failure("cannot write the summary plot");
  }
  if (!(s = writeText(dir / "tables" / "cross_dataset.csv", tableCrossDataset(data, models, TF::kCsv))).ok()) return s;
  if (!(s = writeText(dir / "tables" / "full.csv", tableFull(data, models, TF::kCsv))).ok()) return s;
  if (!(s = writeText(dir / "tables" / "paired.csv", tablePaired(data, models, ev.comparisons, TF::kCsv))).ok())
    return s;

  // Sample windows: half near-stationary (when there are), seeded.
  if (a.plots > 0)
    for (size_t d = 0; d < data.size(); ++d) {
      const auto& ds = data[d];
      for (size_t i : pickPlotWindows(ds.windows, a.plots, a.seed, d)) {
        const Window& w = ds.windows[i];
        const Trajectory& tr = ds.split.trajectories[static_cast<size_t>(w.traj)];
        std::vector<PlotSeries> series;
        for (const auto& m : models) series.push_back({m.label, m.predictions[d][i], m.baseline});
        char title[256];
        std::snprintf(title, sizeof title, "%s/%s frame %d, goal +%d steps, path %.2f m%s", ds.split.name.c_str(),
                      tr.name.c_str(), w.t, w.goal_offset, w.path_m, w.stationary ? " (near-stationary)" : "");
        cv::Mat cur, goal;
        try {
          cur = policy::readRgb(tr.imagePath(w.t));
          goal = policy::readRgb(tr.imagePath(w.goal_t));
        } catch (const std::exception& e) {
          return EvalStatus::failure(e.what());
        }
        const std::string name = plotName(ds, w);
        if (!cv::imwrite((dir / "plots" / name).string(), plotWindow(cur, goal, w.past, w.truth, series, title)))
          return EvalStatus::failure("cannot write " + name);
      }
    }
  return writeText(dir / "report.md", reportMarkdown(a, ev));
}

EvalStatus runEvaluation(const EvaluationOptions& a, const std::vector<std::string>& argv, std::string* markdown,
                         const LogFn& log) {
  const std::vector<std::string> problems = a.validate();
  if (!problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
    return EvalStatus::usage(all);
  }
  const fs::path out(a.out);
  if (fs::exists(out) && !a.force) return EvalStatus::badInput(out.string() + " exists (--force replaces it)");
  const fs::path partial = out.string() + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial, ec);
  if (ec) return EvalStatus::failure("cannot create " + partial.string() + ": " + ec.message());
  // Nothing is left under OUT.partial after a failure.
  struct Cleanup {
    fs::path path;
    bool armed = true;
    ~Cleanup() {
      std::error_code e;
      if (armed) fs::remove_all(path, e);
    }
  } cleanup{partial};

  std::vector<EvaluatedDataset> data;
  EvalStatus s = loadDatasets(a, partial.string(), &data);
  if (!s.ok()) return s;
  Evaluation ev;
  if (!(s = evaluate(a, std::move(data), &ev, log)).ok()) return s;
  if (!(s = writeOutputs(a, ev, argv, partial.string())).ok()) return s;
  if (!a.recordings.empty() && !a.recordings.keep_export) fs::remove_all(partial / "export", ec);
  if (fs::exists(out)) fs::remove_all(out, ec);
  fs::rename(partial, out, ec);
  if (ec) return EvalStatus::failure("cannot rename " + partial.string() + " to " + out.string() + ": " + ec.message());
  cleanup.armed = false;
  if (log) log("wrote " + out.string() + " (report.md, metrics.json, windows.csv, predictions.csv, tables/, plots/)");
  if (markdown) *markdown = reportMarkdown(a, ev);
  return EvalStatus::success();
}

}  // namespace eval
}  // namespace uni_nav
