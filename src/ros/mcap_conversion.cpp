#include "uni_nav/ros/mcap_conversion.h"

#include <tf2_msgs/TFMessage.h>

#include <functional>

namespace uni_nav {

using mcap::Status;
using mcap::StatusCode;

ros::Time toRosTime(const mcap::Time& t) {
  if (t.sec < 0) return ros::Time(0, 1);
  ros::Time r;
  r.sec = static_cast<uint32_t>(t.sec);
  r.nsec = t.nsec;
  if (r.isZero()) r.nsec = 1;
  return r;
}

ros::Time toRosTime(uint64_t ns) {
  ros::Time r;
  r.sec = static_cast<uint32_t>(ns / 1000000000ull);
  r.nsec = static_cast<uint32_t>(ns % 1000000000ull);
  if (r.isZero()) r.nsec = 1;
  return r;
}

namespace {
std_msgs::Header header(const mcap::Time& stamp, const std::string& frame) {
  std_msgs::Header h;
  h.stamp = toRosTime(stamp);
  h.frame_id = frame;
  return h;
}
}  // namespace

sensor_msgs::CompressedImage toRos(const mcap::CompressedImage& m) {
  sensor_msgs::CompressedImage r;
  r.header = header(m.stamp, m.frame_id);
  r.format = m.format;
  r.data = m.data;
  return r;
}

sensor_msgs::Image toRos(const mcap::RawImage& m) {
  sensor_msgs::Image r;
  r.header = header(m.stamp, m.frame_id);
  r.width = m.width;
  r.height = m.height;
  r.encoding = m.encoding;
  r.is_bigendian = 0;
  r.step = m.step;
  r.data = m.data;
  return r;
}

sensor_msgs::CameraInfo toRos(const mcap::CameraCalibration& m) {
  sensor_msgs::CameraInfo r;
  r.header = header(m.stamp, m.frame_id);
  r.width = m.width;
  r.height = m.height;
  r.distortion_model = m.distortion_model;
  r.D = m.D;
  std::copy(m.K.begin(), m.K.end(), r.K.begin());
  std::copy(m.R.begin(), m.R.end(), r.R.begin());
  std::copy(m.P.begin(), m.P.end(), r.P.begin());
  return r;
}

sensor_msgs::NavSatFix toRos(const mcap::LocationFix& m) {
  sensor_msgs::NavSatFix r;
  r.header = header(m.stamp, m.frame_id);
  r.status.status = sensor_msgs::NavSatStatus::STATUS_FIX;
  r.status.service = sensor_msgs::NavSatStatus::SERVICE_GPS;
  r.latitude = m.latitude;
  r.longitude = m.longitude;
  r.altitude = m.altitude;
  std::copy(m.position_covariance.begin(), m.position_covariance.end(), r.position_covariance.begin());
  r.position_covariance_type = m.position_covariance_type;
  return r;
}

sensor_msgs::Imu toRos(const mcap::Imu& m) {
  sensor_msgs::Imu r;
  r.header = header(m.stamp, m.frame_id);
  copyXyzw(m.orientation, &r.orientation);
  std::copy(m.orientation_covariance.begin(), m.orientation_covariance.end(), r.orientation_covariance.begin());
  copyXyz(m.angular_velocity, &r.angular_velocity);
  std::copy(m.angular_velocity_covariance.begin(), m.angular_velocity_covariance.end(),
            r.angular_velocity_covariance.begin());
  copyXyz(m.linear_acceleration, &r.linear_acceleration);
  std::copy(m.linear_acceleration_covariance.begin(), m.linear_acceleration_covariance.end(),
            r.linear_acceleration_covariance.begin());
  return r;
}

geometry_msgs::PoseStamped toRos(const mcap::PoseInFrame& m) {
  geometry_msgs::PoseStamped r;
  r.header = header(m.stamp, m.frame_id);
  copyXyz(m.position, &r.pose.position);
  copyXyzw(m.orientation, &r.pose.orientation);
  return r;
}

geometry_msgs::TransformStamped toRos(const mcap::FrameTransform& m) {
  geometry_msgs::TransformStamped r;
  r.header = header(m.stamp, m.parent_frame_id);
  r.child_frame_id = m.child_frame_id;
  copyXyz(m.translation, &r.transform.translation);
  copyXyzw(m.rotation, &r.transform.rotation);
  return r;
}

uni_nav::RawAudio toRos(const mcap::RawAudio& m) {
  uni_nav::RawAudio r;
  r.header.stamp = toRosTime(m.stamp);
  r.format = m.format;
  r.sample_rate = m.sample_rate;
  r.number_of_channels = m.number_of_channels;
  r.data = m.data;
  return r;
}

const std::string& ChannelConverter::callerid() const { return callerid_; }

namespace {

// ros1 channels: the bytes are already a ROS 1 message.
class Ros1Passthrough : public ChannelConverter {
 public:
  Ros1Passthrough(std::string type, std::string md5, std::string definition, bool latching, std::string callerid)
      : type_(std::move(type)), md5_(std::move(md5)), definition_(std::move(definition)), latching_(latching) {
    callerid_ = std::move(callerid);
  }
  const std::string& rosType() const override { return type_; }
  bool latching() const override { return latching_; }
  void describe(topic_tools::ShapeShifter* p) const override { p->morph(md5_, type_, definition_, latching_ ? "1" : "0"); }
  Status convert(const mcap::Message& m, topic_tools::ShapeShifter* out, ros::Time*) const override {
    out->morph(md5_, type_, definition_, latching_ ? "1" : "0");
    ros::serialization::IStream is(const_cast<uint8_t*>(m.data), static_cast<uint32_t>(m.data_size));
    out->read(is);
    return Status::ok();
  }

 private:
  std::string type_, md5_, definition_;
  bool latching_;
};

// Foxglove / IMU schemas in protobuf or JSON: decode, read the typed struct, convert.
template <typename Typed, typename RosMsg>
class TypedConverter : public ChannelConverter {
 public:
  TypedConverter(std::unique_ptr<mcap::MessageDecoder> decoder, std::string topic)
      : decoder_(std::move(decoder)), topic_(std::move(topic)), type_(ros::message_traits::DataType<RosMsg>::value()) {}
  const std::string& rosType() const override { return type_; }
  void describe(topic_tools::ShapeShifter* p) const override { describeAs<RosMsg>(p); }
  Status convert(const mcap::Message& m, topic_tools::ShapeShifter* out, ros::Time* stamp) const override {
    mcap::Value v;
    Status s = decoder_->decode(m.data, m.data_size, &v);
    if (!s) return s;
    Typed typed;
    s = mcap::fromValue(v, &typed);
    if (!s) return Status(s.code, "topic '" + topic_ + "': " + s.message);
    const RosMsg ros_msg = toRos(typed);
    if (stamp) *stamp = stampOf(ros_msg);
    toShapeShifter(ros_msg, out);
    return Status::ok();
  }

 private:
  template <typename M>
  static ros::Time stampOf(const M& msg) {
    return msg.header.stamp;
  }
  std::unique_ptr<mcap::MessageDecoder> decoder_;
  std::string topic_, type_;
};

// FrameTransform channels become tf2_msgs/TFMessage (one transform per message), as tf expects.
class TfConverter : public ChannelConverter {
 public:
  TfConverter(std::unique_ptr<mcap::MessageDecoder> decoder, std::string topic)
      : decoder_(std::move(decoder)), topic_(std::move(topic)), type_(ros::message_traits::DataType<tf2_msgs::TFMessage>::value()) {}
  const std::string& rosType() const override { return type_; }
  bool latching() const override { return topic_ == "/tf_static" || topic_ == "tf_static"; }
  void describe(topic_tools::ShapeShifter* p) const override { describeAs<tf2_msgs::TFMessage>(p, latching()); }
  Status convert(const mcap::Message& m, topic_tools::ShapeShifter* out, ros::Time* stamp) const override {
    mcap::Value v;
    Status s = decoder_->decode(m.data, m.data_size, &v);
    if (!s) return s;
    mcap::FrameTransform typed;
    s = mcap::fromValue(v, &typed);
    if (!s) return Status(s.code, "topic '" + topic_ + "': " + s.message);
    tf2_msgs::TFMessage tf;
    tf.transforms.push_back(toRos(typed));
    if (stamp) *stamp = tf.transforms[0].header.stamp;
    toShapeShifter(tf, out);
    return Status::ok();
  }

 private:
  std::unique_ptr<mcap::MessageDecoder> decoder_;
  std::string topic_, type_;
};

}  // namespace

Status ChannelConverter::create(const mcap::Channel& channel, const mcap::Schema* schema,
                                std::unique_ptr<ChannelConverter>* out) {
  const std::string schema_name = schema ? schema->name : std::string();
  if (channel.message_encoding == "ros1") {
    if (!schema || schema->encoding != "ros1msg")
      return Status(StatusCode::kUnsupported, "ros1 channel without a ros1msg schema");
    std::string md5;
    const auto it = channel.metadata.find("md5sum");
    const std::string definition(schema->data.begin(), schema->data.end());
    Status s = mcap::ros1Md5(schema->name, definition, &md5);
    if (it != channel.metadata.end() && it->second != "*" && s && it->second != md5)
      return Status(StatusCode::kInvalidRecord, "md5sum " + it->second + " in the channel metadata, " + md5 +
                                                    " computed from the schema");
    if (!s) {
      if (it == channel.metadata.end()) return s;
      md5 = it->second;
    }
    const auto latch = channel.metadata.find("latching");
    const bool latching = latch != channel.metadata.end() && (latch->second == "1" || latch->second == "true");
    const auto caller = channel.metadata.find("callerid");
    out->reset(new Ros1Passthrough(schema->name, md5, definition, latching,
                                   caller == channel.metadata.end() ? std::string() : caller->second));
    return Status::ok();
  }
  if (channel.message_encoding != "protobuf" && channel.message_encoding != "json")
    return Status(StatusCode::kUnsupported, "message encoding '" + channel.message_encoding + "'");
  std::unique_ptr<mcap::MessageDecoder> decoder;
  Status s = mcap::makeDecoder(schema, channel, &decoder);
  if (!s) return s;
  auto strip = [](const std::string& n) {
    const size_t dot = n.find_last_of("./");
    return dot == std::string::npos ? n : n.substr(dot + 1);
  };
  const std::string type = strip(schema_name);
  if (type == "CompressedImage")
    out->reset(new TypedConverter<mcap::CompressedImage, sensor_msgs::CompressedImage>(std::move(decoder), channel.topic));
  else if (type == "RawImage")
    out->reset(new TypedConverter<mcap::RawImage, sensor_msgs::Image>(std::move(decoder), channel.topic));
  else if (type == "CameraCalibration")
    out->reset(new TypedConverter<mcap::CameraCalibration, sensor_msgs::CameraInfo>(std::move(decoder), channel.topic));
  else if (type == "PoseInFrame")
    out->reset(new TypedConverter<mcap::PoseInFrame, geometry_msgs::PoseStamped>(std::move(decoder), channel.topic));
  else if (type == "FrameTransform")
    out->reset(new TfConverter(std::move(decoder), channel.topic));
  else if (type == "LocationFix")
    out->reset(new TypedConverter<mcap::LocationFix, sensor_msgs::NavSatFix>(std::move(decoder), channel.topic));
  else if (type == "RawAudio")
    out->reset(new TypedConverter<mcap::RawAudio, uni_nav::RawAudio>(std::move(decoder), channel.topic));
  else if (type == "Imu")
    out->reset(new TypedConverter<mcap::Imu, sensor_msgs::Imu>(std::move(decoder), channel.topic));
  else
    return Status(StatusCode::kUnsupported, "no ROS conversion for schema '" + schema_name + "'");
  return Status::ok();
}

}  // namespace uni_nav
