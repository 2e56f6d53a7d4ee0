// Small helpers shared by the OpenCV window estimators (mono, rgbd). Private to src/trajectory.
#pragma once

#include <opencv2/calib3d.hpp>

#include <algorithm>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

/// "a; b; c".
inline std::string joinProblems(const std::vector<std::string>& problems) {
  std::string s;
  for (const std::string& p : problems) s += (s.empty() ? "" : "; ") + p;
  return s;
}

/// The median (upper middle for an even count); 0 for none. Takes a copy.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// The rigid motion of an OpenCV rotation vector and translation (CV_64F).
inline Eigen::Isometry3d isometryFromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = tvec.at<double>(r);
  }
  return T;
}

/// PnP + RANSAC (EPnP, 200 iterations, confidence 0.999, inlier threshold in `K`'s pixels), then
/// Levenberg-Marquardt on the inliers where there are at least `min_inliers`. False where RANSAC fails or throws;
/// `inliers` as RANSAC found them. P3 / P2: cv::Point3f / 2f or 3d / 2d.
template <typename P3, typename P2>
bool pnpRansacRefined(const std::vector<P3>& object, const std::vector<P2>& image, const cv::Mat& K,
                      double threshold_px, int min_inliers, cv::Mat* rvec, cv::Mat* tvec, std::vector<int>* inliers) {
  try {
    if (!cv::solvePnPRansac(object, image, K, cv::noArray(), *rvec, *tvec, false, 200,
                            static_cast<float>(threshold_px), 0.999, *inliers, cv::SOLVEPNP_EPNP))
      return false;
    if (static_cast<int>(inliers->size()) < min_inliers) return true;
    std::vector<P3> object_in;
    std::vector<P2> image_in;
    for (int i : *inliers) {
      object_in.push_back(object[i]);
      image_in.push_back(image[i]);
    }
    cv::solvePnPRefineLM(object_in, image_in, K, cv::noArray(), *rvec, *tvec);
  } catch (const cv::Exception&) {
    return false;
  }
  return true;
}

/// Every frame has a CV_8UC3 image of the first frame's size and valid intrinsics of that size.
inline Status checkRgbFrames(const std::vector<Frame>& frames, const std::string& where) {
  for (size_t k = 0; k < frames.size(); ++k) {
    const Frame& f = frames[k];
    const std::string at = where + "frame " + std::to_string(k) + " (index " + std::to_string(f.index) + "): ";
    if (f.rgb.empty() || f.rgb.type() != CV_8UC3) return Status(StatusCode::kInvalidArgument, at + "no BGR image");
    if (!f.rgb_K.valid() || f.rgb_K.width != f.rgb.cols || f.rgb_K.height != f.rgb.rows)
      return Status(StatusCode::kInvalidArgument, at + "RGB intrinsics missing or not of the image's size");
    if (f.rgb.size() != frames[0].rgb.size())
      return Status(StatusCode::kInvalidArgument, at + "image size differs from the window's first frame");
  }
  return Status::ok();
}

/// The start of an OpenCV backend's estimate(): invalid options (`problems`), no frames or bad RGB frames as a
/// Status naming `where`; otherwise `out` reset to n frames without poses or depth, `metric` as given.
inline Status beginWindow(const std::vector<std::string>& problems, const std::vector<Frame>& frames,
                          const std::string& where, bool metric, WindowEstimate* out) {
  if (!problems.empty()) return Status(StatusCode::kInvalidArgument, where + "options: " + joinProblems(problems));
  if (frames.empty()) return Status(StatusCode::kInvalidArgument, where + "no frames");
  Status s = checkRgbFrames(frames, where);
  if (!s) return s;
  const size_t n = frames.size();
  *out = WindowEstimate();
  out->metric = metric;
  out->camera_from_world.assign(n, Eigen::Isometry3d::Identity());
  out->pose_valid.assign(n, false);
  out->depth.assign(n, cv::Mat());
  out->depth_K.assign(n, PinholeIntrinsics());
  out->depth_confidence.assign(n, cv::Mat());
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
