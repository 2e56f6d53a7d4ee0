#include "uni_nav/trajectory/geometry.h"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>

namespace uni_nav {
namespace trajectory {

Sim3 Sim3::inverse() const {
  Sim3 r;
  r.s = 1.0 / s;
  r.R = R.transpose();
  r.t = -(r.s * (r.R * t));
  return r;
}

Sim3 Sim3::operator*(const Sim3& o) const {
  Sim3 r;
  r.s = s * o.s;
  r.R = R * o.R;
  r.t = s * (R * o.t) + t;
  return r;
}

bool alignPoints(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, bool with_scale, Sim3* out) {
  if (src.cols() != dst.cols() || src.cols() < 2) return false;
  if (!src.allFinite() || !dst.allFinite()) return false;
  const Eigen::Vector3d spread = pointSpread(src);
  if (with_scale && !(spread(0) > 0.0)) return false;
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, with_scale);
  if (!T.allFinite()) return false;
  Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
  const double s = with_scale ? std::cbrt(sR.determinant()) : 1.0;
  if (!(s > 0.0)) return false;
  out->s = s;
  out->R = sR / s;
  out->t = T.topRightCorner<3, 1>();
  return true;
}

double alignmentRms(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, const Sim3& T) {
  if (src.cols() == 0) return 0.0;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < src.cols(); ++i) sum += (dst.col(i) - T.apply(src.col(i))).squaredNorm();
  return std::sqrt(sum / static_cast<double>(src.cols()));
}

Eigen::Vector3d pointSpread(const Eigen::Matrix3Xd& points) {
  if (points.cols() == 0) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = points.rowwise().mean();
  const Eigen::Matrix3Xd c = points.colwise() - mean;
  Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(c);
  return svd.singularValues() / std::sqrt(static_cast<double>(points.cols()));
}

Eigen::Matrix3d meanRotation(const std::vector<Eigen::Matrix3d>& rotations) {
  if (rotations.empty()) return Eigen::Matrix3d::Identity();
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& r : rotations) sum += r;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

double rotationAngle(const Eigen::Matrix3d& R) {
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  return std::acos(c);
}

namespace {
template <typename T>
double medianOf(std::vector<T>& v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n), v.end());
  const double hi = static_cast<double>(v[n]);
  if (v.size() % 2 == 1) return hi;
  const double lo = static_cast<double>(*std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n)));
  return 0.5 * (lo + hi);
}
}  // namespace

double median(std::vector<double> values) { return medianOf(values); }
double median(std::vector<float> values) { return medianOf(values); }

}  // namespace trajectory
}  // namespace uni_nav
