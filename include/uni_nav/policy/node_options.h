// policy_node's private parameters (config/policy.yaml): the node's own options and the policy's, read in one
// visitParams list (the protocol of uni_nav/node_options.h). LibTorch-free; the parsing helpers it uses live in the
// policy library.
#pragma once

#include <string>
#include <vector>

#include "uni_nav/policy/policy.h"

namespace uni_nav {

struct PolicyNodeOptions {
  std::string model_file;                      ///< required: a TorchScript file from export_policy.py
  std::string image_transport = "compressed";  ///< compressed | raw
  std::string base_frame = "base_link";
  std::string camera_frame;  ///< "" = the image header's frame_id
  double rate = 4.0;         ///< Hz, in (0, 100]
  std::string device = "cpu";
  int intra_op_threads = 1;       ///< [1, 64]
  int batch_workers = 2;          ///< [1, 64]
  std::string optimize = "auto";  ///< auto | on | off | freeze
  std::string mode = "navigate";  ///< navigate | explore
  std::string goal_image;
  std::string topomap_dir;
  int goal_node = -1;
  int start_node = 0;
  /// The policy's options; its enums and seed come from the strings and the number below (policyOptions()).
  policy::PolicyOptions policy;
  std::string context_mode = "timestamp";    ///< timestamp | camera_rate
  std::string waypoint_scaling = "spacing";  ///< spacing | max_v_over_rate
  double seed = 0;                           ///< NoMaD noise seed, >= 0 (a double: XML-RPC has no 64-bit integer)

  template <class V>
  void visitParams(V&& v) {
    v("model_file", model_file);
    v("image_transport", image_transport);
    v("base_frame", base_frame);
    v("camera_frame", camera_frame);
    v("rate", rate);
    v("device", device);
    v("intra_op_threads", intra_op_threads);
    v("batch_workers", batch_workers);
    v("optimize", optimize);
    v("mode", mode);
    v("goal_image", goal_image);
    v("topomap_dir", topomap_dir);
    v("goal_node", goal_node);
    v("start_node", start_node);
    v("context_mode", context_mode);
    v("context_spacing", policy.context.spacing);
    v("context_tolerance", policy.context.tolerance);
    v("center_crop", policy.center_crop);
    v("waypoint_index", policy.waypoint_index);
    v("waypoint_scaling", waypoint_scaling);
    v("waypoint_spacing", policy.waypoint_spacing);
    v("max_v", policy.max_v);
    v("frame_rate", policy.frame_rate);
    v("close_threshold", policy.close_threshold);
    v("radius", policy.topomap.radius);
    v("switch_margin", policy.topomap.switch_margin);
    v("confirm_steps", policy.topomap.confirm_steps);
    v("max_backward_jump", policy.topomap.max_backward_jump);
    v("num_samples", policy.num_samples);
    v("seed", seed);
    v("stale_timeout", policy.stale_timeout);
  }
  std::vector<std::string> validate() const;
  /// `policy` with context mode, waypoint scaling, seed and the map's close threshold filled in.
  policy::PolicyOptions policyOptions() const;
};

}  // namespace uni_nav
