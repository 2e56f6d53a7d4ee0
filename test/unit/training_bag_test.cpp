// Trajectory files, the recovery output, the base frame, stamp matching (uni_nav_trajectory_io) and the library
// behind mcap_to_bag (uni_nav_bag): plain conversion and training bags, on a tiny uni_synth recording read back
// with librosbag.
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <std_msgs/String.h>
#include <sys/stat.h>
#include <tf2_msgs/TFMessage.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "uni_nav/ros/mcap_to_bag.h"
#include "uni_nav/ros/training_bag.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/trajectory/recovery_output.h"
#include "uni_nav/trajectory/tum.h"

using namespace uni_nav;
using namespace uni_nav::trajectory;

namespace {

std::string tempDir() {
  static std::string dir;
  if (dir.empty()) {
    char tmpl[] = "/tmp/training_bag_test_XXXXXX";
    dir = ::mkdtemp(tmpl);
  }
  return dir;
}

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
}

bool exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

StampedPose pose(uint64_t t, double x, double y, double z, double yaw_deg = 0.0) {
  StampedPose p;
  p.stamp_ns = t;
  p.position = Eigen::Vector3d(x, y, z);
  p.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  return p;
}

}  // namespace

TEST(Tum, StampsParseExactly) {
  uint64_t ns = 0;
  ASSERT_TRUE(parseStampNs("123456.033333333", &ns));
  EXPECT_EQ(ns, 123456033333333ull);
  ASSERT_TRUE(parseStampNs("123456.5", &ns));
  EXPECT_EQ(ns, 123456500000000ull);
  ASSERT_TRUE(parseStampNs("7", &ns));
  EXPECT_EQ(ns, 7000000000ull);
  for (const char* bad : {"", "-1.0", "1e5", "1.", ".5", "1.0000000001", "12a", "1.2.3", "+1"})
    EXPECT_FALSE(parseStampNs(bad, &ns)) << bad;
  EXPECT_EQ(formatStamp(123456033333333ull), "123456.033333333");
  EXPECT_EQ(formatStamp(5), "0.000000005");
}

TEST(Tum, ParsesAndNamesTheLineOfAnError) {
  TumTrajectory t;
  ASSERT_TRUE(parseTum("# a comment\n\n1.0 0 0 0 0 0 0 1\n1.5 1 2 3 0 0 0 2\n", "x.tum", &t).isOk());
  ASSERT_EQ(t.poses.size(), 2u);
  EXPECT_EQ(t.comments, std::vector<std::string>{"a comment"});
  EXPECT_NEAR(t.poses[1].orientation.norm(), 1.0, 1e-12);  // normalised
  EXPECT_EQ(t.poses[1].position, Eigen::Vector3d(1, 2, 3));
  const std::pair<const char*, const char*> cases[] = {
      {"1.0 0 0 0 0 0 0\n", "x.tum:1: expected 8 fields"},
      {"1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n", "x.tum:2: time 0.5 is not after"},
      {"1.0 0 0 nan 0 0 0 1\n", "x.tum:1: field 4 'nan'"},
      {"abc 0 0 0 0 0 0 1\n", "x.tum:1: time 'abc'"},
      {"1.0 0 0 0 0 0 0 0\n", "x.tum:1: quaternion norm"},
  };
  for (const auto& c : cases) {
    const Status s = parseTum(c.first, "x.tum", &t);
    EXPECT_EQ(s.code, StatusCode::kInvalidRecord) << c.first;
    EXPECT_NE(s.message.find(c.second), std::string::npos) << s.message;
  }
  EXPECT_EQ(readTum(tempDir() + "/missing.tum", &t).code, StatusCode::kIoError);
}

TEST(Tum, WritesWhatItReads) {
  TumTrajectory t;
  t.comments = {"tool test", "segment 3"};
  t.poses = {pose(123456000000000ull, 1.25, -2.5, 0.4, 30), pose(123456250000000ull, 1.5, -2.25, 0.41, -170)};
  const std::string path = tempDir() + "/round.tum";
  ASSERT_TRUE(writeTum(path, t).isOk());
  EXPECT_FALSE(exists(path + ".partial"));
  TumTrajectory back;
  ASSERT_TRUE(readTum(path, &back).isOk());
  EXPECT_EQ(back.comments, t.comments);
  ASSERT_EQ(back.poses.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.poses[i].stamp_ns, t.poses[i].stamp_ns);
    EXPECT_LT((back.poses[i].position - t.poses[i].position).norm(), 1e-9);
    EXPECT_LT(back.poses[i].orientation.angularDistance(t.poses[i].orientation), 1e-8);
  }
  EXPECT_EQ(writeTum("/nonexistent-dir/x.tum", t).code, StatusCode::kIoError);
}

TEST(Tum, InterpolatesLinearlyAndBySlerp) {
  const std::vector<StampedPose> poses = {pose(1000, 0, 0, 0, 170), pose(2000, 2, 4, 0, -170),
                                          pose(10000, 3, 4, 0, -170)};
  auto at = [&](uint64_t t, uint64_t gap = 1500) { return interpolatePose(poses, t, gap); };
  ASSERT_TRUE(at(1000));
  EXPECT_LT((at(1000)->translation() - Eigen::Vector3d(0, 0, 0)).norm(), 1e-12);
  const auto mid = at(1250);
  ASSERT_TRUE(mid);
  EXPECT_LT((mid->translation() - Eigen::Vector3d(0.5, 1, 0)).norm(), 1e-12);
  // 170 -> -170 the short way (through 180), a quarter of the way: 175 degrees.
  const Eigen::Vector3d x = mid->linear().col(0);
  EXPECT_NEAR(std::atan2(x.y(), x.x()) * 180 / M_PI, 175.0, 1e-9);
  EXPECT_FALSE(at(999));
  EXPECT_FALSE(at(10001));
  EXPECT_FALSE(at(5000));         // between samples 8 us apart: a gap
  EXPECT_TRUE(at(5000, 10000));   // not with a larger max gap
  EXPECT_TRUE(at(10000));         // a sample itself is never in a gap

  const std::vector<PoseRun> runs = splitAtGaps(poses, 1500);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].first, 0u);
  EXPECT_EQ(runs[0].last, 1u);
  EXPECT_EQ(runs[1].first, 2u);
  EXPECT_EQ(runs[1].last, 2u);
  EXPECT_EQ(splitAtGaps(poses, 100000).size(), 1u);
  EXPECT_TRUE(splitAtGaps({}, 1).empty());
}

TEST(BaseFrame, IsOnTheGroundBelowTheCameraFacingItsHeading) {
  // Camera body: yaw 30 degrees, pitched 8 degrees down, rolled 2 degrees, at (1, 2, 0.43).
  const double yaw = 30 * M_PI / 180, pitch = 8 * M_PI / 180, roll = 2 * M_PI / 180;
  Eigen::Isometry3d world_from_body = Eigen::Isometry3d::Identity();
  world_from_body.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  world_from_body.translation() = Eigen::Vector3d(1, 2, 0.43);
  Eigen::Matrix3d body_from_optical;  // optical z = body x, optical x = -body y, optical y = -body z
  body_from_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d world_from_optical = world_from_body;
  world_from_optical.linear() = world_from_body.linear() * body_from_optical;

  EXPECT_LT((bodyFromOptical(world_from_optical).matrix() - world_from_body.matrix()).norm(), 1e-12);
  const BasePose b = basePose(world_from_optical, 0.40);
  EXPECT_NEAR(b.yaw, yaw, 1e-12);
  EXPECT_LT((b.world_from_base.translation() - Eigen::Vector3d(1, 2, 0.03)).norm(), 1e-12);
  EXPECT_LT((b.world_from_base.linear() - Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix()).norm(),
            1e-12);
  EXPECT_LT((b.base_from_body.translation() - Eigen::Vector3d(0, 0, 0.40)).norm(), 1e-12);
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix();
  EXPECT_LT((b.base_from_body.linear() - expected).norm(), 1e-12);
  EXPECT_LT(((b.world_from_base * b.base_from_body).matrix() - world_from_body.matrix()).norm(), 1e-12);
}

TEST(StampMatcher, FindsTrajectoryStampsWithoutAnImage) {
  StampMatcher m({100, 200, 333, 1000}, 5);
  for (uint64_t t : {90, 102, 150, 198, 330, 400, 995}) m.addImage(t);
  EXPECT_EQ(m.unmatched(), 0u);
  StampMatcher n({100, 200, 250, 1000}, 5);
  for (uint64_t t : {100, 200, 300}) n.addImage(t);
  EXPECT_EQ(n.unmatched(), 2u);
  EXPECT_EQ(n.unmatchedStamps(10), (std::vector<uint64_t>{250, 1000}));
  EXPECT_EQ(n.unmatchedStamps(1), (std::vector<uint64_t>{250}));
}

TEST(RecoveryOutput, ReadsAPrefixAndAPlainTum) {
  const std::string d = tempDir() + "/prefix";
  ::mkdir(d.c_str(), 0777);
  writeFile(d + "/rec.seg2.tum", "# seg 2\n1.0 0 0 0 0 0 0 1\n1.25 0.3 0 0 0 0 0 1\n");
  writeFile(d + "/rec.report.json", R"({"format": "uni_recover report 1", "recording": "rec.mcap", "backend": "da3",
    "segments": [
      {"index": 0, "accepted": false, "reason": "too_short: 3 frames", "t_start": 0.5, "t_end": 0.9},
      {"index": 2, "accepted": true, "reason": "", "t_start": 1.0, "t_end": 1.25, "file": "elsewhere/rec.seg2.tum"}]})");
  RecoveryOutput r;
  Status s = loadRecoveryOutput(d + "/rec", &r);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_TRUE(r.from_report);
  EXPECT_EQ(r.backend, "da3");
  ASSERT_EQ(r.segments.size(), 2u);
  EXPECT_EQ(r.acceptedCount(), 1u);
  EXPECT_FALSE(r.segments[0].accepted);
  EXPECT_EQ(r.segments[0].reason_code, "too_short");
  EXPECT_EQ(r.segments[1].index, 2);
  EXPECT_EQ(r.segments[1].file, d + "/rec.seg2.tum");  // found beside the report by its name
  EXPECT_EQ(r.segments[1].trajectory.poses.size(), 2u);
  EXPECT_EQ(r.rejectedSummary(), "1 rejected: #0 too_short: 3 frames");

  RecoveryOutput plain;
  ASSERT_TRUE(loadRecoveryOutput(d + "/rec.seg2.tum", &plain).isOk());
  EXPECT_FALSE(plain.from_report);
  ASSERT_EQ(plain.segments.size(), 1u);
  EXPECT_TRUE(plain.segments[0].accepted);
  EXPECT_DOUBLE_EQ(plain.segments[0].t_end, 1.25);

  // Errors name the file.
  EXPECT_EQ(loadRecoveryOutput(d + "/nothing", &r).code, StatusCode::kIoError);
  writeFile(d + "/bad.report.json", "{\"format\": \"something else\", \"segments\": []}");
  s = loadRecoveryOutput(d + "/bad", &r);
  EXPECT_NE(s.message.find("bad.report.json: \"format\""), std::string::npos) << s.message;
  writeFile(d + "/missing.report.json",
            R"({"format": "uni_recover report 1", "segments": [{"index": 1, "accepted": true}]})");
  s = loadRecoveryOutput(d + "/missing", &r);
  EXPECT_EQ(s.code, StatusCode::kIoError);
  EXPECT_NE(s.message.find("missing.seg1.tum"), std::string::npos) << s.message;
  writeFile(d + "/twice.report.json", R"({"format": "uni_recover report 1", "segments": [
    {"index": 1, "accepted": false}, {"index": 1, "accepted": false}]})");
  EXPECT_NE(loadRecoveryOutput(d + "/twice", &r).message.find("appears twice"), std::string::npos);
  writeFile(d + "/empty.tum", "# nothing\n");
  EXPECT_NE(loadRecoveryOutput(d + "/empty.tum", &r).message.find("no pose"), std::string::npos);
}

TEST(Options, ListEveryProblem) {
  McapToBagOptions m;
  m.chunk_size = 0;
  m.start = 5;
  m.end = 5;
  EXPECT_EQ(m.validate().size(), 4u);  // input, output, chunk size, range
  TrainingBagOptions t;
  t.profile = "none";
  t.camera_height = 0;
  t.stamp_tolerance = -1;
  t.max_gap = 0;
  t.outing = "a/b";
  EXPECT_EQ(t.validate().size(), 8u);
  t = TrainingBagOptions();
  t.recording = "r.mcap";
  t.trajectory = "r.tum";
  t.out_dir = "out";
  EXPECT_TRUE(t.validate().empty());
  EXPECT_EQ(writeTrainingBags(TrainingBagOptions()).failure, ConversionFailure::kUsage);
  EXPECT_EQ(exitCode(ConversionFailure::kUsage), 64);
  EXPECT_EQ(exitCode(ConversionFailure::kInput), 2);
  EXPECT_EQ(exitCode(ConversionFailure::kOutput), 1);
  uint64_t ns = 0;
  EXPECT_TRUE(parseTimeArgument("1.5", &ns));
  EXPECT_EQ(ns, 1500000000ull);
  EXPECT_TRUE(parseTimeArgument("42ns", &ns));
  EXPECT_EQ(ns, 42ull);
  EXPECT_FALSE(parseTimeArgument("-1", &ns));
  EXPECT_FALSE(parseTimeArgument("x", &ns));
}

// --- The bag writers on a tiny recording ----------------------------------------------------------------------------

class TinyRecording : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    synth::SynthOptions o;
    o.out_path = tempDir() + "/tiny.mcap";
    o.duration_s = 3.0;
    o.width = 160;
    o.height = 90;
    o.fps = 10;
    o.render_scale = 1.0;
    ASSERT_TRUE(synth::writeRecording(o).isOk());
    TumTrajectory gt;
    ASSERT_TRUE(readTum(tempDir() + "/tiny.tum", &gt).isOk());
    ASSERT_EQ(gt.poses.size(), 30u);
    // A recovery output cut from the ground truth: segment 0 (frames 0-9) rejected, segment 1 (frames 12-29,
    // every other frame, as a 5 Hz recovery would) accepted.
    TumTrajectory seg1;
    for (size_t i = 12; i < 30; i += 2) seg1.poses.push_back(gt.poses[i]);
    ASSERT_TRUE(writeTum(tempDir() + "/rec.seg1.tum", seg1).isOk());
    writeFile(tempDir() + "/rec.report.json",
              "{\"format\": \"uni_recover report 1\", \"recording\": \"tiny.mcap\", \"backend\": \"test\", "
              "\"segments\": [{\"index\": 0, \"accepted\": false, \"reason\": \"no_metric_support: test\", "
              "\"t_start\": " + formatStamp(gt.poses[0].stamp_ns) + ", \"t_end\": " + formatStamp(gt.poses[9].stamp_ns) +
              "}, {\"index\": 1, \"accepted\": true, \"t_start\": " + formatStamp(seg1.poses.front().stamp_ns) +
              ", \"t_end\": " + formatStamp(seg1.poses.back().stamp_ns) + ", \"file\": \"rec.seg1.tum\"}]}");
    gt_ = new TumTrajectory(gt);
  }
  static TumTrajectory* gt_;
};
TumTrajectory* TinyRecording::gt_ = nullptr;

TEST_F(TinyRecording, PlainConversionThroughTheLibrary) {
  McapToBagOptions o;
  o.input = tempDir() + "/tiny.mcap";
  o.output = tempDir() + "/tiny.bag";
  o.quiet = true;
  o.topics = {"/camera/rgb/compressed", "/arkit/pose"};
  const McapToBagResult r = convertMcapToBag(o);
  ASSERT_EQ(r.failure, ConversionFailure::kNone) << r.error;
  EXPECT_NE(r.summary.find("messages on"), std::string::npos);
  rosbag::Bag bag(o.output);
  rosbag::View images(bag, rosbag::TopicQuery("/camera/rgb/image_raw/compressed"));
  EXPECT_EQ(images.size(), 30u);
  rosbag::View odom(bag, rosbag::TopicQuery("/vio/odom"));
  EXPECT_EQ(odom.size(), 30u);
  EXPECT_FALSE(exists(o.output + ".partial"));

  o.input = tempDir() + "/missing.mcap";
  EXPECT_EQ(convertMcapToBag(o).failure, ConversionFailure::kInput);
  o.input = tempDir() + "/tiny.mcap";
  o.output = "/nonexistent-dir/x.bag";
  EXPECT_EQ(convertMcapToBag(o).failure, ConversionFailure::kOutput);
}

TEST_F(TinyRecording, TrainingBagHoldsTheAcceptedSegmentOnly) {
  TrainingBagOptions o;
  o.recording = tempDir() + "/tiny.mcap";
  o.trajectory = tempDir() + "/rec";
  o.out_dir = tempDir() + "/bags";
  o.quiet = true;
  const TrainingBagResult r = writeTrainingBags(o);
  ASSERT_EQ(r.failure, ConversionFailure::kNone) << r.error;
  ASSERT_EQ(r.bags.size(), 1u);
  EXPECT_EQ(r.bags[0].name, "tiny_seg1");
  EXPECT_EQ(r.images_total, 30u);
  EXPECT_EQ(r.images_kept, 17u);  // frames 12..28 (the trajectory ends at frame 28)
  EXPECT_EQ(r.left_out.at("rejected_segment"), 10u);
  EXPECT_EQ(r.left_out.at("outside_trajectory"), 3u);  // frames 10, 11 and 29
  EXPECT_TRUE(exists(r.summary_json_path));

  rosbag::Bag bag(r.bags[0].path);
  std::map<uint64_t, nav_msgs::Odometry> odom;
  std::set<uint64_t> images;
  size_t infos = 0, statics = 0, tfs = 0;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    const uint64_t t = m.getTime().toNSec();
    if (m.getTopic() == "/odom") {
      auto o_msg = m.instantiate<nav_msgs::Odometry>();
      ASSERT_TRUE(o_msg);
      EXPECT_EQ(o_msg->header.stamp.toNSec(), t);
      EXPECT_EQ(o_msg->header.frame_id, "odom");
      EXPECT_EQ(o_msg->child_frame_id, "base_link");
      EXPECT_TRUE(odom.emplace(t, *o_msg).second) << "two Odometry at " << t;
    } else if (m.getTopic() == "/camera/rgb/image_raw/compressed") {
      auto img = m.instantiate<sensor_msgs::CompressedImage>();
      ASSERT_TRUE(img);
      EXPECT_EQ(img->header.stamp.toNSec(), t);
      images.insert(t);
    } else if (m.getTopic() == "/uni_nav/training_bag") {
      ++infos;
      auto s = m.instantiate<std_msgs::String>();
      EXPECT_NE(s->data.find("\"outing\":\"tiny\""), std::string::npos) << s->data;
    } else if (m.getTopic() == "/tf_static") {
      ++statics;
    } else if (m.getTopic() == "/tf") {
      auto tf = m.instantiate<tf2_msgs::TFMessage>();
      ASSERT_EQ(tf->transforms.size(), 2u);
      EXPECT_NEAR(tf->transforms[1].transform.translation.z, 0.40, 1e-12);
      ++tfs;
    }
  }
  EXPECT_EQ(infos, 1u);
  EXPECT_EQ(statics, 1u);
  EXPECT_EQ(tfs, images.size());
  ASSERT_EQ(images.size(), 17u);
  // Every image has its Odometry; it equals the ground truth (the trajectory had every other frame: the frames
  // between are interpolated, exact for the position to the walk's curvature over 0.2 s).
  for (size_t i = 12; i <= 28; ++i) {
    const StampedPose& g = gt_->poses[i];
    ASSERT_TRUE(images.count(g.stamp_ns)) << i;
    ASSERT_TRUE(odom.count(g.stamp_ns)) << i;
    const auto& p = odom.at(g.stamp_ns).pose.pose;
    Eigen::Isometry3d opt = Eigen::Isometry3d::Identity();
    opt.linear() = g.orientation.toRotationMatrix();
    opt.translation() = g.position;
    const BasePose want = basePose(opt, 0.40);
    const double tol = i % 2 == 0 ? 1e-9 : 5e-3;
    EXPECT_NEAR(p.position.x, want.world_from_base.translation().x(), tol) << i;
    EXPECT_NEAR(p.position.y, want.world_from_base.translation().y(), tol) << i;
    EXPECT_NEAR(p.position.z, want.world_from_base.translation().z(), tol) << i;
    const double yaw = 2 * std::atan2(p.orientation.z, p.orientation.w);
    EXPECT_NEAR(std::remainder(yaw - want.yaw, 2 * M_PI), 0.0, i % 2 == 0 ? 1e-9 : 5e-3) << i;
  }
  EXPECT_EQ(odom.size(), images.size());
}

TEST_F(TinyRecording, BadInputLeavesNothing) {
  TrainingBagOptions o;
  o.recording = tempDir() + "/tiny.mcap";
  o.quiet = true;
  // No accepted segment.
  writeFile(tempDir() + "/none.report.json",
            R"({"format": "uni_recover report 1", "segments": [{"index": 0, "accepted": false, "reason": "too_short: x"}]})");
  o.trajectory = tempDir() + "/none";
  o.out_dir = tempDir() + "/none_out";
  TrainingBagResult r = writeTrainingBags(o);
  EXPECT_EQ(r.failure, ConversionFailure::kInput);
  EXPECT_NE(r.error.find("no accepted segment"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("too_short"), std::string::npos) << r.error;
  EXPECT_FALSE(exists(o.out_dir));
  // Stamps of another recording (shifted by half a frame, inside the recording's span).
  TumTrajectory shifted = *gt_;
  shifted.poses.pop_back();
  for (auto& p : shifted.poses) p.stamp_ns += 50000000ull;
  ASSERT_TRUE(writeTum(tempDir() + "/shifted.tum", shifted).isOk());
  o.trajectory = tempDir() + "/shifted.tum";
  o.out_dir = tempDir() + "/shifted_out";
  r = writeTrainingBags(o);
  EXPECT_EQ(r.failure, ConversionFailure::kInput);
  EXPECT_NE(r.error.find("match no image"), std::string::npos) << r.error;
  EXPECT_FALSE(exists(o.out_dir));  // made by the call, removed again
  // A trajectory outside the recording's span.
  for (auto& p : shifted.poses) p.stamp_ns += 100000000000ull;
  ASSERT_TRUE(writeTum(tempDir() + "/later.tum", shifted).isOk());
  o.trajectory = tempDir() + "/later.tum";
  r = writeTrainingBags(o);
  EXPECT_EQ(r.failure, ConversionFailure::kInput);
  EXPECT_NE(r.error.find("not this recording's trajectory"), std::string::npos) << r.error;
  // Unwritable output.
  o.trajectory = tempDir() + "/tiny.tum";
  o.out_dir = "/proc/no_such_place/out";
  r = writeTrainingBags(o);
  EXPECT_EQ(r.failure, ConversionFailure::kOutput);
  EXPECT_NE(r.error.find("/proc/no_such_place"), std::string::npos) << r.error;
}
