// makeTopomap (uni_nav/ros/topomap_maker.h), uni_topomap's work, on bags written here with librosbag: nodes every
// metre of odometry, the map's files, the summary, and the errors (metres without poses, an existing map, an output
// that cannot be created, bad options) with their kinds and exit codes. test/check_uni_topomap.py runs the tool end to
// end on synthetic recordings and more bags.
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CompressedImage.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "uni_nav/ros/topomap_maker.h"

namespace uni_nav {
namespace {

namespace fs = std::filesystem;

std::string tempDir() {
  const std::string d = ::testing::TempDir() + "/topomap_maker_" + std::to_string(::getpid());
  fs::create_directories(d);
  return d;
}

/// 10 s at 5 Hz of 32x24 PNGs; with odometry, driving along x at 0.5 m/s.
std::string writeBag(const std::string& path, bool odometry) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  for (int i = 0; i <= 50; ++i) {
    const double t = 10.0 + 0.2 * i;
    sensor_msgs::CompressedImage m;
    m.header.stamp = ros::Time(t);
    m.header.frame_id = "camera";
    m.format = "png";
    cv::imencode(".png", cv::Mat(24, 32, CV_8UC3, cv::Scalar(i, 2 * i, 100)), m.data);
    bag.write("/camera/image/compressed", ros::Time(t), m);
    if (!odometry) continue;
    nav_msgs::Odometry o;
    o.header.stamp = ros::Time(t);
    o.header.frame_id = "odom";
    o.child_frame_id = "base_link";
    o.pose.pose.position.x = 0.5 * (t - 10.0);
    o.pose.pose.orientation.w = 1.0;
    bag.write("/odom", ros::Time(t), o);
  }
  return path;
}

TEST(TopomapMaker, NodesEveryMetreOfOdometry) {
  const std::string dir = tempDir();
  TopomapJobOptions o;
  o.input = writeBag(dir + "/drive.bag", true);
  o.out = dir + "/map";
  o.spacing_m = 1.0;
  o.smooth = 0.0;
  TopomapJobResult r;
  std::vector<std::string> progress;
  const JobStatus s = makeTopomap(o, &r, [&](const std::string& l) { progress.push_back(l); });
  ASSERT_TRUE(s) << s.message;
  EXPECT_EQ(r.pose_type, "odometry");
  EXPECT_EQ(r.pose_topic, "/odom");
  EXPECT_EQ(r.pose_count, 51u);
  EXPECT_EQ(r.nodes, 6u);  // 0, 1, ... 5 m
  EXPECT_NEAR(r.stats.path_length_m, 5.0, 1e-6);
  EXPECT_EQ(r.source_width, 32);
  EXPECT_FALSE(fs::exists(dir + "/map.partial"));
  const YAML::Node y = YAML::LoadFile(dir + "/map/topomap.yaml");
  ASSERT_EQ(y["nodes"].size(), 6u);
  EXPECT_EQ(y["source_type"].as<std::string>(), "bag");
  EXPECT_EQ(y["pose_source"]["type"].as<std::string>(), "odometry");
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(y["nodes"][i]["x"].as<double>(), 1.0 * i, 1e-3);
    const cv::Mat png = cv::imread(dir + "/map/" + std::to_string(i) + ".png");
    ASSERT_FALSE(png.empty());
    EXPECT_EQ(png.at<cv::Vec3b>(0, 0)[2], 100);  // red (BGR in OpenCV)
  }
  const std::string summary = r.summary(o.input);
  EXPECT_NE(summary.find("6 nodes every 1 m from 51 frames of /camera/image/compressed"), std::string::npos) << summary;
  EXPECT_NE(summary.find("path length 5.00 m (poses: odometry /odom, 51)"), std::string::npos) << summary;
  // An existing map is refused without force, replaced with it.
  JobStatus again = makeTopomap(o, &r);
  EXPECT_EQ(again.kind, JobStatus::Kind::kBadInput);
  EXPECT_NE(again.message.find("exists and is not empty"), std::string::npos) << again.message;
  o.force = true;
  o.spacing_m.reset();
  o.spacing_s = 2.0;
  again = makeTopomap(o, &r);
  ASSERT_TRUE(again) << again.message;
  EXPECT_EQ(r.nodes, 6u);  // 10, 12, ... 20 s
  EXPECT_EQ(YAML::LoadFile(dir + "/map/topomap.yaml")["spacing"]["mode"].as<std::string>(), "seconds");
  fs::remove_all(dir);
}

TEST(TopomapMaker, ErrorsAndTheirKinds) {
  const std::string dir = tempDir();
  TopomapJobOptions o;
  o.input = writeBag(dir + "/still.bag", false);
  o.out = dir + "/map";
  o.spacing_m = 1.0;
  TopomapJobResult r;
  JobStatus s = makeTopomap(o, &r);
  EXPECT_EQ(s.exitCode(), 2);
  EXPECT_NE(s.message.find("--spacing-m needs poses"), std::string::npos) << s.message;
  EXPECT_FALSE(fs::exists(dir + "/map"));
  EXPECT_FALSE(fs::exists(dir + "/map.partial"));
  // An output that cannot be created: a failure (exit 1), not bad input.
  std::ofstream(dir + "/a_file") << "x";
  o.spacing_m.reset();
  o.spacing_s = 1.0;
  o.out = dir + "/a_file/map";
  s = makeTopomap(o, &r);
  EXPECT_EQ(s.exitCode(), 1) << s.message;
  // Options: every problem listed; the first is the error.
  TopomapJobOptions bad;
  bad.spacing_m = 1.0;
  bad.spacing_s = 1.0;
  bad.start = 5.0;
  bad.end = 2.0;
  bad.tf_frames = "odom";
  const std::vector<std::string> problems = bad.validate();
  EXPECT_EQ(problems.size(), 5u);  // no input, two spacings, no --out, end before start, tf frames
  s = makeTopomap(bad, &r);
  EXPECT_EQ(s.message, "no INPUT given");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace uni_nav
