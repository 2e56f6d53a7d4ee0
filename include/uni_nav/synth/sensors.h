// Sensor models of the synthetic phone: LiDAR depth + confidence, ARKit VIO (drift and one failure segment), IMU,
// GPS and audio. ROS-free. Each model draws from its own random stream (random.h), so the streams are independent.
//
// Frames (see docs/synthetic-recordings.md):
//   world      REP-103, x forward along the route start, y left, z up (route.h / scene.h)
//   optical    camera optical frame: x right, y down, z forward (the ground truth's frame)
//   arkit_cam  ARKit camera / device axes: x right, y up, z backward  = optical with y and z negated
//   arkit_world  ARKit world (gravity aligned): y up; -z the initial heading; origin = the camera at t = 0
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/synth/random.h"
#include "uni_nav/synth/route.h"

namespace uni_nav {
namespace synth {

/// optical_from_arkit_cam (a rotation: diag(1, -1, -1)).
Eigen::Matrix3d opticalFromArkitCamera();
/// arkit_world_from_world for a camera that starts at `start` (world) heading along +x.
Eigen::Isometry3d arkitWorldFromWorld(const Eigen::Vector3d& start);

// --- Depth -------------------------------------------------------------------------------------------------------------

struct DepthModel {
  double max_range_m = 5.0;      ///< beyond: invalid (0)
  double far_range_m = 3.5;      ///< beyond: confidence 1, noise x1.5
  double noise = 0.01;           ///< multiplicative, 1 sigma (spatially correlated part + white part)
  /// An edge: |second difference of 1/depth| along u or v above this fraction of 1/depth (0 on any plane).
  double edge_curvature = 0.03;
  double ring_dropout = 0.3;     ///< probability that a pixel next to an edge is dropped
  double speckle_dropout = 0.002;  ///< probability of a random invalid pixel
  double grazing_cos = 0.1;      ///< |cos(incidence)| below this: confidence 1
  double quantum_m = 0.001;      ///< depth is stored rounded to this
};

/// Turns a clean z-depth image (CV_32FC1, 0 = nothing) into the stored depth (CV_32FC1 metres, 0 = invalid) and
/// confidence (CV_8UC1: 0 invalid / low, 1 medium, 2 high). Edges (inverse depth not locally affine, i.e. a depth
/// step or a crease, or a neighbour without depth) are invalid; pixels next to an edge are medium or dropped; far and grazing pixels are medium;
/// confidence 0 always comes with depth 0 (the phone marks low-confidence depth invalid).
void applyDepthModel(const DepthModel& model, uint64_t seed, uint64_t frame, const cv::Mat& clean,
                     const cv::Mat& incidence, cv::Mat* depth, cv::Mat* confidence);

// --- VIO ---------------------------------------------------------------------------------------------------------------

struct VioFailure {
  std::string kind = "none";  ///< "none", "frozen" (pose held, then jumps to the estimate), "jump" (relocalisation:
                              ///< a step in position and yaw, noisy poses while it lasts, the offset stays)
  double t_start = 0, t_end = 0;  ///< seconds since the start; frames with t in [t_start, t_end) are affected
  int64_t frame_start = -1, frame_end = -1;  ///< first and last affected frame
  Eigen::Vector3d jump = Eigen::Vector3d::Zero();  ///< world frame, m ("jump")
  double jump_yaw_deg = 0;
};

/// ARKit-like VIO: the estimate integrates the true motion with a scale error, a yaw drift (per metre walked, plus a
/// random walk) and a position random walk, so the error grows with distance (about 1 %) and not while standing.
class VioSimulator {
 public:
  /// `extra_failures_per_minute` > 0: more failure segments after the first (Poisson, from their own random
  /// stream; SynthOptions::vio_failures_per_minute).
  VioSimulator(uint64_t seed, const Route& route, double duration_s, double fps, double extra_failures_per_minute = 0.0);
  /// arkit_world_from_arkit_cam for frame `frame` at time t, given the true world_from_optical. Frames in order.
  Eigen::Isometry3d step(int64_t frame, double t, const Eigen::Isometry3d& world_from_optical);
  const VioFailure& failure() const { return failure_; }
  const std::vector<VioFailure>& extraFailures() const { return extra_; }
  const Eigen::Isometry3d& arkitWorldFromWorld() const { return a_from_w_; }
  nlohmann::ordered_json describe(double clock_start_s) const;

 private:
  Rng rng_;
  VioFailure failure_;
  std::vector<VioFailure> extra_;
  Eigen::Isometry3d a_from_w_ = Eigen::Isometry3d::Identity();
  double scale_error_ = 0, yaw_per_m_ = 0, yaw_walk_ = 0, pos_walk_ = 0, jitter_ = 0;
  bool started_ = false;
  Eigen::Vector3d prev_true_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d est_p_ = Eigen::Vector3d::Zero();
  double est_yaw_ = 0;
  Eigen::Isometry3d held_ = Eigen::Isometry3d::Identity();
};

// --- IMU ---------------------------------------------------------------------------------------------------------------

struct ImuSample {
  Eigen::Vector3d accel;  ///< specific force, m/s^2, ARKit camera axes (at rest: +9.80665 along "up")
  Eigen::Vector3d gyro;   ///< rad/s, ARKit camera axes
};

class ImuSimulator {
 public:
  static constexpr double kGravity = 9.80665;
  explicit ImuSimulator(uint64_t seed);
  /// Truth (no noise, no bias) and measurement at time t.
  ImuSample truth(const Route& route, double t) const;
  ImuSample measure(const Route& route, double t);
  double accelNoise() const { return accel_noise_; }
  double gyroNoise() const { return gyro_noise_; }
  nlohmann::ordered_json describe() const;

 private:
  Rng rng_;
  Eigen::Vector3d accel_bias_, gyro_bias_;
  double accel_noise_ = 0.02, gyro_noise_ = 0.0015;
};

// --- GPS ---------------------------------------------------------------------------------------------------------------

struct GeoFix {
  double latitude = 0, longitude = 0, altitude = 0;  ///< degrees, degrees, metres
  double cov_east = 0, cov_north = 0, cov_up = 0;    ///< m^2 (reported)
};

/// GPS: the true position in a local tangent plane at a fixed origin (world x along `bearing`, clockwise from
/// north), with a first-order Gauss-Markov error (sigma 2.8 m horizontal, 4.5 m vertical, 20 s) plus white noise.
class GpsSimulator {
 public:
  explicit GpsSimulator(uint64_t seed);
  GeoFix fix(double t, const Eigen::Vector3d& world_position);
  /// World position -> geodetic, without error (the tangent-plane formulas of describe()).
  GeoFix toGeodetic(const Eigen::Vector3d& world_position) const;
  nlohmann::ordered_json describe() const;

 private:
  Rng rng_;
  double lat0_ = 42.2709, lon0_ = -71.8063, alt0_ = 152.0, bearing_deg_ = 0;
  double gm_e_ = 0, gm_n_ = 0, gm_u_ = 0, last_t_ = -1;
};

// --- Audio -------------------------------------------------------------------------------------------------------------

/// 16-bit mono street audio: traffic rumble with passing cars, rollator wheel noise growing with speed, footsteps
/// every step while walking, and the ticks of an accessible pedestrian signal while waiting at a crossing.
class AudioSynth {
 public:
  AudioSynth(uint64_t seed, int sample_rate);
  /// Appends n samples starting at time t0 (calls must be contiguous).
  void generate(const Route& route, double t0, int n, std::vector<int16_t>* out);
  int sampleRate() const { return rate_; }

 private:
  Rng rng_;
  int rate_;
  double lp1_ = 0, lp2_ = 0, hp_prev_in_ = 0, hp_ = 0;
  double last_step_ = -1;
  double step_start_ = -1e9;
  std::vector<double> car_times_;
};

}  // namespace synth
}  // namespace uni_nav
