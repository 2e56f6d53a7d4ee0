#include "uni_nav/trajectory/mono_estimator.h"

#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "backend_util.h"

namespace uni_nav {
namespace trajectory {

std::vector<std::string> MonoOptions::validate() const {
  std::vector<std::string> p;
  auto in = [&](double v, double lo, double hi, const char* msg) {
    if (!(v >= lo && v <= hi)) p.push_back(msg);
  };
  in(work_width, 160, 4096, "work_width must be in [160, 4096] px");
  in(max_features, 50, 20000, "max_features must be in [50, 20000]");
  in(min_distance_px, 1, 200, "min_distance_px must be in [1, 200] px");
  if (!(quality_level > 0.0 && quality_level < 1.0)) p.push_back("quality_level must be in (0, 1)");
  if (min_features < 8 || min_features > max_features) p.push_back("min_features must be in [8, max_features]");
  in(lk_window_px, 5, 101, "lk_window_px must be in [5, 101] px");
  in(lk_levels, 0, 8, "lk_levels must be in [0, 8]");
  in(max_fb_error_px, 0.05, 20, "max_fb_error_px must be in [0.05, 20] px");
  in(ransac_px, 0.05, 50, "ransac_px must be in [0.05, 50] px");
  in(max_reprojection_px, 0.1, 100, "max_reprojection_px must be in [0.1, 100] px");
  in(init_parallax_deg, 0.05, 45, "init_parallax_deg must be in [0.05, 45] degrees");
  in(min_parallax_deg, 0.0, 45, "min_parallax_deg must be in [0, 45] degrees");
  if (min_points < 6) p.push_back("min_points must be >= 6");
  if (min_init_points < min_points) p.push_back("min_init_points must be >= min_points");
  in(refine_iterations, 0, 50, "refine_iterations must be in [0, 50]");
  in(depth_width, 16, 4096, "depth_width must be in [16, 4096] px");
  if (!(min_tracked_fraction > 0.0 && min_tracked_fraction <= 1.0))
    p.push_back("min_tracked_fraction must be in (0, 1]");
  return p;
}

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kParallaxQuantile = 0.75;  ///< of the tracks' rotation-compensated parallax (initial pair)

struct Observation {
  int frame = 0;
  int kp = 0;
  bool inlier = true;
};

struct Track {
  std::vector<Observation> obs;  ///< in frame order of creation (not sorted)
  bool has_point = false;
  Eigen::Vector3d X = Eigen::Vector3d::Zero();
};

struct FrameData {
  cv::Mat grey;                     ///< the work image (kept while tracking)
  std::vector<cv::Point2f> pts;     ///< tracked / detected corners, work image pixels
  std::vector<Eigen::Vector2d> xy;  ///< normalised image coordinates (z = 1)
  std::vector<int> track;           ///< per point, its track
  PinholeIntrinsics K;              ///< of the work image
  bool textured = false;
  bool posed = false;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  ///< camera_from_world
};

Eigen::Vector2d normalised(const PinholeIntrinsics& K, const cv::Point2f& p) {
  return Eigen::Vector2d((p.x - K.cx) / K.fx, (p.y - K.cy) / K.fy);
}

/// The dominant image motion a -> b (px of a), by phase correlation of quarter-size, Hann-windowed copies.
cv::Point2d globalShift(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat sa, sb, fa, fb;
  cv::resize(a, sa, cv::Size(a.cols / 4, a.rows / 4), 0, 0, cv::INTER_AREA);
  cv::resize(b, sb, sa.size(), 0, 0, cv::INTER_AREA);
  sa.convertTo(fa, CV_32F);
  sb.convertTo(fb, CV_32F);
  cv::Mat window;
  cv::createHanningWindow(window, fa.size(), CV_32F);
  const cv::Point2d d = cv::phaseCorrelate(fa, fb, window);
  return cv::Point2d(d.x * a.cols / sa.cols, d.y * a.rows / sa.rows);
}

Eigen::Vector3d unit(const Eigen::Vector2d& xy) { return Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized(); }

/// The rotation R minimising sum |b - R a|^2 (Kabsch on unit vectors).
Eigen::Matrix3d fitRotation(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) H += a[i] * b[i].transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixV() * D * svd.matrixU().transpose();
}

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// The best pure rotation between two sets of bearings (least squares, then refitted on the best 80 %), and the
/// angle left after it at the given quantile: the rotation-compensated parallax (distant points have none, so a high
/// quantile measures the baseline by the near ones).
double rotationParallax(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                        Eigen::Matrix3d* R_out, double quantile = 0.5) {
  Eigen::Matrix3d R = fitRotation(a, b);
  std::vector<double> res(a.size());
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 0; i < a.size(); ++i) res[i] = angleBetween(R * a[i], b[i]);
    if (pass == 1) break;
    std::vector<double> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 8 / 10, sorted.end());
    const double cut = sorted[sorted.size() * 8 / 10];
    std::vector<Eigen::Vector3d> ka, kb;
    for (size_t i = 0; i < a.size(); ++i)
      if (res[i] <= cut) {
        ka.push_back(a[i]);
        kb.push_back(b[i]);
      }
    if (ka.size() >= 3) R = fitRotation(ka, kb);
  }
  if (R_out) *R_out = R;
  std::nth_element(res.begin(), res.begin() + static_cast<size_t>(quantile * (res.size() - 1)), res.end());
  return res[static_cast<size_t>(quantile * (res.size() - 1))];
}

Eigen::Vector3d transform(const Eigen::Isometry3d& T, const Eigen::Vector3d& X) { return T.linear() * X + T.translation(); }

/// Reprojection error in normalised units; infinity behind the camera.
double reprojection(const Eigen::Isometry3d& T, const Eigen::Vector3d& X, const Eigen::Vector2d& xy) {
  const Eigen::Vector3d p = transform(T, X);
  if (p.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  return (p.head<2>() / p.z() - xy).norm();
}

/// Linear (DLT) triangulation from several views, then Gauss-Newton on the reprojection error. False when
/// degenerate or behind a camera.
bool triangulate(const std::vector<const Eigen::Isometry3d*>& poses, const std::vector<Eigen::Vector2d>& xy,
                 Eigen::Vector3d* X_out) {
  const size_t n = poses.size();
  Eigen::MatrixXd A(2 * n, 4);
  for (size_t i = 0; i < n; ++i) {
    Eigen::Matrix<double, 3, 4> P = poses[i]->matrix().topRows<3>();
    A.row(2 * i) = xy[i].x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = xy[i].y() * P.row(2) - P.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h(3)) < 1e-12) return false;
  Eigen::Vector3d X = h.head<3>() / h(3);
  for (int it = 0; it < 5; ++it) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = transform(*poses[i], X);
      if (p.z() <= 1e-9) return false;
      const double iz = 1.0 / p.z();
      Eigen::Matrix<double, 2, 3> dpi;
      dpi << iz, 0, -p.x() * iz * iz, 0, iz, -p.y() * iz * iz;
      const Eigen::Matrix<double, 2, 3> J = dpi * poses[i]->linear();
      const Eigen::Vector2d r = p.head<2>() * iz - xy[i];
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * r;
    }
    const Eigen::Vector3d dX = JtJ.ldlt().solve(-Jtr);
    if (!dX.allFinite()) return false;
    X += dX;
    if (dX.norm() < 1e-9 * (1.0 + X.norm())) break;
  }
  for (size_t i = 0; i < n; ++i)
    if (transform(*poses[i], X).z() <= 1e-9) return false;
  *X_out = X;
  return X.allFinite();
}

/// The largest angle between the rays to X from the views' centres (radians).
double maxParallax(const std::vector<const Eigen::Isometry3d*>& poses, const Eigen::Vector3d& X) {
  double best = 0;
  for (size_t i = 0; i < poses.size(); ++i)
    for (size_t j = i + 1; j < poses.size(); ++j) {
      const Eigen::Vector3d ci = -(poses[i]->linear().transpose() * poses[i]->translation());
      const Eigen::Vector3d cj = -(poses[j]->linear().transpose() * poses[j]->translation());
      best = std::max(best, angleBetween(X - ci, X - cj));
    }
  return best;
}

cv::Mat toCv(const std::vector<Eigen::Vector2d>& v) {
  cv::Mat m(static_cast<int>(v.size()), 1, CV_64FC2);
  for (size_t i = 0; i < v.size(); ++i) m.at<cv::Vec2d>(static_cast<int>(i)) = cv::Vec2d(v[i].x(), v[i].y());
  return m;
}

void rvecTvecFromIsometry(const Eigen::Isometry3d& T, cv::Mat* rvec, cv::Mat* tvec) {
  cv::Mat R(3, 3, CV_64FC1);
  *tvec = cv::Mat(3, 1, CV_64FC1);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = T.linear()(r, c);
    tvec->at<double>(r) = T.translation()(r);
  }
  cv::Rodrigues(R, *rvec);
}

}  // namespace

struct MonoEstimator::Impl {};

MonoEstimator::MonoEstimator(const MonoOptions& options) : options_(options), impl_(new Impl) {}
MonoEstimator::~MonoEstimator() = default;

namespace {

/// The window's SfM state and steps (see the header comment).
class WindowSfm {
 public:
  explicit WindowSfm(const MonoOptions& o) : o_(o) {}

  /// The front end: corners tracked frame to frame (pyramidal Lucas-Kanade, forward-backward check, essential
  /// matrix RANSAC), new corners where the image has none; each corner's chain of frames is a track.
  void track(const std::vector<Frame>& frames) {
    frames_.resize(frames.size());
    cv::Mat grey;
    const cv::Size win(o_.lk_window_px, o_.lk_window_px);
    const cv::TermCriteria term(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
    for (size_t k = 0; k < frames.size(); ++k) {
      FrameData& fd = frames_[k];
      const Frame& f = frames[k];
      const int W = o_.work_width;
      const int H = std::max(16, static_cast<int>(std::lround(static_cast<double>(f.rgb.rows) * W / f.rgb.cols)));
      fd.K = f.rgb_K.scaled(static_cast<double>(W) / f.rgb.cols, static_cast<double>(H) / f.rgb.rows, W, H);
      cv::cvtColor(f.rgb, grey, cv::COLOR_BGR2GRAY);
      cv::resize(grey, fd.grey, cv::Size(W, H), 0, 0, cv::INTER_AREA);
      // Continue the previous frame's tracks.
      if (k > 0 && !frames_[k - 1].pts.empty()) {
        FrameData& prev = frames_[k - 1];
        std::vector<cv::Point2f> fwd, back;
        std::vector<uint8_t> ok_f, ok_b;
        std::vector<float> err;
        // A fast turn shifts the whole image by more than the pyramid reaches (a pivot at 4 Hz: 20 degrees, a
        // third of the width): the image shift by phase correlation at quarter size is the initial flow.
        const cv::Point2d shift = globalShift(prev.grey, fd.grey);
        int flags = 0;
        if (std::hypot(shift.x, shift.y) >= 4.0) {
          fwd.resize(prev.pts.size());
          for (size_t i = 0; i < prev.pts.size(); ++i)
            fwd[i] = prev.pts[i] + cv::Point2f(static_cast<float>(shift.x), static_cast<float>(shift.y));
          flags = cv::OPTFLOW_USE_INITIAL_FLOW;
        }
        cv::calcOpticalFlowPyrLK(prev.grey, fd.grey, prev.pts, fwd, ok_f, err, win, o_.lk_levels, term, flags);
        cv::calcOpticalFlowPyrLK(fd.grey, prev.grey, fwd, back, ok_b, err, win, o_.lk_levels, term);
        std::vector<int> from;
        std::vector<Eigen::Vector2d> pa, pb;
        for (size_t i = 0; i < prev.pts.size(); ++i) {
          if (!ok_f[i] || !ok_b[i]) continue;
          const cv::Point2f d = back[i] - prev.pts[i];
          if (d.x * d.x + d.y * d.y > o_.max_fb_error_px * o_.max_fb_error_px) continue;
          if (fwd[i].x < 0 || fwd[i].y < 0 || fwd[i].x > W - 1 || fwd[i].y > H - 1) continue;
          from.push_back(static_cast<int>(i));
          pa.push_back(prev.xy[i]);
          pb.push_back(normalised(fd.K, fwd[i]));
        }
        std::vector<uint8_t> keep(from.size(), 1);
        if (from.size() >= 8) {
          cv::Mat inliers;
          cv::Mat E = cv::findEssentialMat(toCv(pa), toCv(pb), 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999,
                                           o_.ransac_px / fd.K.fx, inliers);
          if (!E.empty() && !inliers.empty())
            for (size_t i = 0; i < from.size(); ++i) keep[i] = inliers.at<uint8_t>(static_cast<int>(i));
        } else {
          keep.assign(from.size(), 0);
        }
        if (getenv("UNI_MONO_DEBUG")) fprintf(stderr, "track %zu: %zu prev, %zu fb ok, %d E inliers\n", k, prev.pts.size(), from.size(), (int)std::count(keep.begin(), keep.end(), 1));
        for (size_t i = 0; i < from.size(); ++i) {
          if (!keep[i]) continue;
          const int t = prev.track[from[i]];
          tracks_[t].obs.push_back({static_cast<int>(k), static_cast<int>(fd.pts.size()), true});
          fd.track.push_back(t);
          fd.pts.push_back(fwd[from[i]]);
          fd.xy.push_back(pb[i]);
        }
        prev.grey.release();  // no longer needed
      }
      const size_t tracked = fd.pts.size();
      // New corners away from the tracked ones.
      if (static_cast<int>(fd.pts.size()) < o_.max_features) {
        cv::Mat mask(H, W, CV_8UC1, cv::Scalar(255));
        for (const cv::Point2f& p : fd.pts) cv::circle(mask, p, o_.min_distance_px, cv::Scalar(0), -1);
        std::vector<cv::Point2f> corners;
        cv::goodFeaturesToTrack(fd.grey, corners, o_.max_features - static_cast<int>(fd.pts.size()),
                                o_.quality_level, o_.min_distance_px, mask);
        for (const cv::Point2f& c : corners) {
          const int t = static_cast<int>(tracks_.size());
          tracks_.emplace_back();
          tracks_[t].obs.push_back({static_cast<int>(k), static_cast<int>(fd.pts.size()), true});
          fd.track.push_back(t);
          fd.pts.push_back(c);
          fd.xy.push_back(normalised(fd.K, c));
        }
      }
      fd.textured = static_cast<int>(fd.pts.size()) >= o_.min_features;
      features_.push_back(static_cast<double>(fd.pts.size()));
      tracked_.push_back(static_cast<double>(tracked));
      if (!fd.textured) {  // too little to track from: the tracks end here
        fd.pts.clear();
        fd.xy.clear();
        for (int t : fd.track) tracks_[t].obs.pop_back();
        fd.track.clear();
      }
    }
    if (!frames_.empty()) frames_.back().grey.release();
  }

  double medianFeatures() const { return median(features_); }
  double medianTracked() const { return median(tracked_); }
  int texturedFrames() const {
    int n = 0;
    for (const FrameData& f : frames_) n += f.textured;
    return n;
  }

  /// Bearings of the tracks seen in both frames: (keypoint in a, keypoint in b).
  std::vector<std::pair<int, int>> common(int a, int b) const {
    std::vector<std::pair<int, int>> out;
    const FrameData& fb = frames_[b];
    for (size_t i = 0; i < frames_[a].track.size(); ++i) {
      const int t = frames_[a].track[i];
      if (t < 0) continue;
      for (const Observation& ob : tracks_[t].obs)
        if (ob.frame == b) {
          out.emplace_back(static_cast<int>(i), ob.kp);
          break;
        }
    }
    (void)fb;
    return out;
  }

  /// Finds the initial pair and its points; false when no frame has enough parallax to a reference. References:
  /// the first frame with texture, then (when it has no partner) later ones, n / 8 frames apart.
  bool initialise() {
    const int n = static_cast<int>(frames_.size());
    const int stride = std::max(1, n / 8);
    for (int a = 0; a < n - 1; a += stride) {
      while (a < n && !frames_[a].textured) ++a;
      if (a >= n - 1) break;
      if (initialiseFrom(a)) return true;
    }
    return false;
  }

  bool initialiseFrom(int a) {
    const int n = static_cast<int>(frames_.size());
    ref_ = a;
    for (int b = a + 1; b < n; ++b) {
      if (!frames_[b].textured) continue;
      const auto pairs = common(a, b);
      if (static_cast<int>(pairs.size()) < o_.min_init_points) {
        break;  // the reference's tracks have ended
      }
      std::vector<Eigen::Vector3d> ba, bb;
      std::vector<Eigen::Vector2d> pa, pb;
      for (const auto& p : pairs) {
        pa.push_back(frames_[a].xy[p.first]);
        pb.push_back(frames_[b].xy[p.second]);
        ba.push_back(unit(pa.back()));
        bb.push_back(unit(pb.back()));
      }
      const double parallax = rotationParallax(ba, bb, nullptr, kParallaxQuantile);
      if (getenv("UNI_MONO_DEBUG")) fprintf(stderr, "init a=%d b=%d common=%zu parallax=%.3f deg (median %.3f)\n", a, b, pairs.size(), parallax / kDeg, rotationParallax(ba, bb, nullptr, 0.5) / kDeg);
      max_parallax_ = std::max(max_parallax_, parallax);
      if (parallax < o_.init_parallax_deg * kDeg) continue;
      cv::Mat inliers, R, t;
      const double thr = o_.ransac_px / frames_[a].K.fx;
      cv::Mat E = cv::findEssentialMat(toCv(pa), toCv(pb), 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, thr, inliers);
      if (E.rows != 3 || E.cols != 3) continue;
      const int good = cv::recoverPose(E, toCv(pa), toCv(pb), R, t, 1.0, cv::Point2d(0, 0), inliers);
      if (good < o_.min_init_points) continue;
      FrameData& fa = frames_[a];
      FrameData& fb = frames_[b];
      fa.T = Eigen::Isometry3d::Identity();
      fb.T = isometryFromRvecTvec([&] {
        cv::Mat rv;
        cv::Rodrigues(R, rv);
        return rv;
      }(), t);
      fa.posed = fb.posed = true;
      int made = 0;
      for (size_t i = 0; i < pairs.size(); ++i)
        if (inliers.at<uint8_t>(static_cast<int>(i))) made += triangulateTrack(fa.track[pairs[i].first]);
      if (made < o_.min_init_points) {
        fa.posed = fb.posed = false;
        for (Track& tr : tracks_) {
          tr.has_point = false;
          for (Observation& ob : tr.obs) ob.inlier = true;
        }
        continue;
      }
      second_ = b;
      init_parallax_ = parallax;
      return true;
    }
    return false;
  }

  /// (Re)triangulates track t from its inlier views in posed frames; views beyond max_reprojection_px after the fit
  /// become outliers and the point is refitted once on the rest. True when it has a point now.
  bool triangulateTrack(int t) {
    Track& tr = tracks_[t];
    tr.has_point = false;
    if (tr.obs.size() < 2) return false;
    const double thr = o_.max_reprojection_px / frames_[tr.obs[0].frame].K.fx;
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<const Eigen::Isometry3d*> poses;
      std::vector<Eigen::Vector2d> xy;
      std::vector<Observation*> used;
      for (Observation& ob : tr.obs)
        if (ob.inlier && frames_[ob.frame].posed) {
          poses.push_back(&frames_[ob.frame].T);
          xy.push_back(frames_[ob.frame].xy[ob.kp]);
          used.push_back(&ob);
        }
      if (poses.size() < 2) return false;
      Eigen::Vector3d X;
      if (!triangulate(poses, xy, &X)) return false;
      if (maxParallax(poses, X) < o_.min_parallax_deg * kDeg) return false;
      int dropped = 0;
      for (size_t i = 0; i < poses.size(); ++i)
        if (reprojection(*poses[i], X, xy[i]) > thr) {
          used[i]->inlier = false;
          ++dropped;
        }
      if (dropped == 0) {
        tr.X = X;
        tr.has_point = true;
        return true;
      }
    }
    return false;
  }

  /// PnP for frame k from its tracks' points; guess from the nearest posed frame.
  bool pose(int k) {
    FrameData& fd = frames_[k];
    if (!fd.textured) return false;
    std::vector<cv::Point3d> X;
    std::vector<cv::Point2d> x;
    std::vector<int> kps;
    for (size_t i = 0; i < fd.track.size(); ++i) {
      const int t = fd.track[i];
      if (t < 0 || !tracks_[t].has_point) continue;
      X.emplace_back(tracks_[t].X.x(), tracks_[t].X.y(), tracks_[t].X.z());
      x.emplace_back(fd.xy[i].x(), fd.xy[i].y());
      kps.push_back(static_cast<int>(i));
    }
    if (static_cast<int>(X.size()) < o_.min_points) {
      if (getenv("UNI_MONO_DEBUG")) fprintf(stderr, "pose %d: only %zu correspondences\n", k, X.size());
      return false;
    }
    const cv::Mat K = cv::Mat::eye(3, 3, CV_64FC1);
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    const double thr = o_.ransac_px / fd.K.fx;
    const bool ok = pnpRansacRefined(X, x, K, thr, o_.min_points, &rvec, &tvec, &inliers);
    if (getenv("UNI_MONO_DEBUG")) fprintf(stderr, "pose %d: %zu correspondences, ok %d, %zu inliers (tracked %zu)\n", k, X.size(), ok, inliers.size(), fd.pts.size());
    if (!ok || static_cast<int>(inliers.size()) < o_.min_points) return false;
    fd.T = isometryFromRvecTvec(rvec, tvec);
    fd.posed = true;
    updateInliers(k);
    return true;
  }

  /// Marks frame k's observations inlier / outlier by their reprojection error.
  void updateInliers(int k) {
    FrameData& fd = frames_[k];
    const double thr = o_.max_reprojection_px / fd.K.fx;
    for (size_t i = 0; i < fd.track.size(); ++i) {
      const int t = fd.track[i];
      if (t < 0) continue;
      for (Observation& ob : tracks_[t].obs)
        if (ob.frame == k) ob.inlier = !tracks_[t].has_point || reprojection(fd.T, tracks_[t].X, fd.xy[i]) <= thr;
    }
  }

  /// New points from frame k's tracks that have none yet.
  void extend(int k) {
    for (int t : frames_[k].track)
      if (t >= 0 && !tracks_[t].has_point) triangulateTrack(t);
  }

  void incremental() {
    const int n = static_cast<int>(frames_.size());
    std::vector<int> order;
    for (int k = second_ + 1; k < n; ++k) order.push_back(k);
    for (int k = second_ - 1; k > ref_; --k) order.push_back(k);
    for (int k = ref_ - 1; k >= 0; --k) order.push_back(k);
    extend(ref_);
    int prev = second_, before = ref_;
    for (int k : order) {
      if (k == second_ - 1 || k == ref_ - 1) {  // the order turned back
        prev = k + 1;
        before = -1;
      }
      if (pose(k) || rotateFrom(prev, k) || relativeFrom(before, prev, k)) {
        extend(k);
        before = prev;
        prev = k;
      }
    }
  }

  /// Frame k from posed frame j by the essential matrix of their shared tracks when PnP has too few points and
  /// there is parallax (the view changed faster than points could be triangulated: a pivot with a step): the
  /// direction of the translation from the essential matrix, its length that of the step from i to j (a walker's
  /// speed changes little in 0.25 s). False without a previous step.
  bool relativeFrom(int i, int j, int k) {
    const int n = static_cast<int>(frames_.size());
    if (i < 0 || j < 0 || i >= n || j >= n || !frames_[i].posed || !frames_[j].posed || !frames_[k].textured)
      return false;
    const auto pairs = common(j, k);
    if (getenv("UNI_MONO_DEBUG")) fprintf(stderr, "relative %d %d %d: common %zu\n", i, j, k, pairs.size());
    if (static_cast<int>(pairs.size()) < o_.min_init_points) return false;
    std::vector<Eigen::Vector2d> pj, pk;
    for (const auto& p : pairs) {
      pj.push_back(frames_[j].xy[p.first]);
      pk.push_back(frames_[k].xy[p.second]);
    }
    cv::Mat inliers, R, t;
    cv::Mat E = cv::findEssentialMat(toCv(pj), toCv(pk), 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999,
                                     o_.ransac_px / frames_[k].K.fx, inliers);
    if (E.rows != 3 || E.cols != 3) return false;
    if (cv::recoverPose(E, toCv(pj), toCv(pk), R, t, 1.0, cv::Point2d(0, 0), inliers) < o_.min_init_points)
      return false;
    const Eigen::Vector3d ci = -(frames_[i].T.linear().transpose() * frames_[i].T.translation());
    const Eigen::Vector3d cj = -(frames_[j].T.linear().transpose() * frames_[j].T.translation());
    const double step = (cj - ci).norm() * std::abs(k - j) / std::max(1, std::abs(j - i));
    if (!(step > 0)) return false;
    cv::Mat rv;
    cv::Rodrigues(R, rv);
    const Eigen::Isometry3d kj = isometryFromRvecTvec(rv, t);  // camera_k_from_camera_j, |t| = 1
    Eigen::Isometry3d scaled = kj;
    scaled.translation() *= step;
    frames_[k].T = scaled * frames_[j].T;
    frames_[k].posed = true;
    ++relative_;
    updateInliers(k);
    return true;
  }

  /// Frame k from posed frame j when PnP has too few points and the tracks they share show no parallax beyond a
  /// rotation (turning on the spot, standing): the centre of j, the rotation fitted on the bearings.
  bool rotateFrom(int j, int k) {
    if (j < 0 || j >= static_cast<int>(frames_.size()) || !frames_[j].posed || !frames_[k].textured) return false;
    const auto pairs = common(j, k);
    if (static_cast<int>(pairs.size()) < o_.min_points) return false;
    std::vector<Eigen::Vector3d> bj, bk;
    for (const auto& p : pairs) {
      bj.push_back(unit(frames_[j].xy[p.first]));
      bk.push_back(unit(frames_[k].xy[p.second]));
    }
    Eigen::Matrix3d R;
    if (rotationParallax(bj, bk, &R, kParallaxQuantile) >= o_.init_parallax_deg * kDeg) return false;
    FrameData& fk = frames_[k];
    const Eigen::Vector3d centre = -(frames_[j].T.linear().transpose() * frames_[j].T.translation());
    fk.T.linear() = R * frames_[j].T.linear();
    fk.T.translation() = -(fk.T.linear() * centre);
    fk.posed = true;
    ++rotated_;
    updateInliers(k);
    return true;
  }

  void refine() {
    for (int it = 0; it < o_.refine_iterations; ++it) {
      for (auto& tr : tracks_) {
        for (Observation& ob : tr.obs) ob.inlier = true;
      }
      for (size_t t = 0; t < tracks_.size(); ++t) {
        if (!tracks_[t].has_point) {
          triangulateTrack(static_cast<int>(t));
          continue;
        }
        // Views whose error is beyond the threshold are dropped, then the point refitted on the rest.
        Track& tr = tracks_[t];
        for (Observation& ob : tr.obs) {
          const FrameData& fd = frames_[ob.frame];
          ob.inlier = fd.posed && reprojection(fd.T, tr.X, fd.xy[ob.kp]) <= 2.0 * o_.max_reprojection_px / fd.K.fx;
        }
        triangulateTrack(static_cast<int>(t));
      }
      const cv::Mat K = cv::Mat::eye(3, 3, CV_64FC1);
      for (int k = 0; k < static_cast<int>(frames_.size()); ++k) {
        FrameData& fd = frames_[k];
        if (!fd.posed) {
          pose(k);
          continue;
        }
        updateInliers(k);
        if (k == ref_) continue;
        std::vector<cv::Point3d> X;
        std::vector<cv::Point2d> x;
        for (size_t i = 0; i < fd.track.size(); ++i) {
          const int t = fd.track[i];
          if (t < 0 || !tracks_[t].has_point) continue;
          bool inlier = false;
          for (const Observation& ob : tracks_[t].obs)
            if (ob.frame == k) inlier = ob.inlier;
          if (!inlier) continue;
          X.emplace_back(tracks_[t].X.x(), tracks_[t].X.y(), tracks_[t].X.z());
          x.emplace_back(fd.xy[i].x(), fd.xy[i].y());
        }
        if (static_cast<int>(X.size()) < o_.min_points) continue;
        cv::Mat rvec, tvec;
        rvecTvecFromIsometry(fd.T, &rvec, &tvec);
        cv::solvePnPRefineLM(X, x, K, cv::noArray(), rvec, tvec);
        fd.T = isometryFromRvecTvec(rvec, tvec);
        updateInliers(k);
      }
    }
  }

  /// No parallax anywhere: rotations only (each frame against the reference, else chained through a neighbour).
  void rotationsOnly() {
    const int n = static_cast<int>(frames_.size());
    int a = 0;
    while (a < n && !frames_[a].textured) ++a;
    if (a >= n) return;
    ref_ = a;
    frames_[a].posed = true;
    frames_[a].T = Eigen::Isometry3d::Identity();
    for (int k = a + 1; k < n; ++k) {
      if (!frames_[k].textured) continue;
      for (int j = k - 1; j >= std::max(0, k - 3); --j) {
        if (!frames_[j].posed) continue;
        const auto pairs = common(j, k);
        if (static_cast<int>(pairs.size()) < o_.min_points) continue;
        std::vector<Eigen::Vector3d> bj, bk;
        for (const auto& p : pairs) {
          bj.push_back(unit(frames_[j].xy[p.first]));
          bk.push_back(unit(frames_[k].xy[p.second]));
        }
        Eigen::Matrix3d R;
        rotationParallax(bj, bk, &R);  // bk = R bj: R = camera_k_from_camera_j
        frames_[k].T = Eigen::Isometry3d::Identity();
        frames_[k].T.linear() = R * frames_[j].T.linear();
        frames_[k].posed = true;
        break;
      }
    }
  }

  void output(const std::vector<Frame>& frames, bool with_points, WindowEstimate* out) const {
    const size_t n = frames_.size();
    std::vector<double> reproj, depth_points;
    for (size_t k = 0; k < n; ++k) {
      const FrameData& fd = frames_[k];
      out->pose_valid[k] = fd.posed;
      out->camera_from_world[k] = fd.T;
      if (!fd.posed || !with_points) continue;
      const Frame& f = frames[k];
      const int W = o_.depth_width;
      const int H = std::max(4, static_cast<int>(std::lround(static_cast<double>(f.rgb.rows) * W / f.rgb.cols)));
      const PinholeIntrinsics dK =
          f.rgb_K.scaled(static_cast<double>(W) / f.rgb.cols, static_cast<double>(H) / f.rgb.rows, W, H);
      cv::Mat depth(H, W, CV_32FC1, cv::Scalar(0)), conf(H, W, CV_32FC1, cv::Scalar(0));
      int count = 0;
      for (size_t i = 0; i < fd.track.size(); ++i) {
        const int t = fd.track[i];
        if (t < 0 || !tracks_[t].has_point) continue;
        int views = 0;
        bool inlier = false;
        for (const Observation& ob : tracks_[t].obs) {
          views += ob.inlier && frames_[ob.frame].posed;
          if (ob.frame == static_cast<int>(k)) inlier = ob.inlier;
        }
        if (!inlier) continue;
        const Eigen::Vector3d p = transform(fd.T, tracks_[t].X);
        reproj.push_back((p.head<2>() / p.z() - fd.xy[i]).norm() * fd.K.fx);
        const int u = static_cast<int>(std::lround(dK.fx * p.x() / p.z() + dK.cx));
        const int v = static_cast<int>(std::lround(dK.fy * p.y() / p.z() + dK.cy));
        if (u < 0 || v < 0 || u >= W || v >= H) continue;
        float& z = depth.at<float>(v, u);
        if (z == 0.f || p.z() < z) {
          if (z == 0.f) ++count;
          z = static_cast<float>(p.z());
          conf.at<float>(v, u) = static_cast<float>(views);
        }
      }
      depth_points.push_back(count);
      out->depth[k] = depth;
      out->depth_K[k] = dK;
      out->depth_confidence[k] = conf;
    }
    int points = 0, posed = 0;
    for (const Track& tr : tracks_) points += tr.has_point;
    for (const FrameData& fd : frames_) posed += fd.posed;
    out->diagnostics.emplace_back("points", points);
    out->diagnostics.emplace_back("posed", posed);
    out->diagnostics.emplace_back("rotation_only", rotated_);
    out->diagnostics.emplace_back("essential_only", relative_);
    out->diagnostics.emplace_back("median_reprojection_px", median(reproj));
    out->diagnostics.emplace_back("median_depth_points", median(depth_points));
  }

  int ref_ = 0, second_ = -1, rotated_ = 0, relative_ = 0;
  double init_parallax_ = 0, max_parallax_ = 0;

 private:
  const MonoOptions& o_;
  std::vector<FrameData> frames_;
  std::vector<Track> tracks_;
  std::vector<double> features_, tracked_;
};

}  // namespace

Status MonoEstimator::estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) {
  const std::string where = "mono window " + std::to_string(window_index) + ": ";
  Status s = beginWindow(options_.validate(), frames, where, false, out);
  if (!s) return s;
  const size_t n = frames.size();

  WindowSfm sfm(options_);
  sfm.track(frames);
  out->diagnostics.emplace_back("median_features", sfm.medianFeatures());
  out->diagnostics.emplace_back("median_tracked", sfm.medianTracked());
  const size_t needed = static_cast<size_t>(std::ceil(options_.min_tracked_fraction * n));
  if (static_cast<size_t>(sfm.texturedFrames()) < needed)
    return Status(StatusCode::kUnsupported,
                  where + "too little texture: " + std::to_string(sfm.texturedFrames()) + " of " +
                      std::to_string(n) + " frames have >= " + std::to_string(options_.min_features) +
                      " features (median " + std::to_string(static_cast<int>(sfm.medianFeatures())) + ")");
  const bool initialised = sfm.initialise();
  if (initialised) {
    sfm.incremental();
    sfm.refine();
  } else {
    sfm.rotationsOnly();
  }
  out->diagnostics.emplace_back("no_parallax", initialised ? 0.0 : 1.0);
  out->diagnostics.emplace_back("init_first", sfm.ref_);
  out->diagnostics.emplace_back("init_second", sfm.second_);
  out->diagnostics.emplace_back("init_parallax_deg", (initialised ? sfm.init_parallax_ : sfm.max_parallax_) / kDeg);
  sfm.output(frames, initialised, out);
  size_t posed = 0;
  for (bool v : out->pose_valid) posed += v;
  if (posed < needed)
    return Status(StatusCode::kUnsupported, where + "only " + std::to_string(posed) + " of " + std::to_string(n) +
                                                " frames posed (tracking lost)");
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
