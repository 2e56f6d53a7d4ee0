// Signal processing of the protocol audit (audit.h): attitude and world-vertical acceleration from the IMU
// (complementary filter), height change from vertical acceleration alone (double integration, zero vertical velocity
// at both ends of a window), stepping impulses, and the ground-plane step profile of one LiDAR depth image in the
// corridor ahead of the rollator. Pure functions; time is an argument. ROS-free.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace uni_nav {
namespace audit {

/// One IMU sample in the REP-103 camera body axes (x forward, y left, z up): specific force (m/s^2, +g up at rest)
/// and angular rate (rad/s).
struct ImuPoint {
  double t = 0;
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
};

/// Attitude (world_from_body, yaw arbitrary) by a complementary filter: the gyro integrated, the tilt pulled towards
/// the accelerometer's gravity direction with time constant `tau_s` (longer: less disturbed by the walker's own
/// accelerations, slower to correct gyro drift). The first call initialises from the accelerometer.
class AttitudeFilter {
 public:
  explicit AttitudeFilter(double tau_s = 2.0) : tau_(tau_s) {}
  void update(const ImuPoint& p);
  bool ready() const { return ready_; }
  const Eigen::Quaterniond& worldFromBody() const { return q_; }
  /// The world's up direction in the body frame.
  Eigen::Vector3d upInBody() const { return q_.conjugate() * Eigen::Vector3d::UnitZ(); }
  /// World-vertical acceleration (gravity removed, m/s^2) of a specific force in the body frame.
  double verticalAcceleration(const Eigen::Vector3d& accel) const;

 private:
  double tau_;
  bool ready_ = false;
  double last_t_ = 0;
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
};

constexpr double kGravity = 9.80665;

struct VerticalSample {
  double t = 0;
  double a = 0;  ///< world-vertical acceleration, gravity removed, m/s^2
};

/// Height (m, relative to the first sample) over samples [i0, i1] of `a` by double integration, with the vertical
/// velocity zero at both ends: the window's mean acceleration is removed first (that also removes a constant bias).
/// One value per sample.
std::vector<double> integrateHeight(const std::vector<VerticalSample>& a, size_t i0, size_t i1);

/// Stepping impulses: local maxima of |a - running mean over `mean_window_s`| above `threshold`, at least
/// `min_separation_s` apart (the larger wins). Returns their sample indices.
std::vector<size_t> findImpulses(const std::vector<VerticalSample>& a, double threshold, double min_separation_s,
                                 double mean_window_s = 1.0);

/// The largest rise (sign +1) or fall (sign -1) of z over [0, n): z[j] - z[i] (times sign) for i < j, with j - i
/// spanning at most `max_span` samples (0: any). Returns the change (>= 0 after the sign) and the indices.
double largestChange(const std::vector<double>& z, int sign, size_t max_span, size_t* i_out, size_t* j_out);

// --- Depth ------------------------------------------------------------------------------------------------------------

struct DepthIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

struct StepProfileOptions {
  double corridor_half_width_m = 0.35;  ///< lateral extent ahead of the rollator (its width is about 0.6 m)
  double min_distance_m = 0.3, max_distance_m = 2.5;  ///< forward range looked at
  double bin_m = 0.05;                  ///< forward bins
  int min_points = 6;                   ///< points a bin needs
  int pixel_stride = 2;                 ///< every n-th pixel in u and v
  double level_span_m = 0.2;            ///< each side of an edge: this much ground, flat within flat_tolerance_m
  double flat_tolerance_m = 0.025;
  double max_gap_m = 0.6;               ///< an edge may hide this much ground behind it (a step down)
};

/// What one depth image shows ahead: the ground level near the rollator and the largest step edge in the corridor.
struct StepProfile {
  bool ground = false;       ///< enough ground near the rollator
  double ground_height = 0;  ///< of the nearest ground below the camera (negative: the camera height)
  bool step = false;         ///< an edge with flat ground on both sides
  double step_m = 0;         ///< far level - near level (positive: a step up)
  double distance_m = 0;     ///< forward distance of the edge
  int bins = 0;              ///< bins with enough points
};

/// Back-projects the depth image (z-depth metres, row-major, NaN or <= 0 invalid) with the intrinsics, expresses every
/// point in a gravity-aligned frame of the camera (`up_optical`: the world's up in the camera optical frame, x right,
/// y down, z forward; forward = the optical axis made horizontal), keeps the corridor ahead, and bins the heights by
/// forward distance (median per bin). The nearest levelled bins give the ground; an edge is the place where two flat
/// levels meet (up to two bins between them may straddle a vertical face, or hidden ground may separate them) and
/// their difference is the step.
StepProfile analyzeStepProfile(const float* depth, int width, int height, const DepthIntrinsics& K,
                               const Eigen::Vector3d& up_optical, const StepProfileOptions& options);

/// R_body_optical: the camera optical frame (x right, y down, z forward) in the body frame (x forward, y left, z up).
Eigen::Matrix3d bodyFromOptical();

}  // namespace audit
}  // namespace uni_nav
