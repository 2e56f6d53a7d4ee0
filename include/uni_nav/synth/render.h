// A small CPU ray caster for the synthetic street: RGB with procedural textures and sun shading, and z-depth, from
// the analytic primitives of a FrameScene (boxes, ramps, the infinite road plane). ROS-free; OpenCV only for images.
//
// Camera model: pinhole, optical frame (x right, y down, z forward), pixel centres at integer coordinates (OpenCV /
// ROS CameraInfo convention): pixel (u, v) looks along K^-1 [u, v, 1]. No distortion.
//
// Speed: primitives are culled and binned into 16x16-pixel tiles per frame (their clipped screen bounds); each ray
// tests only its tile's primitives, nearest lower bound first, and stops when the next one cannot be nearer.
// Textures are band-limited analytically (the pixel footprint on the surface fades fine detail and box-filters
// stripes, joints and window edges), so edges land where the geometry puts them without supersampling.
// Not modelled: cast shadows, reflections, lens distortion, motion blur, sensor noise.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <limits>
#include <vector>

#include "uni_nav/synth/scene.h"

namespace uni_nav {
namespace synth {

struct Intrinsics {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  /// The same camera sampled on another pixel grid: u' = sx (u + 0.5) - 0.5 (and v likewise), size w x h.
  Intrinsics scaled(double sx, double sy, int w, int h) const;
  /// Pixel coordinates of a point in the optical frame (z > 0).
  Eigen::Vector2d project(const Eigen::Vector3d& p) const { return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy}; }
  /// Direction through pixel (u, v) in the optical frame, with z = 1.
  Eigen::Vector3d ray(double u, double v) const { return {(u - cx) / fx, (v - cy) / fy, 1.0}; }
};

/// A ray's nearest surface. With a direction of optical z = 1 (Intrinsics::ray), t is the z-depth.
struct Hit {
  static constexpr int kNothing = -1;  ///< sky
  static constexpr int kRoad = -2;     ///< the road plane z = road_z
  double t = std::numeric_limits<double>::infinity();
  int primitive = kNothing;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  bool hit() const { return primitive != kNothing; }
};

/// Nearest surface along origin + t dir, t > 1e-6, testing every primitive (no tiles): for tests and ground truth.
Hit castRay(const FrameScene& scene, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir);

/// Per-frame ray caster over an image grid.
class RayCaster {
 public:
  static constexpr int kTile = 16;

  /// Culls and bins the scene's primitives for a camera (world_from_optical) and pixel grid.
  void setup(const FrameScene& scene, const Eigen::Isometry3d& world_from_optical, const Intrinsics& K);
  /// The nearest surface through pixel (u, v) (integer pixel of the grid set up); the world direction used is
  /// R K^-1 [u v 1] (optical z = 1), so Hit::t is the z-depth.
  Hit castPixel(int u, int v) const;
  /// The world direction through pixel (u, v) (optical z = 1).
  Eigen::Vector3d direction(double u, double v) const { return R_ * K_.ray(u, v); }
  const Eigen::Vector3d& origin() const { return o_; }

 private:
  struct Prim {
    double rlo[3], rhi[3];  // box corners relative to the camera origin
    double pn[3], pd_rel;   // cutting plane: pn . (p - o) <= pd_rel
    bool plane;
    double tlow;  // lower bound of z-depth over the primitive
    int index;
  };
  Hit cast(const Eigen::Vector3d& d, const std::vector<uint16_t>& candidates) const;

  const FrameScene* scene_ = nullptr;
  Eigen::Vector3d o_;
  Eigen::Matrix3d R_;
  Intrinsics K_;
  double road_rel_z_ = 0;  // road plane height relative to the camera
  int tiles_x_ = 0, tiles_y_ = 0;
  std::vector<Prim> prims_;
  std::vector<std::vector<uint16_t>> tiles_;
};

/// Renders 8-bit BGR (CV_8UC3, K.width x K.height) of the scene from world_from_optical.
void renderRgb(const FrameScene& scene, const Eigen::Isometry3d& world_from_optical, const Intrinsics& K,
               cv::Mat* bgr, RayCaster* caster = nullptr);

/// Renders the z-depth (CV_32FC1 metres; 0 where nothing is hit) and |cos| of the incidence angle (CV_32FC1).
void renderDepth(const FrameScene& scene, const Eigen::Isometry3d& world_from_optical, const Intrinsics& K,
                 cv::Mat* depth, cv::Mat* incidence, RayCaster* caster = nullptr);

}  // namespace synth
}  // namespace uni_nav
