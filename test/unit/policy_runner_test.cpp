// The one policy step path (uni_nav/policy/runner.h) and uni_predict's library on it (uni_nav/ros/predict.h), with
// the random-initialised GNM made at build time (UNI_NAV_MODELS): the step grid, which frames a step feeds (newest
// only / every one in camera-rate mode; duplicates skipped; undecodable ones counted), a clock that jumps back, and
// the camera mount of a bag's /tf_static applied by runPrediction as policy_node applies it.
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <tf2_msgs/TFMessage.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "uni_nav/Waypoints.h"
#include "uni_nav/policy/runner.h"
#include "uni_nav/ros/predict.h"

namespace uni_nav {
namespace policy {
namespace {

std::string modelFile(const char* name) {
  const char* dir = std::getenv("UNI_NAV_MODELS");
  return std::string(dir ? dir : "devel/share/uni_nav/models") + "/" + name;
}

cv::Mat noise(int seed, int w = 96, int h = 72) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG r(static_cast<uint64_t>(seed) + 1);
  r.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

std::unique_ptr<Policy> gnm(ContextMode mode = ContextMode::kTimestamp) {
  LoadOptions lo;
  lo.batch_workers = 1;
  PolicyOptions po;
  po.context.mode = mode;
  auto p = std::make_unique<Policy>(PolicyModel::load(modelFile("gnm_random.pt"), lo), po);
  p->setGoal(noise(999));
  return p;
}

/// A frame whose decoding is counted.
RunnerFrame frame(double stamp, int* decodes, bool good = true) {
  RunnerFrame f;
  f.stamp = stamp;
  f.frame_id = "camera_optical";
  f.decode = [stamp, decodes, good](std::string* why) {
    ++*decodes;
    if (!good) {
      *why = "not a JPEG";
      return cv::Mat();
    }
    return noise(static_cast<int>(stamp * 100));
  };
  return f;
}

TEST(StepSchedule, GridTimesAndOfflineSteps) {
  StepSchedule s(4.0);
  EXPECT_DOUBLE_EQ(s.due(100.30), 100.25);
  EXPECT_DOUBLE_EQ(s.due(100.25 - 1e-9), 100.25);  // a clock in ns just short of the grid time: that step
  EXPECT_DOUBLE_EQ(s.next(100.25), 100.5);
  EXPECT_DOUBLE_EQ(s.next(100.26), 100.5);
  EXPECT_TRUE(s.before(100.03).empty());  // the first frame: the first step is the next grid time
  EXPECT_TRUE(s.before(100.13).empty());
  EXPECT_TRUE(s.before(100.23).empty());
  EXPECT_EQ(s.before(100.33), std::vector<double>{100.25});  // 100.23 is its frame
  EXPECT_TRUE(s.before(100.5).empty());                      // a frame at a grid time belongs to that step
  EXPECT_EQ(s.before(100.53), std::vector<double>{100.5});
  EXPECT_EQ(s.before(101.3), (std::vector<double>{100.75, 101.0, 101.25}));  // a gap: steps on the old frame
  EXPECT_TRUE(s.before(50.01).empty());  // the clock jumped back: restart at the next grid time
  EXPECT_EQ(s.before(50.3), std::vector<double>{50.25});
  EXPECT_EQ(s.finish(), std::optional<double>(50.5));
  StepSchedule none(4.0);
  EXPECT_FALSE(none.finish().has_value());
  StepSchedule three(3.0);  // periods that are not exact in binary: grid indices, no drift
  three.before(0.0);
  const std::vector<double> steps = three.before(1000.01);
  ASSERT_EQ(steps.size(), 3001u);
  EXPECT_NEAR(steps.back(), 1000.0, 1e-9);
  EXPECT_THROW(StepSchedule(0.0), std::invalid_argument);
}

TEST(PolicyRunner, FeedsTheNewestFrameOnceAndSkipsDuplicates) {
  auto policy = gnm();
  PolicyRunner runner(policy.get());
  int decodes = 0;
  RunnerStep s = runner.step(10.0);
  EXPECT_FALSE(s.step.produced);
  EXPECT_NE(s.step.reason.find("no camera frame yet"), std::string::npos) << s.step.reason;
  // Three frames between two steps: only the newest is decoded and fed.
  for (double t : {10.03, 10.13, 10.23}) runner.offer(frame(t, &decodes));
  s = runner.step(10.25);
  EXPECT_EQ(decodes, 1);
  EXPECT_EQ(s.frames_fed, 1);
  EXPECT_EQ(s.step.stamp, 10.23);
  EXPECT_EQ(s.frame_id, "camera_optical");
  EXPECT_FALSE(s.newest_rgb.empty());
  // No new frame: nothing decoded, the policy says so.
  s = runner.step(10.5);
  EXPECT_EQ(decodes, 1);
  EXPECT_NE(s.step.reason.find("no new camera frame"), std::string::npos) << s.step.reason;
  // The same frame again (same stamp), and an older one: skipped, not decoded.
  runner.offer(frame(10.23, &decodes));
  s = runner.step(10.75);
  EXPECT_EQ(s.skipped, 1);
  runner.offer(frame(10.1, &decodes));
  s = runner.step(11.0);
  EXPECT_EQ(s.skipped, 1);
  EXPECT_EQ(decodes, 1);
  EXPECT_EQ(runner.skipped(), 2u);
  // Until the context (6 frames 0.25 s apart) is full, no prediction; then one per step with a new frame.
  double t = 11.0;
  int produced = 0;
  for (int i = 0; i < 8; ++i) {
    t += 0.25;
    runner.offer(frame(t - 0.02, &decodes));
    s = runner.step(t);
    produced += s.step.produced ? 1 : 0;
  }
  EXPECT_GE(produced, 2);
  EXPECT_TRUE(s.step.produced) << s.step.reason;
  EXPECT_EQ(s.step.waypoints.size(), 5u);
  EXPECT_EQ(runner.framesOffered(), 3u + 2u + 8u);
}

TEST(PolicyRunner, ALateOrMissedStepKeepsTheContextSpacing) {
  auto policy = gnm();
  PolicyRunner runner(policy.get(), 0.25);  // as policy_node and uni_predict make it: with the step period
  int decodes = 0;
  runner.offer(frame(20.23, &decodes));
  RunnerStep s = runner.step(20.25);
  EXPECT_EQ(s.frames_fed, 1);
  // The step of 20.5 runs late (a loaded machine): frames captured after 20.5 wait for the next step, so the frame
  // fed is the one of its grid time, 0.25 s after the previous one, as the context's slots expect.
  for (double t : {20.33, 20.43, 20.53, 20.63}) runner.offer(frame(t, &decodes));
  s = runner.step(20.5);
  EXPECT_EQ(s.frames_fed, 1);
  EXPECT_DOUBLE_EQ(s.step.stamp, 20.43);
  // The steps of 20.75 and 21.0 were missed: the step of 21.25 feeds the newest frame at or before each grid time.
  for (double t : {20.73, 20.83, 20.93, 21.03, 21.13, 21.23}) runner.offer(frame(t, &decodes));
  s = runner.step(21.25);
  EXPECT_EQ(s.frames_fed, 3);  // 20.73, 20.93, 21.23
  EXPECT_DOUBLE_EQ(s.step.stamp, 21.23);
  EXPECT_EQ(decodes, 5);
  // Frames stamped after the step time only (a clock ahead of the step clock): the newest, rather than none.
  runner.offer(frame(22.0, &decodes));
  s = runner.step(21.5);
  EXPECT_EQ(s.frames_fed, 1);
  EXPECT_DOUBLE_EQ(s.step.stamp, 22.0);
  // Without a period: the newest frame only (the rule before; a missed step leaves a hole in the context).
  auto other = gnm();
  PolicyRunner newest(other.get());
  newest.offer(frame(20.23, &decodes));
  newest.step(20.25);
  for (double t : {20.73, 20.93, 21.23}) newest.offer(frame(t, &decodes));
  EXPECT_EQ(newest.step(21.25).frames_fed, 1);
}

TEST(PolicyRunner, UndecodableFramesAndClockJumps) {
  auto policy = gnm();
  PolicyRunner runner(policy.get());
  int decodes = 0;
  double t = 20.0;
  for (int i = 0; i < 8; ++i) {
    t += 0.25;
    runner.offer(frame(t - 0.02, &decodes));
    runner.step(t);
  }
  runner.offer(frame(t + 0.23, &decodes, /*good=*/false));
  RunnerStep s = runner.step(t + 0.25);
  EXPECT_EQ(s.undecodable, 1);
  EXPECT_FALSE(s.step.produced);
  EXPECT_EQ(s.step.reason, "not a JPEG");  // the decode error, when it made no prediction
  EXPECT_EQ(runner.undecodable(), 1u);
  // The clock jumps back (a bag played in a loop): context and caches cleared, filling again.
  runner.offer(frame(5.23, &decodes));
  s = runner.step(5.25);
  EXPECT_TRUE(s.clock_jumped);
  EXPECT_DOUBLE_EQ(s.jumped_from, t + 0.25);
  EXPECT_EQ(s.frames_fed, 1);  // older than the last frame fed before the jump, but fed: the clock restarted
  EXPECT_FALSE(s.step.produced);
  EXPECT_NE(s.step.reason.find("context not full"), std::string::npos) << s.step.reason;
}

TEST(PolicyRunner, CameraRateModeFeedsEveryFrame) {
  auto policy = gnm(ContextMode::kCameraRate);
  PolicyRunner runner(policy.get());
  int decodes = 0;
  for (double t : {30.03, 30.06, 30.1, 30.13}) runner.offer(frame(t, &decodes));
  const RunnerStep s = runner.step(30.25);
  EXPECT_EQ(decodes, 4);
  EXPECT_EQ(s.frames_fed, 4);
  EXPECT_EQ(s.step.stamp, 30.13);
}

// --- uni_predict's library on a bag whose camera looks to the left of the base (tf) ----------------------------------

std::string tempDir() {
  const std::string d = ::testing::TempDir() + "/policy_runner_" + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}

void writeBag(const std::string& path, double camera_yaw) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  tf2_msgs::TFMessage tf;
  geometry_msgs::TransformStamped t;
  t.header.stamp = ros::Time(100.0);
  t.header.frame_id = "base_link";
  t.child_frame_id = "cam_optical";
  t.transform.translation.x = 0.4;
  t.transform.translation.y = 0.1;
  t.transform.translation.z = 0.8;
  // base_from_optical: the forward optical frame (-0.5, 0.5, -0.5, 0.5) turned by camera_yaw about z.
  const double cz = std::cos(camera_yaw / 2), sz = std::sin(camera_yaw / 2);
  const double ax = -0.5, ay = 0.5, az = -0.5, aw = 0.5;
  t.transform.rotation.x = cz * ax - sz * ay;
  t.transform.rotation.y = cz * ay + sz * ax;
  t.transform.rotation.z = cz * az + sz * aw;
  t.transform.rotation.w = cz * aw - sz * az;
  tf.transforms.push_back(t);
  bag.write("/tf_static", ros::Time(100.0), tf);
  for (int i = 0; i < 40; ++i) {
    sensor_msgs::CompressedImage m;
    m.header.stamp = ros::Time(100.03 + 0.1 * i);
    m.header.frame_id = "cam_optical";
    m.format = "jpeg";
    cv::imencode(".jpg", noise(i), m.data);
    bag.write("/camera/image_raw/compressed", m.header.stamp, m);
  }
}

std::vector<Waypoints> readWaypoints(const std::string& bag_path) {
  rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
  std::vector<Waypoints> out;
  for (const rosbag::MessageInstance& m : rosbag::View(bag))
    if (auto w = m.instantiate<Waypoints>()) out.push_back(*w);
  return out;
}

TEST(RunPrediction, AppliesTheCameraMountFromTheBagsTf) {
  const std::string dir = tempDir();
  const double yaw = 0.6;
  writeBag(dir + "/in.bag", yaw);
  cv::imwrite(dir + "/goal.png", noise(999));
  PredictOptions o;
  o.input = dir + "/in.bag";
  o.model = modelFile("gnm_random.pt");
  o.goal_image = dir + "/goal.png";
  o.threads = 1;
  o.out = dir + "/tf";
  PredictResult with_tf, fixed;
  JobStatus s = runPrediction(o, &with_tf);
  ASSERT_TRUE(s) << s.message;
  EXPECT_NE(with_tf.mount.find("tf base_link <- cam_optical"), std::string::npos) << with_tf.mount;
  EXPECT_GE(with_tf.produced, 5u);
  EXPECT_EQ(with_tf.steps, 16u);  // grid times 100.25 .. 103.75 before the frames, 104.0 after the last one
  o.out = dir + "/fixed";
  o.camera_x = 0.4;
  o.camera_y = 0.1;
  o.camera_yaw = 0.0;  // the same camera, told it looks straight ahead
  s = runPrediction(o, &fixed);
  ASSERT_TRUE(s) << s.message;
  EXPECT_EQ(fixed.mount, "options (--camera-x/-y/-yaw)");
  const std::vector<Waypoints> a = readWaypoints(with_tf.bag_path), b = readWaypoints(fixed.bag_path);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  const double c = std::cos(yaw), sn = std::sin(yaw);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].header.stamp, b[i].header.stamp);
    ASSERT_EQ(a[i].poses.size(), b[i].poses.size());
    for (size_t k = 0; k < a[i].poses.size(); ++k) {
      // b is relative to the camera position without rotation: a = mount + R(yaw) (b - mount).
      const double bx = b[i].poses[k].position.x - 0.4, by = b[i].poses[k].position.y - 0.1;
      EXPECT_NEAR(a[i].poses[k].position.x, 0.4 + c * bx - sn * by, 1e-9);
      EXPECT_NEAR(a[i].poses[k].position.y, 0.1 + sn * bx + c * by, 1e-9);
      const double ya = 2 * std::atan2(a[i].poses[k].orientation.z, a[i].poses[k].orientation.w);
      const double yb = 2 * std::atan2(b[i].poses[k].orientation.z, b[i].poses[k].orientation.w);
      EXPECT_NEAR(std::remainder(ya - yb - yaw, 2 * M_PI), 0.0, 1e-9);
    }
  }
  // A bad input is a bad input, and leaves nothing.
  o.input = dir + "/missing.bag";
  o.out = dir + "/missing";
  s = runPrediction(o, &fixed);
  EXPECT_EQ(s.kind, JobStatus::Kind::kBadInput);
  EXPECT_EQ(s.exitCode(), 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/missing.csv.partial"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/missing.csv"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
