#include "uni_nav/trajectory/anchor.h"

#include <cmath>
#include <limits>

#include "uni_nav/trajectory/geometry.h"

namespace uni_nav {
namespace trajectory {

std::vector<std::string> AnchorOptions::validate() const {
  std::vector<std::string> p;
  if (!(saturation_m > 0.0) || !std::isfinite(saturation_m)) p.push_back("anchor.saturation_m must be positive and finite");
  if (!(near_range_m >= 0.0 && near_range_m < saturation_m)) p.push_back("anchor.near_range_m must be in [0, saturation_m)");
  if (min_confidence < 0 || min_confidence > 255) p.push_back("anchor.min_confidence must be in [0, 255]");
  if (!(min_prediction_confidence >= 0.0) || !std::isfinite(min_prediction_confidence))
    p.push_back("anchor.min_prediction_confidence must be >= 0");
  if (min_valid_pixels < 1) p.push_back("anchor.min_valid_pixels must be >= 1");
  if (!(min_valid_fraction >= 0.0 && min_valid_fraction <= 1.0)) p.push_back("anchor.min_valid_fraction must be in [0, 1]");
  if (min_supported_frames < 1) p.push_back("anchor.min_supported_frames must be >= 1");
  if (!(min_supported_fraction >= 0.0 && min_supported_fraction <= 1.0))
    p.push_back("anchor.min_supported_fraction must be in [0, 1]");
  if (support_gap_frames < 1) p.push_back("anchor.support_gap_frames must be >= 1");
  if (!(metric_tolerance >= 0.0 && metric_tolerance <= 1.0)) p.push_back("anchor.metric_tolerance must be in [0, 1]");
  return p;
}

namespace {

// The LiDAR pixel (nearest) that the ray of grid pixel (u, v) passes through; false outside the LiDAR image.
struct RayMap {
  RayMap(const PinholeIntrinsics& from, const PinholeIntrinsics& to)
      : ax(to.fx / from.fx), bx(to.cx - to.fx * from.cx / from.fx), ay(to.fy / from.fy),
        by(to.cy - to.fy * from.cy / from.fy), w(to.width), h(to.height) {}
  bool at(int u, int v, int* lu, int* lv) const {
    const double x = ax * u + bx, y = ay * v + by;
    *lu = static_cast<int>(std::lround(x));
    *lv = static_cast<int>(std::lround(y));
    return *lu >= 0 && *lv >= 0 && *lu < w && *lv < h;
  }
  double ax, bx, ay, by;
  int w, h;
};

}  // namespace

void resampleDepth(const cv::Mat& depth, const PinholeIntrinsics& depth_K, const cv::Mat& confidence,
                   int min_confidence, const PinholeIntrinsics& grid_K, cv::Mat* out) {
  out->create(grid_K.height, grid_K.width, CV_32FC1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  PinholeIntrinsics dk = depth_K;
  dk.width = depth.cols;
  dk.height = depth.rows;
  const RayMap map(grid_K, dk);
  const bool use_conf = !confidence.empty() && confidence.size() == depth.size() && min_confidence > 0;
  for (int v = 0; v < grid_K.height; ++v) {
    float* row = out->ptr<float>(v);
    for (int u = 0; u < grid_K.width; ++u) {
      int lu, lv;
      row[u] = nan;
      if (!map.at(u, v, &lu, &lv)) continue;
      const float d = depth.at<float>(lv, lu);
      if (!(d > 0.0f) || !std::isfinite(d)) continue;
      if (use_conf && confidence.at<uint8_t>(lv, lu) < min_confidence) continue;
      row[u] = d;
    }
  }
}

FrameSupport frameSupport(const cv::Mat& lidar, const cv::Mat& confidence, const PinholeIntrinsics& lidar_K,
                          const cv::Mat& predicted, const PinholeIntrinsics& predicted_K,
                          const cv::Mat& predicted_confidence, const AnchorOptions& o) {
  FrameSupport r;
  if (lidar.empty() || predicted.empty() || !lidar_K.valid() || !predicted_K.valid()) return r;
  if (lidar.type() != CV_32FC1 || predicted.type() != CV_32FC1) return r;
  PinholeIntrinsics lk = lidar_K, pk = predicted_K;
  lk.width = lidar.cols;
  lk.height = lidar.rows;
  pk.width = predicted.cols;
  pk.height = predicted.rows;
  const RayMap map(pk, lk);
  const bool use_conf = !confidence.empty() && confidence.size() == lidar.size() && confidence.type() == CV_8UC1 &&
                        o.min_confidence > 0;
  const bool use_pconf = !predicted_confidence.empty() && predicted_confidence.size() == predicted.size() &&
                         predicted_confidence.type() == CV_32FC1 && o.min_prediction_confidence > 0.0;
  std::vector<float> ratios;
  ratios.reserve(static_cast<size_t>(predicted.rows) * predicted.cols / 2);
  for (int v = 0; v < predicted.rows; ++v) {
    const float* prow = predicted.ptr<float>(v);
    for (int u = 0; u < predicted.cols; ++u) {
      const float d = prow[u];
      if (!(d > 0.0f) || !std::isfinite(d)) continue;
      if (use_pconf && !(predicted_confidence.at<float>(v, u) >= o.min_prediction_confidence)) continue;
      int lu, lv;
      if (!map.at(u, v, &lu, &lv)) {
        ++r.outside;
        continue;
      }
      ++r.predicted_pixels;
      const float s = lidar.at<float>(lv, lu);
      if (!(s > 0.0f) || !std::isfinite(s)) {
        ++r.invalid;
      } else if (use_conf && confidence.at<uint8_t>(lv, lu) < o.min_confidence) {
        ++r.low_confidence;
      } else if (s < o.near_range_m) {
        ++r.near;
      } else if (s >= o.saturation_m) {
        ++r.saturated;
      } else {
        ratios.push_back(s / d);
      }
    }
  }
  r.valid_pixels = static_cast<int>(ratios.size());
  if (!ratios.empty()) r.ratio = median(std::move(ratios));
  r.supported = r.valid_pixels >= o.min_valid_pixels &&
                static_cast<double>(r.valid_pixels) >= o.min_valid_fraction * r.predicted_pixels && r.ratio > 0.0;
  return r;
}

}  // namespace trajectory
}  // namespace uni_nav
