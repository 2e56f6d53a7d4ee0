// Recording profile and RecordingReader: profile YAML (defaults, the shipped files, errors), the ARKit -> REP-103
// conversions on known poses, depth invalidation, and recordings written here with the encoders (our recorder's
// conventions and another app's) read into the same typed samples; damaged files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <map>

#include "uni_nav/mcap/encode.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/writer.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"

namespace uni_nav {
namespace recording {
namespace {

using mcap::ByteArray;
using mcap::Encoding;
using mcap::Timestamp;

const double kNaN = std::numeric_limits<double>::quiet_NaN();

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

std::string sourceDir() {
  if (const char* env = std::getenv("UNI_NAV_SOURCE_DIR")) return env;
  const std::string file = __FILE__;  // <repo>/test/unit/recording_test.cpp
  return file.substr(0, file.rfind("/test/unit/"));
}

// ---------------------------------------------------------------------------------------------------------------
// Profile

void expectSameProfile(const RecordingProfile& a, const RecordingProfile& b) {
  EXPECT_EQ(a.name, b.name);
  for (Stream s : allStreams()) {
    EXPECT_EQ(a.source(s).topics, b.source(s).topics) << streamName(s);
    EXPECT_EQ(a.source(s).schemas, b.source(s).schemas) << streamName(s);
  }
  EXPECT_EQ(a.depth.scale, b.depth.scale);
  ASSERT_EQ(a.depth.invalid_values.size(), b.depth.invalid_values.size());
  for (size_t i = 0; i < a.depth.invalid_values.size(); ++i) {
    const double x = a.depth.invalid_values[i], y = b.depth.invalid_values[i];
    EXPECT_TRUE(x == y || (std::isnan(x) && std::isnan(y))) << i;
  }
  EXPECT_EQ(a.depth.min_range, b.depth.min_range);
  EXPECT_EQ(a.depth.max_range, b.depth.max_range);
  EXPECT_EQ(a.depth.min_confidence, b.depth.min_confidence);
  EXPECT_EQ(a.depth.confidence_max_dt, b.depth.confidence_max_dt);
  EXPECT_EQ(a.pose.convention, b.pose.convention);
  EXPECT_EQ(a.pose.frame_id, b.pose.frame_id);
  EXPECT_EQ(a.pose.child_frame_id, b.pose.child_frame_id);
  EXPECT_EQ(a.imu.convention, b.imu.convention);
  EXPECT_EQ(a.imu.linear_acceleration_scale, b.imu.linear_acceleration_scale);
  EXPECT_EQ(a.frames.world, b.frames.world);
  EXPECT_EQ(a.frames.camera, b.frames.camera);
  EXPECT_EQ(a.frames.camera_optical, b.frames.camera_optical);
  EXPECT_EQ(a.frames.depth_optical, b.frames.depth_optical);
  EXPECT_EQ(a.frames.imu, b.frames.imu);
  EXPECT_EQ(a.frames.gps, b.frames.gps);
  EXPECT_EQ(a.frames.base, b.frames.base);
  EXPECT_EQ(a.mount.camera_height, b.mount.camera_height);
}

TEST(Profile, DefaultsAreTheDocumentedOnes) {
  const RecordingProfile p = defaultProfile();
  EXPECT_TRUE(p.validate().isOk());
  EXPECT_EQ(p.source(Stream::kRgb).topics, std::vector<std::string>{"/camera/rgb/compressed"});
  EXPECT_EQ(p.source(Stream::kRgbCalibration).topics, std::vector<std::string>{"/camera/rgb/calibration"});
  EXPECT_EQ(p.source(Stream::kDepth).topics, std::vector<std::string>{"/camera/depth/image"});
  EXPECT_EQ(p.source(Stream::kDepthCalibration).topics, std::vector<std::string>{"/camera/depth/calibration"});
  EXPECT_EQ(p.source(Stream::kConfidence).topics, std::vector<std::string>{"/camera/depth/confidence"});
  EXPECT_EQ(p.source(Stream::kPose).topics, std::vector<std::string>{"/arkit/pose"});
  EXPECT_EQ(p.source(Stream::kImu).topics, std::vector<std::string>{"/imu"});
  EXPECT_EQ(p.source(Stream::kGps).topics, std::vector<std::string>{"/gps"});
  EXPECT_EQ(p.source(Stream::kAudio).topics, std::vector<std::string>{"/audio"});
  EXPECT_EQ(p.pose.frame_id, "arkit_world");
  EXPECT_EQ(p.pose.convention, AxisConvention::kArkit);
  EXPECT_EQ(p.depth.min_range, 0.1);
  EXPECT_EQ(p.depth.max_range, 5.0);
  EXPECT_EQ(p.depth.min_confidence, 1);
  EXPECT_EQ(p.depth.confidence_max_dt, 0.02);
  EXPECT_EQ(p.frames.world, "odom");
  EXPECT_EQ(p.frames.camera, "camera");
  EXPECT_EQ(p.frames.camera_optical, "camera_optical");
  EXPECT_EQ(p.frames.depth_optical, "depth_optical");
  EXPECT_EQ(p.frames.imu, "imu");
  EXPECT_EQ(p.frames.base, "base_link");
  EXPECT_EQ(p.mount.camera_height, 0.40);
  for (Stream s : allStreams()) {
    Stream back;
    ASSERT_TRUE(parseStreamName(streamName(s), &back));
    EXPECT_EQ(back, s);
  }
}

TEST(Profile, ShippedFilesLoad) {
  RecordingProfile loaded;
  Status s = loadProfile(sourceDir() + "/config/recording_profile.yaml", &loaded);
  ASSERT_TRUE(s.isOk()) << s.message;
  expectSameProfile(loaded, defaultProfile());

  RecordingProfile other;
  s = loadProfile(sourceDir() + "/config/recording_profile_other_app.yaml", &other);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(other.source(Stream::kDepth).topics, std::vector<std::string>{"/depth"});
  EXPECT_EQ(other.source(Stream::kPose).topics, std::vector<std::string>{"/tf"});
  EXPECT_EQ(other.pose.convention, AxisConvention::kRep103);
  EXPECT_EQ(other.pose.frame_id, "world");
  EXPECT_EQ(other.pose.child_frame_id, "phone");
  EXPECT_EQ(other.imu.convention, AxisConvention::kRep103);
  EXPECT_EQ(other.depth.scale, 0.0);
  EXPECT_EQ(other.depth.invalid_values, (std::vector<double>{0, 65535}));
}

Status parse(const std::string& yaml, RecordingProfile* out = nullptr) {
  RecordingProfile p;
  return parseProfile(yaml, "test.yaml", out != nullptr ? out : &p);
}

TEST(Profile, MinimalFileKeepsDefaultsAndReadsOnlyListedStreams) {
  RecordingProfile p;
  Status s = parse("streams:\n  depth:\n    topics: [/d]\n    unit: millimetres\n", &p);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(p.source(Stream::kDepth).topics, std::vector<std::string>{"/d"});
  EXPECT_TRUE(p.source(Stream::kDepth).schemas.empty());
  EXPECT_TRUE(p.source(Stream::kRgb).topics.empty());  // not listed: not read
  EXPECT_EQ(p.depth.scale, 0.001);
  EXPECT_EQ(p.depth.min_range, 0.1);
  EXPECT_EQ(p.frames.world, "odom");
  ASSERT_TRUE(parse("streams:\n  depth:\n    topics: [/d]\n    unit: 0.0002\n", &p).isOk());
  EXPECT_EQ(p.depth.scale, 0.0002);
  ASSERT_TRUE(
      parse("streams:\n  depth:\n    topics: [/d]\n    unit: metres\n    invalid_values: [.nan, -1]\n", &p).isOk());
  EXPECT_EQ(p.depth.scale, 1.0);
  ASSERT_EQ(p.depth.invalid_values.size(), 2u);
  EXPECT_TRUE(std::isnan(p.depth.invalid_values[0]));
}

TEST(Profile, ErrorsNameTheKey) {
  struct Case {
    const char* yaml;
    const char* expected;
  };
  const Case cases[] = {
      {"streams: {}\nnmae: x\n", "unknown key 'nmae'"},
      {"streams:\n  depht:\n    topics: [/d]\n", "unknown key 'depht'"},
      {"streams:\n  depth:\n    topics: [/d]\n    unti: auto\n", "streams.depth.unti: unknown key 'unti'"},
      {"streams:\n  rgb:\n    topics: [/d]\n    unit: auto\n", "streams.rgb.unit: unknown key 'unit'"},
      {"streams:\n  rgb:\n    topics: [/d]\nframes:\n  wrold: map\n", "frames.wrold: unknown key 'wrold'"},
      {"streams:\n  rgb:\n    topics: /d\n", "streams.rgb.topics: expected a list of strings"},
      {"streams:\n  rgb:\n    schemas: [x]\n", "streams.rgb: 'topics' is required"},
      {"streams:\n  depth:\n    topics: [/d]\n    min_range: near\n", "streams.depth.min_range: expected a number"},
      {"streams:\n  depth:\n    topics: [/d]\n    min_confidence: 1.5\n",
       "streams.depth.min_confidence: expected an integer"},
      {"streams:\n  depth:\n    topics: [/d]\n    unit: furlongs\n", "streams.depth.unit: expected auto, metres"},
      {"streams:\n  depth:\n    topics: [/d]\n    unit: -2\n", "streams.depth.unit"},
      {"streams:\n  depth:\n    topics: [/d]\n    max_range: 0.05\n", "streams.depth.max_range: must be finite and >"},
      {"streams:\n  depth:\n    topics: [/d]\n    min_confidence: 300\n", "streams.depth.min_confidence: must be in"},
      {"streams:\n  depth:\n    topics: [/d]\n    confidence_max_dt: 5\n", "streams.depth.confidence_max_dt"},
      {"streams:\n  pose:\n    topics: [/p]\n    convention: enu\n",
       "streams.pose.convention: expected arkit or rep103"},
      {"streams:\n  imu:\n    topics: [/i]\n    linear_acceleration_scale: 0\n", "linear_acceleration_scale"},
      {"streams:\n  rgb:\n    topics: [/x]\n  depth:\n    topics: [/x]\n", "'/x' is also a topic of stream 'rgb'"},
      {"streams:\n  rgb:\n    topics: ['']\n", "streams.rgb.topics: empty topic name"},
      {"streams:\n  rgb:\n    topics: [/x]\nframes:\n  world: ''\n", "frames.world: must not be empty"},
      {"name: only a name\n", "'streams' is required"},
      {"streams: [a, b]\n", "streams: expected a mapping"},
      {"streams:\n  rgb: {topics: [/x]\n", "YAML error"},
      {"- just\n- a list\n", "expected a mapping"},
      {"streams:\n  rgb:\n    topics: [[/x]]\n", "streams.rgb.topics[0]: expected a string"},
      {"streams:\n  rgb:\n    topics: [/x]\nmount:\n  camera_hieght: 0.4\n", "mount.camera_hieght: unknown key"},
      {"streams:\n  rgb:\n    topics: [/x]\nmount:\n  camera_height: high\n", "mount.camera_height: expected a number"},
      {"streams:\n  rgb:\n    topics: [/x]\nmount:\n  camera_height: 0\n", "mount.camera_height: must be in (0, 3]"},
      {"streams:\n  rgb:\n    topics: [/x]\nframes:\n  base: ''\n", "frames.base: must not be empty"},
  };
  for (const Case& c : cases) {
    RecordingProfile p;
    Status s = parse(c.yaml, &p);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument) << c.yaml;
    EXPECT_TRUE(contains(s.message, c.expected)) << c.yaml << "\n -> " << s.message;
    EXPECT_TRUE(contains(s.message, "test.yaml")) << s.message;
  }
  // Line numbers of the offending key.
  Status s = parse("streams:\n  depth:\n    topics: [/d]\n    unti: auto\n");
  EXPECT_TRUE(contains(s.message, "test.yaml:4:")) << s.message;
  RecordingProfile p;
  s = loadProfile("/nonexistent/profile.yaml", &p);
  EXPECT_EQ(s.code, StatusCode::kIoError);
  // Garbage never throws.
  for (const char* junk : {"", "\t\x01\x02", "{{{", "streams: !!binary x", "&a [*a]", "streams:\n  rgb: *undefined"}) {
    EXPECT_FALSE(parse(junk).isOk()) << junk;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Conventions

mcap::Vector3 rotate(const mcap::Quaternion& q, const mcap::Vector3& v) {
  // v' = q v q*, expanded.
  const double x = q.x, y = q.y, z = q.z, w = q.w;
  mcap::Vector3 r;
  r.x = (1 - 2 * (y * y + z * z)) * v.x + 2 * (x * y - w * z) * v.y + 2 * (x * z + w * y) * v.z;
  r.y = 2 * (x * y + w * z) * v.x + (1 - 2 * (x * x + z * z)) * v.y + 2 * (y * z - w * x) * v.z;
  r.z = 2 * (x * z - w * y) * v.x + 2 * (y * z + w * x) * v.y + (1 - 2 * (x * x + y * y)) * v.z;
  return r;
}

void expectNear(const mcap::Vector3& a, const mcap::Vector3& b, double tol = 1e-12) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

mcap::Quaternion axisAngle(double ax, double ay, double az, double angle) {
  const double n = std::sqrt(ax * ax + ay * ay + az * az);
  const double s = std::sin(angle / 2) / n;
  return mcap::Quaternion{ax * s, ay * s, az * s, std::cos(angle / 2)};
}

TEST(Conventions, ArkitAxesMapToRep103) {
  const mcap::Vector3 v = arkitToRep103({1.0, 2.0, 3.0});
  EXPECT_EQ(v.x, -3.0);  // ROS x = -ARKit z
  EXPECT_EQ(v.y, -1.0);  // ROS y = -ARKit x
  EXPECT_EQ(v.z, 2.0);   // ROS z = ARKit y
}

TEST(Conventions, IdentityArkitPoseLooksAlongRosX) {
  Pose in;
  in.position = {0.5, 1.2, -3.0};  // 3 m ahead along ARKit -z, 1.2 m up, 0.5 m right
  in.orientation = {0, 0, 0, 1};
  Pose body, optical;
  cameraPoses(in, AxisConvention::kArkit, &body, &optical);
  expectNear(body.position, {3.0, -0.5, 1.2});
  expectNear(optical.position, {3.0, -0.5, 1.2});
  // The camera looks along ARKit -z = ROS +x: body x and optical z point there.
  expectNear(rotate(body.orientation, {1, 0, 0}), {1, 0, 0});
  expectNear(rotate(body.orientation, {0, 0, 1}), {0, 0, 1});
  expectNear(rotate(optical.orientation, {0, 0, 1}), {1, 0, 0});   // optical z = forward
  expectNear(rotate(optical.orientation, {1, 0, 0}), {0, -1, 0});  // optical x = right = ROS -y
  expectNear(rotate(optical.orientation, {0, 1, 0}), {0, 0, -1});  // optical y = down
  EXPECT_NEAR(body.orientation.w * body.orientation.w, 1.0, 1e-15);
}

TEST(Conventions, TurnsAndTiltsKeepTheirMeaning) {
  // Yaw 90 degrees to the left: about ARKit +y (up). The camera now looks along ARKit -x = ROS +y.
  Pose in;
  in.orientation = axisAngle(0, 1, 0, M_PI / 2);
  Pose body, optical;
  cameraPoses(in, AxisConvention::kArkit, &body, &optical);
  expectNear(rotate(optical.orientation, {0, 0, 1}), {0, 1, 0});
  expectNear(rotate(body.orientation, {1, 0, 0}), {0, 1, 0});
  const mcap::Quaternion yaw = axisAngle(0, 0, 1, M_PI / 2);  // REP-103: +90 deg about z
  const double dot =
      body.orientation.x * yaw.x + body.orientation.y * yaw.y + body.orientation.z * yaw.z + body.orientation.w * yaw.w;
  EXPECT_NEAR(std::fabs(dot), 1.0, 1e-12);

  // Pitch down 30 degrees: about ARKit +x (right) by -30 degrees tilts the view direction towards -y (down).
  in.orientation = axisAngle(1, 0, 0, -M_PI / 6);
  cameraPoses(in, AxisConvention::kArkit, &body, &optical);
  expectNear(rotate(optical.orientation, {0, 0, 1}), {std::cos(M_PI / 6), 0, -std::sin(M_PI / 6)});
  expectNear(rotate(body.orientation, {0, 0, 1}), {std::sin(M_PI / 6), 0, std::cos(M_PI / 6)});

  // A general pose: every ARKit direction maps through the fixed axis map.
  in.position = {0.3, -0.2, 0.7};
  in.orientation = axisAngle(0.3, -0.8, 0.5, 1.1);
  cameraPoses(in, AxisConvention::kArkit, &body, &optical);
  for (const mcap::Vector3& d : {mcap::Vector3{1, 0, 0}, mcap::Vector3{0, 1, 0}, mcap::Vector3{0, 0, 1}}) {
    // Camera body axis d (REP-103 body) is ARKit camera axis M^T d; in the world: M R M^T d.
    const mcap::Vector3 arkit_cam{-d.y, d.z, -d.x};  // M^T d
    expectNear(rotate(body.orientation, d), arkitToRep103(rotate(in.orientation, arkit_cam)));
  }
  // The rep103 convention applied to the body pose gives the same optical pose.
  Pose body2, optical2;
  cameraPoses(body, AxisConvention::kRep103, &body2, &optical2);
  EXPECT_EQ(body2.orientation.x, body.orientation.x);
  EXPECT_EQ(body2.position.z, body.position.z);
  EXPECT_EQ(optical2.orientation.x, optical.orientation.x);
  EXPECT_EQ(optical2.orientation.w, optical.orientation.w);
}

TEST(Conventions, ImuIntoRep103BodyAxes) {
  mcap::Imu in;
  in.frame_id = "imu";
  in.linear_acceleration = {0.0, 9.81, 0.0};  // at rest, upright: specific force up = ARKit +y
  in.angular_velocity = {0.0, 0.5, 0.0};      // turning left about ARKit +y
  in.angular_velocity_covariance = {1, 0, 0, 0, 2, 0, 0, 0, 3};
  in.linear_acceleration_covariance = {1, 0.5, 0, 0.5, 2, 0, 0, 0, 3};
  in.orientation_covariance[0] = -1;  // no orientation
  in.orientation = {0, 0, 0, 0};
  const mcap::Imu out = imuToRep103(in, AxisConvention::kArkit, 1.0);
  expectNear(out.linear_acceleration, {0, 0, 9.81}, 0);
  expectNear(out.angular_velocity, {0, 0, 0.5}, 0);
  EXPECT_EQ(out.angular_velocity_covariance, (std::array<double, 9>{3, 0, 0, 0, 1, 0, 0, 0, 2}));
  // Cross terms follow the signs: cov(ros y, ros z) = cov(-ark x, ark y) = -0.5.
  EXPECT_EQ(out.linear_acceleration_covariance, (std::array<double, 9>{3, 0, 0, 0, 1, -0.5, 0, -0.5, 2}));
  EXPECT_EQ(out.orientation_covariance[0], -1);
  EXPECT_EQ(out.orientation.w, 0.0);

  // Forward acceleration (ARKit -z) becomes ROS +x; a g-unit scale flips CoreMotion's sign convention.
  in.linear_acceleration = {0, 0, -1.0};
  EXPECT_EQ(imuToRep103(in, AxisConvention::kArkit, 1.0).linear_acceleration.x, 1.0);
  EXPECT_EQ(imuToRep103(in, AxisConvention::kArkit, -9.80665).linear_acceleration.x, -9.80665);
  EXPECT_EQ(imuToRep103(in, AxisConvention::kArkit, -2.0).linear_acceleration_covariance[0], 12.0);

  // An orientation is conjugated like the camera body pose.
  in.orientation_covariance = {};
  in.orientation = axisAngle(0.2, 0.9, -0.1, 0.7);
  Pose body;
  cameraPoses(Pose{{}, in.orientation}, AxisConvention::kArkit, &body, nullptr);
  const mcap::Imu o = imuToRep103(in, AxisConvention::kArkit, 1.0);
  EXPECT_EQ(o.orientation.x, body.orientation.x);
  EXPECT_EQ(o.orientation.w, body.orientation.w);
  // rep103: unchanged.
  const mcap::Imu same = imuToRep103(in, AxisConvention::kRep103, 1.0);
  EXPECT_EQ(same.linear_acceleration.z, in.linear_acceleration.z);
  EXPECT_EQ(same.orientation.y, in.orientation.y);
}

// ---------------------------------------------------------------------------------------------------------------
// Depth

mcap::RawImage floatImage(const std::vector<float>& values, uint32_t width, uint32_t pad = 0) {
  mcap::RawImage img;
  img.encoding = "32FC1";
  img.width = width;
  img.height = static_cast<uint32_t>(values.size() / width);
  img.step = width * 4 + pad;
  img.data.assign(size_t{img.step} * img.height, 0xEE);
  for (size_t i = 0; i < values.size(); ++i) {
    std::memcpy(img.data.data() + (i / width) * img.step + (i % width) * 4, &values[i], 4);
  }
  return img;
}

mcap::RawImage u16Image(const std::vector<uint16_t>& values, uint32_t width) {
  mcap::RawImage img;
  img.encoding = "16UC1";
  img.width = width;
  img.height = static_cast<uint32_t>(values.size() / width);
  img.step = width * 2;
  for (uint16_t v : values) {
    img.data.push_back(static_cast<uint8_t>(v & 0xFF));
    img.data.push_back(static_cast<uint8_t>(v >> 8));
  }
  return img;
}

mcap::RawImage mono8(const std::vector<uint8_t>& values, uint32_t width) {
  mcap::RawImage img;
  img.encoding = "mono8";
  img.width = width;
  img.height = static_cast<uint32_t>(values.size() / width);
  img.step = width;
  img.data = values;
  return img;
}

TEST(Depth, InvalidValuesRangeAndConfidence) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  //                                 0     1     2     3      4     5     6     7
  const std::vector<float> metres = {0.0f, nanf, 0.05f, 5.5f, 2.0f, inf, 0.1f, 5.0f};
  DepthOptions o;
  DepthImage d;
  Status s = convertDepth(floatImage(metres, 4, 8), nullptr, o, &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  ASSERT_EQ(d.metres.size(), 8u);
  EXPECT_EQ(d.width, 4u);
  EXPECT_EQ(d.height, 2u);
  for (int i : {0, 1, 2, 3, 5}) EXPECT_TRUE(std::isnan(d.metres[i])) << i;
  EXPECT_EQ(d.metres[4], 2.0f);
  EXPECT_EQ(d.metres[6], 0.1f);  // float 0.1 is just above 0.1: valid
  EXPECT_EQ(d.metres[7], 5.0f);  // the limits are inclusive
  EXPECT_EQ(d.valid_pixels, 3u);
  EXPECT_FALSE(d.confidence_applied);

  // Confidence: 0 low -> invalid at min_confidence 1; 2 -> invalid at min_confidence 3, ...
  const mcap::RawImage conf = mono8({2, 2, 2, 2, 0, 2, 1, 2}, 4);
  s = convertDepth(floatImage(metres, 4), &conf, o, &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_TRUE(d.confidence_applied);
  EXPECT_TRUE(std::isnan(d.metres[4]));  // confidence 0
  EXPECT_EQ(d.metres[6], 0.1f);          // confidence 1 >= 1
  o.min_confidence = 2;
  ASSERT_TRUE(convertDepth(floatImage(metres, 4), &conf, o, &d).isOk());
  EXPECT_TRUE(std::isnan(d.metres[6]));
  EXPECT_EQ(d.metres[7], 5.0f);
  o.min_confidence = 0;  // ignored
  ASSERT_TRUE(convertDepth(floatImage(metres, 4), &conf, o, &d).isOk());
  EXPECT_FALSE(d.confidence_applied);
  EXPECT_EQ(d.metres[4], 2.0f);

  // Narrower range.
  o = DepthOptions{};
  o.min_range = 1.0;
  o.max_range = 3.0;
  ASSERT_TRUE(convertDepth(floatImage(metres, 4), nullptr, o, &d).isOk());
  EXPECT_EQ(d.valid_pixels, 1u);
}

TEST(Depth, MillimetresAndExplicitScale) {
  DepthOptions o;
  o.invalid_values = {0, 65535};
  DepthImage d;
  //                                     0  1    2     3     4      5
  const mcap::RawImage mm = u16Image({0, 50, 1500, 4999, 65535, 6000}, 3);
  ASSERT_TRUE(convertDepth(mm, nullptr, o, &d).isOk());
  EXPECT_EQ(d.scale, 0.001);
  EXPECT_TRUE(std::isnan(d.metres[0]));
  EXPECT_TRUE(std::isnan(d.metres[1]));  // 5 cm < min_range
  EXPECT_EQ(d.metres[2], 1.5f);
  EXPECT_EQ(d.metres[3], static_cast<float>(4999 * 0.001));
  EXPECT_TRUE(std::isnan(d.metres[4]));  // invalid value
  EXPECT_TRUE(std::isnan(d.metres[5]));  // 6 m > max_range
  o.scale = 0.0002;                      // a sensor in 0.2 mm units
  ASSERT_TRUE(convertDepth(mm, nullptr, o, &d).isOk());
  EXPECT_EQ(d.metres[3], static_cast<float>(4999 * 0.0002));
  EXPECT_TRUE(std::isnan(d.metres[2]) == false);
  // An invalid value that is not listed is a depth like any other.
  o = DepthOptions{};
  o.max_range = 70.0;
  ASSERT_TRUE(convertDepth(mm, nullptr, o, &d).isOk());
  EXPECT_EQ(d.metres[4], static_cast<float>(65.535));
}

TEST(Depth, Errors) {
  DepthOptions o;
  DepthImage d;
  mcap::RawImage rgb = mono8({1, 2, 3}, 3);
  rgb.encoding = "rgb8";
  EXPECT_EQ(convertDepth(rgb, nullptr, o, &d).code, StatusCode::kUnsupported);
  const mcap::RawImage depth = floatImage({1, 1, 1, 1}, 2);
  const mcap::RawImage small = mono8({2, 2}, 2);
  Status s = convertDepth(depth, &small, o, &d);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "does not match the depth image 2x2")) << s.message;
  mcap::RawImage wrong = mono8({2, 2, 2, 2}, 2);
  wrong.encoding = "16UC1";
  EXPECT_TRUE(contains(convertDepth(depth, &wrong, o, &d).message, "not mono8")) << s.message;
  mcap::RawImage truncated = depth;
  truncated.data.resize(10);
  EXPECT_EQ(convertDepth(truncated, nullptr, o, &d).code, StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------------------------
// Recordings written here

constexpr Timestamp kBoot = 5000ull * 1000000000ull;  // the phone's monotonic clock: 5000 s after boot
constexpr Timestamp kMs = 1000000ull;
constexpr uint32_t kDepthW = 16, kDepthH = 12;  // small images: the reader does not care about size

mcap::Time stampOf(Timestamp t) {
  return mcap::Time{static_cast<int64_t>(t / 1000000000ull), uint32_t(t % 1000000000ull)};
}

/// The true content of a small recording, independent of how an app writes it.
struct Truth {
  struct Depth {
    Timestamp t;
    std::vector<uint16_t> mm;  ///< 0 = no measurement
    std::vector<uint8_t> confidence;
    Timestamp confidence_t;
  };
  std::vector<std::pair<Timestamp, mcap::CompressedImage>> rgb;
  mcap::CameraCalibration rgb_calibration, depth_calibration;
  std::vector<Depth> depth;
  std::vector<std::pair<Timestamp, Pose>> arkit_poses;     ///< camera in ARKit world, ARKit axes
  std::vector<std::pair<Timestamp, mcap::Imu>> arkit_imu;  ///< ARKit device axes
  std::vector<std::pair<Timestamp, mcap::LocationFix>> gps;
  std::vector<std::pair<Timestamp, mcap::RawAudio>> audio;
};

Truth makeTruth() {
  Truth t;
  t.rgb_calibration.stamp = stampOf(kBoot);
  t.rgb_calibration.width = 1280;
  t.rgb_calibration.height = 720;
  t.rgb_calibration.distortion_model = "plumb_bob";
  t.rgb_calibration.D = {0, 0, 0, 0, 0};
  t.rgb_calibration.K = {910.5, 0, 640.25, 0, 910.5, 360.75, 0, 0, 1};
  t.rgb_calibration.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  t.rgb_calibration.P = {910.5, 0, 640.25, 0, 0, 910.5, 360.75, 0, 0, 0, 1, 0};
  t.depth_calibration = t.rgb_calibration;
  t.depth_calibration.width = kDepthW;
  t.depth_calibration.height = kDepthH;
  t.depth_calibration.K = {11.4, 0, 8.0, 0, 11.4, 6.0, 0, 0, 1};
  for (int i = 0; i < 30; ++i) {  // 1 s at 30 Hz
    const Timestamp ft = kBoot + static_cast<Timestamp>(i) * 33333333ull;
    mcap::CompressedImage img;
    img.stamp = stampOf(ft);
    img.format = "jpeg";
    img.data = {0xFF, 0xD8, static_cast<uint8_t>(i), 0x42, 0xFF, 0xD9};
    t.rgb.push_back({ft, img});
    Truth::Depth d;
    d.t = ft;
    d.confidence_t = ft + static_cast<Timestamp>(i % 3) * kMs;  // 0..2 ms after the depth
    for (uint32_t p = 0; p < kDepthW * kDepthH; ++p) {
      const uint32_t k = (p * 7 + static_cast<uint32_t>(i) * 13) % 97;
      uint16_t mm = static_cast<uint16_t>(300 + 45 * k);  // 0.3 .. 4.6 m
      if (k % 11 == 0) mm = 0;                            // no measurement
      if (k == 5) mm = 60;                                // nearer than min_range
      if (k == 7) mm = 5800;                              // beyond max_range
      d.mm.push_back(mm);
      d.confidence.push_back(static_cast<uint8_t>((p + static_cast<uint32_t>(i)) % 3));
    }
    t.depth.push_back(d);
    const double s = i / 30.0;
    Pose pose;
    pose.position = {0.1 * std::sin(s), 1.05 + 0.01 * std::cos(3 * s), -1.2 * s};
    // Walking along ARKit -z, yaw oscillating, a little pitch.
    const mcap::Quaternion yaw = axisAngle(0, 1, 0, 0.3 * std::sin(2 * s));
    const mcap::Quaternion pitch = axisAngle(1, 0, 0, -0.1);
    pose.orientation = {yaw.w * pitch.x, yaw.y * pitch.w, -yaw.y * pitch.x, yaw.w * pitch.w};  // yaw * pitch
    t.arkit_poses.push_back({ft, pose});
  }
  for (int i = 0; i < 100; ++i) {  // 100 Hz
    const Timestamp it = kBoot + static_cast<Timestamp>(i) * 10 * kMs + 1 * kMs;
    mcap::Imu imu;
    imu.stamp = stampOf(it);
    imu.frame_id = "imu";
    imu.orientation_covariance[0] = -1;
    imu.orientation = {0, 0, 0, 0};
    imu.angular_velocity = {0.01 * i, 0.6 * std::sin(i * 0.1), -0.02};
    imu.linear_acceleration = {0.1, 9.81 + 0.05 * std::cos(i * 0.3), -0.4};
    imu.angular_velocity_covariance = {1e-4, 0, 0, 0, 2e-4, 0, 0, 0, 3e-4};
    imu.linear_acceleration_covariance = {1e-2, 1e-3, 0, 1e-3, 2e-2, 0, 0, 0, 3e-2};
    t.arkit_imu.push_back({it, imu});
  }
  mcap::LocationFix fix;
  fix.stamp = stampOf(kBoot + 500 * kMs);
  fix.latitude = 48.137154;
  fix.longitude = 11.576124;
  fix.altitude = 520.5;
  fix.position_covariance = {4, 0, 0, 0, 4, 0, 0, 0, 9};
  fix.position_covariance_type = 2;
  t.gps.push_back({kBoot + 500 * kMs, fix});
  for (int i = 0; i < 5; ++i) {
    const Timestamp at = kBoot + static_cast<Timestamp>(i) * 200 * kMs + 3 * kMs;
    mcap::RawAudio a;
    a.stamp = stampOf(at);
    a.format = "pcm-s16";
    a.sample_rate = 16000;
    a.number_of_channels = 1;
    a.data.assign(64, static_cast<uint8_t>(i));
    t.audio.push_back({at, a});
  }
  return t;
}

/// Writes a recording from timed events (sorted by log time before writing).
class RecordingWriter {
 public:
  explicit RecordingWriter(uint64_t chunk_size = 8192, const std::string& compression = "zstd") {
    mcap::WriterOptions o;
    o.chunk_size = chunk_size;
    o.compression = compression;
    EXPECT_TRUE(writer_.open(&sink_, o).isOk());
  }

  uint16_t channel(const std::string& topic, const std::string& type, Encoding e, mcap::KeyValueMap metadata = {}) {
    const std::string key = type + "|" + mcap::schemaEncoding(e);
    if (!schemas_.count(key)) {
      mcap::Schema schema;
      Status s = mcap::makeSchema(type, e, &schema);
      EXPECT_TRUE(s.isOk()) << s.message;
      EXPECT_TRUE(writer_.addSchema(&schema).isOk());
      schemas_[key] = schema.id;
    }
    mcap::Channel c;
    c.id = writer_.unusedChannelId();
    c.schema_id = schemas_[key];
    c.topic = topic;
    c.message_encoding = mcap::messageEncoding(e);
    c.metadata = std::move(metadata);
    if (e == Encoding::kRos1 && !c.metadata.count("md5sum")) c.metadata["md5sum"] = mcap::kImuRos1Md5;
    EXPECT_TRUE(writer_.addChannel(&c).isOk());
    return c.id;
  }

  /// A channel with a schema of our own making.
  uint16_t channelWithSchema(const std::string& topic, mcap::Schema schema, const std::string& message_encoding) {
    EXPECT_TRUE(writer_.addSchema(&schema).isOk());
    mcap::Channel c;
    c.id = writer_.unusedChannelId();
    c.schema_id = schema.id;
    c.topic = topic;
    c.message_encoding = message_encoding;
    EXPECT_TRUE(writer_.addChannel(&c).isOk());
    return c.id;
  }

  template <typename T>
  void add(uint16_t channel, Timestamp t, const T& m, Encoding e) {
    ByteArray bytes;
    Status s = mcap::encode(m, e, &bytes);
    ASSERT_TRUE(s.isOk()) << s.message;
    addRaw(channel, t, std::move(bytes));
  }
  void addRaw(uint16_t channel, Timestamp t, ByteArray bytes) {
    events_.push_back({t, events_.size(), channel, std::move(bytes)});
  }

  void metadata(const std::string& name, mcap::KeyValueMap values) {
    mcap::Metadata m;
    m.name = name;
    m.metadata = std::move(values);
    EXPECT_TRUE(writer_.writeMetadata(m).isOk());
  }
  void attachment(const std::string& name, const std::string& text) {
    mcap::Attachment a;
    a.name = name;
    a.media_type = "text/plain";
    a.data.assign(text.begin(), text.end());
    EXPECT_TRUE(writer_.writeAttachment(a).isOk());
  }

  ByteArray finish() {
    std::stable_sort(events_.begin(), events_.end(), [](const Event& a, const Event& b) { return a.t < b.t; });
    for (const Event& e : events_) {
      mcap::Message m;
      m.channel_id = e.channel;
      m.sequence = static_cast<uint32_t>(e.seq);
      m.log_time = e.t;
      m.publish_time = e.t;
      m.data = e.bytes.data();
      m.data_size = e.bytes.size();
      EXPECT_TRUE(writer_.write(m).isOk());
    }
    EXPECT_TRUE(writer_.close().isOk());
    return sink_.bytes;
  }

 private:
  struct Event {
    Timestamp t;
    size_t seq;
    uint16_t channel;
    ByteArray bytes;
  };
  mcap::BufferSink sink_;
  mcap::Writer writer_;
  std::map<std::string, uint16_t> schemas_;
  std::vector<Event> events_;
};

mcap::RawImage depth32(const Truth::Depth& d, bool nan_for_missing) {
  std::vector<float> metres;
  for (size_t p = 0; p < d.mm.size(); ++p) {
    float v = static_cast<float>(d.mm[p] / 1000.0);
    if (d.mm[p] == 0 && nan_for_missing && p % 2 == 0) v = std::numeric_limits<float>::quiet_NaN();
    metres.push_back(v);
  }
  mcap::RawImage img = floatImage(metres, kDepthW);
  img.stamp = stampOf(d.t);
  img.frame_id = "camera";
  return img;
}

const std::string kGroundTruth = "# timestamp tx ty tz qx qy qz qw\n5000.0 0 0 0 0 0 0 1\n";

/// Our recorder: protobuf channels, 32FC1 metres, PoseInFrame in ARKit axes, ros1 IMU in device axes.
ByteArray writeDefaultRecording(const Truth& t, uint64_t chunk_size = 8192, const std::string& compression = "zstd") {
  RecordingWriter w(chunk_size, compression);
  const Encoding pb = Encoding::kProtobuf;
  const uint16_t rgb = w.channel("/camera/rgb/compressed", "foxglove.CompressedImage", pb);
  const uint16_t rgb_cal = w.channel("/camera/rgb/calibration", "foxglove.CameraCalibration", pb);
  const uint16_t depth = w.channel("/camera/depth/image", "foxglove.RawImage", pb);
  const uint16_t depth_cal = w.channel("/camera/depth/calibration", "foxglove.CameraCalibration", pb);
  const uint16_t conf = w.channel("/camera/depth/confidence", "foxglove.RawImage", pb);
  const uint16_t pose = w.channel("/arkit/pose", "foxglove.PoseInFrame", pb);
  const uint16_t imu = w.channel("/imu", "sensor_msgs/Imu", Encoding::kRos1);
  const uint16_t gps = w.channel("/gps", "foxglove.LocationFix", pb);
  const uint16_t audio = w.channel("/audio", "foxglove.RawAudio", pb);
  w.channel("/debug/log", "foxglove.LocationFix", Encoding::kJson);  // no stream
  w.metadata(
      "recording",
      {{"device", "iPhone 15 Pro"}, {"app", "uni_nav recorder 1.0"}, {"start_unix_time_ns", "1717000000123456789"}});
  w.attachment("ground_truth.tum", kGroundTruth);
  mcap::CameraCalibration rc = t.rgb_calibration;
  rc.frame_id = "camera";
  w.add(rgb_cal, kBoot, rc, pb);
  mcap::CameraCalibration dc = t.depth_calibration;
  dc.frame_id = "camera";
  w.add(depth_cal, kBoot, dc, pb);
  for (const auto& r : t.rgb) {
    mcap::CompressedImage img = r.second;
    img.frame_id = "camera";
    w.add(rgb, r.first, img, pb);
  }
  for (const Truth::Depth& d : t.depth) {
    w.add(depth, d.t, depth32(d, true), pb);
    mcap::RawImage c = mono8(d.confidence, kDepthW);
    c.stamp = stampOf(d.confidence_t);
    c.frame_id = "camera";
    w.add(conf, d.confidence_t, c, pb);
  }
  for (const auto& p : t.arkit_poses) {
    mcap::PoseInFrame m;
    m.stamp = stampOf(p.first);
    m.frame_id = "arkit_world";
    m.position = p.second.position;
    m.orientation = p.second.orientation;
    w.add(pose, p.first, m, pb);
  }
  for (const auto& i : t.arkit_imu) w.add(imu, i.first, i.second, Encoding::kRos1);
  for (const auto& g : t.gps) w.add(gps, g.first, g.second, pb);
  for (const auto& a : t.audio) w.add(audio, a.first, a.second, pb);
  return w.finish();
}

/// Another app: JSON channels, 16UC1 millimetres, /tf FrameTransform world -> phone in REP-103 axes (plus a
/// transform of another child), IMU in REP-103 body axes (ros1 or JSON).
ByteArray writeOtherAppRecording(const Truth& t, Encoding imu_encoding = Encoding::kRos1) {
  RecordingWriter w;
  const Encoding js = Encoding::kJson;
  const uint16_t rgb = w.channel("/rgb", "foxglove.CompressedImage", js);
  const uint16_t cam_info = w.channel("/camera_info", "foxglove.CameraCalibration", js);
  const uint16_t depth = w.channel("/depth", "foxglove.RawImage", js);
  const uint16_t depth_info = w.channel("/depth/camera_info", "foxglove.CameraCalibration", js);
  const uint16_t conf = w.channel("/depth_confidence", "foxglove.RawImage", js);
  const uint16_t tf = w.channel("/tf", "foxglove.FrameTransform", js);
  const uint16_t imu =
      w.channel("/imu", imu_encoding == Encoding::kRos1 ? "sensor_msgs/Imu" : "uni_nav.Imu", imu_encoding);
  const uint16_t gps = w.channel("/location", "foxglove.LocationFix", js);
  const uint16_t audio = w.channel("/microphone", "foxglove.RawAudio", js);
  w.metadata("recording", {{"device", "Pixel 8"}, {"app", "other app"}});
  mcap::CameraCalibration rc = t.rgb_calibration;
  rc.frame_id = "phone_camera";
  w.add(cam_info, kBoot, rc, js);
  mcap::CameraCalibration dc = t.depth_calibration;
  dc.frame_id = "phone_depth";
  w.add(depth_info, kBoot, dc, js);
  for (const auto& r : t.rgb) {
    mcap::CompressedImage img = r.second;
    img.frame_id = "phone_camera";
    w.add(rgb, r.first, img, js);
  }
  for (const Truth::Depth& d : t.depth) {
    mcap::RawImage img = u16Image(d.mm, kDepthW);
    img.stamp = stampOf(d.t);
    img.frame_id = "phone_depth";
    w.add(depth, d.t, img, js);
    mcap::RawImage c = mono8(d.confidence, kDepthW);
    c.stamp = stampOf(d.confidence_t);
    w.add(conf, d.confidence_t, c, js);
  }
  for (const auto& p : t.arkit_poses) {
    Pose body;
    cameraPoses(p.second, AxisConvention::kArkit, &body, nullptr);
    mcap::FrameTransform m;
    m.stamp = stampOf(p.first);
    m.parent_frame_id = "world";
    m.child_frame_id = "phone";
    m.translation = body.position;
    m.rotation = body.orientation;
    w.add(tf, p.first, m, js);
    mcap::FrameTransform other = m;
    other.child_frame_id = "base_link";  // another transform on /tf: ignored
    w.add(tf, p.first, other, js);
  }
  for (const auto& i : t.arkit_imu) {
    mcap::Imu imu_msg = imuToRep103(i.second, AxisConvention::kArkit, 1.0);
    imu_msg.frame_id = "phone_imu";
    w.add(imu, i.first, imu_msg, imu_encoding);
  }
  for (const auto& g : t.gps) w.add(gps, g.first, g.second, js);
  for (const auto& a : t.audio) w.add(audio, a.first, a.second, js);
  return w.finish();
}

RecordingProfile otherAppProfile() {
  RecordingProfile p;
  Status s = loadProfile(sourceDir() + "/config/recording_profile_other_app.yaml", &p);
  EXPECT_TRUE(s.isOk()) << s.message;
  return p;
}

struct ReadResult {
  std::vector<Sample> samples;
  std::vector<Status> problems;
  Status status;
};

ReadResult readAll(RecordingReader& reader, const ReadOptions& options = {}) {
  ReadResult r;
  r.status = reader.read(
      options,
      [&](const Sample& s) {
        r.samples.push_back(s);
        return true;
      },
      [&](const Status& s) { r.problems.push_back(s); });
  return r;
}

std::vector<const Sample*> ofStream(const ReadResult& r, Stream s) {
  std::vector<const Sample*> out;
  for (const Sample& x : r.samples) {
    if (x.stream == s) out.push_back(&x);
  }
  return out;
}

std::string problemsText(const std::vector<Status>& problems) {
  std::string out;
  for (const Status& s : problems) out += s.message + "\n";
  return out;
}

TEST(RecordingReader, DefaultRecordingBindsEveryStream) {
  const Truth truth = makeTruth();
  const ByteArray bytes = writeDefaultRecording(truth);
  mcap::BufferSource source(bytes.data(), bytes.size(), "default.mcap");
  RecordingReader reader;
  Status s = reader.open(source, defaultProfile());
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_TRUE(reader.openProblems().empty());
  for (Stream st : allStreams()) {
    const StreamBinding* b = reader.binding(st);
    ASSERT_NE(b, nullptr) << streamName(st);
    EXPECT_EQ(b->topic, defaultProfile().source(st).topics[0]);
    EXPECT_EQ(b->channel_ids.size(), 1u);
  }
  EXPECT_EQ(reader.binding(Stream::kImu)->message_encoding, "ros1");
  EXPECT_EQ(reader.binding(Stream::kImu)->schema_name, "sensor_msgs/Imu");
  ASSERT_EQ(reader.skippedChannels().size(), 1u);
  EXPECT_EQ(reader.skippedChannels()[0].topic, "/debug/log");
  EXPECT_TRUE(contains(reader.skippedChannels()[0].reason, "no stream")) << reader.skippedChannels()[0].reason;

  const RecordingInfo& info = reader.info();
  EXPECT_TRUE(info.has_metadata);
  EXPECT_EQ(info.device, "iPhone 15 Pro");
  EXPECT_EQ(info.app, "uni_nav recorder 1.0");
  ASSERT_TRUE(info.has_start_unix_time);
  EXPECT_EQ(info.start_unix_time_ns, 1717000000123456789LL);
  EXPECT_EQ(info.start_log_time, kBoot);
  int64_t unix_ns = 0;
  ASSERT_TRUE(reader.unixTimeNs(kBoot + 250 * kMs, &unix_ns));
  EXPECT_EQ(unix_ns, 1717000000123456789LL + 250000000LL);
  ASSERT_EQ(info.attachments, std::vector<std::string>{"ground_truth.tum"});
  mcap::Attachment gt;
  ASSERT_TRUE(reader.readAttachment("ground_truth.tum", &gt).isOk());
  EXPECT_EQ(std::string(gt.data.begin(), gt.data.end()), kGroundTruth);
  EXPECT_EQ(reader.readAttachment("nope", &gt).code, StatusCode::kInvalidArgument);

  const ReadResult r = readAll(reader);
  ASSERT_TRUE(r.status.isOk()) << r.status.message;
  EXPECT_TRUE(r.problems.empty()) << problemsText(r.problems);
  EXPECT_EQ(ofStream(r, Stream::kRgb).size(), 30u);
  EXPECT_EQ(ofStream(r, Stream::kDepth).size(), 30u);
  EXPECT_EQ(ofStream(r, Stream::kConfidence).size(), 30u);
  EXPECT_EQ(ofStream(r, Stream::kPose).size(), 30u);
  EXPECT_EQ(ofStream(r, Stream::kImu).size(), 100u);
  EXPECT_EQ(ofStream(r, Stream::kGps).size(), 1u);
  EXPECT_EQ(ofStream(r, Stream::kAudio).size(), 5u);
  EXPECT_EQ(ofStream(r, Stream::kRgbCalibration).size(), 1u);
  EXPECT_EQ(ofStream(r, Stream::kDepthCalibration).size(), 1u);
  for (size_t i = 1; i < r.samples.size(); ++i) EXPECT_LE(r.samples[i - 1].log_time, r.samples[i].log_time);
  EXPECT_EQ(reader.lastReadStats().samples[static_cast<size_t>(Stream::kImu)], 100u);
  EXPECT_EQ(reader.lastReadStats().depth_without_confidence, 0u);

  // Values: the original JPEG bytes, stamps, frames, depth rules, converted poses and IMU.
  const auto rgb = ofStream(r, Stream::kRgb);
  EXPECT_EQ(rgb[3]->rgb()->data, truth.rgb[3].second.data);
  EXPECT_EQ(rgb[3]->log_time, truth.rgb[3].first);
  EXPECT_EQ(rgb[3]->stamp.sec, 5000);
  EXPECT_EQ(rgb[3]->stamp.nsec, 99999999u);
  EXPECT_EQ(rgb[3]->frame_id, "camera_optical");
  EXPECT_EQ(rgb[3]->topic, "/camera/rgb/compressed");
  const auto depth = ofStream(r, Stream::kDepth);
  for (size_t i = 0; i < depth.size(); ++i) {
    const DepthImage* d = depth[i]->depth();
    ASSERT_NE(d, nullptr);
    EXPECT_EQ(depth[i]->frame_id, "depth_optical");
    EXPECT_TRUE(d->confidence_applied);
    EXPECT_EQ(d->confidence_log_time, truth.depth[i].confidence_t);
    for (size_t p = 0; p < d->metres.size(); ++p) {
      const uint16_t mm = truth.depth[i].mm[p];
      const bool valid = mm != 0 && mm >= 100 && mm <= 5000 && truth.depth[i].confidence[p] >= 1;
      if (valid) {
        EXPECT_EQ(d->metres[p], static_cast<float>(mm / 1000.0)) << i << " " << p;
      } else {
        EXPECT_TRUE(std::isnan(d->metres[p])) << i << " " << p << " mm " << mm;
      }
    }
  }
  const auto pose = ofStream(r, Stream::kPose);
  Pose body, optical;
  cameraPoses(truth.arkit_poses[7].second, AxisConvention::kArkit, &body, &optical);
  EXPECT_EQ(pose[7]->pose()->optical.orientation.x, optical.orientation.x);
  EXPECT_EQ(pose[7]->pose()->body.position.x, body.position.x);
  EXPECT_EQ(pose[7]->pose()->raw.position.z, truth.arkit_poses[7].second.position.z);
  EXPECT_EQ(pose[7]->pose()->source_frame_id, "arkit_world");
  EXPECT_EQ(pose[7]->frame_id, "odom");
  const auto imu = ofStream(r, Stream::kImu);
  EXPECT_EQ(imu[10]->imu()->imu.linear_acceleration.z, truth.arkit_imu[10].second.linear_acceleration.y);
  EXPECT_EQ(imu[10]->imu()->imu.linear_acceleration.x, -truth.arkit_imu[10].second.linear_acceleration.z);
  EXPECT_EQ(imu[10]->imu()->imu.frame_id, "imu");
  EXPECT_EQ(imu[10]->imu()->raw.angular_velocity.y, truth.arkit_imu[10].second.angular_velocity.y);
}

void expectSameSamples(const ReadResult& a, const ReadResult& b) {
  for (Stream st : allStreams()) {
    SCOPED_TRACE(streamName(st));
    const auto x = ofStream(a, st), y = ofStream(b, st);
    ASSERT_EQ(x.size(), y.size());
    for (size_t i = 0; i < x.size(); ++i) {
      SCOPED_TRACE(i);
      EXPECT_EQ(x[i]->log_time, y[i]->log_time);
      EXPECT_EQ(x[i]->stamp.sec, y[i]->stamp.sec);
      EXPECT_EQ(x[i]->stamp.nsec, y[i]->stamp.nsec);
      EXPECT_EQ(x[i]->frame_id, y[i]->frame_id);
      switch (st) {
        case Stream::kRgb:
          EXPECT_EQ(x[i]->rgb()->data, y[i]->rgb()->data);
          EXPECT_EQ(x[i]->rgb()->format, y[i]->rgb()->format);
          break;
        case Stream::kRgbCalibration:
        case Stream::kDepthCalibration:
          EXPECT_EQ(x[i]->calibration()->K, y[i]->calibration()->K);
          EXPECT_EQ(x[i]->calibration()->P, y[i]->calibration()->P);
          EXPECT_EQ(x[i]->calibration()->D, y[i]->calibration()->D);
          EXPECT_EQ(x[i]->calibration()->width, y[i]->calibration()->width);
          break;
        case Stream::kDepth: {
          const DepthImage& p = *x[i]->depth();
          const DepthImage& q = *y[i]->depth();
          ASSERT_EQ(p.metres.size(), q.metres.size());
          EXPECT_EQ(p.valid_pixels, q.valid_pixels);
          EXPECT_EQ(p.confidence_log_time, q.confidence_log_time);
          for (size_t k = 0; k < p.metres.size(); ++k) {
            if (std::isnan(p.metres[k]) || std::isnan(q.metres[k])) {
              EXPECT_TRUE(std::isnan(p.metres[k]) && std::isnan(q.metres[k])) << k;
            } else {
              EXPECT_NEAR(p.metres[k], q.metres[k], 1e-6) << k;  // float(mm / 1000) vs float(mm * 0.001)
            }
          }
          break;
        }
        case Stream::kConfidence:
          EXPECT_EQ(x[i]->confidence()->data, y[i]->confidence()->data);
          break;
        case Stream::kPose: {
          const PoseSample& p = *x[i]->pose();
          const PoseSample& q = *y[i]->pose();
          for (const auto& pr : {std::make_pair(&p.optical, &q.optical), std::make_pair(&p.body, &q.body)}) {
            EXPECT_EQ(pr.first->position.x, pr.second->position.x);
            EXPECT_EQ(pr.first->position.y, pr.second->position.y);
            EXPECT_EQ(pr.first->position.z, pr.second->position.z);
            EXPECT_EQ(pr.first->orientation.x, pr.second->orientation.x);
            EXPECT_EQ(pr.first->orientation.y, pr.second->orientation.y);
            EXPECT_EQ(pr.first->orientation.z, pr.second->orientation.z);
            EXPECT_EQ(pr.first->orientation.w, pr.second->orientation.w);
          }
          break;
        }
        case Stream::kImu: {
          const mcap::Imu& p = x[i]->imu()->imu;
          const mcap::Imu& q = y[i]->imu()->imu;
          EXPECT_EQ(p.frame_id, q.frame_id);
          EXPECT_EQ(p.angular_velocity.x, q.angular_velocity.x);
          EXPECT_EQ(p.angular_velocity.y, q.angular_velocity.y);
          EXPECT_EQ(p.angular_velocity.z, q.angular_velocity.z);
          EXPECT_EQ(p.linear_acceleration.x, q.linear_acceleration.x);
          EXPECT_EQ(p.linear_acceleration.z, q.linear_acceleration.z);
          EXPECT_EQ(p.linear_acceleration_covariance, q.linear_acceleration_covariance);
          EXPECT_EQ(p.orientation_covariance, q.orientation_covariance);
          break;
        }
        case Stream::kGps:
          EXPECT_EQ(x[i]->gps()->latitude, y[i]->gps()->latitude);
          EXPECT_EQ(x[i]->gps()->position_covariance, y[i]->gps()->position_covariance);
          break;
        case Stream::kAudio:
          EXPECT_EQ(x[i]->audio()->data, y[i]->audio()->data);
          EXPECT_EQ(x[i]->audio()->sample_rate, y[i]->audio()->sample_rate);
          break;
      }
    }
  }
}

TEST(RecordingReader, OtherAppConventionsReadIntoTheSameSamples) {
  const Truth truth = makeTruth();
  const ByteArray ours = writeDefaultRecording(truth);
  mcap::BufferSource ours_source(ours.data(), ours.size());
  RecordingReader ours_reader;
  ASSERT_TRUE(ours_reader.open(ours_source, defaultProfile()).isOk());
  const ReadResult expected = readAll(ours_reader);
  ASSERT_TRUE(expected.problems.empty()) << problemsText(expected.problems);

  for (Encoding imu_encoding : {Encoding::kRos1, Encoding::kJson}) {
    SCOPED_TRACE(mcap::messageEncoding(imu_encoding));
    const ByteArray theirs = writeOtherAppRecording(truth, imu_encoding);
    mcap::BufferSource source(theirs.data(), theirs.size());
    RecordingReader reader;
    ASSERT_TRUE(reader.open(source, otherAppProfile()).isOk());
    for (Stream st : allStreams()) ASSERT_NE(reader.binding(st), nullptr) << streamName(st);
    EXPECT_EQ(reader.binding(Stream::kDepth)->message_encoding, "json");
    EXPECT_EQ(reader.binding(Stream::kPose)->schema_name, "foxglove.FrameTransform");
    EXPECT_TRUE(reader.skippedChannels().empty());
    EXPECT_FALSE(reader.info().has_start_unix_time);
    const ReadResult got = readAll(reader);
    ASSERT_TRUE(got.status.isOk()) << got.status.message;
    EXPECT_TRUE(got.problems.empty()) << problemsText(got.problems);
    EXPECT_EQ(reader.lastReadStats().poses_ignored, 30u);  // the base_link transforms
    expectSameSamples(expected, got);
    EXPECT_EQ(ofStream(got, Stream::kPose)[0]->pose()->source_child_frame_id, "phone");
  }
  // The same file through our profile: nothing binds, every channel is skipped with its reason.
  const ByteArray theirs = writeOtherAppRecording(truth);
  mcap::BufferSource source(theirs.data(), theirs.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, defaultProfile()).isOk());
  EXPECT_EQ(reader.bindings().size(), 1u);  // /imu only
  EXPECT_EQ(reader.skippedChannels().size(), 8u);
}

TEST(RecordingReader, ChannelChoiceAndSkipReasons) {
  const Truth truth = makeTruth();
  RecordingWriter w;
  const uint16_t second = w.channel("/camera/image/compressed", "foxglove.CompressedImage", Encoding::kProtobuf);
  const uint16_t first = w.channel("/rgb", "foxglove.CompressedImage", Encoding::kJson);
  w.channel("/depth", "foxglove.CompressedImage", Encoding::kProtobuf);  // schema not accepted by depth
  w.channel("/imu", "sensor_msgs/Imu", Encoding::kRos1, {{"md5sum", "0123456789abcdef0123456789abcdef"}});
  w.channel("/location", "foxglove.LocationFix", Encoding::kProtobuf);
  w.add(first, kBoot, truth.rgb[0].second, Encoding::kJson);
  w.add(second, kBoot, truth.rgb[1].second, Encoding::kProtobuf);
  const ByteArray bytes = w.finish();
  mcap::BufferSource source(bytes.data(), bytes.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, otherAppProfile()).isOk());
  ASSERT_NE(reader.binding(Stream::kRgb), nullptr);
  EXPECT_EQ(reader.binding(Stream::kRgb)->topic, "/rgb");  // first in the profile's topics wins
  EXPECT_NE(reader.binding(Stream::kGps), nullptr);
  EXPECT_EQ(reader.binding(Stream::kDepth), nullptr);
  EXPECT_EQ(reader.binding(Stream::kImu), nullptr);
  std::map<std::string, std::string> reasons;
  for (const SkippedChannel& s : reader.skippedChannels()) reasons[s.topic] = s.reason;
  EXPECT_TRUE(contains(reasons["/camera/image/compressed"], "stream 'rgb' is served by '/rgb'"))
      << reasons["/camera/image/compressed"];
  EXPECT_TRUE(contains(reasons["/depth"], "schema 'foxglove.CompressedImage' not accepted by stream 'depth'"))
      << reasons["/depth"];
  EXPECT_TRUE(contains(reasons["/imu"], "undecodable")) << reasons["/imu"];
  EXPECT_TRUE(contains(reasons["/imu"], "md5")) << reasons["/imu"];
  const ReadResult r = readAll(reader);
  ASSERT_EQ(r.samples.size(), 1u);
  EXPECT_EQ(r.samples[0].rgb()->data, truth.rgb[0].second.data);
}

TEST(RecordingReader, TimeRangeStreamSubsetAndCalibrationsBeforeStart) {
  const Truth truth = makeTruth();
  const ByteArray bytes = writeDefaultRecording(truth);
  mcap::BufferSource source(bytes.data(), bytes.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, defaultProfile()).isOk());
  ReadOptions o;
  o.streams = {Stream::kDepth, Stream::kRgbCalibration, Stream::kImu};
  o.start = truth.depth[10].t;
  o.end = truth.depth[20].t;
  ReadResult r = readAll(reader, o);
  ASSERT_TRUE(r.status.isOk());
  EXPECT_TRUE(r.problems.empty()) << problemsText(r.problems);
  ASSERT_FALSE(r.samples.empty());
  EXPECT_EQ(r.samples[0].stream, Stream::kRgbCalibration);  // the one in force at start, delivered first
  EXPECT_EQ(r.samples[0].log_time, kBoot);
  const auto depth = ofStream(r, Stream::kDepth);
  ASSERT_EQ(depth.size(), 10u);
  EXPECT_EQ(depth.front()->log_time, truth.depth[10].t);
  for (const Sample* d : depth) EXPECT_TRUE(d->depth()->confidence_applied);  // confidence read, not delivered
  EXPECT_TRUE(ofStream(r, Stream::kConfidence).empty());
  EXPECT_TRUE(ofStream(r, Stream::kPose).empty());
  for (const Sample& s : r.samples) {
    if (s.stream != Stream::kRgbCalibration) {
      EXPECT_GE(s.log_time, o.start);
      EXPECT_LT(s.log_time, o.end);
    }
  }
  // Without the calibration look-back; an early stop.
  o.calibrations_before_start = false;
  r = readAll(reader, o);
  EXPECT_TRUE(ofStream(r, Stream::kRgbCalibration).empty());
  size_t n = 0;
  Status s = reader.read({}, [&](const Sample&) { return ++n < 5; });
  EXPECT_TRUE(s.isOk());
  EXPECT_EQ(n, 5u);
}

TEST(RecordingReader, ConfidenceIsTheNearestWithinTheWindow) {
  RecordingWriter w;
  const Encoding pb = Encoding::kProtobuf;
  const uint16_t depth = w.channel("/camera/depth/image", "foxglove.RawImage", pb);
  const uint16_t conf = w.channel("/camera/depth/confidence", "foxglove.RawImage", pb);
  const std::vector<float> ones(4, 1.0f);
  // Depth A at 100 ms: confidences at 85 ms (high) and 105 ms (low): the later one is nearer -> all invalid.
  w.add(depth, kBoot + 100 * kMs, floatImage(ones, 2), pb);
  w.add(conf, kBoot + 85 * kMs, mono8({2, 2, 2, 2}, 2), pb);
  w.add(conf, kBoot + 105 * kMs, mono8({0, 0, 0, 2}, 2), pb);
  // Depth B at 200 ms: the only confidence is 25 ms later -> not applied.
  w.add(depth, kBoot + 200 * kMs, floatImage(ones, 2), pb);
  w.add(conf, kBoot + 225 * kMs, mono8({0, 0, 0, 0}, 2), pb);
  // Depth C at 300 ms: the only confidence is exactly 20 ms before (the window is inclusive).
  w.add(conf, kBoot + 280 * kMs, mono8({2, 0, 2, 2}, 2), pb);
  w.add(depth, kBoot + 300 * kMs, floatImage(ones, 2), pb);
  // Depth D at 400 ms: the nearest confidence has the wrong size: reported, depth used alone.
  w.add(depth, kBoot + 400 * kMs, floatImage(ones, 2), pb);
  w.add(conf, kBoot + 401 * kMs, mono8({0, 0, 0}, 3), pb);
  const ByteArray bytes = w.finish();
  mcap::BufferSource source(bytes.data(), bytes.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, defaultProfile()).isOk());
  ReadOptions o;
  o.streams = {Stream::kDepth};
  const ReadResult r = readAll(reader, o);
  const auto d = ofStream(r, Stream::kDepth);
  ASSERT_EQ(d.size(), 4u);
  EXPECT_EQ(d[0]->depth()->valid_pixels, 1u);
  EXPECT_EQ(d[0]->depth()->confidence_log_time, kBoot + 105 * kMs);
  EXPECT_FALSE(d[1]->depth()->confidence_applied);
  EXPECT_EQ(d[1]->depth()->valid_pixels, 4u);
  EXPECT_TRUE(d[2]->depth()->confidence_applied);
  EXPECT_EQ(d[2]->depth()->valid_pixels, 3u);
  EXPECT_FALSE(d[3]->depth()->confidence_applied);
  ASSERT_EQ(r.problems.size(), 1u);
  EXPECT_TRUE(contains(r.problems[0].message, "does not match the depth image")) << r.problems[0].message;
  EXPECT_TRUE(contains(r.problems[0].message, "/camera/depth/image")) << r.problems[0].message;
  EXPECT_EQ(reader.lastReadStats().depth_without_confidence, 2u);

  // min_confidence 0: confidence not even read.
  RecordingProfile p = defaultProfile();
  p.depth.min_confidence = 0;
  ASSERT_TRUE(reader.open(source, p).isOk());
  const ReadResult r0 = readAll(reader, o);
  for (const Sample* s : ofStream(r0, Stream::kDepth)) EXPECT_EQ(s->depth()->valid_pixels, 4u);
  EXPECT_TRUE(r0.problems.empty());
}

TEST(RecordingReader, BadMessagesAndPosesGoToTheCallback) {
  RecordingWriter w;
  const Encoding pb = Encoding::kProtobuf;
  const uint16_t pose = w.channel("/arkit/pose", "foxglove.PoseInFrame", pb);
  const uint16_t gps = w.channel("/gps", "foxglove.LocationFix", pb);
  mcap::PoseInFrame good;
  good.frame_id = "arkit_world";
  w.add(pose, kBoot + 1, good, pb);
  w.addRaw(pose, kBoot + 2, ByteArray{0x0A, 0xFF, 0x01});  // truncated protobuf
  mcap::PoseInFrame other_frame = good;
  other_frame.frame_id = "map";
  w.add(pose, kBoot + 3, other_frame, pb);
  mcap::PoseInFrame zero = good;
  zero.orientation = {0, 0, 0, 0};
  w.add(pose, kBoot + 4, zero, pb);
  mcap::LocationFix fix;
  w.add(gps, kBoot + 5, fix, pb);
  w.add(pose, kBoot + 6, good, pb);
  const ByteArray bytes = w.finish();
  mcap::BufferSource source(bytes.data(), bytes.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, defaultProfile()).isOk());
  const ReadResult r = readAll(reader);
  ASSERT_TRUE(r.status.isOk());
  EXPECT_EQ(ofStream(r, Stream::kPose).size(), 2u);
  EXPECT_EQ(ofStream(r, Stream::kGps).size(), 1u);
  ASSERT_EQ(r.problems.size(), 3u) << problemsText(r.problems);
  EXPECT_TRUE(contains(r.problems[0].message, "topic '/arkit/pose'")) << r.problems[0].message;
  EXPECT_TRUE(contains(r.problems[0].message, "log_time " + std::to_string(kBoot + 2))) << r.problems[0].message;
  EXPECT_TRUE(contains(r.problems[1].message, "pose frame 'map' is not the profile's 'arkit_world'"))
      << r.problems[1].message;
  EXPECT_TRUE(contains(r.problems[2].message, "not a unit quaternion")) << r.problems[2].message;
  EXPECT_EQ(reader.lastReadStats().problems, 3u);
}

TEST(RecordingReader, TransformArraysOnTf) {
  // foxglove.FrameTransforms (JSON): several transforms per message; only world -> phone is the pose.
  mcap::Schema schema;
  schema.name = "foxglove.FrameTransforms";
  schema.encoding = "jsonschema";
  const std::string schema_text = "{\"type\": \"object\"}";
  schema.data.assign(schema_text.begin(), schema_text.end());
  RecordingWriter w;
  const uint16_t tf = w.channelWithSchema("/tf", schema, "json");
  const std::string msg =
      "{\"transforms\": ["
      "{\"timestamp\": {\"sec\": 5000, \"nsec\": 7}, \"parent_frame_id\": \"world\", \"child_frame_id\": "
      "\"base_link\", \"translation\": {\"x\": 9, \"y\": 9, \"z\": 9}, \"rotation\": {\"x\": 0, \"y\": 0, "
      "\"z\": 0, \"w\": 1}},"
      "{\"timestamp\": {\"sec\": 5000, \"nsec\": 8}, \"parent_frame_id\": \"world\", \"child_frame_id\": "
      "\"phone\", \"translation\": {\"x\": 1.5, \"y\": -2, \"z\": 0.4}, \"rotation\": {\"x\": 0, \"y\": 0, "
      "\"z\": 0.7071067811865476, \"w\": 0.7071067811865476}}]}";
  w.addRaw(tf, kBoot, ByteArray(msg.begin(), msg.end()));
  const ByteArray bytes = w.finish();
  mcap::BufferSource source(bytes.data(), bytes.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(source, otherAppProfile()).isOk());
  const ReadResult r = readAll(reader);
  EXPECT_TRUE(r.problems.empty()) << problemsText(r.problems);
  ASSERT_EQ(r.samples.size(), 1u);
  const PoseSample& p = *r.samples[0].pose();
  EXPECT_EQ(r.samples[0].stamp.nsec, 8u);
  EXPECT_EQ(p.body.position.x, 1.5);
  EXPECT_EQ(p.source_child_frame_id, "phone");
  // Yawed 90 degrees left in REP-103: the optical z axis (view direction) points along world +y.
  expectNear(rotate(p.optical.orientation, {0, 0, 1}), {0, 1, 0});
  EXPECT_EQ(reader.lastReadStats().poses_ignored, 1u);
}

TEST(RecordingReader, DamagedFilesReadEveryGoodMessage) {
  const Truth truth = makeTruth();
  const ByteArray intact = writeDefaultRecording(truth, 4096, "");  // uncompressed chunks: easy to damage
  mcap::BufferSource intact_source(intact.data(), intact.size());
  RecordingReader reader;
  ASSERT_TRUE(reader.open(intact_source, defaultProfile()).isOk());
  const size_t all = readAll(reader).samples.size();
  const auto& chunks = reader.summary().chunk_indexes;
  ASSERT_GT(chunks.size(), 4u);

  // A bad CRC in one chunk: its messages are lost and reported, the rest reads.
  ByteArray bad = intact;
  const mcap::ChunkIndex& victim = chunks[chunks.size() / 2];
  bad[victim.chunk_start_offset + victim.chunk_length - 20] ^= 0x5A;
  mcap::BufferSource bad_source(bad.data(), bad.size());
  ASSERT_TRUE(reader.open(bad_source, defaultProfile()).isOk());
  ReadResult r = readAll(reader);
  ASSERT_TRUE(r.status.isOk()) << r.status.message;
  EXPECT_LT(r.samples.size(), all);
  EXPECT_GT(r.samples.size(), all / 2);
  ASSERT_FALSE(r.problems.empty());
  bool crc = false;
  for (const Status& s : r.problems) crc = crc || s.code == StatusCode::kCrcMismatch;
  EXPECT_TRUE(crc) << problemsText(r.problems);
  for (size_t i = 1; i < r.samples.size(); ++i) EXPECT_LE(r.samples[i - 1].log_time, r.samples[i].log_time);

  // Truncated in the middle: scanned, every complete message before the cut reads.
  const ByteArray cut(intact.begin(), intact.begin() + static_cast<long>(intact.size() / 2));
  mcap::BufferSource cut_source(cut.data(), cut.size());
  ASSERT_TRUE(reader.open(cut_source, defaultProfile()).isOk());
  EXPECT_FALSE(reader.summary().has_summary_section);
  EXPECT_FALSE(reader.openProblems().empty());
  EXPECT_NE(reader.binding(Stream::kRgb), nullptr);
  r = readAll(reader);
  EXPECT_GT(r.samples.size(), all / 4);
  EXPECT_LT(r.samples.size(), all);

  // Not MCAP at all: open fails.
  const ByteArray junk(100, 0x42);
  mcap::BufferSource junk_source(junk.data(), junk.size());
  EXPECT_EQ(reader.open(junk_source, defaultProfile()).code, StatusCode::kNotMcap);
  EXPECT_EQ(reader.read({}, [](const Sample&) { return true; }).code, StatusCode::kInvalidArgument);
  // An invalid profile is refused.
  RecordingProfile p = defaultProfile();
  p.depth.max_range = 0;
  EXPECT_EQ(reader.open(intact_source, p).code, StatusCode::kInvalidArgument);
}

TEST(RecordingReader, OpensFiles) {
  const Truth truth = makeTruth();
  const ByteArray bytes = writeDefaultRecording(truth);
  const std::string path = ::testing::TempDir() + "/recording_test_" + std::to_string(::getpid()) + ".mcap";
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(std::fwrite(bytes.data(), 1, bytes.size(), f), bytes.size());
    std::fclose(f);
  }
  RecordingReader reader;
  ASSERT_TRUE(reader.open(path, defaultProfile()).isOk());
  EXPECT_EQ(readAll(reader).samples.size(), 30u * 4 + 100 + 1 + 5 + 2);
  std::remove(path.c_str());
  EXPECT_EQ(reader.open(path, defaultProfile()).code, StatusCode::kIoError);
}

}  // namespace
}  // namespace recording
}  // namespace uni_nav
