#include "uni_nav/ros/recording_conversion.h"

#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2_msgs/TFMessage.h>

#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "uni_nav/ros/mcap_conversion.h"

namespace uni_nav {

using mcap::Status;
using mcap::StatusCode;

namespace {

geometry_msgs::TransformStamped transform(const ros::Time& t, const std::string& parent, const std::string& child,
                                          const recording::Pose& p) {
  geometry_msgs::TransformStamped tf;
  tf.header.stamp = t;
  tf.header.frame_id = parent;
  tf.child_frame_id = child;
  copyXyz(p.position, &tf.transform.translation);
  copyXyzw(p.orientation, &tf.transform.rotation);
  return tf;
}

template <typename M>
RosOutput output(const std::string& topic, const ros::Time& t, const M& msg, bool latched = false) {
  RosOutput o;
  o.topic = topic;
  o.time = t;
  o.latched = latched;
  toShapeShifter(msg, &o.message);
  return o;
}

template <typename M>
RosOutput prototype(const std::string& topic, bool latched = false) {
  RosOutput o;
  o.topic = topic;
  o.latched = latched;
  describeAs<M>(&o.message, latched);
  return o;
}

}  // namespace

RecordingToRos::RecordingToRos(const recording::RecordingProfile& profile, const RecordingTopics& topics,
                               bool decode_rgb)
    : profile_(profile), topics_(topics), decode_rgb_(decode_rgb) {}

RosOutput RecordingToRos::staticTransforms(const ros::Time& time) const {
  // Camera body (x forward, y left, z up) -> optical (x right, y down, z forward).
  recording::Pose optical;
  optical.orientation = mcap::Quaternion{-0.5, 0.5, -0.5, 0.5};
  recording::Pose identity;
  const auto& f = profile_.frames;
  tf2_msgs::TFMessage tf;
  tf.transforms.push_back(transform(time, f.camera, f.camera_optical, optical));
  if (f.depth_optical != f.camera_optical) tf.transforms.push_back(transform(time, f.camera, f.depth_optical, optical));
  if (f.imu != f.camera) tf.transforms.push_back(transform(time, f.camera, f.imu, identity));
  return output(topics_.tf_static, time, tf, /*latched=*/true);
}

std::vector<RosOutput> RecordingToRos::prototypes() const {
  std::vector<RosOutput> p;
  p.push_back(prototype<sensor_msgs::CompressedImage>(topics_.rgb_compressed));
  if (decode_rgb_) p.push_back(prototype<sensor_msgs::Image>(topics_.rgb_image));
  p.push_back(prototype<sensor_msgs::CameraInfo>(topics_.rgb_info));
  p.push_back(prototype<sensor_msgs::Image>(topics_.depth_image));
  p.push_back(prototype<sensor_msgs::CameraInfo>(topics_.depth_info));
  p.push_back(prototype<sensor_msgs::Image>(topics_.confidence));
  p.push_back(prototype<nav_msgs::Odometry>(topics_.odometry));
  p.push_back(prototype<sensor_msgs::Imu>(topics_.imu));
  p.push_back(prototype<sensor_msgs::NavSatFix>(topics_.gps));
  p.push_back(prototype<uni_nav::RawAudio>(topics_.audio));
  p.push_back(prototype<tf2_msgs::TFMessage>(topics_.tf));
  p.push_back(prototype<tf2_msgs::TFMessage>(topics_.tf_static, true));
  return p;
}

Status RecordingToRos::convert(const recording::Sample& s, std::vector<RosOutput>* out) {
  const ros::Time t = toRosTime(s.log_time);
  const ros::Time stamp = toRosTime(s.stamp);
  using recording::Stream;
  switch (s.stream) {
    case Stream::kRgbCalibration:
      if (const auto* c = s.calibration()) {
        rgb_calibration_ = *c;
        have_rgb_calibration_ = true;
      }
      return Status::ok();
    case Stream::kDepthCalibration:
      if (const auto* c = s.calibration()) {
        depth_calibration_ = *c;
        have_depth_calibration_ = true;
      }
      return Status::ok();
    case Stream::kRgb: {
      const auto* img = s.rgb();
      if (!img) break;
      sensor_msgs::CompressedImage msg = toRos(*img);
      msg.header.frame_id = s.frame_id;
      out->push_back(output(topics_.rgb_compressed, t, msg));
      if (decode_rgb_) {
        const cv::Mat raw(1, static_cast<int>(img->data.size()), CV_8UC1, const_cast<uint8_t*>(img->data.data()));
        const cv::Mat bgr = cv::imdecode(raw, cv::IMREAD_COLOR);
        if (bgr.empty())
          return Status(StatusCode::kInvalidRecord, "RGB frame at " + std::to_string(s.log_time) +
                                                        " ns does not decode as " + img->format);
        sensor_msgs::Image im;
        im.header = msg.header;
        im.width = static_cast<uint32_t>(bgr.cols);
        im.height = static_cast<uint32_t>(bgr.rows);
        im.encoding = "bgr8";
        im.step = static_cast<uint32_t>(bgr.cols * 3);
        im.data.resize(static_cast<size_t>(im.step) * im.height);
        for (int r = 0; r < bgr.rows; ++r) std::memcpy(&im.data[static_cast<size_t>(r) * im.step], bgr.ptr(r), im.step);
        out->push_back(output(topics_.rgb_image, t, im));
      }
      if (have_rgb_calibration_) {
        sensor_msgs::CameraInfo info = toRos(rgb_calibration_);
        info.header = msg.header;
        out->push_back(output(topics_.rgb_info, t, info));
      }
      return Status::ok();
    }
    case Stream::kDepth: {
      const auto* d = s.depth();
      if (!d) break;
      sensor_msgs::Image im;
      im.header.stamp = stamp;
      im.header.frame_id = s.frame_id;
      im.width = d->width;
      im.height = d->height;
      im.encoding = "32FC1";
      im.step = d->width * 4;
      im.data.resize(d->metres.size() * 4);
      if (!d->metres.empty()) std::memcpy(im.data.data(), d->metres.data(), im.data.size());
      out->push_back(output(topics_.depth_image, t, im));
      if (have_depth_calibration_) {
        sensor_msgs::CameraInfo info = toRos(depth_calibration_);
        info.header = im.header;
        out->push_back(output(topics_.depth_info, t, info));
      }
      return Status::ok();
    }
    case Stream::kConfidence: {
      const auto* c = s.confidence();
      if (!c) break;
      sensor_msgs::Image im = toRos(*c);
      im.header.frame_id = s.frame_id;
      out->push_back(output(topics_.confidence, t, im));
      return Status::ok();
    }
    case Stream::kPose: {
      const auto* p = s.pose();
      if (!p) break;
      const auto& f = profile_.frames;
      nav_msgs::Odometry odom;
      odom.header.stamp = stamp;
      odom.header.frame_id = f.world;
      odom.child_frame_id = f.camera;
      copyXyz(p->body.position, &odom.pose.pose.position);
      copyXyzw(p->body.orientation, &odom.pose.pose.orientation);
      out->push_back(output(topics_.odometry, t, odom));
      tf2_msgs::TFMessage tf;
      tf.transforms.push_back(transform(stamp, f.world, f.camera, p->body));
      out->push_back(output(topics_.tf, t, tf));
      return Status::ok();
    }
    case Stream::kImu: {
      const auto* i = s.imu();
      if (!i) break;
      sensor_msgs::Imu msg = toRos(i->imu);
      msg.header.frame_id = s.frame_id;
      out->push_back(output(topics_.imu, t, msg));
      return Status::ok();
    }
    case Stream::kGps: {
      const auto* g = s.gps();
      if (!g) break;
      sensor_msgs::NavSatFix msg = toRos(*g);
      msg.header.frame_id = s.frame_id;
      out->push_back(output(topics_.gps, t, msg));
      return Status::ok();
    }
    case Stream::kAudio: {
      const auto* a = s.audio();
      if (!a) break;
      uni_nav::RawAudio msg = toRos(*a);
      msg.header.frame_id = s.frame_id;
      out->push_back(output(topics_.audio, t, msg));
      return Status::ok();
    }
  }
  return Status(StatusCode::kInvalidRecord, "sample of stream " + std::string(recording::streamName(s.stream)) +
                                                " without its data");
}

}  // namespace uni_nav
