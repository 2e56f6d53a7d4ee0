// uni_topomap's work as a library: a topological map (goal images at a spacing in metres of travelled path or in
// seconds) from a ROS bag or a phone recording (frames through uni_nav/ros/frame_source.h), in the layout the policy
// node reads (DIR/0.png, 1.png, ... + DIR/topomap.yaml, include/uni_nav/policy/topomap_io.h). Node choice:
// uni_nav::policy::TopomapBuilder (topomap_builder.h). Poses: bag nav_msgs/Odometry or /tf, or the recording's pose
// stream, interpolated at each image's stamp. The map is built as DIR.partial and renamed when complete.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/policy/topomap_builder.h"
#include "uni_nav/ros/frame_source.h"

namespace uni_nav {

struct TopomapJobOptions {
  std::string input;                   ///< a .bag or .mcap (by content)
  std::string out;                     ///< the map directory
  std::optional<double> spacing_m;     ///< a node every D metres of travelled path (needs poses)
  std::optional<double> spacing_s;     ///< or every T seconds of capture time
  std::string image_topic;             ///< FrameSourceOptions::image_topic
  std::string odom_topic;              ///< bag: nav_msgs/Odometry topic ("" = the first); MCAP: the pose stream's
  std::string tf_frames;               ///< bag without odometry: "WORLD:BODY" from /tf ("" = chosen)
  std::string profile;                 ///< MCAP: recording profile file
  std::optional<double> start, end;    ///< seconds after the input's start (end exclusive)
  std::optional<double> smooth;        ///< s: positions averaged before integrating the path (builder default)
  std::optional<double> max_speed;     ///< m/s: faster pose steps are jumps (builder default)
  int max_width = 0;                   ///< downscale wider images to this width (0 = keep)
  bool include_last = false;           ///< the final frame is a node too
  bool force = false;                  ///< replace an existing, non-empty DIR

  /// Every problem (no input, not exactly one spacing, spacing <= 0, no --out, bad range, ...), "" when none.
  std::vector<std::string> validate() const;
};

struct TopomapJobResult {
  std::string out;  ///< the map directory written (normalised)
  std::string source_type, image_topic, image_type;
  std::string pose_type, pose_topic;  ///< "odometry", "tf", "vio" or "none"
  size_t pose_count = 0;
  size_t nodes = 0;
  policy::TopomapStats stats;
  policy::SpacingMode mode = policy::SpacingMode::kSeconds;
  double spacing = 0.0;
  int source_width = 0, source_height = 0;   ///< the input's image size
  int image_width = 0, image_height = 0;     ///< node 0 as written
  bool mixed_sizes = false;
  uint64_t undecodable = 0;
  std::string first_undecodable;
  std::vector<std::string> input_problems;
  uint64_t input_problem_count = 0;
  double wall_s = 0.0;

  /// The summary uni_topomap prints (several lines).
  std::string summary(const std::string& input) const;
};

/// Builds the map. Bad input (unreadable, no image topic, metres without poses, time going backwards, no node):
/// kBadInput; writing the map: kFailure. Nothing is left under options.out on failure. `progress` (optional) gets
/// a line every 2 s.
JobStatus makeTopomap(const TopomapJobOptions& options, TopomapJobResult* result,
                      const std::function<void(const std::string&)>& progress = {});

}  // namespace uni_nav
