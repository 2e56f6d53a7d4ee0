// uni_eval_traj: windowed evaluation of recovered trajectories against ground truth, in the layout of the paper's
// metric recovery table. `uni_eval_traj --help`; docs/trajectory-recovery.md. main() parses arguments and calls
// the library (evaluation.h).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "trajectory_cli.h"
#include "uni_nav/cli.h"
#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/trajectory/evaluation.h"
#include "uni_nav/trajectory/recovery_output.h"

namespace tr = uni_nav::trajectory;
namespace cli = uni_nav::cli;
namespace tcli = uni_nav::trajectory::cli;
namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

const char* kUsage = R"(uni_eval_traj: windowed metric evaluation of recovered trajectories (the paper's table)

usage: uni_eval_traj EST... --gt GT.tum [options]

EST is a TUM trajectory file, a uni_recover PREFIX (its accepted PREFIX.seg<N>.tum, from PREFIX.report.json) or a
PREFIX.report.json; several are one estimate (its segments, each in its own gauge). GT is a TUM file (uni_synth's
rec.tum or ground_truth.tum, a TUM RGB-D groundtruth.txt). Poses are associated by time (TUM rule: greedy, closest
first, |dt| < 0.02 s); the truth's span is cut into windows of the pipeline's length (12 s = 48 frames at 4 Hz); a
window is scored when one estimate file covers 90 % of its frames; per scored window the metric ATE (RMSE after a
rigid SE(3) alignment, no scale) and the scale error (|k - 1| %, k from a Sim(3) alignment; where the truth moved
at least 0.5 m). Medians and coverage in the paper's layout (Markdown on stdout, and CSV / JSON / PNG with --out).

options:
  --gt FILE            ground truth (TUM)                                                  (required)
  --out PREFIX         write PREFIX.json (per window), PREFIX.md, PREFIX.csv, PREFIX.png
  --png FILE           the top view PNG elsewhere (default PREFIX.png)
  --dataset NAME       the table's Dataset column                                          (default uni_synth)
  --method NAME        the table's Method column                         (default: the backend of the report)
  --scene FILE         a uni_synth scene.json (or the .mcap holding it): extra rows for the clean windows and
                       for those overlapping a VIO failure, an occlusion or a carry
  --window-s S         window length, s                                                    (default 12)
  --stride-s S         between window starts, s (0 = the window length)                    (default 0)
  --rate-hz F          the estimate's frame rate                                           (default 4)
  --max-dt S           association tolerance, s                                            (default 0.02)
  --min-coverage F     share of a window's frames needed to score it                       (default 0.9)
  --min-motion M       truth's path length in a window needed for a scale error, m         (default 0.5)
  --quiet              no table on stdout
  --help               this text

Exit status: 0 ok, 1 failure (cannot write), 2 unreadable input, 64 usage.
)";

// The trajectories of an EST argument: a TUM file, a PREFIX, or a report (read by the recovery-output reader the
// training data uses). *method: the report's backend.
bool expand(const std::string& arg, std::vector<std::string>* files, std::vector<std::vector<tr::StampedPose>>* est,
            std::string* method, std::string* error) {
  const std::string suffix = ".report.json";
  const bool report = arg.size() > suffix.size() && arg.compare(arg.size() - suffix.size(), suffix.size(), suffix) == 0;
  if (!report && fs::is_regular_file(arg)) {
    tr::TumTrajectory t;
    const tr::Status st = tr::readTum(arg, &t);
    if (!st) {
      *error = st.message;
      return false;
    }
    files->push_back(arg);
    est->push_back(std::move(t.poses));
    return true;
  }
  const std::string prefix = report ? arg.substr(0, arg.size() - suffix.size()) : arg;
  if (!fs::is_regular_file(prefix + suffix)) {
    *error = arg + ": no such file, and no " + prefix + suffix;
    return false;
  }
  tr::RecoveryOutput out;
  const tr::Status st = tr::loadRecoveryOutput(prefix, &out);
  if (!st) {
    *error = st.message;
    return false;
  }
  if (method->empty()) *method = out.backend;
  for (tr::RecoveredSegment& seg : out.segments) {
    if (!seg.accepted) continue;
    files->push_back(seg.file);
    est->push_back(std::move(seg.trajectory.poses));
  }
  return true;
}

// scene.json as text: the file, or the attachment of a uni_synth recording.
bool sceneText(const std::string& path, std::string* text, std::string* error) {
  if (path.size() > 5 && path.substr(path.size() - 5) == ".mcap") {
    std::unique_ptr<uni_nav::mcap::FileSource> file;
    uni_nav::mcap::Status st = uni_nav::mcap::FileSource::open(path, &file);
    uni_nav::mcap::IndexedReader reader;
    if (st) st = reader.open(*file);
    if (!st) {
      *error = st.describe(path);
      return false;
    }
    for (const auto& ai : reader.summary().attachment_indexes) {
      uni_nav::mcap::Attachment a;
      if (ai.name == "scene.json" && reader.readAttachment(ai, &a)) {
        text->assign(a.data.begin(), a.data.end());
        return true;
      }
    }
    *error = path + ": no scene.json attachment (not a uni_synth recording?)";
    return false;
  }
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot open";
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  *text = ss.str();
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> est_args;
  std::string gt_path, out, png, dataset = "uni_synth", method, scene_path;
  tr::EvalOptions o;
  bool quiet = false;
  cli::Args args("uni_eval_traj", kUsage);
  args.positionals("ESTIMATE", &est_args).flag("--quiet", &quiet).option("--gt", &gt_path).option("--out", &out);
  args.option("--png", &png).option("--dataset", &dataset).option("--method", &method).option("--scene", &scene_path);
  args.option("--window-s", &o.window_s).option("--stride-s", &o.stride_s).option("--rate-hz", &o.rate_hz);
  args.option("--max-dt", &o.max_dt_s).option("--min-coverage", &o.min_coverage);
  args.option("--min-motion", &o.min_motion_m);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (est_args.empty()) return args.usage("no estimate");
  if (gt_path.empty()) return args.usage("--gt is required");
  if (dataset.empty()) return args.usage("--dataset needs a value");
  const std::vector<std::string> problems = o.validate();
  if (!problems.empty()) return args.usage(tcli::joined(problems));

  std::vector<std::string> files;
  std::vector<std::vector<tr::StampedPose>> est;
  std::string error;
  for (const auto& a : est_args)
    if (!expand(a, &files, &est, &method, &error)) {
      std::fprintf(stderr, "uni_eval_traj: %s\n", error.c_str());
      return cli::kBadInput;
    }
  if (method.empty()) method = "estimate";
  tr::TumTrajectory gt_file;
  tr::Status st = tr::readTum(gt_path, &gt_file);
  const std::vector<tr::StampedPose>& gt = gt_file.poses;
  if (!st) {
    std::fprintf(stderr, "uni_eval_traj: %s\n", st.message.c_str());
    return cli::kBadInput;
  }
  if (gt.size() < 2) {
    std::fprintf(stderr, "uni_eval_traj: %s: fewer than two poses\n", gt_path.c_str());
    return cli::kBadInput;
  }
  std::vector<tr::EvalInterval> intervals;
  if (!scene_path.empty()) {
    std::string text;
    if (!sceneText(scene_path, &text, &error)) {
      std::fprintf(stderr, "uni_eval_traj: %s\n", error.c_str());
      return cli::kBadInput;
    }
    try {
      intervals = tr::sceneIntervals(json::parse(text));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "uni_eval_traj: %s: %s\n", scene_path.c_str(), e.what());
      return cli::kBadInput;
    }
  }
  const tr::EvalResult r = tr::evaluate(est, gt, o, intervals);
  std::vector<tr::TableRow> rows = {{dataset, method, r.all}};
  for (const auto& s : r.subsets) rows.push_back({dataset, method + " (" + s.first + " windows)", s.second});
  const std::string md = tr::tableMarkdown(rows);
  if (!quiet) std::fputs(md.c_str(), stdout);
  if (!out.empty()) {
    json j;
    j["format"] = "uni_eval_traj 1";
    j["ground_truth"] = gt_path;
    j["estimates"] = files;
    j["dataset"] = dataset;
    j["method"] = method;
    j["options"] = {{"window_s", o.window_s}, {"stride_s", o.stride_s}, {"rate_hz", o.rate_hz},
                    {"max_dt_s", o.max_dt_s}, {"min_coverage", o.min_coverage}, {"min_motion_m", o.min_motion_m}};
    json iv = json::array();
    for (const auto& x : intervals) iv.push_back({{"kind", x.kind}, {"t_start", x.t_start}, {"t_end", x.t_end}});
    j["intervals"] = iv;
    const json body = r.toJson(files);
    for (auto it = body.begin(); it != body.end(); ++it) j[it.key()] = it.value();
    const fs::path parent = fs::path(out).parent_path();
    std::error_code ec;
    if (!parent.empty()) fs::create_directories(parent, ec);
    std::string coverage_line;
    char buf[160];
    std::snprintf(buf, sizeof(buf), "\nCoverage: %.1f%% of the truth's span at %.1f Hz; %d of %d windows scored.\n",
                  100.0 * r.all.coverage, o.rate_hz, r.all.scored, r.all.windows);
    for (const auto& w : std::vector<std::pair<std::string, std::string>>{
             {out + ".json", j.dump(1) + "\n"}, {out + ".md", md + buf}, {out + ".csv", tr::tableCsv(rows)}}) {
      if (!(st = tr::writeFileAtomically(w.first, w.second))) {
        std::fprintf(stderr, "uni_eval_traj: %s\n", st.message.c_str());
        return cli::kFailure;
      }
    }
    if (png.empty()) png = out + ".png";
  }
  if (!png.empty()) {
    std::vector<std::string> names;
    for (const auto& f : files) names.push_back(fs::path(f).filename().string());
    if (!tr::plotTopView(png, est, names, gt, o.max_dt_s, dataset + ": " + method + " vs ground truth (SE(3)-aligned)")) {
      std::fprintf(stderr, "uni_eval_traj: %s: cannot write the PNG\n", png.c_str());
      return cli::kFailure;
    }
  }
  return cli::kOk;
}
