// uni_predict's work as a library: a navigation policy run offline over a ROS bag or an MCAP phone recording
// (frames through uni_nav/ros/frame_source.h), stepping as policy_node does live (uni_nav/policy/runner.h: the same
// step schedule on the recording's clock, the same frame handling, the same camera-to-base conversion with the
// camera mount from the bag's tf), writing every step as CSV and every prediction as a bag of uni_nav/Waypoints.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/ros/frame_source.h"

namespace uni_nav {

struct PredictOptions {
  std::string input;       ///< a .bag or .mcap (by content)
  std::string model;       ///< TorchScript policy (scripts/export_policy.py)
  std::string goal_image;  ///< one of goal_image, topomap, explore
  std::string topomap;
  bool explore = false;
  std::string out;          ///< PREFIX: PREFIX.csv and PREFIX.bag
  std::string image_topic;  ///< FrameSourceOptions::image_topic
  double rate = 4.0;        ///< steps per second of recorded time (at the grid times k / rate)
  std::optional<double> start, end;  ///< seconds after the input's start (end exclusive)
  int goal_node = -1, start_node = 0;
  std::string context_mode = "timestamp";  ///< timestamp | camera_rate
  int waypoint_index = 2;
  double waypoint_spacing = 0.0;  ///< <= 0: the model file's
  int num_samples = 8;
  long seed = 0;
  int threads = 2;  ///< batch workers, one torch intra-op thread each
  std::string frame_id = "base_link";  ///< the waypoints' frame
  /// The camera mount (its position and optical-axis heading in frame_id). Unset: base_frame <- the images' frame
  /// from the bag's /tf_static and /tf (as policy_node looks it up), else 0 for what is not given.
  std::optional<double> camera_x, camera_y, camera_yaw;
  bool center_crop = false;
  bool reference_topomap = false;

  std::vector<std::string> validate() const;
};

struct PredictResult {
  std::string csv_path, bag_path;
  std::string image_topic, image_type, model_type;
  bool random_init = false;
  std::string mount;  ///< how the camera mount was found ("tf base_link <- camera_optical", "options", ...)
  uint64_t frames = 0, steps = 0, produced = 0, undecodable = 0, skipped = 0;
  std::map<std::string, uint64_t> reasons;  ///< steps without prediction, by kind of reason
  double median_step_ms = 0.0, wall_s = 0.0;

  /// The summary uni_predict prints (several lines).
  std::string summary(const std::string& input) const;
};

/// Runs the policy over the input. Bad input, a model that does not load or does not fit the options: kBadInput;
/// writing: kFailure. The outputs are written as .partial and renamed; nothing is left on failure. A run without any
/// prediction is ok (result->produced == 0; uni_predict exits 1). `progress` (optional) gets a line now and then.
JobStatus runPrediction(const PredictOptions& options, PredictResult* result,
                        const std::function<void(const std::string&)>& progress = {});

}  // namespace uni_nav
