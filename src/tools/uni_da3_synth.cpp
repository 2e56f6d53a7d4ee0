// uni_da3_synth: DA3-like per-window predictions from a uni_synth recording's ground truth, in the da3 backend's file
// layout (for tests and benchmarks without a GPU). `uni_da3_synth --help`; docs/trajectory-recovery.md.
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "trajectory_cli.h"
#include "uni_nav/trajectory/da3_synth.h"

namespace tr = uni_nav::trajectory;
namespace cli = uni_nav::trajectory::cli;

namespace {

const char* kUsage = R"(uni_da3_synth: DA3-like window predictions from a uni_synth recording (no GPU needed)

usage: uni_da3_synth REC.mcap --out DIR [options]

Writes DIR/window_N/ (window.json, depth.npy, conf.npy, extrinsics.npy, intrinsics.npy, prediction.json) for every
window of the recording, as scripts/da3_predict.py would with Depth Anything 3: per window an unknown scale and
the gauge of the middle reference view (plus a random rigid transform), per frame the true pose and the true depth
at DA3's processing resolution with noise; frames DA3 cannot reconstruct (a covered lens, only sky) get garbage.
Then: uni_recover REC.mcap --backend da3 --da3-dir DIR --out PREFIX (with the same --set windows / selection).

options:
  --out DIR                 the prediction folders                                          (required)
  --seed N                  noise, scales and gauges                                        (default 1)
  --noiseless               no noise: exact up to scale and gauge
  --process-res N           long side of the depth grid, multiples of 14 (504 -> 504x280)   (default 504)
  --scale-range MIN,MAX     the per-window unknown scale (log-uniform)                      (default 0.3,3)
  --no-random-gauge         only the reference-view gauge
  --rotation-noise-deg X    per frame, 1 sigma per axis                                     (default 0.3)
  --position-noise X        per frame, share of the median depth                            (default 0.004)
  --drift X                 position error per metre from the reference frame               (default 0.01)
  --depth-noise X           smooth multiplicative depth error                               (default 0.03)
  --depth-white-noise X     white multiplicative depth error                                (default 0.01)
  --depth-scale-jitter X    per window, depth scale vs pose scale                           (default 0.01)
  --corrupt-window N        shift frames 6 .. 23 of window N by --corrupt-jump M sideways   (repeatable)
  --corrupt-jump M          (default 1.0)
  --set NAME=VALUE          the pipeline's selection / window options (as uni_recover --set)
  --quiet                   no progress on stderr
  --help                    this text

Exit status: 0 ok, 1 failure, 2 unreadable input or not a uni_synth recording, 64 usage.
)";

int usage(const std::string& error) {
  std::fprintf(stderr, "uni_da3_synth: %s\n(see uni_da3_synth --help)\n", error.c_str());
  return cli::kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  std::string input, out;
  tr::RecoveryOptions options;
  tr::Da3SynthOptions so;
  bool quiet = false, noiseless = false;
  cli::Args args(argc, argv);
  while (args.next()) {
    const std::string a = args.name();
    std::string v, error;
    double d;
    long long n;
    std::vector<double> list;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return cli::kExitOk;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--noiseless") {
      noiseless = true;
    } else if (a == "--no-random-gauge") {
      so.random_gauge = false;
    } else if (a == "--out") {
      if (!args.value(&out) || out.empty()) return usage("--out needs a folder");
    } else if (a == "--seed" || a == "--process-res" || a == "--corrupt-window") {
      if (!args.value(&v) || !cli::integer(v, &n) || n < 0) return usage(a + " needs a non-negative integer");
      if (a == "--seed") so.seed = static_cast<uint64_t>(n);
      if (a == "--process-res") so.process_res = static_cast<int>(n);
      if (a == "--corrupt-window") so.corrupt_windows.push_back(n);
    } else if (a == "--scale-range") {
      if (!args.value(&v) || !cli::numbers(v, &list) || list.size() != 2) return usage("--scale-range needs MIN,MAX");
      so.scale_min = list[0];
      so.scale_max = list[1];
    } else if (a == "--rotation-noise-deg" || a == "--position-noise" || a == "--drift" || a == "--depth-noise" ||
               a == "--depth-white-noise" || a == "--depth-scale-jitter" || a == "--corrupt-jump") {
      if (!args.value(&v) || !cli::number(v, &d)) return usage(a + " needs a number");
      if (a == "--rotation-noise-deg") so.rotation_noise_deg = d;
      if (a == "--position-noise") so.position_noise = d;
      if (a == "--drift") so.drift = d;
      if (a == "--depth-noise") so.depth_noise = d;
      if (a == "--depth-white-noise") so.depth_white_noise = d;
      if (a == "--depth-scale-jitter") so.depth_scale_jitter = d;
      if (a == "--corrupt-jump") so.corrupt_jump_m = d;
    } else if (a == "--set") {
      if (!args.value(&v) || !cli::setOption(v, &options, &error)) return usage(error.empty() ? "--set needs NAME=VALUE" : error);
    } else if (a.rfind("-", 0) == 0) {
      return usage("unknown option '" + a + "'");
    } else if (input.empty()) {
      input = a;
    } else {
      return usage("more than one input");
    }
  }
  if (input.empty()) return usage("no input recording");
  if (out.empty()) return usage("--out is required");
  if (noiseless) so.noiseless();
  std::vector<std::string> problems = options.validate();
  const std::vector<std::string> sp = so.validate();
  problems.insert(problems.end(), sp.begin(), sp.end());
  if (!problems.empty()) return usage(cli::joined(problems));
  const auto t0 = std::chrono::steady_clock::now();
  double last = -1e9;
  auto progress = [&](double done, double total) {
    if (quiet || done - last < 30.0) return;
    last = done;
    std::fprintf(stderr, "uni_da3_synth: %.0f / %.0f s\n", done, total);
  };
  int windows = 0;
  const tr::Status st = tr::generateDa3Like(input, out, options, so, progress, &windows);
  if (!st) {
    std::fprintf(stderr, "uni_da3_synth: %s\n", st.describe().c_str());
    return st.code == tr::StatusCode::kIoError && windows > 0 ? cli::kExitFailure : cli::kExitBadInput;
  }
  if (!quiet) {
    std::fprintf(stderr, "uni_da3_synth: wrote %d windows to %s in %.1f s, peak RSS %ld MiB\n", windows, out.c_str(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), cli::peakRssMiB());
  }
  return cli::kExitOk;
}
