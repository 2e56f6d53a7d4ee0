// FrameSource (uni_nav/ros/frame_source.h), the one "bag or recording -> frames" reader of uni_topomap and uni_predict:
// bags written here with librosbag (topic choice, time range, stamps, decoding, errors), the sample recording (MCAP
// through the recording profile), and the bag transforms helper.
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "uni_nav/ros/frame_source.h"

namespace uni_nav {
namespace {

std::string tempDir() {
  const std::string d = ::testing::TempDir() + "/frame_source_" + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}

sensor_msgs::Image rgbImage(double stamp, uint8_t red) {
  sensor_msgs::Image m;
  m.header.stamp = ros::Time(stamp);
  m.header.frame_id = "cam";
  m.width = 8;
  m.height = 6;
  m.encoding = "rgb8";
  m.step = 24;
  m.data.assign(8 * 6 * 3, 0);
  for (size_t i = 0; i < m.data.size(); i += 3) m.data[i] = red;
  return m;
}

sensor_msgs::CompressedImage pngImage(double stamp, uint8_t red, bool zero_stamp = false) {
  cv::Mat bgr(6, 8, CV_8UC3, cv::Scalar(0, 0, red));
  sensor_msgs::CompressedImage m;
  if (!zero_stamp) m.header.stamp = ros::Time(stamp);
  m.header.frame_id = "cam_optical";
  m.format = "png";
  cv::imencode(".png", bgr, m.data);
  return m;
}

/// 10 s at 2 Hz: a depth Image, an rgb8 Image and a PNG CompressedImage topic, odometry.
std::string writeBag(const std::string& dir, bool with_compressed) {
  const std::string path = dir + (with_compressed ? "/all.bag" : "/raw.bag");
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  for (int i = 0; i < 20; ++i) {
    const double t = 50.0 + 0.5 * i;
    sensor_msgs::Image depth = rgbImage(t, 0);
    depth.encoding = "32FC1";
    depth.step = 32;
    depth.data.assign(8 * 6 * 4, 0);
    bag.write("/camera/depth", ros::Time(t), depth);
    bag.write("/camera/image", ros::Time(t), rgbImage(t, static_cast<uint8_t>(10 * i)));
    // The compressed frames' capture stamps lag their message times by 20 ms; frame 3 has no stamp.
    if (with_compressed)
      bag.write("/camera/compressed", ros::Time(t + 0.02), pngImage(t, static_cast<uint8_t>(10 * i), i == 3));
    nav_msgs::Odometry o;
    o.header.stamp = ros::Time(t);
    bag.write("/odom", ros::Time(t), o);
  }
  return path;
}

std::vector<SourceFrame> readAll(FrameSource& src) {
  std::vector<SourceFrame> out;
  const JobStatus s = src.read([&](SourceFrame&& f) {
    out.push_back(std::move(f));
    return true;
  });
  EXPECT_TRUE(s) << s.message;
  return out;
}

TEST(FrameSource, BagTopicChoiceStampsAndDecoding) {
  const std::string dir = tempDir();
  std::unique_ptr<FrameSource> src;
  JobStatus s = FrameSource::open(writeBag(dir, true), {}, &src);
  ASSERT_TRUE(s) << s.message;
  EXPECT_EQ(src->kind(), InputKind::kBag);
  EXPECT_EQ(src->imageTopic(), "/camera/compressed");  // CompressedImage first
  EXPECT_EQ(src->imageType(), "sensor_msgs/CompressedImage");
  EXPECT_DOUBLE_EQ(src->begin(), 50.0);
  std::vector<SourceFrame> frames = readAll(*src);
  ASSERT_EQ(frames.size(), 20u);
  EXPECT_NEAR(frames[1].stamp, 50.5, 1e-9);
  EXPECT_NEAR(frames[1].message_time, 50.52, 1e-9);
  EXPECT_NEAR(frames[3].stamp, frames[3].message_time, 1e-12);  // no header stamp: the message time
  EXPECT_EQ(frames[1].frame_id, "cam_optical");
  EXPECT_EQ(frames[1].encoding, "png");
  std::string error;
  const cv::Mat rgb = frames[5].decode(&error);
  ASSERT_FALSE(rgb.empty()) << error;
  EXPECT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(rgb.at<cv::Vec3b>(2, 3), cv::Vec3b(50, 0, 0));  // RGB order

  // Without a CompressedImage topic: the first Image topic not named depth/confidence.
  s = FrameSource::open(writeBag(dir, false), {}, &src);
  ASSERT_TRUE(s) << s.message;
  EXPECT_EQ(src->imageTopic(), "/camera/image");
  frames = readAll(*src);
  ASSERT_EQ(frames.size(), 20u);
  EXPECT_FALSE(frames[0].compressed);
  EXPECT_EQ(frames[0].encoding, "rgb8");
  EXPECT_EQ(frames[7].decode(&error).at<cv::Vec3b>(0, 0), cv::Vec3b(70, 0, 0));

  // A time range, seconds after the input's start, end exclusive.
  FrameSourceOptions o;
  o.image_topic = "/camera/image";
  o.start = 1.0;
  o.end = 3.0;
  s = FrameSource::open(dir + "/all.bag", o, &src);
  ASSERT_TRUE(s) << s.message;
  frames = readAll(*src);
  ASSERT_EQ(frames.size(), 4u);  // 51.0, 51.5, 52.0, 52.5
  EXPECT_NEAR(frames.front().stamp, 51.0, 1e-9);
  EXPECT_NEAR(frames.back().stamp, 52.5, 1e-9);
  // Stopping early.
  int n = 0;
  EXPECT_TRUE(src->read([&](SourceFrame&&) { return ++n < 2; }));
  EXPECT_EQ(n, 2);
  std::filesystem::remove_all(dir);
}

TEST(FrameSource, BadInputsNameTheFileAndTheReason) {
  const std::string dir = tempDir();
  const std::string bag = writeBag(dir, true);
  std::unique_ptr<FrameSource> src;
  FrameSourceOptions o;
  o.image_topic = "/nope";
  JobStatus s = FrameSource::open(bag, o, &src);
  EXPECT_EQ(s.kind, JobStatus::Kind::kBadInput);
  EXPECT_NE(s.message.find("no topic /nope; image topics: /camera/depth [sensor_msgs/Image]"), std::string::npos)
      << s.message;
  o.image_topic = "/odom";
  s = FrameSource::open(bag, o, &src);
  EXPECT_NE(s.message.find("/odom is nav_msgs/Odometry"), std::string::npos) << s.message;
  EXPECT_EQ(s.exitCode(), 2);
  s = FrameSource::open(dir + "/missing.bag", {}, &src);
  EXPECT_NE(s.message.find("missing.bag: no such file"), std::string::npos) << s.message;
  s = FrameSource::open(dir, {}, &src);
  EXPECT_NE(s.message.find("is a directory"), std::string::npos) << s.message;
  std::ofstream(dir + "/text.bag") << "hello";
  s = FrameSource::open(dir + "/text.bag", {}, &src);
  EXPECT_NE(s.message.find("neither a ROS bag nor an MCAP file"), std::string::npos) << s.message;
  {
    rosbag::Bag empty(dir + "/odom_only.bag", rosbag::bagmode::Write);
    nav_msgs::Odometry od;
    empty.write("/odom", ros::Time(1.0), od);
  }
  s = FrameSource::open(dir + "/odom_only.bag", {}, &src);
  EXPECT_NE(s.message.find("no image topic"), std::string::npos) << s.message;
  std::filesystem::remove_all(dir);
}

TEST(FrameSource, SampleRecording) {
  const char* sample = std::getenv("UNI_NAV_SAMPLE_RECORDING");  // set by CMake when the sample is built
  if (!sample) GTEST_SKIP() << "built without the sample recording (UNI_NAV_SAMPLE_RECORDING=OFF)";
  ASSERT_TRUE(std::filesystem::exists(sample)) << sample;
  FrameSourceOptions o;
  o.start = 2.0;
  o.end = 3.0;
  std::unique_ptr<FrameSource> src;
  const JobStatus s = FrameSource::open(sample, o, &src);
  ASSERT_TRUE(s) << s.message;
  EXPECT_EQ(src->kind(), InputKind::kMcap);
  EXPECT_EQ(src->imageTopic(), "/camera/rgb/compressed");
  ASSERT_NE(src->recording(), nullptr);
  const std::vector<SourceFrame> frames = readAll(*src);
  ASSERT_GE(frames.size(), 25u);  // 30 fps
  EXPECT_LE(frames.size(), 31u);
  for (size_t i = 1; i < frames.size(); ++i) EXPECT_GT(frames[i].stamp, frames[i - 1].stamp);
  EXPECT_GE(frames.front().message_time, src->begin() + 2.0 - 1e-9);
  EXPECT_LT(frames.back().message_time, src->begin() + 3.0);
  EXPECT_EQ(frames.front().frame_id, src->profile().frames.camera);
  std::string error;
  const cv::Mat rgb = frames.front().decode(&error);
  EXPECT_FALSE(rgb.empty()) << error;
  EXPECT_EQ(src->problemCount(), 0u);
}

TEST(BagTransforms, StaticAndDynamicInTheRange) {
  const std::string dir = tempDir();
  {
    rosbag::Bag bag(dir + "/tf.bag", rosbag::bagmode::Write);
    tf2_msgs::TFMessage st;
    geometry_msgs::TransformStamped t;
    t.header.stamp = ros::Time(1.0);
    t.header.frame_id = "base_link";
    t.child_frame_id = "cam";
    t.transform.rotation.w = 1.0;
    t.transform.translation.x = 0.5;
    st.transforms.push_back(t);
    bag.write("/tf_static", ros::Time(1.0), st);
    for (int i = 0; i < 50; ++i) {
      tf2_msgs::TFMessage d;
      t.header.stamp = ros::Time(1.0 + 0.1 * i);
      t.header.frame_id = "odom";
      t.child_frame_id = "base_link";
      t.transform.translation.x = 0.1 * i;
      d.transforms.push_back(t);
      bag.write("/tf", t.header.stamp, d);
    }
  }
  rosbag::Bag bag(dir + "/tf.bag", rosbag::bagmode::Read);
  const BagTransforms tf = readBagTransforms(bag, 2.0, 4.0, 0.5);
  ASSERT_TRUE(tf.buffer);
  EXPECT_EQ(tf.dynamic, 31u);  // stamps 1.5 .. 4.5
  EXPECT_EQ(tf.parents, (std::vector<std::string>{"base_link", "odom"}));
  EXPECT_EQ(tf.children, (std::vector<std::string>{"base_link", "cam"}));
  const auto at3 = tf.buffer->lookupTransform("odom", "cam", ros::Time(3.05));
  EXPECT_NEAR(at3.transform.translation.x, 2.05 + 0.5, 1e-6);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace uni_nav
