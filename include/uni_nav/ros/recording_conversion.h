// Phone recordings (recording::Sample, REP-103 already) -> the ROS topics a robotics user expects: camera image +
// camera_info for RGB and depth (depth as 32FC1 metres, NaN invalid), confidence, VIO as nav_msgs/Odometry and tf,
// IMU, GPS, audio, and the static transforms between the camera frames.
#pragma once

#include <ros/time.h>
#include <topic_tools/shape_shifter.h>

#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"

namespace uni_nav {

/// Output topic names (relative; the defaults follow the camera driver conventions).
struct RecordingTopics {
  std::string rgb_compressed = "camera/rgb/image_raw/compressed";
  std::string rgb_image = "camera/rgb/image_raw";
  std::string rgb_info = "camera/rgb/camera_info";
  std::string depth_image = "camera/depth/image_raw";
  std::string depth_info = "camera/depth/camera_info";
  std::string confidence = "camera/depth/confidence";
  std::string odometry = "vio/odom";
  std::string imu = "imu/data";
  std::string gps = "gps/fix";
  std::string audio = "audio";
  std::string tf = "/tf";
  std::string tf_static = "/tf_static";

  /// The same names made absolute ("/camera/rgb/image_raw", ...), as a bag stores resolved names.
  RecordingTopics absolute() const {
    RecordingTopics t = *this;
    for (std::string* s : {&t.rgb_compressed, &t.rgb_image, &t.rgb_info, &t.depth_image, &t.depth_info,
                           &t.confidence, &t.odometry, &t.imu, &t.gps, &t.audio, &t.tf, &t.tf_static})
      if (s->empty() || (*s)[0] != '/') *s = "/" + *s;
    return t;
  }
};

struct RosOutput {
  std::string topic;
  ros::Time time;  ///< the recording time of the sample (bag time / publish time)
  topic_tools::ShapeShifter message;
  bool latched = false;
};

class RecordingToRos {
 public:
  /// decode_rgb: also publish the decoded RGB image (bgr8) next to the original JPEG bytes.
  RecordingToRos(const recording::RecordingProfile& profile, const RecordingTopics& topics, bool decode_rgb);

  /// The ROS messages of one sample (none for a calibration: it is published with each image instead).
  mcap::Status convert(const recording::Sample& sample, std::vector<RosOutput>* out);
  /// camera -> camera_optical, camera -> depth_optical, camera -> imu (latched /tf_static), stamped `time`.
  RosOutput staticTransforms(const ros::Time& time) const;
  /// Every topic this converter can publish, each with a message of its type (for advertising up front).
  std::vector<RosOutput> prototypes() const;

 private:
  recording::RecordingProfile profile_;
  RecordingTopics topics_;
  bool decode_rgb_;
  bool have_rgb_calibration_ = false, have_depth_calibration_ = false;
  mcap::CameraCalibration rgb_calibration_, depth_calibration_;
};

}  // namespace uni_nav
