// ros1 MCAP messages into ROS C++ types, on the @mcap/core ros1 fixture (sensor_msgs/Imu with md5 metadata,
// std_msgs/String without).
#include <gtest/gtest.h>
#include <sensor_msgs/Imu.h>
#include <std_msgs/String.h>

#include <map>
#include <memory>

#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/ros1_types.h"

namespace uni_nav {
namespace mcap {
namespace {

TEST(Ros1Types, ImuAndStringFromTheRos1Fixture) {
  const char* dir = std::getenv("UNI_NAV_MCAP_FIXTURES");
  ASSERT_NE(dir, nullptr);
  std::unique_ptr<FileSource> src;
  ASSERT_TRUE(FileSource::open(std::string(dir) + "/ros1.mcap", &src).isOk());
  IndexedReader r;
  ASSERT_TRUE(r.open(*src).isOk());
  int imus = 0, strings = 0;
  ASSERT_TRUE(r.readMessages({}, [&](const Message& m, const Channel& c, const Schema* s) {
                 if (checkRos1Type<sensor_msgs::Imu>(c, s)) {
                   sensor_msgs::Imu imu;
                   EXPECT_TRUE(deserializeRos1(m, &imu).isOk());
                   EXPECT_EQ(imu.header.frame_id, "imu_link");
                   EXPECT_EQ(imu.header.seq, m.sequence);
                   EXPECT_GT(imu.linear_acceleration.z, 9.0);
                   ++imus;
                 } else if (checkRos1Type<std_msgs::String>(c, s)) {
                   std_msgs::String str;
                   EXPECT_TRUE(deserializeRos1(m, &str).isOk());
                   EXPECT_FALSE(str.data.empty());
                   ++strings;
                 } else {
                   ADD_FAILURE() << "unexpected channel " << c.topic;
                 }
                 return true;
               }).isOk());
  EXPECT_GT(imus, 0);
  EXPECT_GT(strings, 0);
  EXPECT_EQ(imus + strings, 25);
  // A type that does not match is refused with the reason.
  const Channel& any = r.summary().channels.begin()->second;
  const Status s = checkRos1Type<std_msgs::String>(any, &r.summary().schemas.at(any.schema_id));
  if (r.summary().schemas.at(any.schema_id).name != "std_msgs/String") {
    EXPECT_FALSE(s.isOk());
    EXPECT_NE(s.message.find("not std_msgs/String"), std::string::npos) << s.message;
  }
}

}  // namespace
}  // namespace mcap
}  // namespace uni_nav
