#include "uni_nav/synth/view_job.h"

#include <time.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "uni_nav/mcap/io.h"

namespace uni_nav {
namespace synth {

using mcap::Status;
using mcap::StatusCode;

namespace {

int64_t nowNs(clockid_t clock) {
  timespec ts;
  ::clock_gettime(clock, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// The view of a valid job: the street long enough to reach 100 m beyond the base.
ViewOptions streetFor(const ViewJob& job) {
  ViewOptions vo = job.view;
  vo.street_length = std::max(vo.street_length, job.x + 100.0);
  return vo;
}

}  // namespace

bool parseNumbers(const std::string& text, size_t n, std::vector<double>* out) {
  out->clear();
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(v)) return false;
    out->push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out->size() == n;
}

bool parseCameraMount(const std::string& text, CameraMount* out) {
  std::vector<double> v;
  if (text == "wheelchair") {
    *out = CameraMount();
  } else if (text == "rollator") {
    *out = CameraMount{0.42, 0.0, 0.40, 0.0, 0.14, 0.0};
  } else if (parseNumbers(text, 6, &v)) {
    *out = CameraMount{v[0], v[1], v[2], v[3], v[4], v[5]};
  } else {
    return false;
  }
  return true;
}

Eigen::Isometry3d cameraOnStreet(const StreetTerrain& terrain, const CameraMount& mount, double x, double y,
                                 double yaw) {
  return cameraPose(basePose(x, y, terrain.at(x, y).z, 0.0, 0.0, yaw), mount);
}

Status ViewJob::validate() const {
  const Status s = view.validate();
  if (!s) return s;
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(yaw))
    return Status(StatusCode::kInvalidArgument, "the base pose must be finite");
  return Status::ok();
}

Status writeViewImage(const ViewJob& job, const std::string& path) {
  Status s = job.validate();
  if (!s) return s;
  StreetView view(streetFor(job));
  const StreetTerrain terrain(view.scene());
  cv::Mat bgr;
  view.render(cameraOnStreet(terrain, job.mount, job.x, job.y, job.yaw), &bgr);
  std::vector<uint8_t> bytes;
  const bool jpg = endsWith(path, ".jpg") || endsWith(path, ".jpeg");
  if (!(jpg ? view.encodeJpeg(bgr, &bytes) : cv::imencode(".png", bgr, bytes)))
    return Status(StatusCode::kIoError, path + ": cannot encode the image");
  return mcap::writeFile(path, std::string(bytes.begin(), bytes.end()));
}

Status benchView(const ViewJob& job, int frames, ViewBench* out) {
  Status s = job.validate();
  if (!s) return s;
  if (frames < 1) return Status(StatusCode::kInvalidArgument, "the benchmark needs at least one frame");
  StreetView view(streetFor(job));
  const StreetTerrain terrain(view.scene());
  *out = ViewBench();
  out->K = view.intrinsics();
  out->K_render = renderIntrinsics(out->K, job.view.render_scale);
  cv::Mat bgr;
  std::vector<uint8_t> jpeg;
  const double period = 0.1;  // a frame every 0.1 s of the drive (10 Hz) at 1 m/s
  for (int k = 0; k < frames; ++k) {
    const double d = k * period;
    const Eigen::Isometry3d pose = cameraOnStreet(terrain, job.mount, job.x + d * std::cos(job.yaw),
                                                  job.y + d * std::sin(job.yaw), job.yaw);
    const int64_t c0 = nowNs(CLOCK_PROCESS_CPUTIME_ID), t0 = nowNs(CLOCK_MONOTONIC);
    view.render(pose, &bgr);
    const int64_t t1 = nowNs(CLOCK_MONOTONIC);
    view.encodeJpeg(bgr, &jpeg);
    const int64_t t2 = nowNs(CLOCK_MONOTONIC), c1 = nowNs(CLOCK_PROCESS_CPUTIME_ID);
    out->render_ms.push_back((t1 - t0) * 1e-6);
    out->encode_ms.push_back((t2 - t1) * 1e-6);
    out->cpu_ms.push_back((c1 - c0) * 1e-6);
  }
  return Status::ok();
}

}  // namespace synth
}  // namespace uni_nav
