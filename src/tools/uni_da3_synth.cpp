// uni_da3_synth: DA3-like per-window predictions from a uni_synth recording's ground truth, in the da3 backend's file
// layout (for tests and benchmarks without a GPU). `uni_da3_synth --help`; docs/trajectory-recovery.md.
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "trajectory_cli.h"
#include "uni_nav/cli.h"
#include "uni_nav/trajectory/da3_synth.h"

namespace tr = uni_nav::trajectory;
namespace cli = uni_nav::cli;
namespace tcli = uni_nav::trajectory::cli;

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

}  // namespace

int main(int argc, char** argv) {
  std::string input, out, scale_range;
  tr::RecoveryOptions options;
  tr::Da3SynthOptions so;
  bool quiet = false, noiseless = false, no_random_gauge = false;
  int64_t seed = static_cast<int64_t>(so.seed);
  int process_res = so.process_res;
  std::vector<std::string> corrupt_windows, sets;
  cli::Args args("uni_da3_synth", kUsage);
  args.positional("INPUT", &input, false).flag("--quiet", &quiet).flag("--noiseless", &noiseless);
  args.flag("--no-random-gauge", &no_random_gauge).option("--out", &out).option("--seed", &seed);
  args.option("--process-res", &process_res).repeated("--corrupt-window", &corrupt_windows);
  args.option("--scale-range", &scale_range).option("--rotation-noise-deg", &so.rotation_noise_deg);
  args.option("--position-noise", &so.position_noise).option("--drift", &so.drift);
  args.option("--depth-noise", &so.depth_noise).option("--depth-white-noise", &so.depth_white_noise);
  args.option("--depth-scale-jitter", &so.depth_scale_jitter).option("--corrupt-jump", &so.corrupt_jump_m);
  args.repeated("--set", &sets);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (no_random_gauge) so.random_gauge = false;
  if (seed < 0) return args.usage("--seed needs a non-negative integer");
  so.seed = static_cast<uint64_t>(seed);
  if (process_res < 0) return args.usage("--process-res needs a non-negative integer");
  so.process_res = process_res;
  for (const std::string& w : corrupt_windows) {
    long long n = 0;
    if (!tcli::integer(w, &n) || n < 0) return args.usage("--corrupt-window needs a non-negative integer");
    so.corrupt_windows.push_back(n);
  }
  if (!scale_range.empty()) {
    std::vector<double> list;
    if (!tcli::numbers(scale_range, &list) || list.size() != 2) return args.usage("--scale-range needs MIN,MAX");
    so.scale_min = list[0];
    so.scale_max = list[1];
  }
  for (const std::string& s : sets) {
    std::string error;
    if (!tcli::setOption(s, &options, &error)) return args.usage(error.empty() ? "--set needs NAME=VALUE" : error);
  }
  if (input.empty()) return args.usage("no input recording");
  if (out.empty()) return args.usage("--out is required");
  if (noiseless) so.noiseless();
  std::vector<std::string> problems = options.validate();
  const std::vector<std::string> sp = so.validate();
  problems.insert(problems.end(), sp.begin(), sp.end());
  if (!problems.empty()) return args.usage(tcli::joined(problems));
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
    return st.code == tr::StatusCode::kIoError && windows > 0 ? cli::kFailure : cli::kBadInput;
  }
  if (!quiet) {
    std::fprintf(stderr, "uni_da3_synth: wrote %d windows to %s in %.1f s, peak RSS %ld MiB\n", windows, out.c_str(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), tcli::peakRssMiB());
  }
  return cli::kOk;
}
