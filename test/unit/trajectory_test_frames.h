// Test and benchmark helpers for the window estimators: `Frame`s from a phone recording (MCAP, read with the
// project's RecordingReader) at a fixed rate, the ground truth beside a uni_synth recording, and per-window scores
// after a rigid (SE(3)) or similarity (Sim(3)) alignment of the estimated camera centres to the true ones.
//
// The frame selection here is deliberately simple (the first RGB frame at or after each 1/rate tick; depth,
// confidence and pose of the same capture instant, within 5 ms); the pipeline's own selection lives in the
// trajectory library.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/recording/reader.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {
namespace test {

inline PinholeIntrinsics intrinsicsOf(const mcap::CameraCalibration& c) {
  return {static_cast<int>(c.width), static_cast<int>(c.height), c.K[0], c.K[4], c.K[2], c.K[5]};
}

inline Eigen::Isometry3d isometryOf(const recording::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
                   .normalized()
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

struct LoadOptions {
  double rate_hz = 4.0;
  double start_s = 0.0;     ///< since the first RGB frame
  double duration_s = 1e9;  ///< from start_s
  bool rgb = true;          ///< decode the JPEGs
  bool lidar = true;        ///< attach depth and confidence
  /// The clock origin of start_s and of the 1/rate ticks (log time, ns); 0: the first RGB frame of the recording.
  /// With an origin, reading starts (by the index) at origin + start_s.
  uint64_t origin_ns = 0;
};

/// The log time of the recording's first RGB frame (0 when none).
inline uint64_t firstRgbTime(const std::string& path) {
  recording::RecordingReader reader;
  if (!reader.open(path, recording::defaultProfile())) return 0;
  uint64_t t = 0;
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb};
  (void)reader.read(ro, [&](const recording::Sample& sample) {
    t = sample.log_time;
    return false;
  });
  return t;
}

/// The frames of `path` at options.rate_hz in [start, start + duration). Frame::index counts from the recording's
/// first selected frame (so windows of one recording have consistent indices).
inline Status loadFrames(const std::string& path, const LoadOptions& options, std::vector<Frame>* out) {
  out->clear();
  recording::RecordingReader reader;
  Status s = reader.open(path, recording::defaultProfile());
  if (!s) return s;
  std::map<uint64_t, size_t> by_stamp;  // selected RGB stamp -> position in *out
  PinholeIntrinsics rgb_K, depth_K;
  bool have_first = options.origin_ns != 0;
  uint64_t first = options.origin_ns;
  int64_t next_tick = 0;
  const double period_ns = 1e9 / options.rate_hz;
  auto nearest = [&](uint64_t t) -> Frame* {
    auto it = by_stamp.lower_bound(t >= 5000000 ? t - 5000000 : 0);
    if (it == by_stamp.end() || it->first > t + 5000000) return nullptr;
    return &(*out)[it->second];
  };
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb, recording::Stream::kRgbCalibration, recording::Stream::kPose};
  if (options.lidar) {
    ro.streams.insert(recording::Stream::kDepth);
    ro.streams.insert(recording::Stream::kDepthCalibration);
    ro.streams.insert(recording::Stream::kConfidence);
  }
  if (have_first) {
    const double from = static_cast<double>(first) + options.start_s * 1e9 - 1e6;
    ro.start = from > 0 ? static_cast<uint64_t>(from) : 0;
  }
  Status decode_error;
  s = reader.read(ro, [&](const recording::Sample& sample) {
    if (const auto* c = sample.calibration()) {
      (sample.stream == recording::Stream::kRgbCalibration ? rgb_K : depth_K) = intrinsicsOf(*c);
    } else if (const auto* img = sample.rgb()) {
      if (!have_first) {
        have_first = true;
        first = sample.log_time;
      }
      if (sample.log_time < first) return true;
      const double rel_ns = static_cast<double>(sample.log_time - first);
      const int64_t tick = static_cast<int64_t>(std::floor(rel_ns / period_ns + 1e-6));
      if (tick < next_tick) return true;
      next_tick = tick + 1;
      if (rel_ns < options.start_s * 1e9 - 1e3) return true;
      if (rel_ns >= (options.start_s + options.duration_s) * 1e9 - 1e3) return false;
      Frame f;
      f.index = tick;
      f.stamp_ns = sample.log_time;
      if (options.rgb) {
        f.rgb = cv::imdecode(cv::Mat(1, static_cast<int>(img->data.size()), CV_8UC1,
                                     const_cast<uint8_t*>(img->data.data())),
                             cv::IMREAD_COLOR);
        if (f.rgb.empty()) {
          decode_error = Status(StatusCode::kInvalidRecord, path + ": undecodable JPEG at " +
                                                                std::to_string(sample.log_time));
          return false;
        }
      }
      f.rgb_K = rgb_K;
      by_stamp[sample.log_time] = out->size();
      out->push_back(std::move(f));
    } else if (const auto* d = sample.depth()) {
      if (Frame* f = nearest(sample.log_time)) {
        f->lidar_depth = cv::Mat(static_cast<int>(d->height), static_cast<int>(d->width), CV_32FC1,
                                 const_cast<float*>(d->metres.data()))
                             .clone();
        f->lidar_K = depth_K;
      }
    } else if (const auto* c = sample.confidence()) {
      if (Frame* f = nearest(sample.log_time))
        f->lidar_confidence = cv::Mat(static_cast<int>(c->height), static_cast<int>(c->width), CV_8UC1,
                                      const_cast<uint8_t*>(c->data.data()), c->step)
                                  .clone();
    } else if (const auto* p = sample.pose()) {
      if (Frame* f = nearest(sample.log_time)) {
        f->has_vio = true;
        f->vio_world_from_camera = isometryOf(p->optical);
      }
    }
    return true;
  });
  if (!decode_error) return decode_error;
  return s;
}

/// A TUM trajectory (t tx ty tz qx qy qz qw per line, '#' comments): stamp (ns) -> world_from_camera.
inline bool readTum(const std::string& path, std::map<uint64_t, Eigen::Isometry3d>* out) {
  std::ifstream in(path);
  if (!in) return false;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    double t, x, y, z, qx, qy, qz, qw;
    if (!(ss >> t >> x >> y >> z >> qx >> qy >> qz >> qw)) return false;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(x, y, z);
    (*out)[static_cast<uint64_t>(std::llround(t * 1e9))] = T;
  }
  return true;
}

/// One window's score against the ground truth.
struct WindowScore {
  int frames = 0;             ///< with a valid pose and a ground-truth pose
  double scale = 1.0;         ///< Sim(3) scale (estimate -> truth)
  double scale_error = 0.0;   ///< |scale - 1| (metric estimators); for up-to-scale ones meaningless
  double ate_rigid = 0.0;     ///< RMSE of the camera centres after SE(3) alignment (no scale), truth units
  double ate_sim = 0.0;       ///< after Sim(3) alignment
  double rot_rpe_deg = 0.0;   ///< median rotation error of consecutive relative poses, degrees
  double trans_rpe = 0.0;     ///< median translation error of consecutive relative poses after the Sim(3) scale
  double path_length = 0.0;   ///< true camera path length over the scored frames
};

inline Eigen::Vector3d centreOf(const Eigen::Isometry3d& camera_from_world) {
  return -(camera_from_world.linear().transpose() * camera_from_world.translation());
}

/// Scores `est` for `frames` against `truth` (stamp -> world_from_camera). frames without truth are skipped.
inline WindowScore scoreWindow(const std::vector<Frame>& frames, const WindowEstimate& est,
                               const std::map<uint64_t, Eigen::Isometry3d>& truth) {
  WindowScore score;
  std::vector<Eigen::Vector3d> e, g;
  std::vector<Eigen::Isometry3d> e_pose, g_pose;  // world_from_camera
  for (size_t k = 0; k < frames.size() && k < est.camera_from_world.size(); ++k) {
    if (!est.pose_valid[k]) continue;
    auto it = truth.find(frames[k].stamp_ns);
    if (it == truth.end()) continue;
    e_pose.push_back(est.camera_from_world[k].inverse());
    g_pose.push_back(it->second);
    e.push_back(e_pose.back().translation());
    g.push_back(it->second.translation());
  }
  score.frames = static_cast<int>(e.size());
  if (e.size() < 3) return score;
  Eigen::Matrix3Xd E(3, e.size()), G(3, g.size());
  for (size_t i = 0; i < e.size(); ++i) {
    E.col(i) = e[i];
    G.col(i) = g[i];
  }
  for (size_t i = 1; i < g.size(); ++i) score.path_length += (g[i] - g[i - 1]).norm();
  auto rmse = [&](const Eigen::Matrix4d& T) {
    double sum = 0;
    for (size_t i = 0; i < e.size(); ++i)
      sum += ((T.topLeftCorner<3, 3>() * e[i] + T.topRightCorner<3, 1>()) - g[i]).squaredNorm();
    return std::sqrt(sum / e.size());
  };
  const Eigen::Matrix4d rigid = Eigen::umeyama(E, G, false);
  const Eigen::Matrix4d sim = Eigen::umeyama(E, G, true);
  score.ate_rigid = rmse(rigid);
  score.ate_sim = rmse(sim);
  score.scale = sim.topLeftCorner<3, 3>().determinant() > 0 ? std::cbrt(sim.topLeftCorner<3, 3>().determinant())
                                                              : 0.0;
  score.scale_error = std::abs(score.scale - 1.0);
  std::vector<double> rot, trans;
  for (size_t i = 1; i < e_pose.size(); ++i) {
    const Eigen::Isometry3d de = e_pose[i - 1].inverse() * e_pose[i];
    const Eigen::Isometry3d dg = g_pose[i - 1].inverse() * g_pose[i];
    rot.push_back(Eigen::AngleAxisd(de.linear().transpose() * dg.linear()).angle() * 180.0 / M_PI);
    trans.push_back((score.scale * de.translation() - dg.translation()).norm());
  }
  auto med = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  score.rot_rpe_deg = med(rot);
  score.trans_rpe = med(trans);
  return score;
}

}  // namespace test
}  // namespace trajectory
}  // namespace uni_nav
