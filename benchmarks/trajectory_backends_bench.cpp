// uni_trajectory_backends_bench: the mono / rgbd window estimators on a uni_synth recording, window by window:
// accuracy against the ground truth beside it (REC.tum) and throughput. A measurement, not a test.
//
//   uni_trajectory_backends_bench REC.mcap --backend mono|rgbd [--window 48] [--overlap 12] [--start S]
//       [--windows N] [--threads T] [--work-width W] [--rgbd-method rgbd_icp|rgbd|icp] [--iterations 7,7,10]
//       [--max-features N] [--refine I] [--repeat R] [--no-vio-prior] [--keep-guess]
//
// Per window (stdout, one line each): frames posed, Sim(3) scale (estimate -> truth), ATE after SE(3) and after
// Sim(3) alignment, median relative rotation / translation error of consecutive frames, the depth check (median of
// true LiDAR depth / (scale x estimated depth) at the estimate's valid pixels), estimate wall time. Then medians and
// throughput: frames per CPU second of estimate() alone (process CPU time: the build machine is shared, so wall time
// depends on the load; load + JPEG decode timed apart), and recorded hours per CPU hour at 4 Hz with the window
// layout's overlap (each recorded 4 Hz frame costs window / (window - overlap) estimates).
#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "trajectory_test_frames.h"
#include "uni_nav/trajectory/mono_estimator.h"
#include "uni_nav/trajectory/rgbd_estimator.h"

using namespace uni_nav::trajectory;

namespace {

double medianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// CPU time of the process, s (the machine is shared: wall time depends on the other users' load).
double cpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/// Median over the frames of median(LiDAR / (scale * estimated depth)) at the estimate's valid depth pixels.
double depthCheck(const std::vector<Frame>& frames, const WindowEstimate& est, double scale) {
  std::vector<double> per_frame;
  for (size_t k = 0; k < frames.size(); ++k) {
    if (!est.pose_valid[k] || est.depth[k].empty() || !frames[k].hasLidar()) continue;
    const PinholeIntrinsics& dK = est.depth_K[k];
    const PinholeIntrinsics& lK = frames[k].lidar_K;
    std::vector<double> ratios;
    for (int v = 0; v < est.depth[k].rows; ++v)
      for (int u = 0; u < est.depth[k].cols; ++u) {
        const float z = est.depth[k].at<float>(v, u);
        if (!(z > 0)) continue;
        const int ul = static_cast<int>(std::lround(lK.cx + lK.fx / dK.fx * (u - dK.cx)));
        const int vl = static_cast<int>(std::lround(lK.cy + lK.fy / dK.fy * (v - dK.cy)));
        if (ul < 0 || vl < 0 || ul >= lK.width || vl >= lK.height) continue;
        const float l = frames[k].lidar_depth.at<float>(vl, ul);
        if (l > 0.3f && l < 4.9f) ratios.push_back(l / (scale * z));
      }
    if (ratios.size() >= 10) per_frame.push_back(medianOf(ratios));
  }
  return medianOf(per_frame);
}

std::vector<int> parseInts(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::atoi(item.c_str()));
  return v;
}

int usage(const char* msg) {
  if (msg) std::fprintf(stderr, "uni_trajectory_backends_bench: %s\n", msg);
  std::fprintf(stderr,
               "usage: uni_trajectory_backends_bench REC.mcap --backend mono|rgbd [--window 48] [--overlap 12]\n"
               "       [--start S] [--windows N] [--threads T] [--work-width W] [--rgbd-method M]\n"
               "       [--iterations a,b,c] [--max-features N] [--refine I] [--repeat R] [--no-vio-prior] [--keep-guess]\n");
  return msg ? 64 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path, backend;
  int window = 48, overlap = 12, windows = 1000000, threads = 1, work_width = 0, max_features = 0, refine = -1;
  int repeat = 1;
  bool no_vio = false, keep_guess = false, verbose = false;
  double start = 0.0;
  std::string method, iterations;
  std::vector<int> lk;  // window, levels, forward-backward error x10
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = nullptr;
    if (a == "--help" || a == "-h") return usage(nullptr);
    if (a == "--no-vio-prior") {
      no_vio = true;
      continue;
    }
    if (a == "--verbose") {
      verbose = true;
      continue;
    }
    if (a == "--keep-guess") {
      keep_guess = true;
      continue;
    }
    if (a[0] != '-') {
      path = a;
      continue;
    }
    if (!(v = next())) return usage(("missing value for " + a).c_str());
    if (a == "--backend") backend = v;
    else if (a == "--window") window = std::atoi(v);
    else if (a == "--overlap") overlap = std::atoi(v);
    else if (a == "--start") start = std::atof(v);
    else if (a == "--windows") windows = std::atoi(v);
    else if (a == "--threads") threads = std::atoi(v);
    else if (a == "--work-width") work_width = std::atoi(v);
    else if (a == "--rgbd-method") method = v;
    else if (a == "--iterations") iterations = v;
    else if (a == "--max-features") max_features = std::atoi(v);
    else if (a == "--refine") refine = std::atoi(v);
    else if (a == "--lk") lk = parseInts(v);
    else if (a == "--repeat") repeat = std::max(1, std::atoi(v));
    else return usage(("unknown option " + a).c_str());
  }
  if (path.empty() || (backend != "mono" && backend != "rgbd")) return usage("need REC.mcap and --backend");
  if (window < 3 || overlap < 0 || overlap >= window) return usage("bad --window / --overlap");
  cv::setNumThreads(threads);

  std::unique_ptr<WindowEstimator> estimator;
  if (backend == "mono") {
    MonoOptions o;
    if (work_width) o.work_width = work_width;
    if (max_features) o.max_features = max_features;
    if (refine >= 0) o.refine_iterations = refine;
    if (lk.size() == 3) {
      o.lk_window_px = lk[0];
      o.lk_levels = lk[1];
      o.max_fb_error_px = lk[2] / 10.0;
    }
    for (const auto& p : o.validate()) return usage(p.c_str());
    estimator.reset(new MonoEstimator(o));
  } else {
    RgbdOptions o;
    if (work_width) o.work_width = work_width;
    if (!method.empty() && !parseRgbdMethod(method, &o.method)) return usage("unknown --rgbd-method");
    o.use_vio_prior = !no_vio;
    o.keep_unrefined_guess = keep_guess;
    if (!iterations.empty()) {
      o.iterations = parseInts(iterations);
      o.min_gradient.assign(o.iterations.size(), 10.0);
    }
    for (const auto& p : o.validate()) return usage(p.c_str());
    estimator.reset(new RgbdEstimator(o));
  }

  std::map<uint64_t, Eigen::Isometry3d> truth;
  const std::string tum = path.substr(0, path.size() - (path.size() > 5 && path.compare(path.size() - 5, 5, ".mcap") == 0 ? 5 : 0)) + ".tum";
  if (!test::readTum(tum, &truth)) {
    std::fprintf(stderr, "cannot read the ground truth %s\n", tum.c_str());
    return 2;
  }
  const uint64_t origin = test::firstRgbTime(path);
  if (!origin) {
    std::fprintf(stderr, "%s: no RGB frames\n", path.c_str());
    return 2;
  }
  const double rate = 4.0;
  std::printf("# %s backend %s window %d overlap %d threads %d\n", path.c_str(), backend.c_str(), window, overlap,
              threads);
  std::printf("# win  t0_s  posed/n  scale  scale_err%%  ate_se3_m  ate_sim3_m  rpe_rot_deg  rpe_trans_m  path_m  "
              "depth_check  cpu_ms  status\n");
  std::vector<double> scale_err, ate_se3, ate_sim3, rpe_rot, depth_checks;
  double t_load = 0, t_est = 0, cpu_est = 0;
  int frames_estimated = 0, ok = 0, failed = 0;
  for (int w = 0; w < windows; ++w) {
    test::LoadOptions lo;
    lo.rate_hz = rate;
    lo.origin_ns = origin;
    lo.start_s = start + w * (window - overlap) / rate;
    lo.duration_s = window / rate - 1e-3;
    lo.lidar = true;
    std::vector<Frame> frames;
    const auto t0 = std::chrono::steady_clock::now();
    uni_nav::mcap::Status s = test::loadFrames(path, lo, &frames);
    const auto t1 = std::chrono::steady_clock::now();
    if (!s) {
      std::fprintf(stderr, "%s\n", s.describe(path).c_str());
      return 2;
    }
    if (static_cast<int>(frames.size()) < window) break;
    t_load += seconds(t0, t1);
    WindowEstimate est;
    const auto t2 = std::chrono::steady_clock::now();
    const double c2 = cpuSeconds();
    for (int r = 0; r < repeat; ++r) s = estimator->estimate(frames, w, &est);
    const double c3 = cpuSeconds();
    const auto t3 = std::chrono::steady_clock::now();
    t_est += seconds(t2, t3);
    cpu_est += c3 - c2;
    frames_estimated += static_cast<int>(frames.size()) * repeat;
    const double ms = 1000.0 * (c3 - c2) / repeat;
    if (!s) {
      ++failed;
      std::printf("%4d %6.2f  -  failed (%.0f ms): %s\n", w, lo.start_s, ms, s.message.c_str());
      continue;
    }
    ++ok;
    const test::WindowScore sc = test::scoreWindow(frames, est, truth);
    int posed = 0;
    for (bool b : est.pose_valid) posed += b;
    const double dc = depthCheck(frames, est, sc.scale);
    // Scale error is only meaningful for metric estimates; for mono report the Sim(3) ATE.
    std::printf("%4d %6.2f  %2d/%2zu  %.4f  %6.2f  %.4f  %.4f  %.3f  %.4f  %.2f  %.3f  %.0f  ok", w, lo.start_s,
                posed, frames.size(), sc.scale, 100.0 * sc.scale_error, sc.ate_rigid, sc.ate_sim, sc.rot_rpe_deg,
                sc.trans_rpe, sc.path_length, dc, ms);
    for (const auto& d : est.diagnostics) std::printf(" %s=%g", d.first.c_str(), d.second);
    std::printf("\n");
    if (verbose) {  // consecutive relative poses against the truth
      for (size_t k = 1; k < frames.size(); ++k) {
        if (!est.pose_valid[k] || !est.pose_valid[k - 1]) continue;
        const Eigen::Isometry3d de = est.camera_from_world[k] * est.camera_from_world[k - 1].inverse();
        const Eigen::Isometry3d dg =
            truth.at(frames[k].stamp_ns).inverse() * truth.at(frames[k - 1].stamp_ns);  // camera_k_from_camera_k-1
        const Eigen::Isometry3d dv = frames[k].vio_world_from_camera.inverse() * frames[k - 1].vio_world_from_camera;
        std::printf("   step %2zu |t| %.3f err %.4f rot err %.3f deg   vio err %.4f\n", k, dg.translation().norm(),
                    (de.translation() - dg.translation()).norm(),
                    Eigen::AngleAxisd(de.linear() * dg.linear().transpose()).angle() * 180 / M_PI,
                    (dv.translation() - dg.translation()).norm());
      }
    }
    if (sc.path_length > 0.5) {  // scale and ATE of a window without motion say nothing
      scale_err.push_back(100.0 * sc.scale_error);
      ate_se3.push_back(sc.ate_rigid);
      ate_sim3.push_back(sc.ate_sim);
    }
    rpe_rot.push_back(sc.rot_rpe_deg);
    if (dc > 0) depth_checks.push_back(dc);
  }
  const double fps = frames_estimated / std::max(1e-9, cpu_est);
  const double per_recorded_s = rate * window / static_cast<double>(window - overlap);  // estimates per second
  std::printf("# windows ok %d failed %d; moving windows %zu\n", ok, failed, scale_err.size());
  std::printf("# median scale error %.2f %%, ATE SE(3) %.4f m, ATE Sim(3) %.4f m, RPE rot %.3f deg, depth check %.3f\n",
              medianOf(scale_err), medianOf(ate_se3), medianOf(ate_sim3), medianOf(rpe_rot), medianOf(depth_checks));
  std::printf("# estimate: %d frames in %.2f s CPU (%.2f s wall) = %.1f frames per CPU second (threads %d) -> %.1f "
              "recorded h per CPU hour at 4 Hz (overlap %d/%d)\n",
              frames_estimated, cpu_est, t_est, fps, threads, fps / per_recorded_s, overlap, window);
  std::printf("# loading + JPEG decode (the test helper, not the pipeline's): %.1f ms per frame\n",
              1000.0 * t_load / std::max(1, frames_estimated / repeat));
  return 0;
}
