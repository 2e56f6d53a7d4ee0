// MCAP messages -> ROS 1 messages: the typed Foxglove / IMU structs of uni_nav::mcap to the standard ROS types, and
// whole channels to ros messages of their natural ROS type, uniformly as topic_tools::ShapeShifter (so that the same
// converter feeds rosbag::Bag::write and ros::Publisher). ros1-encoded channels pass through byte for byte.
#pragma once

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <ros/time.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>
#include <topic_tools/shape_shifter.h>

#include <memory>
#include <string>

#include "uni_nav/RawAudio.h"
#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/mcap/typed.h"

namespace uni_nav {

/// Copies x, y, z (and w) between any vector / quaternion types with those members (mcap, recording, ROS).
template <typename To, typename From>
void copyXyz(const From& from, To* to) {
  to->x = from.x;
  to->y = from.y;
  to->z = from.z;
}
template <typename To, typename From>
void copyXyzw(const From& from, To* to) {
  copyXyz(from, to);
  to->w = from.w;
}

ros::Time toRosTime(const mcap::Time& t);
/// Nanoseconds of the recording clock -> ros::Time (values below 1 s map to 1 ns: ros::Time(0) means "unset").
ros::Time toRosTime(uint64_t ns);

sensor_msgs::CompressedImage toRos(const mcap::CompressedImage& m);
sensor_msgs::Image toRos(const mcap::RawImage& m);
sensor_msgs::CameraInfo toRos(const mcap::CameraCalibration& m);
sensor_msgs::NavSatFix toRos(const mcap::LocationFix& m);
sensor_msgs::Imu toRos(const mcap::Imu& m);
geometry_msgs::PoseStamped toRos(const mcap::PoseInFrame& m);
geometry_msgs::TransformStamped toRos(const mcap::FrameTransform& m);
uni_nav::RawAudio toRos(const mcap::RawAudio& m);

/// Morphs a ShapeShifter into the type of M (no data).
template <typename M>
void describeAs(topic_tools::ShapeShifter* out, bool latching = false) {
  out->morph(ros::message_traits::MD5Sum<M>::value(), ros::message_traits::DataType<M>::value(),
             ros::message_traits::Definition<M>::value(), latching ? "1" : "0");
}

/// Serialises a ROS message into a ShapeShifter of its type.
template <typename M>
void toShapeShifter(const M& msg, topic_tools::ShapeShifter* out) {
  const uint32_t n = ros::serialization::serializationLength(msg);
  std::vector<uint8_t> buf(n);
  ros::serialization::OStream os(buf.data(), n);
  ros::serialization::serialize(os, msg);
  out->morph(ros::message_traits::MD5Sum<M>::value(), ros::message_traits::DataType<M>::value(),
             ros::message_traits::Definition<M>::value(), "false");
  ros::serialization::IStream is(buf.data(), n);
  out->read(is);
}

/// Converts the messages of one MCAP channel to its ROS type.
class ChannelConverter {
 public:
  virtual ~ChannelConverter() = default;
  /// Picks the conversion for a channel: ros1 channels pass through (md5 from the channel's md5sum metadata, or
  /// computed from the ros1msg schema); Foxglove CompressedImage -> sensor_msgs/CompressedImage, RawImage -> Image,
  /// CameraCalibration -> CameraInfo, PoseInFrame -> geometry_msgs/PoseStamped, FrameTransform ->
  /// tf2_msgs/TFMessage (latched on /tf_static), LocationFix -> NavSatFix, RawAudio -> uni_nav/RawAudio, IMU
  /// (protobuf or JSON) -> sensor_msgs/Imu. Anything else: kUnsupported with the reason (the channel is skipped).
  static mcap::Status create(const mcap::Channel& channel, const mcap::Schema* schema,
                             std::unique_ptr<ChannelConverter>* out);

  /// The ROS type the channel becomes ("sensor_msgs/CompressedImage", ...).
  virtual const std::string& rosType() const = 0;
  /// True for latched ros1 channels (channel metadata latching = 1).
  virtual bool latching() const { return false; }
  /// The ROS 1 connection header callerid from the channel metadata ("" if none).
  virtual const std::string& callerid() const;
  /// Morphs `prototype` into the output type (md5, definition) without data: for advertising before the first message.
  virtual void describe(topic_tools::ShapeShifter* prototype) const = 0;
  /// Converts one message. `stamp` receives the message's own header stamp when it has one (else unchanged).
  virtual mcap::Status convert(const mcap::Message& message, topic_tools::ShapeShifter* out,
                               ros::Time* stamp) const = 0;

 protected:
  std::string callerid_;
};

}  // namespace uni_nav
