// The C++ policy path against the Python reference on identical inputs (test/policy/make_reference_vectors.py:
// random-initialised GNM / ViNT / NoMaD exported by export_policy.py, preprocessed inputs, outputs of the eager
// reference forward, NoMaD with fixed noise), model-file errors, and the Policy engine (encoding cache, context
// by capture time, metric conversion, topological map, NoMaD samples).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include "uni_nav/policy/ddpm.h"
#include "uni_nav/policy/model.h"
#include "uni_nav/policy/policy.h"
#include "uni_nav/policy/preprocess.h"

namespace uni_nav {
namespace policy {
namespace {

constexpr double kTol = 1e-4;

std::string vectorsDir() {
  const char* d = std::getenv("UNI_NAV_POLICY_VECTORS");
  return d ? d : "";
}

nlohmann::json manifest(const std::string& model) {
  std::ifstream in(vectorsDir() + "/" + model + "_vectors.json");
  EXPECT_TRUE(in.good()) << "no vectors for " << model << " in '" << vectorsDir()
                         << "' (UNI_NAV_POLICY_VECTORS; made by make_reference_vectors.py)";
  nlohmann::json j;
  if (in) in >> j;
  return j;
}

std::vector<float> readFloats(const nlohmann::json& spec) {
  if (spec.contains("data")) return spec["data"].get<std::vector<float>>();
  std::ifstream in(vectorsDir() + "/" + spec["file"].get<std::string>(), std::ios::binary);
  EXPECT_TRUE(in.good()) << spec["file"];
  size_t n = 1;
  for (int64_t d : spec["shape"].get<std::vector<int64_t>>()) n *= static_cast<size_t>(d);
  std::vector<float> v(n);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(float)));
  EXPECT_TRUE(in.good()) << spec["file"] << " is shorter than its shape";
  return v;
}

std::unique_ptr<PolicyModel> loadModel(const nlohmann::json& j, bool optimize = false) {
  LoadOptions o;
  o.optimize = optimize ? Optimize::kOn : Optimize::kOff;
  return PolicyModel::load(vectorsDir() + "/" + j["model_file"].get<std::string>(), o);
}

/// Pointers to the frames (3 x H x W each) of an [N, 3k, H, W] tensor.
std::vector<PolicyModel::Image> frames(const std::vector<float>& t, size_t per_frame) {
  std::vector<PolicyModel::Image> out;
  for (size_t off = 0; off + per_frame <= t.size(); off += per_frame) out.push_back(t.data() + off);
  return out;
}

double maxAbs(const std::vector<float>& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

void checkGoalConditioned(const std::string& name, bool optimize = false) {
  const nlohmann::json j = manifest(name);
  ASSERT_FALSE(j.is_null());
  auto model = loadModel(j, optimize);
  const ModelInfo& info = model->info();
  EXPECT_EQ(toString(info.type), name);
  EXPECT_TRUE(info.random_init);
  for (const auto& c : j["cases"]) {
    SCOPED_TRACE(name + " case " + c["name"].get<std::string>());
    const std::vector<float> stack = readFloats(c["inputs"]["obs_stack"]);
    const std::vector<float> goals = readFloats(c["inputs"]["goals"]);
    const auto stack_frames = frames(stack, info.imageFloats());
    const auto goal_frames = frames(goals, info.imageFloats());
    ASSERT_EQ(static_cast<int>(stack_frames.size()), info.frames());
    std::vector<Encoding> context;
    std::vector<PolicyModel::Image> current;
    if (info.per_frame_encoding) {
      context = model->encodeFrames(stack_frames);  // each frame once
      current = {stack_frames.back()};
    } else {
      context = {model->encodeContext(stack_frames)};
      current = stack_frames;
    }
    const auto goal_enc = model->encodeGoals(current, goal_frames);
    const auto pred = model->decode(context, goal_enc);
    ASSERT_EQ(pred.size(), goal_frames.size());
    const auto dist = c["expected"]["distance"]["data"].get<std::vector<double>>();
    const auto wp = c["expected"]["waypoints"]["data"].get<std::vector<double>>();
    std::vector<float> got_d, got_wp;
    for (const auto& p : pred) {
      got_d.push_back(p.distance);
      for (const auto& w : p.waypoints) got_wp.insert(got_wp.end(), w.begin(), w.end());
    }
    EXPECT_LT(maxAbs(got_d, dist), kTol);
    EXPECT_LT(maxAbs(got_wp, wp), kTol);
    // The check can fail: another goal's prediction differs by far more than the tolerance.
    if (pred.size() > 1) {
      std::vector<float> shifted(got_wp.begin() + static_cast<long>(info.len_traj_pred) * 4, got_wp.end());
      std::vector<double> head(wp.begin(), wp.end() - static_cast<long>(info.len_traj_pred) * 4);
      EXPECT_GT(maxAbs(shifted, head), 100 * kTol);
    }
  }
}

TEST(PolicyModel, GnmMatchesReference) { checkGoalConditioned("gnm"); }
TEST(PolicyModel, VintMatchesReference) { checkGoalConditioned("vint"); }
// LoadOptions::optimize (freeze + optimize_for_inference, BatchNorm folded; on by default for GNM and ViNT) keeps
// the reference's numerics.
TEST(PolicyModel, OptimizedGnmAndVintMatchReference) {
  checkGoalConditioned("gnm", true);
  checkGoalConditioned("vint", true);
}

// NoMaD against the reference for a load configuration: `film` = the U-Net conditioning precomputed per conditioning
// vector (diffusion_film + predict_noise_film) or predict_noise at every step, `optimize` as LoadOptions.
void checkNomad(Optimize optimize, bool film) {
  const nlohmann::json j = manifest("nomad");
  ASSERT_FALSE(j.is_null());
  LoadOptions o;
  o.optimize = optimize;
  o.precompute_conditioning = film;
  auto model = PolicyModel::load(vectorsDir() + "/" + j["model_file"].get<std::string>(), o);
  ASSERT_EQ(model->precomputesConditioning(), film) << "the exported file lacks diffusion_film / predict_noise_film";
  const ModelInfo& info = model->info();
  DdpmOptions d;
  const DdpmScheduler scheduler(d);
  ASSERT_EQ(scheduler.timesteps(), j["ddpm"]["timesteps"].get<std::vector<int64_t>>());
  for (const auto& c : j["cases"]) {
    SCOPED_TRACE("nomad case " + c["name"].get<std::string>());
    const std::vector<float> stack = readFloats(c["inputs"]["obs_stack"]);
    const std::vector<float> goal = readFloats(c["inputs"]["goal"]);
    const bool mask = c["inputs"]["goal_mask"]["data"][0].get<int>() == 1;
    const auto stack_frames = frames(stack, info.imageFloats());
    const auto context = model->encodeFrames(stack_frames);
    std::vector<Encoding> goal_enc;
    if (!mask) goal_enc = model->encodeGoals({stack_frames.back()}, {goal.data()});
    const auto cond = model->condition(context, goal_enc, mask);
    ASSERT_EQ(cond.size(), 1u);
    const auto expected_cond = c["expected"]["cond"]["data"].get<std::vector<double>>();
    EXPECT_LT(maxAbs(cond[0].values(), expected_cond), kTol);
    if (!mask) {
      const auto dist = model->distance(cond);
      EXPECT_LT(maxAbs(dist, c["expected"]["distance"]["data"].get<std::vector<double>>()), kTol);
    }
    // The DDPM loop in C++ with the reference's noise.
    const int n = c["inputs"]["num_samples"].get<int>();
    std::vector<float> x = readFloats(c["inputs"]["initial_sample"]);
    const std::vector<float> noise = readFloats(c["inputs"]["step_noise"]);
    const size_t per_step = x.size();
    size_t k = 0;
    for (int64_t t : scheduler.timesteps()) {
      const auto eps = model->predictNoise(x, n, static_cast<int>(t), cond[0]);
      if (k == 0) {
        const auto first = readFloats(c["expected"]["first_epsilon"]);
        std::vector<double> fd(first.begin(), first.end());
        EXPECT_LT(maxAbs(eps, fd), kTol);
      }
      const std::vector<float> z(noise.begin() + static_cast<long>(k * per_step),
                                 noise.begin() + static_cast<long>((k + 1) * per_step));
      x = scheduler.step(eps, t, x, t > 0 ? z : std::vector<float>());
      ++k;
    }
    EXPECT_LT(maxAbs(x, c["expected"]["naction"]["data"].get<std::vector<double>>()), kTol);
    ActionStats stats;
    stats.min = {info.action_min[0], info.action_min[1]};
    stats.max = {info.action_max[0], info.action_max[1]};
    const std::vector<double> wp = actionsToWaypoints(x, n, info.len_traj_pred, stats);
    const auto expected = c["expected"]["waypoints"]["data"].get<std::vector<double>>();
    ASSERT_EQ(wp.size(), expected.size());
    double m = 0;
    for (size_t i = 0; i < wp.size(); ++i) m = std::max(m, std::abs(wp[i] - expected[i]));
    EXPECT_LT(m, 4 * kTol);  // a cumulative sum of 8 deltas, each scaled by up to 4.5
  }
}

TEST(PolicyModel, NomadMatchesReferenceWithFixedNoise) { checkNomad(Optimize::kOff, false); }
// The sampling loop's fast path (on by default) and freezing (NoMaD's auto) keep the reference's numerics; the FiLM
// rows are computed once per conditioning vector, so the cases' different vectors also check that they are not
// reused across vectors.
TEST(PolicyModel, NomadPrecomputedConditioningMatchesReference) { checkNomad(Optimize::kOff, true); }
TEST(PolicyModel, FrozenAndOptimizedNomadMatchReference) {
  checkNomad(Optimize::kFreeze, true);
  checkNomad(Optimize::kOn, true);
}

TEST(PolicyModel, RejectsBadFiles) {
  const std::string dir = ::testing::TempDir();
  auto expectError = [](const std::string& path, const std::string& what) {
    try {
      PolicyModel::load(path);
      ADD_FAILURE() << path << " loaded";
    } catch (const ModelError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  };
  expectError(dir + "/does_not_exist.pt", "cannot open");
  {
    std::ofstream(dir + "/text.pt") << "hello";
  }
  expectError(dir + "/text.pt", "not a TorchScript file");
  // A truncated copy of a real policy file.
  const std::string src = vectorsDir() + "/vint.pt";
  std::ifstream in(src, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  std::ofstream(dir + "/truncated.pt", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  expectError(dir + "/truncated.pt", "corrupt or truncated");
}

TEST(PolicyModel, MetadataParsing) {
  EXPECT_THROW(parseModelInfo("{"), ModelError);
  EXPECT_THROW(parseModelInfo(R"({"format": "other"})"), ModelError);
  const std::string ok = R"({"format": "uni_nav_policy", "format_version": 1, "model_type": "vint",
    "image_size": [85, 64], "context_size": 5, "len_traj_pred": 5, "learn_angle": true, "encoding_size": 512,
    "per_frame_encoding": true})";
  const ModelInfo info = parseModelInfo(ok);
  EXPECT_EQ(info.type, ModelType::kVint);
  EXPECT_EQ(info.frames(), 6);
  EXPECT_THROW(parseModelInfo(R"({"format": "uni_nav_policy", "format_version": 2})"), ModelError);
  try {
    parseModelInfo(R"({"format": "uni_nav_policy", "format_version": 1, "model_type": "vint"})");
    ADD_FAILURE();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("image_size"), std::string::npos) << e.what();
  }
}

cv::Mat randomImage(std::mt19937& rng, int w = 160, int h = 120) {
  cv::Mat m(h, w, CV_8UC3);
  std::uniform_int_distribution<int> d(0, 255);
  for (auto it = m.begin<cv::Vec3b>(); it != m.end<cv::Vec3b>(); ++it)
    for (int c = 0; c < 3; ++c) (*it)[c] = static_cast<uint8_t>(d(rng));
  return m;
}

// The engine: 30 Hz frames, a step every 0.25 s; each step encodes only its new frame; the context is the frames
// 0.25 s apart; the waypoints are the model's decode of exactly those frames, times the spacing.
TEST(Policy, EncodesEachFrameOnceAndMatchesDirectDecode) {
  const nlohmann::json j = manifest("vint");
  ASSERT_FALSE(j.is_null());
  PolicyOptions o;
  o.waypoint_spacing = 0.3;
  Policy policy(loadModel(j), o);
  std::mt19937 rng(3);
  const cv::Mat goal = randomImage(rng);
  policy.setGoal(goal);
  std::vector<std::pair<double, cv::Mat>> stepped;  // the frames that were newest at a step
  double t = 10.0;
  int produced = 0;
  for (int i = 0; i < 120; ++i) {
    t += 1.0 / 30.0;
    cv::Mat f = randomImage(rng);
    policy.addFrame(t, f);
    if (i % 8 != 7) continue;  // a step every 8 frames = 0.267 s
    stepped.emplace_back(t, f);
    PolicyStep s = policy.step(t + 0.01);
    if (stepped.size() < 6) {
      EXPECT_FALSE(s.produced);
      EXPECT_NE(s.reason.find("context not full"), std::string::npos) << s.reason;
      continue;
    }
    ASSERT_TRUE(s.produced) << s.reason;
    // The first full context encodes its 6 frames, every later step only its new one.
    EXPECT_EQ(s.timing.frames_encoded, produced == 0 ? 6 : 1);
    ++produced;
    EXPECT_EQ(s.timing.goals_encoded, 1);
    EXPECT_DOUBLE_EQ(s.stamp, t);
    EXPECT_LE(policy.cachedEncodings(), 8u);
    // Direct path on the last 6 stepped frames (0.267 s apart: each is the closest to its 0.25 s slot).
    PolicyModel& m = policy.model();
    PreprocessOptions po;
    po.width = m.info().image_width;
    po.height = m.info().image_height;
    std::vector<std::vector<float>> imgs;
    for (size_t k = stepped.size() - 6; k < stepped.size(); ++k) imgs.push_back(preprocessImage(stepped[k].second, po));
    const std::vector<float> g = preprocessImage(goal, po);
    std::vector<PolicyModel::Image> ptrs;
    for (const auto& v : imgs) ptrs.push_back(v.data());
    const auto pred = m.decode(m.encodeFrames(ptrs), m.encodeGoals({ptrs.back()}, {g.data()}));
    ASSERT_EQ(s.waypoints.size(), pred[0].waypoints.size());
    for (size_t k = 0; k < s.waypoints.size(); ++k) {
      EXPECT_NEAR(s.waypoints[k].x, 0.3 * pred[0].waypoints[k][0], 1e-5);
      EXPECT_NEAR(s.waypoints[k].y, 0.3 * pred[0].waypoints[k][1], 1e-5);
      EXPECT_NEAR(s.waypoints[k].yaw, std::atan2(pred[0].waypoints[k][3], pred[0].waypoints[k][2]), 1e-4);
    }
    EXPECT_NEAR(s.distance, pred[0].distance, 1e-5);
    EXPECT_EQ(s.track_index, 2);
  }
  EXPECT_GE(produced, 8);
  // No new frame: no step; a stale frame: no step.
  EXPECT_FALSE(policy.step(t + 0.05).produced);
  policy.addFrame(t + 0.1, randomImage(rng));
  const PolicyStep stale = policy.step(t + 2.0);
  EXPECT_FALSE(stale.produced);
  EXPECT_NE(stale.reason.find("stale"), std::string::npos) << stale.reason;
}

TEST(Policy, TopomapWindowAndNomadSamples) {
  {
    const nlohmann::json j = manifest("gnm");
    ASSERT_FALSE(j.is_null());
    Policy policy(loadModel(j), PolicyOptions());
    std::mt19937 rng(5);
    std::vector<cv::Mat> map;
    for (int i = 0; i < 30; ++i) map.push_back(randomImage(rng));
    policy.setTopomap(map, -1, 15);
    EXPECT_EQ(policy.topomapSize(), 30u);
    double t = 0;
    int produced = 0;
    for (int i = 0; i < 12; ++i) {
      t += 0.25;
      policy.addFrame(t, randomImage(rng));
      PolicyStep s = policy.step(t);
      if (!s.produced) continue;
      ++produced;
      ASSERT_TRUE(s.topomap.valid);
      EXPECT_LE(s.topomap.window_end - s.topomap.window_start, 10);
      EXPECT_EQ(s.timing.goals_encoded, s.topomap.window_end - s.topomap.window_start);
      EXPECT_GE(s.topomap.track_node, s.topomap.window_start);
      EXPECT_LT(s.topomap.track_node, s.topomap.window_end);
    }
    EXPECT_GE(produced, 5);
  }
  {
    // NoMaD exploring: every sample reported, the first chosen (as the reference), no headings, seedable.
    const nlohmann::json j = manifest("nomad");
    ASSERT_FALSE(j.is_null());
    auto run = [&](uint64_t seed) {
      PolicyOptions o;
      o.num_samples = 4;
      o.seed = seed;
      Policy policy(loadModel(j), o);
      policy.setMode(PolicyMode::kExplore);
      std::mt19937 rng(5);
      std::vector<PolicyStep> out;
      double t = 0;
      for (int i = 0; i < 6; ++i) {
        t += 0.25;
        policy.addFrame(t, randomImage(rng, 96, 96));
        PolicyStep s = policy.step(t);
        if (s.produced) out.push_back(s);
      }
      return out;
    };
    const auto a = run(9), b = run(9), c = run(10);
    ASSERT_EQ(a.size(), 3u);  // context 3 + 1 frames
    for (const auto& s : a) {
      ASSERT_EQ(s.samples.size(), 4u);
      EXPECT_EQ(s.chosen_sample, 0);
      ASSERT_EQ(s.waypoints.size(), 8u);
      EXPECT_FALSE(s.waypoints[0].has_yaw);
      EXPECT_EQ(s.waypoints[3].x, s.samples[0][3].x);
      EXPECT_FALSE(s.reached_goal);
      EXPECT_NE(s.samples[0][7].x, s.samples[1][7].x);
    }
    EXPECT_EQ(a[2].waypoints[7].x, b[2].waypoints[7].x);
    EXPECT_NE(a[2].waypoints[7].x, c[2].waypoints[7].x);
  }
  {
    const nlohmann::json j = manifest("vint");
    Policy policy(loadModel(j), PolicyOptions());
    EXPECT_THROW(policy.setMode(PolicyMode::kExplore), std::invalid_argument);
    PolicyOptions bad;
    bad.waypoint_index = 5;
    EXPECT_THROW(Policy(loadModel(j), bad), std::invalid_argument);
  }
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
