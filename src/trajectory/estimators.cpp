#include "uni_nav/trajectory/estimators.h"

#include <cmath>
#include <cstdlib>

#include "backend_util.h"
#include "uni_nav/trajectory/da3_estimator.h"
#include "uni_nav/trajectory/vio_estimator.h"

namespace uni_nav {
namespace trajectory {

namespace {

Status badParam(const std::string& name, const std::string& what) {
  return Status(StatusCode::kInvalidArgument, "backend option " + name + ": " + what);
}

bool parseBool(const std::string& v, bool* out) {
  if (v == "true" || v == "1") return (*out = true), true;
  if (v == "false" || v == "0") return (*out = false), true;
  return false;
}

bool parseNumber(const std::string& v, double* out) {
  char* end = nullptr;
  *out = std::strtod(v.c_str(), &end);
  return !v.empty() && *end == '\0';
}

// One "rgbd.<field>=value" onto RgbdOptions (the fields a user may want to tune; validate() checks the ranges).
Status applyRgbdParam(const std::string& k, const std::string& v, RgbdOptions* r) {
  const std::string f = k.substr(5);
  double d;
  bool b;
  struct Num {
    const char* name;
    double* field;
  };
  struct Int {
    const char* name;
    int* field;
  };
  struct Flag {
    const char* name;
    bool* field;
  };
  const Num nums[] = {{"min_depth_m", &r->min_depth_m},
                      {"max_depth_m", &r->max_depth_m},
                      {"max_depth_diff_m", &r->max_depth_diff_m},
                      {"max_points_part", &r->max_points_part},
                      {"max_translation_m", &r->max_translation_m},
                      {"max_rotation_deg", &r->max_rotation_deg},
                      {"prior_agreement_m", &r->prior_agreement_m},
                      {"prior_agreement_deg", &r->prior_agreement_deg},
                      {"consistency", &r->consistency},
                      {"min_consistent_fraction", &r->min_consistent_fraction},
                      {"min_depth_fraction", &r->min_depth_fraction},
                      {"min_tracked_fraction", &r->min_tracked_fraction},
                      {"feature_min_distance_px", &r->feature_min_distance_px},
                      {"feature_quality", &r->feature_quality},
                      {"depth_smooth", &r->depth_smooth},
                      {"flow_backward_px", &r->flow_backward_px},
                      {"pnp_reprojection_px", &r->pnp_reprojection_px},
                      {"refine_agreement_m", &r->refine_agreement_m},
                      {"refine_agreement_deg", &r->refine_agreement_deg}};
  const Int ints[] = {{"work_width", &r->work_width},         {"min_confidence", &r->min_confidence},
                      {"max_gap_frames", &r->max_gap_frames}, {"feature_width", &r->feature_width},
                      {"max_features", &r->max_features},     {"flow_window_px", &r->flow_window_px},
                      {"flow_levels", &r->flow_levels},       {"min_pnp_inliers", &r->min_pnp_inliers},
                      {"depth_smooth_px", &r->depth_smooth_px}};
  const Flag flags[] = {{"use_vio_prior", &r->use_vio_prior},     {"keep_unrefined_guess", &r->keep_unrefined_guess},
                        {"feature_guess", &r->feature_guess},     {"refine", &r->refine},
                        {"output_depth", &r->output_depth}};
  for (const Num& n : nums)
    if (f == n.name) {
      if (!parseNumber(v, &d)) return badParam(k, "needs a number");
      *n.field = d;
      return Status::ok();
    }
  for (const Int& n : ints)
    if (f == n.name) {
      if (!parseNumber(v, &d) || d != std::floor(d)) return badParam(k, "needs an integer");
      *n.field = static_cast<int>(d);
      return Status::ok();
    }
  for (const Flag& n : flags)
    if (f == n.name) {
      if (!parseBool(v, &b)) return badParam(k, "needs true or false");
      *n.field = b;
      return Status::ok();
    }
  if (f == "method") {
    if (!parseRgbdMethod(v, &r->method)) return badParam(k, "needs rgbd, rgbd_icp or icp");
    return Status::ok();
  }
  return badParam(k, "unknown rgbd option");
}

// The params of one backend ("<backend>.<name>=value") applied to the options; others are errors.
Status applyParams(const std::string& backend, EstimatorOptions* o) {
  for (const auto& kv : o->params) {
    const std::string& k = kv.first;
    const std::string& v = kv.second;
    double d;
    if (backend == "da3" && k == "da3.stamp_tolerance_s") {
      if (!parseNumber(v, &d) || !(d >= 0.0 && d <= 1.0)) return badParam(k, "needs a number in [0, 1] s");
      o->da3_stamp_tolerance_s = d;
    } else if (backend == "vio" && k == "vio.check_plausibility") {
      if (!parseBool(v, &o->vio_check_plausibility)) return badParam(k, "needs true or false");
    } else if (backend == "vio" && k == "vio.lidar_depth") {
      if (!parseBool(v, &o->vio_lidar_depth)) return badParam(k, "needs true or false");
    } else if (backend == "rgbd" && k.compare(0, 5, "rgbd.") == 0) {
      Status st = applyRgbdParam(k, v, &o->rgbd);
      if (!st) return st;
    } else {
      return badParam(k, "unknown for backend " + backend +
                             " (known: da3.stamp_tolerance_s; vio.check_plausibility, vio.lidar_depth; rgbd.<option> "
                             "of docs/trajectory-recovery.md)");
    }
  }
  return Status::ok();
}

}  // namespace

std::vector<std::string> estimatorNames() { return {"da3", "vio"}; }

Status makeEstimator(const std::string& name, const EstimatorOptions& options, std::unique_ptr<WindowEstimator>* out) {
  EstimatorOptions o = options;
  // Backends are created here.
  if (name == "da3") {
    Status st = applyParams(name, &o);
    if (!st) return st;
    if (o.da3_dir.empty())
      return Status(StatusCode::kInvalidArgument, "backend da3 needs the folder of the DA3 predictions (--da3-dir)");
    *out = std::make_unique<Da3Estimator>(o.da3_dir, o.da3_stamp_tolerance_s);
    return Status::ok();
  }
  if (name == "vio") {
    Status st = applyParams(name, &o);
    if (!st) return st;
    const std::vector<std::string> p = o.vio_check.validate();
    if (!p.empty()) return Status(StatusCode::kInvalidArgument, joinProblems(p));
    *out = std::make_unique<VioEstimator>(o.vio_check_plausibility, o.vio_check, o.vio_lidar_depth);
    return Status::ok();
  }
  if (name == "rgbd") {
    // rgbd_estimator.h builds and runs, but its windows are not yet accurate enough on uni_synth to recover
    // trajectories from (docs/trajectory-recovery.md, "Backends"): refused unless asked for by
    // rgbd.experimental=true (for measuring it).
    bool experimental = false;
    for (auto it = o.params.begin(); it != o.params.end();) {
      if (it->first == "rgbd.experimental") {
        if (!parseBool(it->second, &experimental)) return badParam(it->first, "needs true or false");
        it = o.params.erase(it);
      } else {
        ++it;
      }
    }
    if (!experimental)
      return Status(StatusCode::kUnsupported,
                    "backend 'rgbd' is not available yet: its window estimates are not accurate enough "
                    "(docs/trajectory-recovery.md); use da3 or vio (or --param rgbd.experimental=true to measure it)");
    Status st = applyParams(name, &o);
    if (!st) return st;
    const std::vector<std::string> p = o.rgbd.validate();
    if (!p.empty()) return Status(StatusCode::kInvalidArgument, "backend rgbd: " + joinProblems(p));
    *out = std::make_unique<RgbdEstimator>(o.rgbd);
    return Status::ok();
  }
  if (name == "mono") {
    // mono_estimator.h builds, but its windows are not yet accurate enough on uni_synth to recover
    // trajectories from (docs/trajectory-recovery.md, "Backends"): not offered until they are.
    return Status(StatusCode::kUnsupported, "backend '" + name +
                                                "' is not available yet: its window estimates are not accurate enough "
                                                "(docs/trajectory-recovery.md); use da3 or vio");
  }
  std::string known;
  for (const auto& n : estimatorNames()) known += (known.empty() ? "" : ", ") + n;
  return Status(StatusCode::kInvalidArgument, "unknown backend '" + name + "' (known: " + known + ")");
}

}  // namespace trajectory
}  // namespace uni_nav
