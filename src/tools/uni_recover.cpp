// uni_recover: metric trajectory recovery from a phone recording (the paper's DA3+Anchor pipeline).
// `uni_recover --help`; docs/trajectory-recovery.md. main() parses arguments and calls the library (recover.h).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "trajectory_cli.h"
#include "uni_nav/cli.h"
#include "uni_nav/trajectory/recover.h"

namespace tr = uni_nav::trajectory;
namespace cli = uni_nav::cli;
namespace tcli = uni_nav::trajectory::cli;

namespace {

const char* kUsage = R"(uni_recover: metric camera trajectories from a phone recording (DA3 + LiDAR anchor)

usage: uni_recover INPUT --backend da3|vio --out PREFIX [options]
       uni_recover INPUT --export-windows DIR [options]

INPUT is a phone recording (.mcap, docs/recording-profile.md) or a TUM RGB-D dataset folder (rgb.txt, depth.txt,
16-bit depth PNGs at 5000 per metre). Frames are selected at 4 Hz by capture time, cut into windows of 48 frames
(12 shared with the previous window), estimated by the backend, chained by Sim(3) alignment over the shared
frames (joins whose RMS disagreement is too large relative to the motion start a new segment), and each segment
gets one metric scale from the LiDAR depth (segments without enough LiDAR support are rejected, with the reason).

Outputs (written as .partial, renamed when complete):
  PREFIX.seg<N>.tum     per accepted segment N (N counts all candidate segments): t tx ty tz qx qy qz qw, the
                        camera optical frame in a REP-103 world (z up, x = the first camera's heading, origin =
                        the first camera), metres, t on the recording clock
  PREFIX.report.json    every decision: windows, joins (RMS), segments (scale, support, reasons), VIO plausibility
  PREFIX.report.md      a short summary
  PREFIX.vio.tum        with --write-vio: the recording's raw VIO at the selected frames

backends:
  da3    Depth Anything 3 predictions per window from --da3-dir DIR (scripts/da3_predict.py on a GPU machine, or
         uni_da3_synth for DA3-like ones from a uni_synth recording)
  mono, rgbd  not available yet (OpenCV estimators in the library, not accurate enough to offer: refused;
         --param rgbd.experimental=true runs rgbd anyway, to measure it; rgbd.<option> sets its RgbdOptions)
  vio    the phone's VIO, windows implausible for walking rejected

options:
  --backend NAME          the window estimator                                                (required)
  --out PREFIX            output prefix (folders are created)                                 (required)
  --da3-dir DIR           da3: the per-window prediction folders
  --export-windows DIR    instead of recovering: write each window's frames (DIR/window_N/window.json + frames/)
                          for scripts/da3_predict.py
  --set NAME=VALUE        a pipeline option, e.g. --set anchor.near_range_m=0.3 (repeatable; --list-options)
  --param NAME=VALUE      a backend option, e.g. --param vio.check_plausibility=false (repeatable)
  --profile FILE          recording profile YAML (default: the built-in default profile)
  --tum-intrinsics FX,FY,CX,CY   TUM RGB-D input: the camera (else DIR/intrinsics.txt)
  --tum-depth-scale S     TUM RGB-D input: depth units per metre                             (default 5000)
  --write-vio             also write PREFIX.vio.tum
  --list-options          print every --set option with its default and exit
  --quiet                 no progress on stderr
  --help                  this text

Exit status: 0 ok (also when every segment is rejected: the report says why), 1 failure, 2 unreadable input,
64 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  tr::RecoverJob job;
  std::string export_dir, tum_intrinsics;
  std::vector<std::string> sets, params;
  bool quiet = false, list_options = false;
  double tum_depth_scale = std::numeric_limits<double>::quiet_NaN();  // unset (cli::Args takes finite numbers only)
  cli::Args args("uni_recover", kUsage);
  args.positional("INPUT", &job.input, false).flag("--list-options", &list_options).flag("--quiet", &quiet);
  args.flag("--write-vio", &job.write_vio).option("--backend", &job.backend).option("--out", &job.out_prefix);
  args.option("--da3-dir", &job.estimator.da3_dir).option("--export-windows", &export_dir);
  args.option("--profile", &job.source.profile_path).repeated("--set", &sets).repeated("--param", &params);
  args.option("--tum-intrinsics", &tum_intrinsics).option("--tum-depth-scale", &tum_depth_scale);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (list_options) {
    const nlohmann::ordered_json j = tr::RecoveryOptions().toJson();
    for (auto it = j.begin(); it != j.end(); ++it) std::printf("%s=%s\n", it.key().c_str(), it.value().dump().c_str());
    return cli::kOk;
  }
  for (const std::string& s : sets) {
    std::string error;
    if (!tcli::setOption(s, &job.options, &error)) return args.usage(error.empty() ? "--set needs NAME=VALUE" : error);
  }
  for (const std::string& p : params) {
    std::string k, val;
    if (!tcli::keyValue(p, &k, &val)) return args.usage("--param needs NAME=VALUE");
    job.estimator.params.emplace_back(k, val);
  }
  if (!tum_intrinsics.empty()) {
    std::vector<double> k;
    if (!tcli::numbers(tum_intrinsics, &k) || k.size() != 4) return args.usage("--tum-intrinsics needs FX,FY,CX,CY");
    job.source.tum_rgb_K = tr::PinholeIntrinsics{1, 1, k[0], k[1], k[2], k[3]};
  }
  if (!std::isnan(tum_depth_scale)) job.source.tum_depth_scale = tum_depth_scale;
  if (job.input.empty()) return args.usage("no input recording");
  const std::vector<std::string> problems = job.options.validate();
  if (!problems.empty()) return args.usage(tcli::joined(problems));
  const std::vector<std::string> sp = job.source.validate();
  if (!sp.empty()) return args.usage(tcli::joined(sp));

  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto wall = [&]() { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto progress = [&](double done, double total, const nlohmann::ordered_json& s) {
    if (quiet) return;
    const double pct = total > 0 ? 100.0 * done / total : 0.0;
    if (s.contains("segments")) {
      std::fprintf(stderr, "uni_recover: %.0f / %.0f s read (%.0f%%), %d windows, %d segments decided, %.0f s\n", done,
                   total, pct, s["windows"].value("total", 0), s["segments"].value("candidates", 0), wall());
    } else {
      std::fprintf(stderr, "uni_recover: %.0f / %.0f s read (%.0f%%), %d windows, %.0f s\n", done, total, pct,
                   s.value("windows", 0), wall());
    }
  };

  if (!export_dir.empty()) {
    int windows = 0;
    bool input_error = false;
    const tr::Status st = tr::exportWindows(job.input, export_dir, job.options, job.source, progress, &windows, &input_error);
    if (!st) {
      std::fprintf(stderr, "uni_recover: %s\n", st.describe().c_str());
      return input_error ? cli::kBadInput : cli::kFailure;
    }
    if (!quiet) std::fprintf(stderr, "uni_recover: wrote %d windows to %s in %.1f s\n", windows, export_dir.c_str(), wall());
    return cli::kOk;
  }
  if (job.backend.empty()) return args.usage("--backend is required (da3, vio)");
  if (job.out_prefix.empty()) return args.usage("--out is required");

  tr::RecoverResult result;
  const tr::Status st = tr::recoverTrajectory(job, progress, &result);
  if (!st) {
    std::fprintf(stderr, "uni_recover: %s\n", st.describe().c_str());
    if (result.input_error) return cli::kBadInput;
    return st.code == tr::StatusCode::kInvalidArgument ? cli::kUsage : cli::kFailure;
  }
  const nlohmann::ordered_json& r = result.report;
  const nlohmann::ordered_json& in = r["input"];
  if (!quiet) {
    for (const auto& p : in["problems"]) std::fprintf(stderr, "uni_recover: input problem: %s\n", p.get<std::string>().c_str());
    const double recorded = r["frames"].value("selected", 0) / job.options.selection.rate_hz;
    const double w = wall();
    std::fprintf(stderr,
                 "uni_recover: %d of %d candidate segments accepted (%d frames); %s; %.1f s wall, %.1f recorded hours "
                 "per hour, peak RSS %ld MiB\n",
                 result.accepted, result.candidates, r["summary"]["segments"].value("frames_recovered", 0),
                 (job.out_prefix + ".report.json").c_str(), w, w > 0 ? recorded / w : 0.0, tcli::peakRssMiB());
  }
  return cli::kOk;
}
