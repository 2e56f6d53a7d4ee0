// The OpenCV window estimators (mono, rgbd) against uni_synth ground truth: windows of a short synthetic recording
// read back through the RecordingReader, frames rendered from chosen poses (standing still, turning on the spot),
// and the failure cases (no texture, no depth, tracking loss).
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

#include "trajectory_test_frames.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/synth/route.h"
#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/sensors.h"
#include "uni_nav/trajectory/mono_estimator.h"
#include "uni_nav/trajectory/rgbd_estimator.h"

namespace uni_nav {
namespace trajectory {
namespace {

using test::WindowScore;

constexpr uint64_t kSeed = 3;
constexpr int kWidth = 640, kHeight = 360;

PinholeIntrinsics pinhole(const synth::Intrinsics& K) { return {K.width, K.height, K.fx, K.fy, K.cx, K.cy}; }

/// The recording (22 s, 640x360) and its ground truth, made once for all tests.
class Recording {
 public:
  static Recording& get() {
    static Recording r;
    return r;
  }
  std::string path;
  std::map<uint64_t, Eigen::Isometry3d> truth;
  uint64_t origin = 0;
  mcap::Status status;

  /// 48 frames at 4 Hz from `start_s`.
  std::vector<Frame> window(double start_s, int n = 48) const {
    test::LoadOptions lo;
    lo.origin_ns = origin;
    lo.start_s = start_s;
    lo.duration_s = n / 4.0 - 1e-3;
    std::vector<Frame> frames;
    EXPECT_TRUE(test::loadFrames(path, lo, &frames).isOk());
    EXPECT_EQ(static_cast<int>(frames.size()), n);
    return frames;
  }

 private:
  Recording() {
    char dir[] = "/tmp/uni_nav_traj_backends_XXXXXX";
    if (!mkdtemp(dir)) {
      status = mcap::Status(mcap::StatusCode::kIoError, "mkdtemp");
      return;
    }
    synth::SynthOptions o;
    o.seed = kSeed;
    o.duration_s = 22.0;
    o.width = kWidth;
    o.height = kHeight;
    o.out_path = std::string(dir) + "/rec.mcap";
    status = synth::writeRecording(o);
    path = o.out_path;
    if (status.isOk() && !test::readTum(synth::tumPathFor(path), &truth))
      status = mcap::Status(mcap::StatusCode::kIoError, "no ground truth");
    origin = test::firstRgbTime(path);
  }
};

/// Frames rendered from the given camera poses (world_from_optical) of the seed's street, as a recording would hold
/// them (RGB cast at half size, resized, JPEG round trip; LiDAR depth with the depth model), with stamps 0.25 s apart.
std::vector<Frame> renderFrames(const std::vector<Eigen::Isometry3d>& poses) {
  synth::SynthOptions o;
  o.seed = kSeed;
  o.width = kWidth;
  o.height = kHeight;
  const synth::StreetScene scene(kSeed, 200.0);
  const synth::Intrinsics K = synth::rgbIntrinsics(o);
  const synth::Intrinsics Kd = synth::depthIntrinsics(K);
  const synth::Intrinsics Kr = K.scaled(0.5, 0.5, kWidth / 2, kHeight / 2);
  const synth::DepthModel model;
  synth::FrameScene fs;
  std::vector<Frame> frames;
  for (size_t k = 0; k < poses.size(); ++k) {
    scene.frame(poses[k].translation(), 260.0, &fs);
    cv::Mat small, full, clean, incidence;
    synth::renderRgb(fs, poses[k], Kr, &small);
    cv::resize(small, full, cv::Size(kWidth, kHeight), 0, 0, cv::INTER_LINEAR);
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", full, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
    Frame f;
    f.index = static_cast<int64_t>(k);
    f.stamp_ns = 1000000000ull + k * 250000000ull;
    f.rgb = cv::imdecode(jpeg, cv::IMREAD_COLOR);
    f.rgb_K = pinhole(K);
    synth::renderDepth(fs, poses[k], Kd, &clean, &incidence);
    cv::Mat depth, conf;
    synth::applyDepthModel(model, kSeed, k, clean, incidence, &depth, &conf);
    depth.setTo(std::numeric_limits<float>::quiet_NaN(), conf == 0);
    f.lidar_depth = depth;
    f.lidar_confidence = conf;
    f.lidar_K = pinhole(Kd);
    frames.push_back(f);
  }
  return frames;
}

/// The route's camera at t (s since the start) of the seed's recording.
Eigen::Isometry3d routePose(double t) {
  const synth::StreetScene scene(kSeed, 200.0);
  synth::RouteOptions ro;
  ro.duration_s = 60.0;
  const synth::Route route(scene, kSeed, ro);
  return route.pose(t);
}

std::map<uint64_t, Eigen::Isometry3d> truthOf(const std::vector<Frame>& frames,
                                              const std::vector<Eigen::Isometry3d>& poses) {
  std::map<uint64_t, Eigen::Isometry3d> truth;
  for (size_t k = 0; k < frames.size(); ++k) truth[frames[k].stamp_ns] = poses[k];
  return truth;
}

double valueOf(const WindowEstimate& est, const std::string& key) {
  for (const auto& d : est.diagnostics)
    if (d.first == key) return d.second;
  ADD_FAILURE() << "no diagnostic " << key;
  return -1;
}

int posedCount(const WindowEstimate& est) {
  int n = 0;
  for (bool v : est.pose_valid) n += v;
  return n;
}

double translationSpread(const WindowEstimate& est) {
  double spread = 0;
  for (size_t k = 0; k < est.camera_from_world.size(); ++k)
    if (est.pose_valid[k])
      for (size_t j = 0; j < k; ++j)
        if (est.pose_valid[j])
          spread = std::max(spread, (test::centreOf(est.camera_from_world[k]) -
                                     test::centreOf(est.camera_from_world[j])).norm());
  return spread;
}

/// Median over frames of median(LiDAR / (scale x estimated depth)) at the estimate's valid depth pixels, and the
/// frames that had any.
double depthRatio(const std::vector<Frame>& frames, const WindowEstimate& est, double scale, int* frames_used) {
  std::vector<double> per_frame;
  for (size_t k = 0; k < frames.size(); ++k) {
    if (!est.pose_valid[k] || est.depth[k].empty()) continue;
    const PinholeIntrinsics& dK = est.depth_K[k];
    const PinholeIntrinsics& lK = frames[k].lidar_K;
    std::vector<double> r;
    for (int v = 0; v < est.depth[k].rows; ++v)
      for (int u = 0; u < est.depth[k].cols; ++u) {
        const float z = est.depth[k].at<float>(v, u);
        if (!(z > 0)) continue;
        const int ul = static_cast<int>(std::lround(lK.cx + lK.fx / dK.fx * (u - dK.cx)));
        const int vl = static_cast<int>(std::lround(lK.cy + lK.fy / dK.fy * (v - dK.cy)));
        if (ul < 0 || vl < 0 || ul >= lK.width || vl >= lK.height) continue;
        const float l = frames[k].lidar_depth.at<float>(vl, ul);
        if (l > 0.3f && l < 4.9f) r.push_back(l / (scale * z));
      }
    if (r.size() < 10) continue;
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    per_frame.push_back(r[r.size() / 2]);
  }
  *frames_used = static_cast<int>(per_frame.size());
  if (per_frame.empty()) return 0;
  std::nth_element(per_frame.begin(), per_frame.begin() + per_frame.size() / 2, per_frame.end());
  return per_frame[per_frame.size() / 2];
}

// --- Options ---------------------------------------------------------------------------------------------------------

TEST(TrajectoryBackends, OptionsValidate) {
  EXPECT_TRUE(MonoOptions().validate().empty());
  EXPECT_TRUE(RgbdOptions().validate().empty());
  MonoOptions m;
  m.work_width = 10;
  m.min_points = 2;
  m.match_ratio = 1.5;
  EXPECT_EQ(m.validate().size(), 3u);
  RgbdOptions r;
  r.iterations = {5, 5};
  r.max_depth_m = 0.1;
  r.min_confidence = 3;
  const auto problems = r.validate();
  EXPECT_EQ(problems.size(), 3u);  // min_gradient size, max < min, confidence
  // Invalid options come back from estimate() as a Status naming them.
  RgbdEstimator bad(r);
  WindowEstimate est;
  const mcap::Status s = bad.estimate(renderFrames({routePose(0.0)}), 0, &est);
  EXPECT_EQ(s.code, mcap::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("max_depth_m"), std::string::npos) << s.message;
  RgbdMethod method;
  EXPECT_TRUE(parseRgbdMethod("icp", &method));
  EXPECT_EQ(method, RgbdMethod::kIcp);
  EXPECT_FALSE(parseRgbdMethod("kinfu", &method));
}

// --- Depth registration ------------------------------------------------------------------------------------------

TEST(TrajectoryBackends, RegisterDepthUsesBothIntrinsics) {
  // The synthetic phone: depth 256x192 is the RGB camera on the 4:3 sensor whose 16:9 centre crop the RGB is.
  synth::SynthOptions o;
  o.seed = kSeed;
  o.width = kWidth;
  o.height = kHeight;
  const synth::Intrinsics K = synth::rgbIntrinsics(o);
  const PinholeIntrinsics rgb = pinhole(K), dK = pinhole(synth::depthIntrinsics(K));
  // A tilted plane n . X = 1 in the camera frame: z(u, v) = 1 / (n . K^-1 [u v 1]); depth on the LiDAR grid.
  const Eigen::Vector3d n(0.05, 0.3, 0.25);
  auto planeZ = [&](const PinholeIntrinsics& k, double u, double v) {
    return 1.0 / n.dot(Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0));
  };
  cv::Mat depth(dK.height, dK.width, CV_32FC1), conf(dK.height, dK.width, CV_8UC1, cv::Scalar(2));
  for (int v = 0; v < dK.height; ++v)
    for (int u = 0; u < dK.width; ++u) depth.at<float>(v, u) = static_cast<float>(planeZ(dK, u, v));
  depth.at<float>(96, 128) = std::numeric_limits<float>::quiet_NaN();
  conf.at<uint8_t>(100, 60) = 0;
  const PinholeIntrinsics grid = rgb.scaled(0.25, 0.25, kWidth / 4, kHeight / 4);  // 160x90
  cv::Mat out;
  registerDepth(depth, dK, conf, grid, 0.2, 4.0, 1, &out);
  ASSERT_EQ(out.cols, 160);
  ASSERT_EQ(out.rows, 90);
  int checked = 0, masked = 0;
  const double step = dK.fx / grid.fx;  // LiDAR pixels per grid pixel
  for (int v = 0; v < out.rows; ++v)
    for (int u = 0; u < out.cols; ++u) {
      const float z = out.at<float>(v, u);
      const double truth = planeZ(grid, u, v);
      if (std::isnan(z)) {
        ++masked;
        continue;
      }
      // Nearest LiDAR pixel: off by at most half a LiDAR pixel along the ray's footprint.
      const double dz_du = std::abs(truth * truth * n.x() / dK.fx) + std::abs(truth * truth * n.y() / dK.fy);
      EXPECT_NEAR(z, truth, 0.5 * dz_du + 1e-4) << u << "," << v;
      ++checked;
    }
  EXPECT_GT(checked, 160 * 90 * 0.9);
  EXPECT_GE(masked, 1);  // NaN, the low-confidence pixel (where a grid pixel lands on them), > 4 m
  EXPECT_GT(step, 1.0);
  // The grid's top row looks 24 LiDAR rows below the LiDAR's top (the RGB is the 16:9 crop): the centre maps back.
  registerDepth(depth, dK, cv::Mat(), rgb.scaled(0.4, 0.4, 256, 144), 0.0, 100.0, 0, &out);
  for (int v : {0, 71, 143})
    for (int u : {0, 128, 255}) EXPECT_NEAR(out.at<float>(v, u), depth.at<float>(v + 24, u), 1e-6) << u << "," << v;
}

// --- rgbd ------------------------------------------------------------------------------------------------------------

TEST(TrajectoryBackends, RgbdWindowsAreMetric) {
  Recording& rec = Recording::get();
  ASSERT_TRUE(rec.status.isOk()) << rec.status.describe();
  RgbdEstimator rgbd;
  for (double start : {0.0, 9.0}) {
    const std::vector<Frame> frames = rec.window(start);
    WindowEstimate est;
    const mcap::Status s = rgbd.estimate(frames, 0, &est);
    ASSERT_TRUE(s.isOk()) << s.describe();
    EXPECT_TRUE(est.metric);
    EXPECT_EQ(posedCount(est), 48);
    const WindowScore sc = test::scoreWindow(frames, est, rec.truth);
    SCOPED_TRACE("window from " + std::to_string(start) + " s: scale " + std::to_string(sc.scale) + ", ATE " +
                 std::to_string(sc.ate_rigid) + " m over " + std::to_string(sc.path_length) + " m");
    EXPECT_GT(sc.path_length, 5.0);
    EXPECT_LT(sc.scale_error, 0.03);
    EXPECT_LT(sc.ate_rigid, 0.05);
    EXPECT_LT(sc.rot_rpe_deg, 0.5);
    EXPECT_LT(sc.trans_rpe, 0.02);
    // Depth out: the registered LiDAR depth on the working grid (256 wide), so the anchor checks ~1.0.
    int used = 0;
    EXPECT_NEAR(depthRatio(frames, est, 1.0, &used), 1.0, 0.01);
    EXPECT_GT(used, 40);
    ASSERT_FALSE(est.depth[0].empty());
    EXPECT_EQ(est.depth_K[0].width, 256);
  }
}

TEST(TrajectoryBackends, RgbdStandingStillAndTurningOnTheSpot) {
  const Eigen::Isometry3d start = routePose(3.0);
  std::vector<Eigen::Isometry3d> still(12, start), turn;
  for (int k = 0; k < 16; ++k) {
    Eigen::Isometry3d p = start;
    p.linear() = Eigen::AngleAxisd(k * 3.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 start.linear();
    turn.push_back(p);
  }
  RgbdEstimator rgbd;
  {
    const std::vector<Frame> frames = renderFrames(still);
    WindowEstimate est;
    ASSERT_TRUE(rgbd.estimate(frames, 0, &est).isOk());
    EXPECT_EQ(posedCount(est), 12);
    EXPECT_LT(translationSpread(est), 0.005);
  }
  {
    const std::vector<Frame> frames = renderFrames(turn);
    WindowEstimate est;
    ASSERT_TRUE(rgbd.estimate(frames, 0, &est).isOk());
    EXPECT_EQ(posedCount(est), 16);
    EXPECT_LT(translationSpread(est), 0.03);
    const WindowScore sc = test::scoreWindow(frames, est, truthOf(frames, turn));
    EXPECT_LT(sc.rot_rpe_deg, 0.3);
  }
}

TEST(TrajectoryBackends, RgbdMissingDepthAndTrackingLoss) {
  Recording& rec = Recording::get();
  ASSERT_TRUE(rec.status.isOk()) << rec.status.describe();
  RgbdEstimator rgbd;
  std::vector<Frame> frames = rec.window(0.0);
  // No depth at all: a Status, not a guess.
  std::vector<Frame> no_depth = frames;
  for (Frame& f : no_depth) f.lidar_depth = cv::Mat();
  WindowEstimate est;
  mcap::Status s = rgbd.estimate(no_depth, 7, &est);
  EXPECT_EQ(s.code, mcap::StatusCode::kUnsupported);
  EXPECT_NE(s.message.find("rgbd window 7"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("LiDAR depth"), std::string::npos) << s.message;
  // Every 4th frame without depth (or with the LiDAR covered: all invalid): those frames get no pose; the others
  // stay accurate (the odometry bridges the gap).
  std::vector<Frame> holes = frames;
  for (size_t k = 2; k < holes.size(); k += 4) {
    if (k % 8 == 2)
      holes[k].lidar_depth = cv::Mat();
    else
      holes[k].lidar_depth.setTo(std::numeric_limits<float>::quiet_NaN());
  }
  ASSERT_TRUE(rgbd.estimate(holes, 0, &est).isOk());
  EXPECT_EQ(posedCount(est), 36);
  for (size_t k = 2; k < holes.size(); k += 4) EXPECT_FALSE(est.pose_valid[k]) << k;
  WindowScore sc = test::scoreWindow(holes, est, rec.truth);
  EXPECT_LT(sc.scale_error, 0.03);
  EXPECT_LT(sc.ate_rigid, 0.05);
  // Tracking loss: frames 30.. come from another place (10 s later); the odometry cannot link them, so the window
  // keeps the longest run (frames 0..29), the rest without a pose.
  std::vector<Frame> jump = frames;
  const std::vector<Frame> later = rec.window(10.0 + 30 * 0.25, 18);
  for (size_t k = 30; k < 48; ++k) jump[k] = later[k - 30];
  ASSERT_TRUE(rgbd.estimate(jump, 0, &est).isOk());
  EXPECT_EQ(posedCount(est), 30);
  EXPECT_GE(valueOf(est, "chains"), 2.0);
  for (size_t k = 0; k < 30; ++k) EXPECT_TRUE(est.pose_valid[k]) << k;
  sc = test::scoreWindow(jump, est, rec.truth);
  EXPECT_LT(sc.ate_rigid, 0.05);
  // The same loss at the middle: no run covers half the window -> a Status.
  std::vector<Frame> mid = frames;
  const std::vector<Frame> later2 = rec.window(12.0, 24);
  for (size_t k = 23; k < 48; ++k) mid[k] = later2[std::min<size_t>(k - 23, 23)];
  s = rgbd.estimate(mid, 0, &est);
  EXPECT_EQ(s.code, mcap::StatusCode::kUnsupported) << s.describe();
}

// --- mono ------------------------------------------------------------------------------------------------------------

TEST(TrajectoryBackends, MonoWindowsUpToScale) {
  Recording& rec = Recording::get();
  ASSERT_TRUE(rec.status.isOk()) << rec.status.describe();
  MonoEstimator mono;
  for (double start : {0.0, 9.0}) {
    const std::vector<Frame> frames = rec.window(start);
    WindowEstimate est;
    const mcap::Status s = mono.estimate(frames, 0, &est);
    ASSERT_TRUE(s.isOk()) << s.describe();
    EXPECT_FALSE(est.metric);
    EXPECT_GE(posedCount(est), 46);
    const WindowScore sc = test::scoreWindow(frames, est, rec.truth);
    SCOPED_TRACE("window from " + std::to_string(start) + " s: scale " + std::to_string(sc.scale) + ", ATE " +
                 std::to_string(sc.ate_sim) + " m over " + std::to_string(sc.path_length) + " m");
    EXPECT_GT(sc.path_length, 5.0);
    EXPECT_LT(sc.ate_sim, 0.02 * sc.path_length);
    EXPECT_LT(sc.rot_rpe_deg, 0.5);
    EXPECT_LT(sc.trans_rpe, 0.05);
    EXPECT_EQ(valueOf(est, "no_parallax"), 0.0);
    // Depth consistent with the poses: scaled by the poses' Sim(3) scale, the sparse depth matches the LiDAR.
    int used = 0;
    const double ratio = depthRatio(frames, est, sc.scale, &used);
    EXPECT_NEAR(ratio, 1.0, 0.05);
    EXPECT_GT(used, 30);
    EXPECT_GT(valueOf(est, "median_depth_points"), 50.0);
    EXPECT_LT(valueOf(est, "median_reprojection_px"), 1.0);
  }
}

TEST(TrajectoryBackends, MonoStandingStillAndTurningOnTheSpot) {
  const Eigen::Isometry3d start = routePose(3.0);
  std::vector<Eigen::Isometry3d> still(12, start), turn;
  for (int k = 0; k < 16; ++k) {
    Eigen::Isometry3d p = start;
    p.linear() = Eigen::AngleAxisd(k * 3.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 start.linear();
    turn.push_back(p);
  }
  MonoEstimator mono;
  {
    const std::vector<Frame> frames = renderFrames(still);
    WindowEstimate est;
    ASSERT_TRUE(mono.estimate(frames, 0, &est).isOk());
    EXPECT_EQ(posedCount(est), 12);
    EXPECT_EQ(valueOf(est, "no_parallax"), 1.0);
    EXPECT_EQ(translationSpread(est), 0.0);
    for (const auto& T : est.camera_from_world)
      EXPECT_LT(Eigen::AngleAxisd(T.linear()).angle(), 0.1 * M_PI / 180.0);
  }
  {
    const std::vector<Frame> frames = renderFrames(turn);
    WindowEstimate est;
    ASSERT_TRUE(mono.estimate(frames, 0, &est).isOk());
    EXPECT_EQ(posedCount(est), 16);
    EXPECT_EQ(valueOf(est, "no_parallax"), 1.0);
    const WindowScore sc = test::scoreWindow(frames, est, truthOf(frames, turn));
    EXPECT_LT(sc.rot_rpe_deg, 0.2);
    // 45 degrees in all, the rotation between the first and last frame.
    const Eigen::Isometry3d rel = est.camera_from_world.back() * est.camera_from_world.front().inverse();
    EXPECT_NEAR(Eigen::AngleAxisd(rel.linear()).angle() * 180.0 / M_PI, 45.0, 0.5);
  }
  // A stop inside a moving window (the recording's first second, before walking starts) keeps equal poses.
  Recording& rec = Recording::get();
  ASSERT_TRUE(rec.status.isOk());
  const std::vector<Frame> frames = rec.window(0.0, 24);
  WindowEstimate est;
  ASSERT_TRUE(mono.estimate(frames, 0, &est).isOk());
  const WindowScore sc = test::scoreWindow(frames, est, rec.truth);
  for (size_t k = 1; k < 4; ++k) {
    const Eigen::Vector3d d = test::centreOf(est.camera_from_world[k]) - test::centreOf(est.camera_from_world[0]);
    EXPECT_LT(sc.scale * d.norm(), 0.01) << k;
  }
}

TEST(TrajectoryBackends, NoTextureFails) {
  Recording& rec = Recording::get();
  ASSERT_TRUE(rec.status.isOk());
  std::vector<Frame> frames = rec.window(0.0, 12);
  for (Frame& f : frames) f.rgb.setTo(cv::Scalar(0, 0, 0));
  MonoEstimator mono;
  WindowEstimate est;
  const mcap::Status s = mono.estimate(frames, 3, &est);
  EXPECT_EQ(s.code, mcap::StatusCode::kUnsupported);
  EXPECT_NE(s.message.find("too little texture"), std::string::npos) << s.message;
  // Missing images or intrinsics are bad input.
  frames[4].rgb = cv::Mat();
  EXPECT_EQ(mono.estimate(frames, 3, &est).code, mcap::StatusCode::kInvalidArgument);
  EXPECT_EQ(mono.estimate({}, 3, &est).code, mcap::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace trajectory
}  // namespace uni_nav
