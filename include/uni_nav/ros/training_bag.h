// Training bags (`mcap_to_bag --trajectory`): a phone recording + its metric trajectory (the recovery output, or a
// plain TUM such as uni_synth's ground truth; trajectory/recovery_output.h) -> one ROS 1 bag per accepted segment
// (per run of it between gaps), holding the original JPEGs and, at each image's capture time, nav_msgs/Odometry of
// the trajectory (linear position, slerp rotation between its samples) in a REP-105 base frame on the ground below
// the camera, plus /tf and /tf_static. Images outside accepted segments are left out and counted. See
// docs/training-data.md.
//
// Topics (absolute):
//   /camera/rgb/image_raw/compressed  sensor_msgs/CompressedImage, the recorded JPEG bytes, bag time = capture time
//   /camera/rgb/camera_info           sensor_msgs/CameraInfo with each image (once a calibration was recorded)
//   /odom                             nav_msgs/Odometry: frames.world (odom) -> frames.base (base_link), stamp = the
//                                     image's header stamp, twist in the base frame (central difference)
//   /tf                               odom -> base_link, base_link -> camera (camera body: its pitch and roll, height)
//   /tf_static                        camera -> camera_optical (+ depth_optical, imu), latched, once
//   /uni_nav/training_bag             std_msgs/String (latched, once): JSON with recording, trajectory, outing,
//                                     segment, part, time range, image count, camera height, frames
#pragma once

#include <rosbag/bag.h>

#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "uni_nav/ros/mcap_to_bag.h"

namespace uni_nav {

struct TrainingBagOptions {
  std::string recording;   ///< REC.mcap
  std::string trajectory;  ///< recovery PREFIX or FILE.tum
  std::string out_dir;     ///< created if missing; bags are OUT_DIR/<outing>_seg<N>[_part<k>].bag
  std::string outing;      ///< "" = the recording's file name without .mcap
  std::string profile = "auto";  ///< as McapToBagOptions::profile ("none" is not allowed: images are a stream)
  /// m; NaN = the profile's mount.camera_height.
  double camera_height = std::numeric_limits<double>::quiet_NaN();
  /// A trajectory stamp must be an image's capture time within this (s); else the trajectory belongs elsewhere.
  double stamp_tolerance = 0.001;
  /// Two trajectory samples further apart than this (s) are a gap: the segment's bag ends, the next part begins.
  double max_gap = 0.5;
  rosbag::compression::CompressionType compression = rosbag::compression::LZ4;
  uint32_t chunk_size = 768 * 1024;
  bool quiet = false;

  /// Every problem (empty: valid).
  std::vector<std::string> validate() const;
};

struct TrainingBagInfo {
  std::string path;  ///< final name
  std::string name;  ///< <outing>_seg<N>[_part<k>]
  int segment = 0;
  int part = -1;  ///< -1: the segment is one run (no _part suffix)
  uint64_t t_start_ns = 0, t_end_ns = 0;  ///< of the trajectory run
  uint64_t images = 0;                    ///< images written (each with its Odometry)
  uint64_t trajectory_samples = 0;
};

struct TrainingBagResult : ConversionOutcome {
  std::vector<TrainingBagInfo> bags;
  std::string outing;
  double camera_height = 0;
  uint64_t images_total = 0;  ///< RGB images in the recording (read)
  uint64_t images_kept = 0;
  /// Images left out, by reason: "rejected_segment" (inside a rejected segment's time range), "gap" (between two
  /// runs of an accepted segment), "outside_trajectory" (anything else).
  std::map<std::string, uint64_t> left_out;
  std::vector<std::string> rejected;  ///< "#<N> <reason>" per rejected segment
  std::string summary_json_path;      ///< OUT_DIR/<outing>.training_bags.json
  std::string summary;                ///< printed on stdout by the tool
};

/// Writes the training bags of one recording. Every bag and the summary JSON are written as .partial and renamed
/// only when everything succeeded: input errors (kInput: the recording does not open, the trajectory does not load,
/// has no accepted segment, does not overlap the recording, or has stamps that match no image) leave nothing under
/// a final name, and nothing at all when found before reading the images. An out_dir that cannot be created or
/// written is kOutput.
TrainingBagResult writeTrainingBags(const TrainingBagOptions& options);

}  // namespace uni_nav
