// uni_policy_bench: per-step latency of the C++ policy path (uni_nav::policy::Policy) on a model file, with a single
// goal or a topological-map window, on synthetic camera frames. scripts/bench_policy.sh runs it next to the Python
// reference loop (scripts/bench_policy_reference.py) on the same weights and prints medians and ratios.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/percentile.h"
#include "uni_nav/policy/policy.h"

namespace {

using uni_nav::percentile;

const char* kUsage =
    R"(usage: uni_policy_bench --model FILE.pt [--case single|topomap] [--steps N] [--warmup N] [--threads T] [--workers W]
                        [--width W --height H] [--nodes N] [--seed S] [--optimize auto|on|off|freeze]
                        [--film on|off] [--json]

Per-step latency of the C++ policy path: camera frames arrive 0.25 s apart (capture time), each step preprocesses
the newest frame (PIL-compatible bicubic), encodes it once (encoding cache), encodes the goal(s) against it and
decodes (GNM/ViNT) or runs the 10-step DDPM with 8 samples (NoMaD).

  --case single    one goal image (default)
  --case topomap   a topological map; every step localises over the window of 2*radius+1 = 9 nodes
  --steps N        measured steps (default 40), after --warmup N (default 5)
  --threads T      threads in all (default 2): --workers W batch workers with T / W torch intra-op threads
                   each; OpenBLAS, if torch uses it, is pinned to 1 thread
  --workers W      batch workers (default 2; 1: one worker with T intra-op threads)
  --width/--height camera frame size (default 160x120, the reference deployment's camera)
  --nodes N        topological map size (default 9: localisation is held at node 4 before every step, so
                   every step scores the same 9-node window, as scripts/bench_policy_reference.py does)
  --optimize M     on: freeze + torch.jit.optimize_for_inference at load; freeze: freeze only; off: neither;
                   auto (default): on for GNM and ViNT, off for NoMaD
  --film on|off    NoMaD: the U-Net conditioning precomputed once per step for all timesteps (default on) or
                   predict_noise at every denoising step (the exported graph as the reference runs it)
  --json           print one JSON line {"median_ms":..,"p90_ms":..,...} as the last line
Exit status: 0 ok, 2 the model cannot be loaded, 64 usage.
)";

cv::Mat randomFrame(std::mt19937& rng, int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  std::uniform_int_distribution<int> d(0, 255);
  for (int y = 0; y < h; ++y) {
    auto* row = m.ptr<uint8_t>(y);
    for (int x = 0; x < w * 3; ++x) row[x] = static_cast<uint8_t>(d(rng));
  }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_file, which = "single";
  int steps = 40, warmup = 5, threads = 2, workers = 2, width = 160, height = 120, nodes = 9, seed = 1;
  bool json = false;
  std::string optimize = "auto", film = "on";
  namespace cli = uni_nav::cli;
  cli::Args args("uni_policy_bench", kUsage);
  args.option("--model", &model_file).option("--case", &which).option("--steps", &steps).option("--warmup", &warmup);
  args.option("--threads", &threads).option("--workers", &workers).option("--width", &width);
  args.option("--height", &height).option("--nodes", &nodes).option("--seed", &seed).option("--optimize", &optimize);
  args.option("--film", &film);
  args.flag("--json", &json);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (model_file.empty()) return args.usage("--model is required");
  if (which != "single" && which != "topomap") return args.usage("--case must be single or topomap");
  if (steps <= 0 || warmup < 0 || width <= 0 || height <= 0 || nodes < 2)
    return args.usage("--steps, --width, --height must be > 0, --warmup >= 0, --nodes >= 2");
  using namespace uni_nav::policy;
  Optimize optimize_mode;
  if (!parseOptimize(optimize, &optimize_mode)) return args.usage("--optimize must be auto, on, off or freeze");
  if (film != "on" && film != "off") return args.usage("--film must be on or off");
  std::unique_ptr<Policy> policy;
  try {
    LoadOptions lo;
    lo.intra_op_threads = std::max(1, threads / std::max(1, workers));
    lo.batch_workers = std::max(1, workers);
    lo.optimize = optimize_mode;
    lo.precompute_conditioning = film == "on";
    PolicyOptions po;
    po.stale_timeout = 1e9;  // frames are fed synthetically
    policy = std::make_unique<Policy>(PolicyModel::load(model_file, lo), po);
  } catch (const std::exception& e) {
    return args.fail(cli::kBadInput, e.what());
  }
  std::mt19937 rng(seed);
  if (which == "single") {
    policy->setGoal(randomFrame(rng, width, height));
  } else {
    std::vector<cv::Mat> map;
    for (int i = 0; i < nodes; ++i) map.push_back(randomFrame(rng, width, height));
    policy->setTopomap(map, -1, std::min(4, nodes - 1));
  }
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 16; ++i) frames.push_back(randomFrame(rng, width, height));
  std::vector<double> step_ms, encode_ms, decode_ms;
  double t = 0.0;
  int produced = 0, encoded = 0, goals = 0, window = 0;
  const int total = warmup + steps;
  for (int k = 0; k < total + 64 && static_cast<int>(step_ms.size()) < steps; ++k) {
    t += 0.25;
    const auto start = std::chrono::steady_clock::now();
    if (which == "topomap") policy->relocalize(std::min(4, nodes - 1));
    policy->addFrame(t, frames[k % frames.size()]);
    PolicyStep s = policy->step(t);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (!s.produced) continue;  // context still filling
    if (++produced <= warmup) continue;
    if (which == "topomap" && s.topomap.valid) {
      // Keep localisation in the middle of the map: the window stays 9 nodes wide.
      window = s.topomap.window_end - s.topomap.window_start;
    }
    step_ms.push_back(ms);
    encode_ms.push_back(s.timing.encode_ms);
    decode_ms.push_back(s.timing.decode_ms);
    encoded += s.timing.frames_encoded;
    goals += s.timing.goals_encoded;
  }
  if (step_ms.empty()) {
    std::cerr << "uni_policy_bench: the policy never produced a prediction\n";
    return 1;
  }
  const double n = static_cast<double>(step_ms.size());
  std::printf("%s %s: %zu steps, median %.2f ms, p90 %.2f ms (encode frames + goals %.2f, decode/sample %.2f ms); "
              "%.2f frame encodings and %.2f goal encodings per step%s\n",
              toString(policy->info().type), which.c_str(), step_ms.size(), percentile(step_ms, 0.5),
              percentile(step_ms, 0.9), percentile(encode_ms, 0.5),
              percentile(decode_ms, 0.5), encoded / n, goals / n,
              which == "topomap" ? (", window " + std::to_string(window) + " nodes").c_str() : "");
  if (json)
    std::printf("{\"impl\": \"cpp\", \"model\": \"%s\", \"case\": \"%s\", \"threads\": %d, \"steps\": %zu, "
                "\"median_ms\": %.3f, \"p90_ms\": %.3f, \"window\": %d}\n",
                toString(policy->info().type), which.c_str(), threads, step_ms.size(), percentile(step_ms, 0.5),
                percentile(step_ms, 0.9), which == "topomap" ? window : 1);
  return 0;
}
