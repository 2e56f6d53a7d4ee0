#include "uni_nav/trajectory/mono_estimator.h"

#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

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
  in(grid_cols, 1, 32, "grid_cols must be in [1, 32]");
  in(grid_rows, 1, 32, "grid_rows must be in [1, 32]");
  in(fast_threshold, 1, 100, "fast_threshold must be in [1, 100]");
  if (min_features < 8 || min_features > max_features) p.push_back("min_features must be in [8, max_features]");
  if (!(match_ratio > 0.0 && match_ratio <= 1.0)) p.push_back("match_ratio must be in (0, 1]");
  in(max_match_gap, 1, 10, "max_match_gap must be in [1, 10]");
  in(ransac_px, 0.05, 50, "ransac_px must be in [0.05, 50] px");
  in(max_reprojection_px, 0.1, 100, "max_reprojection_px must be in [0.1, 100] px");
  in(init_parallax_deg, 0.05, 45, "init_parallax_deg must be in [0.05, 45] degrees");
  in(min_parallax_deg, 0.0, 45, "min_parallax_deg must be in [0, 45] degrees");
  if (min_points < 6) p.push_back("min_points must be >= 6");
  in(refine_iterations, 0, 50, "refine_iterations must be in [0, 50]");
  in(depth_width, 16, 4096, "depth_width must be in [16, 4096] px");
  if (!(min_tracked_fraction > 0.0 && min_tracked_fraction <= 1.0))
    p.push_back("min_tracked_fraction must be in (0, 1]");
  return p;
}

namespace {

constexpr double kDeg = M_PI / 180.0;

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
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  std::vector<Eigen::Vector2d> xy;  ///< normalised image coordinates (z = 1)
  std::vector<int> track;           ///< per keypoint, -1 none
  PinholeIntrinsics K;              ///< of the work image
  bool textured = false;
  bool posed = false;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  ///< camera_from_world
};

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
/// median angle left after it: the rotation-compensated parallax.
double rotationParallax(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                        Eigen::Matrix3d* R_out) {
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
  return median(res);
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

Eigen::Isometry3d isometryFromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = tvec.at<double>(r);
  }
  return T;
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

struct MonoEstimator::Impl {
  cv::Ptr<cv::ORB> orb;
  cv::BFMatcher matcher{cv::NORM_HAMMING};
};

MonoEstimator::MonoEstimator(const MonoOptions& options) : options_(options), impl_(new Impl) {}
MonoEstimator::~MonoEstimator() = default;

namespace {

/// The window's SfM state and steps (see the header comment).
class WindowSfm {
 public:
  WindowSfm(const MonoOptions& o, cv::ORB& orb, cv::BFMatcher& matcher) : o_(o), orb_(orb), matcher_(matcher) {}

  void detect(const std::vector<Frame>& frames) {
    frames_.resize(frames.size());
    cv::Mat grey, small;
    for (size_t k = 0; k < frames.size(); ++k) {
      FrameData& fd = frames_[k];
      const Frame& f = frames[k];
      const int W = o_.work_width;
      const int H = std::max(16, static_cast<int>(std::lround(static_cast<double>(f.rgb.rows) * W / f.rgb.cols)));
      fd.K = f.rgb_K.scaled(static_cast<double>(W) / f.rgb.cols, static_cast<double>(H) / f.rgb.rows, W, H);
      cv::cvtColor(f.rgb, grey, cv::COLOR_BGR2GRAY);
      cv::resize(grey, small, cv::Size(W, H), 0, 0, cv::INTER_AREA);
      std::vector<cv::KeyPoint> all;
      orb_.detect(small, all);
      // The strongest per grid cell.
      const int cells = o_.grid_cols * o_.grid_rows;
      const int per_cell = std::max(1, o_.max_features / cells);
      std::vector<std::vector<cv::KeyPoint>> grid(cells);
      for (const cv::KeyPoint& kp : all) {
        const int cx = std::min(o_.grid_cols - 1, static_cast<int>(kp.pt.x * o_.grid_cols / W));
        const int cy = std::min(o_.grid_rows - 1, static_cast<int>(kp.pt.y * o_.grid_rows / H));
        grid[cy * o_.grid_cols + cx].push_back(kp);
      }
      std::vector<cv::KeyPoint> kept;
      for (auto& cell : grid) {
        cv::KeyPointsFilter::retainBest(cell, per_cell);
        kept.insert(kept.end(), cell.begin(), cell.end());
      }
      orb_.compute(small, kept, fd.descriptors);
      fd.keypoints = kept;
      fd.xy.resize(kept.size());
      for (size_t i = 0; i < kept.size(); ++i)
        fd.xy[i] = Eigen::Vector2d((kept[i].pt.x - fd.K.cx) / fd.K.fx, (kept[i].pt.y - fd.K.cy) / fd.K.fy);
      fd.track.assign(kept.size(), -1);
      fd.textured = static_cast<int>(kept.size()) >= o_.min_features;
      features_.push_back(static_cast<double>(kept.size()));
    }
  }

  double medianFeatures() const { return median(features_); }
  int texturedFrames() const {
    int n = 0;
    for (const FrameData& f : frames_) n += f.textured;
    return n;
  }

  /// Descriptor matches a -> b (ratio test, one to one), verified by an essential matrix; pairs of keypoints.
  std::vector<std::pair<int, int>> match(int a, int b) {
    const FrameData& fa = frames_[a];
    const FrameData& fb = frames_[b];
    std::vector<std::pair<int, int>> out;
    if (fa.descriptors.empty() || fb.descriptors.empty()) return out;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher_.knnMatch(fa.descriptors, fb.descriptors, knn, 2);
    std::vector<int> best_for_b(fb.keypoints.size(), -1);
    std::vector<float> best_dist(fb.keypoints.size(), std::numeric_limits<float>::max());
    for (const auto& m : knn) {
      if (m.empty()) continue;
      if (m.size() == 2 && m[0].distance > o_.match_ratio * m[1].distance) continue;
      const int qa = m[0].queryIdx, tb = m[0].trainIdx;
      if (m[0].distance < best_dist[tb]) {
        best_dist[tb] = m[0].distance;
        best_for_b[tb] = qa;
      }
    }
    std::vector<Eigen::Vector2d> pa, pb;
    for (size_t j = 0; j < best_for_b.size(); ++j)
      if (best_for_b[j] >= 0) {
        out.emplace_back(best_for_b[j], static_cast<int>(j));
        pa.push_back(fa.xy[best_for_b[j]]);
        pb.push_back(fb.xy[j]);
      }
    if (out.size() < 8) return {};
    cv::Mat inliers;
    const double thr = o_.ransac_px / fa.K.fx;
    cv::Mat E = cv::findEssentialMat(toCv(pa), toCv(pb), 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, thr, inliers);
    if (E.empty() || inliers.empty()) return {};
    std::vector<std::pair<int, int>> verified;
    for (size_t i = 0; i < out.size(); ++i)
      if (inliers.at<uint8_t>(static_cast<int>(i))) verified.push_back(out[i]);
    return verified;
  }

  void buildTracks() {
    const int n = static_cast<int>(frames_.size());
    for (int k = 1; k < n; ++k) {
      if (!frames_[k].textured) continue;
      int linked = 0;
      for (int gap = 1; gap <= o_.max_match_gap && k - gap >= 0; ++gap) {
        const int j = k - gap;
        if (!frames_[j].textured) continue;
        if (gap > 1 && linked >= 2 * o_.min_points) break;
        for (const auto& m : match(j, k)) {
          if (frames_[k].track[m.second] >= 0) continue;
          int t = frames_[j].track[m.first];
          if (t < 0) {
            t = static_cast<int>(tracks_.size());
            tracks_.emplace_back();
            tracks_[t].obs.push_back({j, m.first, true});
            frames_[j].track[m.first] = t;
          } else {
            bool in_k = false;
            for (const Observation& ob : tracks_[t].obs) in_k |= ob.frame == k;
            if (in_k) continue;
          }
          tracks_[t].obs.push_back({k, m.second, true});
          frames_[k].track[m.second] = t;
          ++linked;
        }
      }
    }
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
      if (static_cast<int>(pairs.size()) < o_.min_points) {
        if (b > a + o_.max_match_gap) break;  // the reference's tracks have ended
        continue;
      }
      std::vector<Eigen::Vector3d> ba, bb;
      std::vector<Eigen::Vector2d> pa, pb;
      for (const auto& p : pairs) {
        pa.push_back(frames_[a].xy[p.first]);
        pb.push_back(frames_[b].xy[p.second]);
        ba.push_back(unit(pa.back()));
        bb.push_back(unit(pb.back()));
      }
      const double parallax = rotationParallax(ba, bb, nullptr);
      max_parallax_ = std::max(max_parallax_, parallax);
      if (parallax < o_.init_parallax_deg * kDeg) continue;
      cv::Mat inliers, R, t;
      const double thr = o_.ransac_px / frames_[a].K.fx;
      cv::Mat E = cv::findEssentialMat(toCv(pa), toCv(pb), 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, thr, inliers);
      if (E.rows != 3 || E.cols != 3) continue;
      const int good = cv::recoverPose(E, toCv(pa), toCv(pb), R, t, 1.0, cv::Point2d(0, 0), inliers);
      if (good < o_.min_points) continue;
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
      if (made < o_.min_points) {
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
    if (static_cast<int>(X.size()) < o_.min_points) return false;
    const cv::Mat K = cv::Mat::eye(3, 3, CV_64FC1);
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    const double thr = o_.ransac_px / fd.K.fx;
    bool ok = false;
    try {
      ok = cv::solvePnPRansac(X, x, K, cv::noArray(), rvec, tvec, false, 200, static_cast<float>(thr), 0.999,
                              inliers, cv::SOLVEPNP_EPNP);
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok || static_cast<int>(inliers.size()) < o_.min_points) return false;
    std::vector<cv::Point3d> Xi;
    std::vector<cv::Point2d> xi;
    for (int i : inliers) {
      Xi.push_back(X[i]);
      xi.push_back(x[i]);
    }
    cv::solvePnPRefineLM(Xi, xi, K, cv::noArray(), rvec, tvec);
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
    for (int k : order)
      if (pose(k)) extend(k);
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
      for (int j = k - 1; j >= std::max(0, k - o_.max_match_gap); --j) {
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
    out->diagnostics.emplace_back("median_reprojection_px", median(reproj));
    out->diagnostics.emplace_back("median_depth_points", median(depth_points));
  }

  int ref_ = 0, second_ = -1;
  double init_parallax_ = 0, max_parallax_ = 0;

 private:
  const MonoOptions& o_;
  cv::ORB& orb_;
  cv::BFMatcher& matcher_;
  std::vector<FrameData> frames_;
  std::vector<Track> tracks_;
  std::vector<double> features_;
};

}  // namespace

Status MonoEstimator::estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) {
  const std::string where = "mono window " + std::to_string(window_index) + ": ";
  const std::vector<std::string> problems = options_.validate();
  if (!problems.empty()) return Status(StatusCode::kInvalidArgument, where + "options: " + joinProblems(problems));
  if (frames.empty()) return Status(StatusCode::kInvalidArgument, where + "no frames");
  Status s = checkRgbFrames(frames, where);
  if (!s) return s;
  const size_t n = frames.size();
  *out = WindowEstimate();
  out->metric = false;
  out->camera_from_world.assign(n, Eigen::Isometry3d::Identity());
  out->pose_valid.assign(n, false);
  out->depth.assign(n, cv::Mat());
  out->depth_K.assign(n, PinholeIntrinsics());
  out->depth_confidence.assign(n, cv::Mat());

  if (!impl_->orb) impl_->orb = cv::ORB::create();
  cv::ORB& orb = *impl_->orb;
  orb.setMaxFeatures(options_.max_features * 3);
  orb.setFastThreshold(options_.fast_threshold);

  WindowSfm sfm(options_, orb, impl_->matcher);
  sfm.detect(frames);
  out->diagnostics.emplace_back("median_features", sfm.medianFeatures());
  const size_t needed = static_cast<size_t>(std::ceil(options_.min_tracked_fraction * n));
  if (static_cast<size_t>(sfm.texturedFrames()) < needed)
    return Status(StatusCode::kUnsupported,
                  where + "too little texture: " + std::to_string(sfm.texturedFrames()) + " of " +
                      std::to_string(n) + " frames have >= " + std::to_string(options_.min_features) +
                      " features (median " + std::to_string(static_cast<int>(sfm.medianFeatures())) + ")");
  sfm.buildTracks();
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
