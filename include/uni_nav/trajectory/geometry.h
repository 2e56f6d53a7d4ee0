// Small geometry helpers of trajectory recovery and evaluation: similarity transforms, Umeyama / Horn alignment of
// point sets (Eigen::umeyama), rotation averaging, camera centres. ROS-free.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace uni_nav {
namespace trajectory {

/// A similarity transform x' = s R x + t.
struct Sim3 {
  double s = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return s * (R * x) + t; }
  Sim3 inverse() const;
  Sim3 operator*(const Sim3& o) const;  ///< (this * o)(x) = this(o(x))
};

/// Least-squares alignment dst_i ~ s R src_i + t (Umeyama 1991; with_scale false: s = 1, Horn's rigid alignment).
/// Columns are points; both the same size. False with fewer than 2 points (3 for a rotation that is fixed by
/// the points) or a source without spread when scaling.
bool alignPoints(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, bool with_scale, Sim3* out);

/// RMS of |dst_i - T(src_i)|.
double alignmentRms(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, const Sim3& T);

/// The singular values (descending) of the centred point set: spread along its principal axes (RMS, per point).
Eigen::Vector3d pointSpread(const Eigen::Matrix3Xd& points);

/// Chordal L2 mean of rotations: the rotation nearest (Frobenius) to their sum. Identity for an empty list.
Eigen::Matrix3d meanRotation(const std::vector<Eigen::Matrix3d>& rotations);

/// Angle of a rotation, radians, in [0, pi].
double rotationAngle(const Eigen::Matrix3d& R);

/// Camera centre in the world of a camera_from_world pose: -R^T t.
inline Eigen::Vector3d cameraCentre(const Eigen::Isometry3d& camera_from_world) {
  return -camera_from_world.linear().transpose() * camera_from_world.translation();
}

/// Median of the values (copied; NaN for an empty list).
double median(std::vector<double> values);
double median(std::vector<float> values);

}  // namespace trajectory
}  // namespace uni_nav
