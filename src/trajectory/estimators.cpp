#include "uni_nav/trajectory/estimators.h"

#include <cstdlib>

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
    } else {
      return badParam(k, "unknown for backend " + backend +
                             " (known: da3.stamp_tolerance_s; vio.check_plausibility, vio.lidar_depth)");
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
    if (!p.empty()) {
      std::string m;
      for (const auto& s : p) m += (m.empty() ? "" : "; ") + s;
      return Status(StatusCode::kInvalidArgument, m);
    }
    *out = std::make_unique<VioEstimator>(o.vio_check_plausibility, o.vio_check, o.vio_lidar_depth);
    return Status::ok();
  }
  if (name == "mono" || name == "rgbd") {
    // mono_estimator.h / rgbd_estimator.h build, but their windows are not yet accurate enough on uni_synth to
    // recover trajectories from (docs/trajectory-recovery.md, "Backends"): not offered until they are.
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
