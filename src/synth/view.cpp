#include "uni_nav/synth/view.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "uni_nav/synth/recording.h"
#include "uni_nav/synth/route.h"

namespace uni_nav {
namespace synth {

using mcap::Status;
using mcap::StatusCode;

void renderRgbFrame(const FrameScene& frame, const Eigen::Isometry3d& world_from_optical, const Intrinsics& K,
                    const Intrinsics& K_render, RayCaster* caster, cv::Mat* small, cv::Mat* out) {
  renderRgb(frame, world_from_optical, K_render, small, caster);
  if (K_render.width != K.width || K_render.height != K.height) {
    cv::resize(*small, *out, cv::Size(K.width, K.height), 0, 0, cv::INTER_LINEAR);
  } else {
    *out = *small;
  }
}

Intrinsics renderIntrinsics(const Intrinsics& K, double render_scale) {
  const int rw = std::max(16, static_cast<int>(std::lround(K.width * render_scale)));
  const int rh = std::max(16, static_cast<int>(std::lround(K.height * render_scale)));
  return K.scaled(static_cast<double>(rw) / K.width, static_cast<double>(rh) / K.height, rw, rh);
}

Eigen::Isometry3d basePose(double x, double y, double z, double roll, double pitch, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

Eigen::Isometry3d cameraPose(const Eigen::Isometry3d& world_from_base, const CameraMount& m) {
  Eigen::Isometry3d optical = Eigen::Isometry3d::Identity();
  optical.linear() = bodyFromOptical();
  return world_from_base * basePose(m.x, m.y, m.z, m.roll, m.pitch, m.yaw) * optical;
}

Status ViewOptions::validate() const {
  std::string problems;
  auto bad = [&problems](const std::string& p) { problems += (problems.empty() ? "" : "; ") + p; };
  if (width < 16 || width > 8192 || height < 16 || height > 8192) bad("the image size must be in [16, 8192] a side");
  if (!(render_scale > 0.0 && render_scale <= 1.0)) bad("the render scale must be in (0, 1]");
  if (jpeg_quality < 1 || jpeg_quality > 100) bad("the JPEG quality must be in [1, 100]");
  if (!(street_length > 0.0) || !std::isfinite(street_length)) bad("the street length must be a finite number > 0");
  if (problems.empty()) return Status::ok();
  return Status(StatusCode::kInvalidArgument, problems);
}

namespace {

const ViewOptions& checked(const ViewOptions& o) {
  const Status s = o.validate();
  if (!s) throw std::invalid_argument("ViewOptions: " + s.message);
  return o;
}

}  // namespace

StreetView::StreetView(const ViewOptions& options)
    : options_(checked(options)), scene_(options.seed, options.street_length) {
  SynthOptions so;
  so.seed = options.seed;
  so.width = options.width;
  so.height = options.height;
  K_ = rgbIntrinsics(so);
  K_render_ = renderIntrinsics(K_, options.render_scale);
}

void StreetView::render(const Eigen::Isometry3d& world_from_optical, cv::Mat* bgr) {
  scene_.frame(world_from_optical.translation(), kRenderRadius, &frame_);
  renderRgbFrame(frame_, world_from_optical, K_, K_render_, &caster_, &small_, bgr);
}

bool StreetView::encodeJpeg(const cv::Mat& bgr, std::vector<uint8_t>* jpeg) const {
  const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality};
  return cv::imencode(".jpg", bgr, *jpeg, params);
}

}  // namespace synth
}  // namespace uni_nav
