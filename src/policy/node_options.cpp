#include "uni_nav/policy/node_options.h"

namespace uni_nav {

policy::PolicyOptions PolicyNodeOptions::policyOptions() const {
  policy::PolicyOptions po = policy;
  po.topomap.close_threshold = po.close_threshold;
  po.seed = seed >= 0 ? static_cast<uint64_t>(seed) : 0;
  policy::parseContextMode(context_mode, &po.context.mode);
  policy::parseWaypointScaling(waypoint_scaling, &po.scaling);
  return po;
}

std::vector<std::string> PolicyNodeOptions::validate() const {
  std::vector<std::string> p;
  if (model_file.empty()) p.push_back("~model_file is required (a TorchScript file from export_policy.py)");
  if (image_transport != "compressed" && image_transport != "raw")
    p.push_back("~image_transport must be \"compressed\" or \"raw\" (got \"" + image_transport + "\")");
  if (base_frame.empty()) p.push_back("~base_frame must not be empty");
  if (!(rate > 0.0 && rate <= 100.0)) p.push_back("~rate must be in (0, 100] Hz");
  if (intra_op_threads < 1 || intra_op_threads > 64) p.push_back("~intra_op_threads must be in [1, 64]");
  if (batch_workers < 1 || batch_workers > 64) p.push_back("~batch_workers must be in [1, 64]");
  policy::Optimize optimize_mode;
  if (!policy::parseOptimize(optimize, &optimize_mode))
    p.push_back("~optimize must be \"auto\", \"on\", \"off\" or \"freeze\" (got \"" + optimize + "\")");
  policy::ContextMode cm;
  if (!policy::parseContextMode(context_mode, &cm))
    p.push_back("~context_mode must be \"timestamp\" or \"camera_rate\" (got \"" + context_mode + "\")");
  policy::WaypointScaling ws;
  if (!policy::parseWaypointScaling(waypoint_scaling, &ws))
    p.push_back("~waypoint_scaling must be \"spacing\" or \"max_v_over_rate\" (got \"" + waypoint_scaling + "\")");
  policy::PolicyMode pm;
  if (!policy::parsePolicyMode(mode, &pm))
    p.push_back("~mode must be \"navigate\" or \"explore\" (got \"" + mode + "\")");
  if (!goal_image.empty() && !topomap_dir.empty()) p.push_back("~goal_image and ~topomap_dir are exclusive");
  if (seed < 0) p.push_back("~seed must be >= 0");
  const auto invalid = policyOptions().validate();
  p.insert(p.end(), invalid.begin(), invalid.end());
  return p;
}

}  // namespace uni_nav
