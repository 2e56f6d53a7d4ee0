// Metric trajectory recovery, stage by stage, against uni_synth's ground truth: frame selection, window layout,
// Sim(3) chaining (exact on noiseless DA3-like windows, bounded with noise), join rejection, the LiDAR anchor (scale,
// exclusions, unsupported segments), occluded and carried segments, a crossing wait, the vio backend, the TUM RGB-D
// reader, the evaluation on hand-computed cases. Recordings are short (tens of seconds) at 160x90.
#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/trajectory/anchor.h"
#include "uni_nav/trajectory/da3_estimator.h"
#include "uni_nav/trajectory/da3_synth.h"
#include "uni_nav/trajectory/estimators.h"
#include "uni_nav/trajectory/evaluation.h"
#include "uni_nav/trajectory/geometry.h"
#include "uni_nav/trajectory/npy.h"
#include "uni_nav/trajectory/pipeline.h"
#include "uni_nav/trajectory/rgbd_estimator.h"
#include "uni_nav/trajectory/selection.h"
#include "uni_nav/trajectory/source.h"
#include "uni_nav/trajectory/tum.h"
#include "uni_nav/trajectory/vio_estimator.h"

namespace uni_nav {
namespace trajectory {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

const std::string& tempDir() {
  static const std::string d = [] {
    const std::string p = ::testing::TempDir() + "/trajectory_test_" + std::to_string(::getpid());
    fs::create_directories(p);
    return p;
  }();
  return d;
}

// The poses of a TUM file (false when it does not read).
bool readPoses(const std::string& path, std::vector<StampedPose>* poses) {
  TumTrajectory t;
  if (!readTum(path, &t).isOk()) return false;
  *poses = std::move(t.poses);
  return true;
}

// A 160x90 recording at 30 Hz (or `width` wide, 16:9, at `fps`), made once per process.
struct Recording {
  std::string mcap, tum;
  json scene;
  std::vector<StampedPose> gt;
};

const Recording& recording(const std::string& name, uint64_t seed, double duration,
                           const std::vector<synth::TimeSpan>& occlusions = {},
                           const std::vector<synth::TimeSpan>& carries = {}, double vio_failures_per_minute = 0.0,
                           int width = 160, double fps = 30.0) {
  static std::map<std::string, Recording> made;
  auto it = made.find(name);
  if (it != made.end()) return it->second;
  synth::SynthOptions o;
  o.seed = seed;
  o.duration_s = duration;
  o.width = width;
  o.height = width * 9 / 16;
  o.fps = fps;
  o.render_scale = 1.0;
  o.occlusions = occlusions;
  o.carries = carries;
  o.vio_failures_per_minute = vio_failures_per_minute;
  o.out_path = tempDir() + "/" + name + ".mcap";
  Recording r;
  r.mcap = o.out_path;
  r.tum = synth::tumPathFor(o.out_path);
  const Status st = synth::writeRecording(o);
  EXPECT_TRUE(st.isOk()) << st.describe();
  EXPECT_TRUE(readPoses(r.tum, &r.gt));
  std::unique_ptr<mcap::FileSource> file;
  EXPECT_TRUE(mcap::FileSource::open(r.mcap, &file).isOk());
  mcap::IndexedReader reader;
  EXPECT_TRUE(reader.open(*file).isOk());
  for (const auto& ai : reader.summary().attachment_indexes) {
    if (ai.name != "scene.json") continue;
    mcap::Attachment a;
    EXPECT_TRUE(reader.readAttachment(ai, &a).isOk());
    r.scene = json::parse(std::string(a.data.begin(), a.data.end()));
  }
  return made.emplace(name, r).first->second;
}

// The clean recording: seed 1, 50 s (VIO failure at 12-20 s, crossing wait from ~36 s).
const Recording& clean() { return recording("clean", 1, 50.0); }
// Occluded 10-16 s, carried 28-36 s.
const Recording& events() { return recording("events", 2, 48.0, {{10.0, 6.0}}, {{28.0, 8.0}}); }

// DA3-like predictions for a recording (cached by name).
std::string da3Windows(const Recording& r, const std::string& name, const Da3SynthOptions& so,
                       const RecoveryOptions& options = RecoveryOptions()) {
  static std::map<std::string, std::string> made;
  auto it = made.find(name);
  if (it != made.end()) return it->second;
  const std::string dir = tempDir() + "/da3_" + name;
  int windows = 0;
  const Status st = generateDa3Like(r.mcap, dir, options, so, {}, &windows);
  EXPECT_TRUE(st.isOk()) << st.describe();
  EXPECT_GT(windows, 0);
  return made.emplace(name, dir).first->second;
}

Da3SynthOptions smallDa3(bool noise) {
  Da3SynthOptions so;
  so.process_res = 168;  // 168 x 98 for 16:9 (a fast stand-in for 504 x 280)
  if (!noise) so.noiseless();
  return so;
}

struct PipelineRun {
  std::vector<Segment> segments;
  json windows, summary;
  std::vector<Frame> frames;  // selected (without images)
};

// Source -> windows -> Recovery, with the segments (and their poses) kept.
PipelineRun runPipeline(const std::string& input, WindowEstimator* est, const RecoveryOptions& o = RecoveryOptions(),
                const std::function<void(Frame*)>& edit = {}) {
  PipelineRun run;
  SourceOptions so;
  so.selection = o.selection;
  so.decode_rgb = est->needsRgb();
  std::unique_ptr<FrameSource> src;
  Status st = openFrameSource(input, so, &src);
  EXPECT_TRUE(st.isOk()) << st.describe();
  if (!st) return run;
  Recovery rec(o, est, [&](const Segment& s) {
    run.segments.push_back(s);
    return Status::ok();
  });
  WindowBuilder builder(o.windows, o.selection);
  Window w;
  st = src->read([&](Frame&& f) {
    if (edit) edit(&f);
    Frame copy = f;
    copy.rgb.release();
    run.frames.push_back(copy);
    if (est->needsLidar() && !f.hasLidar()) return Status::ok();
    if (builder.push(std::move(f), &w)) return rec.addWindow(w);
    return Status::ok();
  });
  EXPECT_TRUE(st.isOk()) << st.describe();
  if (builder.finish(&w)) {
    EXPECT_TRUE(rec.addWindow(w).isOk());
  }
  EXPECT_TRUE(rec.finish().isOk());
  run.windows = rec.windows();
  run.summary = rec.summary();
  return run;
}

// The truth at each pose of a segment (stamps are exact in uni_synth).
void pairsWithTruth(const Segment& s, const std::vector<StampedPose>& gt, Eigen::Matrix3Xd* est, Eigen::Matrix3Xd* tru,
                    std::vector<Eigen::Matrix3d>* Re = nullptr, std::vector<Eigen::Matrix3d>* Rt = nullptr) {
  std::vector<StampedPose> e;
  for (const SegmentPose& p : s.poses) {
    StampedPose t;
    t.stamp_ns = p.stamp_ns;
    t.position = p.world_from_camera.translation();
    t.orientation = Eigen::Quaterniond(p.world_from_camera.linear());
    e.push_back(t);
  }
  const auto pairs = associate(e, gt, 0.002);
  est->resize(3, static_cast<Eigen::Index>(pairs.size()));
  tru->resize(3, static_cast<Eigen::Index>(pairs.size()));
  for (size_t k = 0; k < pairs.size(); ++k) {
    est->col(static_cast<Eigen::Index>(k)) = e[pairs[k].est].position;
    tru->col(static_cast<Eigen::Index>(k)) = gt[pairs[k].gt].position;
    if (Re) Re->push_back(e[pairs[k].est].orientation.toRotationMatrix());
    if (Rt) Rt->push_back(gt[pairs[k].gt].orientation.toRotationMatrix());
  }
}

double sceneTime(const json& j, const char* key) { return j[key].get<double>(); }

// --- Frame selection and windows ----------------------------------------------------------------------------------

TEST(Selection, NearestFrameToEachTickWithinHalfAPeriod) {
  FrameSelector sel(4.0);
  std::vector<uint64_t> chosen;
  uint64_t cand = 0;
  auto offer = [&](uint64_t t) {
    const auto d = sel.offer(t);
    if (d.emit_candidate) chosen.push_back(cand);
    if (d.take) cand = t;
  };
  // 30 Hz for 2 s, a 2.5 s gap, 30 Hz again.
  std::vector<uint64_t> in;
  for (int k = 0; k < 60; ++k) in.push_back(1000000000ull + static_cast<uint64_t>(std::llround(k * 1e9 / 30.0)));
  for (int k = 0; k < 30; ++k) in.push_back(4500000000ull + static_cast<uint64_t>(std::llround(k * 1e9 / 30.0)));
  for (uint64_t t : in) offer(t);
  if (sel.finish()) chosen.push_back(cand);
  // Ticks every 250 ms from the first frame; each takes the nearest frame (within a half period).
  ASSERT_EQ(chosen.size(), 9u + 5u);
  for (size_t i = 0; i < 8; ++i) EXPECT_NEAR(chosen[i] * 1e-9, 1.0 + 0.25 * i, 1.0 / 60.0 + 1e-9) << i;
  EXPECT_NEAR(chosen[8] * 1e-9, 1.0 + 59.0 / 30.0, 1e-9);  // the 3.0 s tick takes the last frame, 33 ms early
  // The gap: ticks 3.25 .. 4.25 s are skipped (no frame within 125 ms), selection resumes at 4.5 s.
  EXPECT_EQ(sel.skippedTicks(), 5u);
  EXPECT_NEAR(chosen[9] * 1e-9, 4.5, 1e-9);
  EXPECT_NEAR(chosen[12] * 1e-9, 5.25, 1.0 / 60.0 + 1e-9);
  EXPECT_NEAR(chosen[13] * 1e-9, 4.5 + 29.0 / 30.0, 1e-9);  // the 5.5 s tick: the last frame
  for (size_t i = 1; i < chosen.size(); ++i) EXPECT_GT(chosen[i], chosen[i - 1]);
}

TEST(Selection, WindowsOf48With12SharedAndBreaksAtGaps) {
  WindowOptions wo;
  SelectionOptions so;
  WindowBuilder b(wo, so);
  std::vector<Window> out;
  Window w;
  auto push = [&](int64_t i, double t) {
    Frame f;
    f.index = i;
    f.stamp_ns = static_cast<uint64_t>(t * 1e9);
    if (b.push(f, &w)) out.push_back(w);
  };
  int64_t i = 0;
  for (; i < 130; ++i) push(i, 100.0 + 0.25 * i);  // 130 frames
  for (int64_t k = 0; k < 20; ++k, ++i) push(i, 200.0 + 0.25 * k);  // after a 67 s gap: 20 frames
  if (b.finish(&w)) out.push_back(w);
  // 0-47, 36-83, 72-119, then 108-129 (22 frames, cut by the gap), then 130-149 (20 frames, no overlap).
  ASSERT_EQ(out.size(), 5u);
  EXPECT_EQ(out[0].frames.front().index, 0);
  EXPECT_EQ(out[0].frames.back().index, 47);
  EXPECT_EQ(out[0].overlap, 0);
  EXPECT_EQ(out[1].frames.front().index, 36);
  EXPECT_EQ(out[1].frames.back().index, 83);
  EXPECT_EQ(out[1].overlap, 12);
  EXPECT_EQ(out[2].frames.front().index, 72);
  EXPECT_EQ(out[3].frames.front().index, 108);
  EXPECT_EQ(out[3].frames.back().index, 129);
  EXPECT_EQ(out[4].frames.front().index, 130);
  EXPECT_EQ(out[4].overlap, 0);
  for (size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].index, static_cast<int64_t>(k));
  EXPECT_EQ(b.breaks(), 1);
  // Options are checked.
  wo.overlap_frames = 48;
  EXPECT_FALSE(wo.validate().empty());
  RecoveryOptions ro;
  std::string err;
  EXPECT_TRUE(ro.set("anchor.near_range_m", "0.3", &err));
  EXPECT_DOUBLE_EQ(ro.anchor.near_range_m, 0.3);
  EXPECT_FALSE(ro.set("anchor.nope", "1", &err));
  EXPECT_FALSE(ro.set("windows.window_frames", "x", &err));
  ro.chain.max_join_rms_relative = -1;
  EXPECT_FALSE(ro.validate().empty());
}

TEST(Selection, FromTheRecordingAt4HzPairedWithDepthAndVioOfTheSameInstant) {
  const Recording& r = clean();
  SourceOptions so;
  so.decode_rgb = false;
  std::unique_ptr<FrameSource> src;
  ASSERT_TRUE(openFrameSource(r.mcap, so, &src).isOk());
  std::vector<Frame> frames;
  ASSERT_TRUE(src->read([&](Frame&& f) {
                   frames.push_back(std::move(f));
                   return Status::ok();
                 }).isOk());
  ASSERT_NEAR(static_cast<double>(frames.size()), 50.0 * 4.0 + 1.0, 1.0);
  const uint64_t t0 = frames.front().stamp_ns;
  int at_rest = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    // 30 Hz frames nearest to ticks every 0.25 s: within half a frame.
    if (i + 1 < frames.size()) {
      EXPECT_NEAR((f.stamp_ns - t0) * 1e-9, 0.25 * i, 1.0 / 60.0 + 1e-6) << i;
    }
    ASSERT_TRUE(f.hasLidar()) << i;
    EXPECT_EQ(f.lidar_depth.cols, 256);
    EXPECT_EQ(f.lidar_depth.rows, 192);
    EXPECT_FALSE(f.lidar_confidence.empty());
    EXPECT_TRUE(f.rgb_K.valid());
    ASSERT_TRUE(f.has_vio);
    // The VIO of this instant: its orientation is the truth's up to a yaw drift (gravity-aligned).
    auto it = std::lower_bound(r.gt.begin(), r.gt.end(), f.stamp_ns * 1e-9 - 1e-6,
                               [](const StampedPose& p, double t) { return p.seconds() < t; });
    ASSERT_NE(it, r.gt.end());
    EXPECT_NEAR(it->seconds(), f.stamp_ns * 1e-9, 1e-6);
    const Eigen::Vector3d up_vio = f.vio_world_from_camera.linear().transpose() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d up_gt = it->orientation.toRotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(std::min(1.0, up_vio.dot(up_gt))), 0.2 * M_PI / 180.0) << i;
    if (f.imu_at_rest) {
      ++at_rest;
      EXPECT_LT(std::acos(std::min(1.0, f.imu_up_camera.dot(up_gt))), 1.0 * M_PI / 180.0) << i;
    }
  }
  EXPECT_GT(at_rest, 20);  // the start and the crossing wait
}

// --- The anchor -----------------------------------------------------------------------------------------------------

TEST(Anchor, ResamplesBetweenGridsAndExcludesInvalidNearSaturatedLowConfidence) {
  // One camera: a 16:9 prediction grid (168 x 98) and the 4:3 LiDAR (256 x 192) that sees more above and below.
  const PinholeIntrinsics rgb{1280, 720, 910, 910, 639.5, 359.5};
  const PinholeIntrinsics pk = rgb.scaled(168.0 / 1280, 98.0 / 720, 168, 98);
  PinholeIntrinsics sensor = rgb;
  sensor.cy += 0.5 * (960 - 720);
  const PinholeIntrinsics lk = sensor.scaled(0.2, 0.2, 256, 192);
  // A slanted plane z = 2 + 0.5 y (camera coordinates): depth per pixel of each grid from its own ray.
  auto planeDepth = [](const PinholeIntrinsics& k, int /*u*/, int v) {
    const double y = (v - k.cy) / k.fy;  // z = 2 + 0.5 y z -> z = 2 / (1 - 0.5 y)
    return 2.0 / (1.0 - 0.5 * y);
  };
  const double s = 0.4;  // predicted = s * metric
  cv::Mat lidar(192, 256, CV_32FC1), conf(192, 256, CV_8UC1, cv::Scalar(2)), pred(98, 168, CV_32FC1);
  for (int v = 0; v < 192; ++v)
    for (int u = 0; u < 256; ++u) lidar.at<float>(v, u) = static_cast<float>(planeDepth(lk, u, v));
  for (int v = 0; v < 98; ++v)
    for (int u = 0; u < 168; ++u) pred.at<float>(v, u) = static_cast<float>(s * planeDepth(pk, u, v));
  AnchorOptions o;
  FrameSupport fsup = frameSupport(lidar, conf, lk, pred, pk, cv::Mat(), o);
  ASSERT_TRUE(fsup.supported);
  EXPECT_NEAR(fsup.ratio, 1.0 / s, 0.02 / s);  // nearest-pixel resampling of a slanted plane
  EXPECT_EQ(fsup.predicted_pixels, 168 * 98);
  EXPECT_EQ(fsup.outside, 0);
  // Bad LiDAR pixels of one kind over 60 % of the image, with values that would pull the median: excluded, the
  // ratio unchanged; without that exclusion the ratio is wrong (the test can fail).
  struct Kind {
    const char* name;
    float value;
    bool low_confidence;
  };
  for (const Kind& k : {Kind{"near", 0.05f, false}, Kind{"saturated", 4.95f, false}, Kind{"low confidence", 30.0f, true},
                        Kind{"invalid", std::numeric_limits<float>::quiet_NaN(), false}}) {
    cv::Mat bad = lidar.clone(), bconf = conf.clone();
    for (int v = 0; v < 192; ++v)
      for (int u = 0; u < 256; ++u)
        if ((u + 3 * v) % 5 < 3) {
          bad.at<float>(v, u) = k.value;
          if (k.low_confidence) bconf.at<uint8_t>(v, u) = 0;
        }
    const FrameSupport fb = frameSupport(bad, bconf, lk, pred, pk, cv::Mat(), o);
    ASSERT_TRUE(fb.supported) << k.name;
    EXPECT_NEAR(fb.ratio, 1.0 / s, 0.02 / s) << k.name;
    EXPECT_NEAR(fb.valid_pixels, 0.4 * 168 * 98, 0.05 * 168 * 98) << k.name;
    const int excluded = std::string(k.name) == "near" ? fb.near : std::string(k.name) == "saturated" ? fb.saturated
                         : std::string(k.name) == "invalid" ? fb.invalid : fb.low_confidence;
    EXPECT_NEAR(excluded, 0.6 * 168 * 98, 0.05 * 168 * 98) << k.name;
    AnchorOptions loose = o;
    loose.near_range_m = 0.0;
    loose.saturation_m = 1e9;
    loose.min_confidence = 0;
    if (std::string(k.name) != "invalid") {
      EXPECT_GT(std::fabs(frameSupport(bad, bconf, lk, pred, pk, cv::Mat(), loose).ratio - 1.0 / s), 0.2 / s) << k.name;
    }
  }
  // All near-range (a covered lens): no support.
  cv::Mat hand(192, 256, CV_32FC1, cv::Scalar(0.04));
  EXPECT_FALSE(frameSupport(hand, conf, lk, pred, pk, cv::Mat(), o).supported);
  // The resampling itself: the LiDAR onto the prediction grid.
  cv::Mat reg;
  resampleDepth(lidar, lk, conf, 1, pk, &reg);
  EXPECT_NEAR(reg.at<float>(49, 84), planeDepth(pk, 84, 49), 0.03);
}

TEST(Npy, RoundTripAndClearErrors) {
  const std::string p = tempDir() + "/a.npy";
  std::vector<float> v = {1, 2, 3, 4, 5, 6};
  ASSERT_TRUE(writeNpy(p, {2, 3}, v.data()).isOk());
  NpyArray a;
  ASSERT_TRUE(readNpy(p, &a).isOk());
  EXPECT_EQ(a.shape, (std::vector<size_t>{2, 3}));
  EXPECT_EQ(a.data[5], 6.0);
  {
    std::ofstream f(tempDir() + "/bad.npy", std::ios::binary);
    f << "not numpy";
  }
  const Status st = readNpy(tempDir() + "/bad.npy", &a);
  EXPECT_FALSE(st.isOk());
  EXPECT_NE(st.message.find("bad.npy"), std::string::npos);
  // Truncated data.
  std::string bytes;
  {
    std::ifstream f(p, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  {
    std::ofstream f(tempDir() + "/short.npy", std::ios::binary);
    f << bytes.substr(0, bytes.size() - 4);
  }
  EXPECT_FALSE(readNpy(tempDir() + "/short.npy", &a).isOk());
}

// --- Chaining and the anchor on DA3-like windows --------------------------------------------------------------------

TEST(Chain, ExactOnNoiselessDa3LikeWindows) {
  const Recording& r = clean();
  const std::string dir = da3Windows(r, "clean_noiseless", smallDa3(false));
  Da3Estimator est(dir, 0.002);
  const PipelineRun run = runPipeline(r.mcap, &est);
  ASSERT_FALSE(run.segments.empty());
  // One segment over the whole recording: every join accepted (moving, straight, turning and standing still).
  ASSERT_EQ(run.segments.size(), 1u) << run.windows.dump(1);
  const Segment& s = run.segments[0];
  ASSERT_TRUE(s.accepted) << s.reason;
  EXPECT_GE(s.posed_frames, 195);
  for (const auto& w : run.windows) {
    if (!w.contains("join")) continue;
    EXPECT_TRUE(w["join"]["accepted"].get<bool>()) << w.dump();
    EXPECT_LT(w["join"]["rms_relative"].get<double>(), 1e-3) << w.dump();
  }
  // The chained trajectory is the truth up to one similarity, to float32 precision.
  Eigen::Matrix3Xd e, t;
  std::vector<Eigen::Matrix3d> Re, Rt;
  pairsWithTruth(s, r.gt, &e, &t, &Re, &Rt);
  Sim3 T;
  ASSERT_TRUE(alignPoints(e, t, true, &T));
  EXPECT_LT(alignmentRms(e, t, T), 2e-3);
  // The anchor: the LiDAR (1 % noise, 1 mm steps) gives the metric scale within 1 %.
  EXPECT_NEAR(T.s, 1.0, 0.01);
  // The gauge: z is up (gravity from the VIO), so the output differs from the truth's world by a yaw only.
  for (size_t k = 0; k < Re.size(); ++k) {
    const Eigen::Vector3d up_out = Re[k].transpose() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d up_gt = Rt[k].transpose() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(std::min(1.0, up_out.dot(up_gt))), 0.3 * M_PI / 180.0);
  }
  // Origin at the first camera, x along its heading.
  EXPECT_LT(s.poses.front().world_from_camera.translation().norm(), 1e-9);
  const Eigen::Vector3d fwd = s.poses.front().world_from_camera.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(fwd.y(), 0.0, 1e-9);
  EXPECT_GT(fwd.x(), 0.9);
}

TEST(Chain, BoundedErrorWithDa3LikeNoiseAndTheCrossingWaitStaysOneSegment) {
  const Recording& r = clean();
  const std::string dir = da3Windows(r, "clean_noisy", smallDa3(true));
  Da3Estimator est(dir, 0.002);
  const PipelineRun run = runPipeline(r.mcap, &est);
  int accepted = 0;
  for (const Segment& s : run.segments) accepted += s.accepted;
  ASSERT_EQ(accepted, 1) << run.windows.dump(1);
  const Segment& s = run.segments[0];
  Eigen::Matrix3Xd e, t;
  pairsWithTruth(s, r.gt, &e, &t);
  Sim3 T;
  ASSERT_TRUE(alignPoints(e, t, true, &T));
  EXPECT_NEAR(T.s, 1.0, 0.03);
  Sim3 R;
  ASSERT_TRUE(alignPoints(e, t, false, &R));
  EXPECT_LT(alignmentRms(e, t, R), 0.5);  // 50 s, 55 m, chained over 6 windows
  // The crossing wait lies inside the accepted segment, joined by stationary alignment.
  bool found = false;
  for (const auto& stop : r.scene["route"]["stops"]) {
    if (stop["reason"] != "crossing_wait") continue;
    found = true;
    const double a = sceneTime(stop, "t_start"), b = std::min(sceneTime(stop, "t_end"), s.t_end_ns * 1e-9 - 1.0);
    EXPECT_LE(s.t_start_ns * 1e-9, a);
    EXPECT_GE(s.t_end_ns * 1e-9, b);
  }
  EXPECT_TRUE(found);
  EXPECT_GE(run.summary["joins"]["methods"].value("stationary", 0) + run.summary["joins"]["methods"].value("collinear", 0),
            1);
}

TEST(Chain, ACorruptedWindowIsRejectedAndStartsANewSegment) {
  // Window 2's poses from its 6th frame (the middle of its overlap with window 1) to its middle jump by 1 m.
  const Recording& r = clean();
  Da3SynthOptions so = smallDa3(false);
  so.corrupt_windows = {2};
  const std::string dir = da3Windows(r, "clean_corrupt2", so);
  Da3Estimator est(dir, 0.002);
  const PipelineRun run = runPipeline(r.mcap, &est);
  ASSERT_GE(run.windows.size(), 4u);
  EXPECT_TRUE(run.windows[1]["join"]["accepted"].get<bool>());
  EXPECT_FALSE(run.windows[2]["join"]["accepted"].get<bool>()) << run.windows[2].dump();
  EXPECT_NE(run.windows[2]["join"]["reason"].get<std::string>().find("join_rejected"), std::string::npos);
  ASSERT_GE(run.segments.size(), 2u);
  EXPECT_EQ(run.segments[0].end, "join_rejected");
  EXPECT_EQ(run.segments[0].windows.back(), 1);
  EXPECT_EQ(run.segments[1].windows.front(), 2);
  EXPECT_EQ(run.segments[1].first_frame, run.segments[0].last_frame + 1);
}

TEST(Anchor, ASegmentWithoutLidarIsRejectedWithTheReason) {
  const Recording& r = clean();
  const std::string dir = da3Windows(r, "clean_noiseless", smallDa3(false));
  Da3Estimator est(dir, 0.002);
  const PipelineRun run = runPipeline(r.mcap, &est, RecoveryOptions(), [](Frame* f) {
    f->lidar_depth.release();
    f->lidar_confidence.release();
  });
  ASSERT_FALSE(run.segments.empty());
  for (const Segment& s : run.segments) {
    EXPECT_FALSE(s.accepted);
    EXPECT_EQ(s.reason.rfind("no_metric_support:", 0), 0u) << s.reason;
    EXPECT_EQ(s.scale, 0.0);  // never a forced scale
    EXPECT_TRUE(s.poses.empty());
  }
}

TEST(Anchor, OccludedAndCarriedSegmentsAreRejected) {
  const Recording& r = events();
  const std::string dir = da3Windows(r, "events_noisy", smallDa3(true));
  Da3Estimator est(dir, 0.002);
  const PipelineRun run = runPipeline(r.mcap, &est);
  ASSERT_TRUE(r.scene.contains("occlusions"));
  ASSERT_TRUE(r.scene.contains("carries"));
  struct Span {
    double a, b;
  };
  // The occlusion is abrupt; the carry ramps over 1 s at both ends (still on its wheels at first).
  const std::vector<Span> bad = {{sceneTime(r.scene["occlusions"][0], "t_start"), sceneTime(r.scene["occlusions"][0], "t_end")},
                                 {sceneTime(r.scene["carries"][0], "t_start") + 1.0, sceneTime(r.scene["carries"][0], "t_end") - 1.0}};
  int accepted = 0, rejected_inside = 0;
  for (const Segment& s : run.segments) {
    if (s.accepted) {
      ++accepted;
      for (const SegmentPose& p : s.poses)
        for (const Span& b : bad) EXPECT_FALSE(p.stamp_ns * 1e-9 >= b.a && p.stamp_ns * 1e-9 < b.b) << p.stamp_ns;
    } else {
      for (const Span& b : bad)
        if (s.t_start_ns * 1e-9 < b.b && s.t_end_ns * 1e-9 > b.a) ++rejected_inside;
    }
  }
  EXPECT_GE(accepted, 2);          // the clean parts before, between and after
  EXPECT_GE(rejected_inside, 2);   // one rejected candidate per event (at least)
  bool no_support = false;
  for (const Segment& s : run.segments) no_support = no_support || s.reason.rfind("no_metric_support", 0) == 0;
  EXPECT_TRUE(no_support);
}

// --- The vio backend ------------------------------------------------------------------------------------------------

TEST(VioBackend, FailsTheWindowsOfTheVioFailureAndReportsTheImplausibleShare) {
  const Recording& r = clean();
  VioEstimator est(true, VioCheckOptions(), true);
  const PipelineRun run = runPipeline(r.mcap, &est);
  const json& f = r.scene["vio"]["failure"];
  ASSERT_NE(f["kind"], "none");
  const double a = f["t_start"].get<double>(), b = f["t_end"].get<double>();
  int failed = 0;
  for (const auto& w : run.windows) {
    const bool overlaps = w["t_start"].get<double>() < b + 0.5 && w["t_end"].get<double>() > a - 0.5;
    if (w["status"] == "failed") {
      ++failed;
      EXPECT_TRUE(overlaps) << w.dump();
      EXPECT_NE(w["reason"].get<std::string>().find("implausible VIO"), std::string::npos);
    } else {
      EXPECT_FALSE(overlaps && w["vio"]["plausible"] == false) << w.dump();
    }
  }
  EXPECT_GE(failed, 1);
  EXPECT_EQ(run.summary["vio"]["implausible_chunks"].get<int>(), failed);
  // Accepted vio segments are metric with a scale of 1 and match the truth.
  int accepted = 0;
  for (const Segment& s : run.segments) {
    if (!s.accepted) continue;
    ++accepted;
    EXPECT_NEAR(s.scale, 1.0, 1e-6);
    Eigen::Matrix3Xd e, t;
    pairsWithTruth(s, r.gt, &e, &t);
    Sim3 R;
    ASSERT_TRUE(alignPoints(e, t, false, &R));
    EXPECT_LT(alignmentRms(e, t, R), 0.3);
  }
  EXPECT_GE(accepted, 1);
  // Without the check every window passes.
  VioEstimator raw(false, VioCheckOptions(), true);
  const PipelineRun r2 = runPipeline(r.mcap, &raw);
  for (const auto& w : r2.windows) EXPECT_EQ(w["status"], "ok");
}

TEST(VioBackend, MoreFrequentVioFailuresAreDeclaredAndFoundByTheCheck) {
  const Recording& r = recording("vio_failures", 1, 40.0, {}, {}, 6.0);
  ASSERT_TRUE(r.scene["vio"].contains("failures"));
  std::vector<std::pair<double, double>> fails = {
      {r.scene["vio"]["failure"]["t_start"].get<double>(), r.scene["vio"]["failure"]["t_end"].get<double>()}};
  for (const auto& f : r.scene["vio"]["failures"]) {
    EXPECT_TRUE(f["kind"] == "jump" || f["kind"] == "frozen");
    fails.emplace_back(f["t_start"].get<double>(), f["t_end"].get<double>());
  }
  EXPECT_GE(fails.size(), 3u);
  for (size_t i = 1; i < fails.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      EXPECT_TRUE(fails[i].first > fails[j].second || fails[j].first > fails[i].second) << i << " " << j;
  // Every window the check calls implausible overlaps a declared failure.
  VioEstimator est(true, VioCheckOptions(), true);
  const PipelineRun run = runPipeline(r.mcap, &est);
  int implausible = 0;
  for (const auto& w : run.windows) {
    if (w["vio"]["plausible"].get<bool>()) continue;
    ++implausible;
    bool overlaps = false;
    for (const auto& f : fails)
      overlaps = overlaps || (w["t_start"].get<double>() < f.second + 0.5 && w["t_end"].get<double>() > f.first - 0.5);
    EXPECT_TRUE(overlaps) << w.dump();
  }
  EXPECT_GE(implausible, 2);
}

// --- TUM RGB-D ------------------------------------------------------------------------------------------------------

TEST(TumRgbd, TheReaderGivesTheRecordingsFramesFromAFolderUniSynthWrote) {
  const Recording& r = clean();
  const std::string dir = tempDir() + "/clean_tum";
  int n = 0;
  ASSERT_TRUE(exportTumRgbd(r.mcap, dir, 4.0, &n).isOk());
  EXPECT_TRUE(fs::exists(dir + "/groundtruth.txt"));
  EXPECT_FALSE(fs::exists(dir + ".partial"));
  SourceOptions so;
  std::unique_ptr<FrameSource> mc, tu;
  ASSERT_TRUE(openFrameSource(r.mcap, so, &mc).isOk());
  ASSERT_TRUE(openFrameSource(dir, so, &tu).isOk());
  std::vector<Frame> a, b;
  ASSERT_TRUE(mc->read([&](Frame&& f) { a.push_back(std::move(f)); return Status::ok(); }).isOk());
  ASSERT_TRUE(tu->read([&](Frame&& f) { b.push_back(std::move(f)); return Status::ok(); }).isOk());
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(static_cast<int>(a.size()), n);
  for (size_t i = 0; i < a.size(); i += 7) {
    EXPECT_NEAR(static_cast<double>(a[i].stamp_ns), static_cast<double>(b[i].stamp_ns), 1000.0);  // us in file names
    EXPECT_NEAR(a[i].rgb_K.fx, b[i].rgb_K.fx, 1e-6);
    ASSERT_TRUE(b[i].hasLidar());
    EXPECT_EQ(b[i].lidar_depth.size(), b[i].rgb.size());  // registered onto the RGB grid
    cv::Mat reg;
    resampleDepth(a[i].lidar_depth, a[i].lidar_K, a[i].lidar_confidence, 1, a[i].rgb_K, &reg);
    int compared = 0;
    for (int v = 0; v < reg.rows; v += 5)
      for (int u = 0; u < reg.cols; u += 5) {
        const float x = reg.at<float>(v, u), y = b[i].lidar_depth.at<float>(v, u);
        if (std::isfinite(x) && x > 0) {
          ASSERT_TRUE(std::isfinite(y));
          EXPECT_NEAR(x, y, 1.0 / 5000.0);
          ++compared;
        }
      }
    EXPECT_GT(compared, 50);
  }
  // The da3 backend on the folder with the recording's DA3-like windows: the same windows, a metric trajectory.
  const std::string da3 = da3Windows(r, "clean_noiseless", smallDa3(false));
  Da3Estimator est(da3, 0.002);
  const PipelineRun run = runPipeline(dir, &est);
  ASSERT_EQ(run.segments.size(), 1u);
  ASSERT_TRUE(run.segments[0].accepted) << run.segments[0].reason;
  std::vector<StampedPose> gt;
  ASSERT_TRUE(readPoses(dir + "/groundtruth.txt", &gt));
  Eigen::Matrix3Xd e, t;
  pairsWithTruth(run.segments[0], gt, &e, &t);
  Sim3 T;
  ASSERT_TRUE(alignPoints(e, t, true, &T));
  EXPECT_NEAR(T.s, 1.0, 0.01);
  // No intrinsics anywhere: a clear error.
  fs::remove(dir + "/intrinsics.txt");
  std::unique_ptr<FrameSource> none;
  const Status st = openFrameSource(dir, so, &none);
  EXPECT_FALSE(st.isOk());
  EXPECT_NE(st.message.find("--tum-intrinsics"), std::string::npos);
}

// --- The registry ---------------------------------------------------------------------------------------------------

TEST(Registry, OffersDa3AndVioAndRefusesMonoAndRgbdWithTheReason) {
  EXPECT_EQ(estimatorNames(), (std::vector<std::string>{"da3", "vio"}));
  std::unique_ptr<WindowEstimator> est;
  EstimatorOptions o;
  o.da3_dir = tempDir();
  ASSERT_TRUE(makeEstimator("da3", o, &est).isOk());
  EXPECT_EQ(est->name(), "da3");
  ASSERT_TRUE(makeEstimator("vio", EstimatorOptions(), &est).isOk());
  EXPECT_EQ(est->name(), "vio");
  for (const char* name : {"mono", "rgbd"}) {
    const Status st = makeEstimator(name, EstimatorOptions(), &est);
    EXPECT_EQ(st.code, StatusCode::kUnsupported) << name;
    EXPECT_NE(st.message.find("not accurate enough"), std::string::npos) << st.message;
  }
  EXPECT_EQ(makeEstimator("sfm", EstimatorOptions(), &est).code, StatusCode::kInvalidArgument);
  o.params = {{"vio.frobnicate", "1"}};
  EXPECT_FALSE(makeEstimator("vio", o, &est).isOk());
}

TEST(Registry, RgbdOnlyWhenAskedForAsExperimentalWithItsParams) {
  std::unique_ptr<WindowEstimator> est;
  EstimatorOptions o;
  o.params = {{"rgbd.max_features", "200"}};
  EXPECT_EQ(makeEstimator("rgbd", o, &est).code, StatusCode::kUnsupported);
  o.params = {{"rgbd.experimental", "true"}, {"rgbd.max_features", "200"}, {"rgbd.refine", "false"},
              {"rgbd.method", "rgbd_icp"}, {"rgbd.pnp_reprojection_px", "1.5"}};
  ASSERT_TRUE(makeEstimator("rgbd", o, &est).isOk());
  const auto* rgbd = dynamic_cast<const RgbdEstimator*>(est.get());
  ASSERT_NE(rgbd, nullptr);
  EXPECT_EQ(rgbd->options().max_features, 200);
  EXPECT_FALSE(rgbd->options().refine);
  EXPECT_EQ(rgbd->options().method, RgbdMethod::kRgbdIcp);
  EXPECT_DOUBLE_EQ(rgbd->options().pnp_reprojection_px, 1.5);
  for (const auto& bad : std::vector<std::pair<std::string, std::string>>{{"rgbd.max_features", "3"},
                                                                          {"rgbd.max_features", "2.5"},
                                                                          {"rgbd.refine", "maybe"},
                                                                          {"rgbd.method", "sfm"},
                                                                          {"rgbd.frobnicate", "1"},
                                                                          {"rgbd.experimental", "yes"}}) {
    o.params = {{"rgbd.experimental", "true"}, bad};
    const Status st = makeEstimator("rgbd", o, &est);
    EXPECT_EQ(st.code, StatusCode::kInvalidArgument) << bad.first << "=" << bad.second;
    EXPECT_NE(st.message.find(bad.first.substr(5)), std::string::npos) << st.message;
  }
}

// --- The rgbd backend -----------------------------------------------------------------------------------------------

TEST(RgbdBackend, RecoversAMetricSegmentCloseToTheTruth) {
  // 14 s at 640x360 and 10 Hz (seed 1: walking from the start): one window, metric, scale 1.
  const Recording& r = recording("rgbd", 1, 14.0, {}, {}, 0.0, 640, 10.0);
  RgbdEstimator est;  // the defaults (feature start + refinement: 0.03 m, 0.7 %; the dense odometry alone 0.8 m)
  const PipelineRun run = runPipeline(r.mcap, &est);
  ASSERT_FALSE(run.windows.empty());
  EXPECT_EQ(run.windows[0]["status"], "ok") << run.windows[0].dump();
  // The sparse-feature start posed (nearly) every step.
  EXPECT_GE(run.windows[0]["diagnostics"]["feature_steps"].get<double>(), 40.0) << run.windows[0].dump();
  double posed_m = 0;
  for (const Segment& s : run.segments) {
    if (!s.accepted) continue;
    EXPECT_NEAR(s.scale, 1.0, 1e-6);
    Eigen::Matrix3Xd e, t;
    pairsWithTruth(s, r.gt, &e, &t);
    if (e.cols() < 20) continue;
    // Rigid alignment (no scale): the metric ATE of the segment; with scale: the scale error.
    Sim3 rigid, sim;
    ASSERT_TRUE(alignPoints(e, t, false, &rigid));
    ASSERT_TRUE(alignPoints(e, t, true, &sim));
    const double length = (t.rightCols(1) - t.leftCols(1)).norm();
    posed_m += length;
    EXPECT_LT(alignmentRms(e, t, rigid), 0.08) << "over " << length << " m";
    EXPECT_NEAR(sim.s, 1.0, 0.05);
  }
  EXPECT_GT(posed_m, 5.0);
}

// --- Evaluation -----------------------------------------------------------------------------------------------------

std::vector<StampedPose> curve(double t0, double dt, int n) {
  std::vector<StampedPose> v;
  for (int i = 0; i < n; ++i) {
    StampedPose p;
    p.stamp_ns = static_cast<uint64_t>(std::llround((t0 + i * dt) * 1e9));
    const double s = 1.1 * i * dt;
    p.position = Eigen::Vector3d(s, 0.3 * std::sin(0.2 * s), 0.05 * std::cos(0.5 * s));
    v.push_back(p);
  }
  return v;
}

TEST(Evaluation, AssociationAndHandComputedCases) {
  const std::vector<StampedPose> gt = curve(100.0, 1.0 / 30.0, 30 * 48 + 1);  // 48 s at 30 Hz
  std::vector<StampedPose> est;
  for (size_t i = 0; i < gt.size(); i += 8) est.push_back(gt[i]);  // ~3.75 Hz
  for (auto& p : est) p.stamp_ns += 10000000;  // within 0.02 s
  // A known rotation and translation: ATE 0, scale error 0.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 0.3, 1.0).normalized()).toRotationMatrix();
  std::vector<StampedPose> moved = est;
  for (auto& p : moved) p.position = R * p.position + Eigen::Vector3d(5, -3, 2);
  EvalOptions o;
  o.rate_hz = 30.0 / 8.0;
  EvalResult r = evaluate({moved}, gt, o);
  ASSERT_EQ(r.all.windows, 4);
  EXPECT_EQ(r.all.scored, 4);
  EXPECT_LT(r.all.median_ate_m, 1e-9);
  EXPECT_LT(r.all.median_scale_error_pct, 1e-6);
  EXPECT_NEAR(r.all.coverage, 1.0, 0.02);
  // A known scale error: 5 %; ATE after rigid alignment = 0.05 x the RMS distance from the window's centroid.
  std::vector<StampedPose> big = est;
  for (auto& p : big) p.position *= 1.05;
  r = evaluate({big}, gt, o);
  EXPECT_NEAR(r.all.median_scale_error_pct, 5.0, 1e-6);
  std::vector<double> expect;
  for (const WindowScore& w : r.windows) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& p : est)
      if (p.seconds() - 0.01 >= w.t_start && p.seconds() - 0.01 < w.t_end) c += p.position, ++n;
    c /= n;
    double sq = 0;
    for (const auto& p : est)
      if (p.seconds() - 0.01 >= w.t_start && p.seconds() - 0.01 < w.t_end) sq += (p.position - c).squaredNorm();
    expect.push_back(0.05 * std::sqrt(sq / n));
    EXPECT_NEAR(w.ate_m, expect.back(), 1e-6 * (1 + expect.back()));
  }
  // Stamps 0.02 s or more off do not associate (a 1 Hz truth).
  const std::vector<StampedPose> g1 = curve(0.0, 1.0, 5);
  std::vector<StampedPose> off = g1;
  off[1].stamp_ns += 20000000;
  off[2].stamp_ns -= 30000000;
  off[3].stamp_ns += 19000000;
  const auto a1 = associate(off, g1, 0.02);
  ASSERT_EQ(a1.size(), 3u);
  EXPECT_EQ(a1[0].est, 0u);
  EXPECT_EQ(a1[1].est, 3u);
  EXPECT_EQ(a1[2].est, 4u);
  // Greedy one-to-one: two estimates near one truth stamp take one each at most.
  const std::vector<StampedPose> g2 = curve(0.0, 1.0, 3);
  std::vector<StampedPose> e2 = {g2[1], g2[1]};
  e2[0].stamp_ns = 1005000000;
  e2[1].stamp_ns = 995000000;
  EXPECT_EQ(associate(e2, g2, 0.02).size(), 1u);
  // Half the poses missing in the second window: not scored.
  std::vector<StampedPose> holes;
  for (const auto& p : est)
    if (!(p.seconds() > 112.0 && p.seconds() < 124.0 && static_cast<int>(p.seconds() * 10) % 2 == 0)) holes.push_back(p);
  r = evaluate({holes}, gt, o);
  EXPECT_FALSE(r.windows[1].scored);
  EXPECT_TRUE(r.windows[0].scored);
  // The table.
  const std::string md = tableMarkdown({{"uni_synth", "test", r.all}});
  EXPECT_NE(md.find("| uni_synth | test | 3/4 |"), std::string::npos) << md;
}

}  // namespace
}  // namespace trajectory
}  // namespace uni_nav
