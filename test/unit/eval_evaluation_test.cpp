// uni_nav::eval evaluation (the library of uni_eval_policy): options and their validation, the export command of the
// recordings input and its exit-status mapping, the baselines evaluated on an in-memory split with known poses
// (windows, scores against hand-computed values, comparisons), the plot-window choice, the outputs and the run's
// refusals (existing output, usage, bad input) leaving nothing behind. The recordings input end to end (uni_recover,
// uni_export, identical metrics) is test/training/check_eval_recordings.py.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "uni_nav/eval/evaluation.h"

namespace fs = std::filesystem;
using namespace uni_nav::eval;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("eval_evaluation_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool mentions(const std::vector<std::string>& problems, const std::string& text) {
  for (const auto& p : problems)
    if (p.find(text) != std::string::npos) return true;
  return false;
}

// A straight walk at `speed` m per frame along yaw 0, optionally standing still for frames [stop_from, stop_to).
Trajectory walk(const std::string& name, int frames, double speed, int stop_from = -1, int stop_to = -1) {
  Trajectory t;
  t.dataset = "mem";
  t.name = name;
  t.outing = outingFromName(name);
  double x = 0.0;
  for (int i = 0; i < frames; ++i) {
    if (i > 0 && !(i > stop_from && i <= stop_to)) x += speed;
    t.position.push_back({x, 0.0});
    t.yaw.push_back(0.0);
  }
  return t;
}

EvaluatedDataset memoryDataset() {
  EvaluatedDataset d;
  d.split.name = "mem";
  d.split.split = "test";
  d.split.metric_waypoint_spacing = 0.2;
  d.split.trajectories = {walk("a_seg0", 20, 0.2), walk("b_seg0", 30, 0.1, 10, 22)};
  return d;
}

EvaluationOptions baselineOptions() {
  EvaluationOptions o;
  o.data = {"unused"};
  o.out = "unused";
  o.bootstrap = 50;
  o.plots = 0;
  return o;
}

}  // namespace

TEST(EvalEvaluation, ModelSpecAndComparison) {
  ModelSpec m;
  ASSERT_TRUE(parseModelSpec("fine-tuned=/models/vint.pt", &m));
  EXPECT_EQ(m.variant, "fine-tuned");
  EXPECT_EQ(m.file, "/models/vint.pt");
  ASSERT_TRUE(parseModelSpec("/models/gnm_random.pt", &m));
  EXPECT_EQ(m.variant, "gnm_random");
  EXPECT_EQ(m.file, "/models/gnm_random.pt");
  EXPECT_FALSE(parseModelSpec("=x.pt", &m));
  EXPECT_FALSE(parseModelSpec("v=", &m));
  std::pair<std::string, std::string> c;
  ASSERT_TRUE(parseComparison("vint/trained:cv", &c));
  EXPECT_EQ(c.first, "vint/trained");
  EXPECT_EQ(c.second, "cv");
  for (const char* bad : {"a", ":b", "a:", ""}) EXPECT_FALSE(parseComparison(bad, &c)) << bad;
}

TEST(EvalEvaluation, ValidateListsEveryProblem) {
  EvaluationOptions o = baselineOptions();
  EXPECT_TRUE(o.validate().empty());
  o.recordings.inputs = {"rec.mcap"};
  o.data.clear();
  EXPECT_TRUE(o.validate().empty()) << "recordings alone are an input";

  EvaluationOptions bad;
  bad.conversion = "both";
  bad.baselines = "none";
  bad.cv_steps = 0;
  bad.num_samples = 0;
  bad.threads = 0;
  bad.plots = -1;
  bad.seed = -1;
  bad.spacing_override = -1;
  bad.horizon = 0;
  bad.stride = 0;
  bad.goal_current = true;
  bad.goal_min = 2;
  bad.bootstrap = -1;
  const auto p = bad.validate();
  for (const char* text : {"--data or --recording", "--out", "--metric-conversion", "nothing to evaluate", "--cv-steps", "--num-samples", "--threads", "--plots", "--seed",
                           "--metric-waypoint-spacing", "--goal-current", "horizon", "stride", "bootstrap"})
    EXPECT_TRUE(mentions(p, text)) << text;
  EvaluationOptions b = baselineOptions();
  b.baselines = "stil";
  EXPECT_TRUE(mentions(b.validate(), "--baselines still,cv|still|cv|none"));
  b.baselines = "cv,still";
  EXPECT_TRUE(b.validate().empty());
  EXPECT_TRUE(b.hasBaseline("still") && b.hasBaseline("cv"));
}

TEST(EvalEvaluation, RecordingsOptionsAndTheExportCommand) {
  RecordingsInput r;
  EXPECT_TRUE(r.validate().empty()) << "no recordings: nothing to check";
  r.inputs = {"a.mcap", "b.mcap=b_rec"};
  r.name = "walks";
  r.export_args = {"--image-size=96x96", "--min-frames", "20"};
  EXPECT_TRUE(r.validate().empty());
  const auto cmd = exportCommand(r, "/bin/uni_export", "/tmp/x/export", true);
  const std::vector<std::string> want = {"/bin/uni_export", "/tmp/x/export", "a.mcap", "b.mcap=b_rec", "--name", "walks",
                                         "--test-fraction", "1", "--image-size=96x96", "--min-frames", "20",
                                         "--quiet"};
  EXPECT_EQ(cmd, want);
  EXPECT_EQ(exportCommand(r, "u", "f", false).back(), "20");
  // What uni_eval_policy sets itself cannot be overridden.
  for (const char* owned : {"--test-fraction=0.5", "--test-outings", "--name=x", "--split-name", "--overwrite"}) {
    RecordingsInput o = r;
    o.export_args = {owned};
    EXPECT_FALSE(o.validate().empty()) << owned;
  }
  r.name = "a/b";
  EXPECT_TRUE(mentions(r.validate(), "without '/'"));
}

TEST(EvalEvaluation, ExportExitStatusesMapToBadInputAndFailure) {
  const fs::path dir = tempDir("export_status");
  auto script = [&](const std::string& name, int code) {
    const fs::path p = dir / name;
    std::ofstream(p) << "#!/bin/sh\necho \"$@\" > \"" << (dir / (name + ".args")).string() << "\"\nexit " << code
                     << "\n";
    fs::permissions(p, fs::perms::owner_all);
    return p.string();
  };
  RecordingsInput r;
  r.inputs = {"rec.mcap"};
  DatasetOptions d;
  r.export_tool = script("ok", 0);
  ASSERT_TRUE(exportRecordings(r, (dir / "out").string(), false, &d).ok());
  EXPECT_EQ(d.data_folder, (dir / "out" / "recordings").string());
  EXPECT_EQ(d.split, "test");
  std::string args;
  std::getline(std::ifstream(dir / "ok.args"), args);
  EXPECT_EQ(args, (dir / "out").string() + " rec.mcap --name recordings --test-fraction 1");
  r.export_tool = script("bad_input", 2);
  EXPECT_EQ(exportRecordings(r, "out", false, &d).kind, EvalStatus::Kind::kBadInput);
  r.export_tool = script("failure", 1);
  EXPECT_EQ(exportRecordings(r, "out", false, &d).kind, EvalStatus::Kind::kFailure);
  r.export_tool = (dir / "missing").string();
  const EvalStatus s = exportRecordings(r, "out", false, &d);
  EXPECT_EQ(s.kind, EvalStatus::Kind::kFailure);
  EXPECT_NE(s.message.find("cannot run"), std::string::npos) << s.message;
}

TEST(EvalEvaluation, BaselinesOnKnownPoses) {
  EvaluationOptions o = baselineOptions();
  o.compare = {{"still", "cv"}};
  Evaluation ev;
  ASSERT_TRUE(evaluate(o, {memoryDataset()}, &ev).ok());
  ASSERT_EQ(ev.models.size(), 2u);
  EXPECT_EQ(ev.models[0].key, "still");
  EXPECT_EQ(ev.models[1].key, "cv");
  EXPECT_EQ(ev.context_steps, 5) << "the constant-velocity context";
  const auto& w = ev.data[0].windows;
  int in_a = 0;
  for (const auto& x : w) in_a += x.traj == 0;
  EXPECT_EQ(in_a, 10) << "trajectory a: t in [C, N - 1 - max(H, goal_min)] = [5, 14]";
  // Trajectory a walks 0.2 m per frame: standing still errs by mean(0.2 k) = 0.6 m, constant velocity by 0.
  const ModelScores& still = ev.models[0].scores[0];
  const ModelScores& cv = ev.models[1].scores[0];
  EXPECT_NEAR(still.trajectories[0].mean[0][static_cast<int>(Metric::kAde)], 0.6, 1e-9);
  EXPECT_NEAR(still.trajectories[0].mean[0][static_cast<int>(Metric::kFde)], 1.0, 1e-9);
  EXPECT_NEAR(cv.trajectories[0].mean[0][static_cast<int>(Metric::kAde)], 0.0, 1e-9);
  // Equal weight across trajectories: the overall mean is the mean of the two trajectory means.
  const double b = still.trajectories[1].mean[0][static_cast<int>(Metric::kAde)];
  EXPECT_NEAR(still.stat(Metric::kAde, Category::kAll).mean, 0.5 * (0.6 + b), 1e-9);
  EXPECT_GT(still.stat(Metric::kAde, Category::kStationary).windows, 0) << "trajectory b waits";
  // One paired comparison per metric and category that has it.
  EXPECT_EQ(ev.comparisons.size(), 11u);
  EXPECT_EQ(ev.comparisons[0].result.trajectories, 2);

  o.compare = {{"still", "gnm/none"}};
  const EvalStatus s = evaluate(o, {memoryDataset()}, &ev);
  EXPECT_EQ(s.kind, EvalStatus::Kind::kUsage);
  EXPECT_NE(s.message.find("known: still, cv"), std::string::npos) << s.message;

  EvaluatedDataset tiny = memoryDataset();
  for (auto& t : tiny.split.trajectories) t = walk(t.name, 8, 0.1);
  EXPECT_EQ(evaluate(baselineOptions(), {tiny}, &ev).kind, EvalStatus::Kind::kBadInput) << "no window";
}

TEST(EvalEvaluation, PlotWindowsHalfStationarySeededSorted) {
  std::vector<Window> w(40);
  for (size_t i = 0; i < w.size(); ++i) w[i].stationary = i % 4 == 0;  // 10 stationary
  const auto p = pickPlotWindows(w, 6, 3, 0);
  ASSERT_EQ(p.size(), 6u);
  int st = 0;
  for (size_t i : p) st += w[i].stationary;
  EXPECT_EQ(st, 3);
  EXPECT_TRUE(std::is_sorted(p.begin(), p.end()));
  EXPECT_EQ(p, pickPlotWindows(w, 6, 3, 0));
  EXPECT_NE(p, pickPlotWindows(w, 6, 4, 0));
  EXPECT_TRUE(pickPlotWindows(w, 0, 3, 0).empty());
  EXPECT_EQ(pickPlotWindows(std::vector<Window>(3), 6, 0, 0).size(), 3u);
}

TEST(EvalEvaluation, OutputsOfAnEvaluation) {
  EvaluationOptions o = baselineOptions();
  Evaluation ev;
  ASSERT_TRUE(evaluate(o, {memoryDataset()}, &ev).ok());
  const fs::path dir = tempDir("outputs");
  ASSERT_TRUE(writeOutputs(o, ev, {"uni_eval_policy", "--data", "x"}, dir.string()).ok());
  for (const char* f : {"report.md", "metrics.json", "windows.csv", "predictions.csv", "tables/comparison.csv",
                        "tables/stationary.csv", "tables/shape.csv", "tables/per_outing.csv", "tables/full.csv",
                        "tables/cross_dataset.csv", "tables/paired.csv", "plots/summary.png"})
    EXPECT_TRUE(fs::is_regular_file(dir / f)) << f;
  const auto j = nlohmann::json::parse(std::ifstream(dir / "metrics.json"));
  EXPECT_EQ(j["options"]["argv"][1], "--data");
  EXPECT_EQ(j["options"]["context_steps"], 5);
  EXPECT_FALSE(j["options"].contains("recordings"));
  std::ifstream wc(dir / "windows.csv");
  int lines = 0;
  for (std::string l; std::getline(wc, l);) ++lines;
  EXPECT_EQ(lines, 1 + static_cast<int>(ev.data[0].windows.size()));
  const std::string md = reportMarkdown(o, ev);
  EXPECT_NE(md.find("## mem (test: 2 trajectories"), std::string::npos);
  EXPECT_EQ(md.find("Sample windows"), std::string::npos) << "plots 0";

  // With recordings, metrics.json names where the export ends up (kept) instead of the scratch folder.
  o.recordings.inputs = {"rec.mcap"};
  o.recordings.keep_export = true;
  o.out = "/results/run1";
  ev.data[0].split.folder = "/results/run1.partial/export/mem";
  ASSERT_TRUE(writeOutputs(o, ev, {}, dir.string()).ok());
  const auto k = nlohmann::json::parse(std::ifstream(dir / "metrics.json"));
  EXPECT_EQ(k["datasets"][0]["folder"], "/results/run1/export/mem");
  EXPECT_EQ(k["options"]["recordings"]["inputs"][0], "rec.mcap");
}

TEST(EvalEvaluation, RunRefusesAndLeavesNothingBehind) {
  const fs::path dir = tempDir("run");
  EvaluationOptions o = baselineOptions();
  o.out = (dir / "existing").string();
  fs::create_directories(o.out);
  std::ofstream(dir / "existing" / "keep.txt") << "x";
  EvalStatus s = runEvaluation(o, {});
  EXPECT_EQ(s.kind, EvalStatus::Kind::kBadInput);
  EXPECT_NE(s.message.find("exists (--force replaces it)"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "existing" / "keep.txt"));

  o.out = (dir / "new").string();
  o.data = {(dir / "no_such_dataset").string()};
  s = runEvaluation(o, {});
  EXPECT_EQ(s.kind, EvalStatus::Kind::kBadInput);
  EXPECT_NE(s.message.find("not a directory"), std::string::npos) << s.message;
  EXPECT_FALSE(fs::exists(dir / "new.partial"));
  EXPECT_FALSE(fs::exists(dir / "new"));

  o.threads = 0;
  s = runEvaluation(o, {});
  EXPECT_EQ(s.kind, EvalStatus::Kind::kUsage);
  EXPECT_NE(s.message.find("--threads"), std::string::npos);
  fs::remove_all(dir.parent_path());
}
