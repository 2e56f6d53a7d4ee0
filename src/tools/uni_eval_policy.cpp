// uni_eval_policy: offline evaluation of navigation policies (GNM / ViNT / NoMaD policy files) and non-learned
// baselines on identical windows and goals of model-ready folders or of recordings with their recovered
// trajectories: ADE, FDE, ADE_shape, FDE_shape, heading error, moving / near-stationary, bootstrap intervals, paired
// comparisons; tables in the paper's layouts. `--help`. main() parses arguments and calls uni_nav::eval
// (evaluation.h); inference: uni_nav::policy::Policy.
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/eval/evaluation.h"

namespace {

const char* kUsage =
    R"(uni_eval_policy: evaluate navigation policies and baselines on identical windows of model-ready folders or
of recordings with their recovered trajectories

usage: uni_eval_policy --data ROOT/DATASET [--data ...] --model [VARIANT=]FILE.pt [--model ...] --out DIR [options]
       uni_eval_policy --recording REC.mcap[=TRAJECTORY] [--recording ...] --model ... --out DIR [options]

  --data DIR            a dataset folder of the model-ready format (ROOT/<dataset>/<traj>/{0..N-1}.jpg +
                        traj_data.pkl; splits in ROOT/data_splits/<dataset>/<split>/traj_names.txt; the metric
                        spacing in ROOT/data_config.yaml). Several: the cross-dataset table has one block each.
  --recording INPUT     a recording with its recovered trajectory: REC.mcap (the uni_recover output PREFIX
                        REC.report.json + REC.seg<N>.tum beside it, else REC.tum), REC.mcap=TRAJECTORY, a folder of
                        recordings or a manifest (.txt/.list), as uni_export takes them. Several: one dataset. The
                        recordings go through uni_export itself (its 4 Hz frames, the poses of the accepted segments,
                        its frames and trajectory cuts) and are evaluated exactly as the folder it writes. The split:
                        every recording given is held out (give only the test recordings).
  --recordings-name N   the recordings' dataset name (default recordings; uni_export --name)
  --export-option ARG   passed to uni_export (repeatable, e.g. --export-option=--image-size=160x120); use the
                        options of the export the models were trained on. Not --name/--test-*/--overwrite
  --uni-export FILE     the uni_export tool (default: beside this program, then PATH)
  --keep-export         keep the exported recordings as DIR/export (default: removed)
  --model [V=]FILE      a policy file (scripts/export_policy.py); V names its variant, the column of the
                        comparison table (e.g. released, scratch, fine-tuned; default: the file name). Several.
  --out DIR             results (built as DIR.partial, renamed when complete): report.md, metrics.json,
                        windows.csv, predictions.csv, tables/*.csv, plots/*.png
options:
  --split NAME          the evaluated split of the --data folders (default test)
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
Exit status: 0 done, 1 failure (a model produced no prediction, cannot write, uni_export cannot run or failed),
2 bad input (dataset, model file, a recording uni_export refuses), 64 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  using namespace uni_nav;
  eval::EvaluationOptions o;
  std::vector<std::string> models, compare;
  cli::Args args("uni_eval_policy", kUsage);
  args.repeated("--data", &o.data)
      .repeated("--recording", &o.recordings.inputs)
      .option("--recordings-name", &o.recordings.name)
      .repeated("--export-option", &o.recordings.export_args)
      .option("--uni-export", &o.recordings.export_tool)
      .flag("--keep-export", &o.recordings.keep_export)
      .repeated("--model", &models)
      .option("--out", &o.out)
      .option("--split", &o.split)
      .option("--splits-root", &o.splits_root)
      .option("--data-config", &o.data_config)
      .option("--metric-waypoint-spacing", &o.spacing_override)
      .option("--metric-conversion", &o.conversion)
      .option("--waypoint-spacing", &o.waypoint_spacing)
      .option("--horizon", &o.horizon)
      .option("--stride", &o.stride)
      .option("--max-windows-per-trajectory", &o.max_windows)
      .option("--goal-min", &o.goal_min)
      .option("--goal-max", &o.goal_max)
      .flag("--goal-current", &o.goal_current)
      .option("--seed", &o.seed)
      .option("--baselines", &o.baselines)
      .option("--cv-steps", &o.cv_steps)
      .repeated("--compare", &compare)
      .option("--bootstrap", &o.bootstrap)
      .option("--heading-min", &o.heading_min)
      .flag("--allow-negative-scale", &o.allow_negative)
      .option("--num-samples", &o.num_samples)
      .flag("--no-center-crop", &o.center_crop, false)
      .option("--threads", &o.threads)
      .option("--plots", &o.plots)
      .flag("--force", &o.force)
      .flag("--quiet", &o.quiet);
  if (auto rc = args.parse(argc, argv)) return *rc;
  for (const std::string& m : models) {
    o.models.emplace_back();
    if (!eval::parseModelSpec(m, &o.models.back())) return args.usage("--model [VARIANT=]FILE");
  }
  for (const std::string& c : compare) {
    o.compare.emplace_back();
    if (!eval::parseComparison(c, &o.compare.back())) return args.usage("--compare A:B");
  }
  eval::LogFn log;
  if (!o.quiet) log = [](const std::string& line) { std::fprintf(stderr, "[eval] %s\n", line.c_str()); };
  std::string md;
  const eval::EvalStatus s = eval::runEvaluation(o, std::vector<std::string>(argv, argv + argc), &md, log);
  switch (s.kind) {
    case eval::EvalStatus::Kind::kOk: break;
    case eval::EvalStatus::Kind::kUsage: return args.usage(s.message);
    case eval::EvalStatus::Kind::kBadInput: return args.fail(cli::kBadInput, s.message);
    case eval::EvalStatus::Kind::kFailure: return args.fail(cli::kFailure, s.message);
  }
  if (!o.quiet) std::cout << md.substr(0, md.find("## Sample windows"));
  return cli::kOk;
}
