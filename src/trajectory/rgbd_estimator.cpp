#include "uni_nav/trajectory/rgbd_estimator.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include "backend_util.h"

namespace uni_nav {
namespace trajectory {

const char* toString(RgbdMethod method) {
  switch (method) {
    case RgbdMethod::kRgbdIcp: return "rgbd_icp";
    case RgbdMethod::kRgbd: return "rgbd";
    case RgbdMethod::kIcp: return "icp";
  }
  return "?";
}

bool parseRgbdMethod(const std::string& name, RgbdMethod* out) {
  for (RgbdMethod m : {RgbdMethod::kRgbdIcp, RgbdMethod::kRgbd, RgbdMethod::kIcp}) {
    if (name == toString(m)) {
      *out = m;
      return true;
    }
  }
  return false;
}

std::vector<std::string> RgbdOptions::validate() const {
  std::vector<std::string> p;
  if (work_width < 32 || work_width > 4096) p.push_back("work_width must be in [32, 4096] px");
  if (!(min_depth_m >= 0.0) || !std::isfinite(min_depth_m)) p.push_back("min_depth_m must be >= 0");
  if (!(max_depth_m > min_depth_m) || !std::isfinite(max_depth_m)) p.push_back("max_depth_m must be > min_depth_m");
  if (min_confidence < 0 || min_confidence > 2) p.push_back("min_confidence must be 0, 1 or 2");
  if (!(max_depth_diff_m > 0.0) || !std::isfinite(max_depth_diff_m)) p.push_back("max_depth_diff_m must be > 0");
  if (!(max_points_part > 0.0 && max_points_part <= 1.0)) p.push_back("max_points_part must be in (0, 1]");
  if (iterations.empty() || iterations.size() > 6) p.push_back("iterations must have 1..6 levels");
  for (int it : iterations)
    if (it < 1 || it > 100) {
      p.push_back("iterations must be in [1, 100] per level");
      break;
    }
  if (min_gradient.size() != iterations.size()) p.push_back("min_gradient must have one value per level");
  for (double g : min_gradient)
    if (!(g >= 0.0) || !std::isfinite(g)) {
      p.push_back("min_gradient must be >= 0");
      break;
    }
  if (!(max_translation_m > 0.0) || !std::isfinite(max_translation_m)) p.push_back("max_translation_m must be > 0");
  if (!(max_rotation_deg > 0.0 && max_rotation_deg <= 180.0)) p.push_back("max_rotation_deg must be in (0, 180]");
  if (!(prior_agreement_m > 0.0) || !std::isfinite(prior_agreement_m)) p.push_back("prior_agreement_m must be > 0");
  if (!(prior_agreement_deg > 0.0 && prior_agreement_deg <= 180.0))
    p.push_back("prior_agreement_deg must be in (0, 180]");
  if (!(consistency > 0.0 && consistency < 1.0)) p.push_back("consistency must be in (0, 1)");
  if (!(min_consistent_fraction > 0.0 && min_consistent_fraction < 1.0))
    p.push_back("min_consistent_fraction must be in (0, 1)");
  if (!(min_depth_fraction > 0.0 && min_depth_fraction < 1.0)) p.push_back("min_depth_fraction must be in (0, 1)");
  if (max_gap_frames < 0 || max_gap_frames > 10) p.push_back("max_gap_frames must be in [0, 10]");
  if (feature_width < 64 || feature_width > 4096) p.push_back("feature_width must be in [64, 4096] px");
  if (max_features < 20 || max_features > 5000) p.push_back("max_features must be in [20, 5000]");
  if (!(feature_min_distance_px > 0.0) || !std::isfinite(feature_min_distance_px))
    p.push_back("feature_min_distance_px must be > 0");
  if (!(feature_quality > 0.0 && feature_quality < 1.0)) p.push_back("feature_quality must be in (0, 1)");
  if (!(depth_smooth > 0.0 && depth_smooth < 1.0)) p.push_back("depth_smooth must be in (0, 1)");
  if (depth_smooth_px < 1 || depth_smooth_px > 10) p.push_back("depth_smooth_px must be in [1, 10]");
  if (flow_window_px < 5 || flow_window_px > 61 || flow_window_px % 2 == 0)
    p.push_back("flow_window_px must be odd in [5, 61]");
  if (flow_levels < 0 || flow_levels > 8) p.push_back("flow_levels must be in [0, 8]");
  if (!(flow_backward_px > 0.0) || !std::isfinite(flow_backward_px)) p.push_back("flow_backward_px must be > 0");
  if (!(pnp_reprojection_px > 0.0) || !std::isfinite(pnp_reprojection_px))
    p.push_back("pnp_reprojection_px must be > 0");
  if (min_pnp_inliers < 6) p.push_back("min_pnp_inliers must be >= 6");
  if (!(refine_agreement_m > 0.0) || !std::isfinite(refine_agreement_m)) p.push_back("refine_agreement_m must be > 0");
  if (!(refine_agreement_deg > 0.0 && refine_agreement_deg <= 180.0))
    p.push_back("refine_agreement_deg must be in (0, 180]");
  if (!(min_tracked_fraction > 0.0 && min_tracked_fraction <= 1.0))
    p.push_back("min_tracked_fraction must be in (0, 1]");
  return p;
}

// --- Registration ----------------------------------------------------------------------------------------------------

namespace {

/// For each grid pixel, the index of the depth pixel its ray passes through (nearest), -1 outside.
std::vector<int> registrationTable(const PinholeIntrinsics& depth_K, const PinholeIntrinsics& grid_K) {
  std::vector<int> table(static_cast<size_t>(grid_K.width) * grid_K.height, -1);
  const double ax = depth_K.fx / grid_K.fx, ay = depth_K.fy / grid_K.fy;
  for (int v = 0; v < grid_K.height; ++v) {
    const int vd = static_cast<int>(std::lround(depth_K.cy + ay * (v - grid_K.cy)));
    if (vd < 0 || vd >= depth_K.height) continue;
    for (int u = 0; u < grid_K.width; ++u) {
      const int ud = static_cast<int>(std::lround(depth_K.cx + ax * (u - grid_K.cx)));
      if (ud < 0 || ud >= depth_K.width) continue;
      table[static_cast<size_t>(v) * grid_K.width + u] = vd * depth_K.width + ud;
    }
  }
  return table;
}

bool sameGrid(const PinholeIntrinsics& a, const PinholeIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy;
}

void applyRegistration(const std::vector<int>& table, const cv::Mat& depth, const cv::Mat& confidence,
                       const PinholeIntrinsics& grid_K, double min_depth_m, double max_depth_m, int min_confidence,
                       cv::Mat* out) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  out->create(grid_K.height, grid_K.width, CV_32FC1);
  const bool use_conf = min_confidence > 0 && !confidence.empty() && confidence.size() == depth.size() &&
                        confidence.type() == CV_8UC1;
  const float lo = static_cast<float>(min_depth_m), hi = static_cast<float>(max_depth_m);
  for (int v = 0; v < grid_K.height; ++v) {
    float* row = out->ptr<float>(v);
    for (int u = 0; u < grid_K.width; ++u) {
      const int i = table[static_cast<size_t>(v) * grid_K.width + u];
      float z = nan;
      if (i >= 0) {
        const int vd = i / depth.cols, ud = i % depth.cols;
        const float d = depth.at<float>(vd, ud);
        if (d >= lo && d <= hi && (!use_conf || confidence.at<uint8_t>(vd, ud) >= min_confidence)) z = d;
      }
      row[u] = z;
    }
  }
}

}  // namespace

void registerDepth(const cv::Mat& depth, const PinholeIntrinsics& depth_K, const cv::Mat& confidence,
                   const PinholeIntrinsics& grid_K, double min_depth_m, double max_depth_m, int min_confidence,
                   cv::Mat* out) {
  applyRegistration(registrationTable(depth_K, grid_K), depth, confidence, grid_K, min_depth_m, max_depth_m,
                    min_confidence, out);
}

// --- The estimator ---------------------------------------------------------------------------------------------------

namespace {

/// A registration table, remade when the grids change.
struct RegistrationCache {
  PinholeIntrinsics depth_K, grid_K;
  std::vector<int> table;

  const std::vector<int>& tableFor(const PinholeIntrinsics& d, const PinholeIntrinsics& g) {
    if (table.empty() || !sameGrid(d, depth_K) || !sameGrid(g, grid_K)) {
      table = registrationTable(d, g);
      depth_K = d;
      grid_K = g;
    }
    return table;
  }
};

}  // namespace

struct RgbdEstimator::Impl {
  cv::Ptr<cv::rgbd::Odometry> odometry;
  PinholeIntrinsics odometry_K;  ///< the grid the odometry was made for
  RegistrationCache work;        ///< LiDAR -> working grid
  RegistrationCache features;    ///< LiDAR -> feature grid
};

RgbdEstimator::RgbdEstimator(const RgbdOptions& options) : options_(options), impl_(new Impl) {}
RgbdEstimator::~RgbdEstimator() = default;

namespace {

cv::Ptr<cv::rgbd::Odometry> makeOdometry(const RgbdOptions& o, const PinholeIntrinsics& K) {
  const cv::Mat camera = (cv::Mat_<float>(3, 3) << K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
  std::vector<float> gradient(o.min_gradient.begin(), o.min_gradient.end());
  const float lo = static_cast<float>(o.min_depth_m), hi = static_cast<float>(o.max_depth_m);
  const float diff = static_cast<float>(o.max_depth_diff_m), part = static_cast<float>(o.max_points_part);
  cv::Ptr<cv::rgbd::Odometry> odo;
  switch (o.method) {
    case RgbdMethod::kRgbdIcp: {
      auto p = cv::rgbd::RgbdICPOdometry::create(camera, lo, hi, diff, part, o.iterations, gradient);
      p->setMaxTranslation(o.max_translation_m);
      p->setMaxRotation(o.max_rotation_deg);
      odo = p;
      break;
    }
    case RgbdMethod::kRgbd: {
      auto p = cv::rgbd::RgbdOdometry::create(camera, lo, hi, diff, o.iterations, gradient, part);
      p->setMaxTranslation(o.max_translation_m);
      p->setMaxRotation(o.max_rotation_deg);
      odo = p;
      break;
    }
    case RgbdMethod::kIcp: {
      auto p = cv::rgbd::ICPOdometry::create(camera, lo, hi, diff, part, o.iterations);
      p->setMaxTranslation(o.max_translation_m);
      p->setMaxRotation(o.max_rotation_deg);
      odo = p;
      break;
    }
  }
  return odo;
}

Eigen::Isometry3d fromRt(const cv::Mat& Rt) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = Rt.at<double>(r, c);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = m.topLeftCorner<3, 3>();
  T.translation() = m.topRightCorner<3, 1>();
  return T;
}

cv::Mat toRt(const Eigen::Isometry3d& T) {
  cv::Mat Rt = cv::Mat::eye(4, 4, CV_64FC1);
  const Eigen::Matrix4d m = T.matrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) Rt.at<double>(r, c) = m(r, c);
  return Rt;
}

struct Chain {
  std::vector<int> frames;               ///< input indices, in order
  std::vector<Eigen::Isometry3d> poses;  ///< camera_from_world, world = the first frame's camera
};


/// Two motions within `m` metres and `deg` degrees of each other.
bool closeMotions(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double m, double deg) {
  const Eigen::Isometry3d d = a.inverse() * b;
  return d.translation().norm() <= m && Eigen::AngleAxisd(d.linear()).angle() <= deg * M_PI / 180.0;
}

/// A motion within the step limits (max_translation_m, max_rotation_deg).
bool plausibleStep(const Eigen::Isometry3d& step, const RgbdOptions& o) {
  return step.translation().norm() <= o.max_translation_m &&
         Eigen::AngleAxisd(step.linear()).angle() <= o.max_rotation_deg * M_PI / 180.0;
}

/// The sparse-feature data of a prepared frame (feature_guess).
struct Features {
  std::vector<cv::Mat> pyramid;          ///< Lucas-Kanade pyramid of the grey image on the feature grid
  std::vector<cv::Point2f> corners;      ///< feature-grid pixels with LiDAR depth
  std::vector<cv::Point3f> points;       ///< their 3D points in the frame's camera, m
};

/// The corners of a frame (`fgrey` on the feature grid `fK`) that have depth in `depth` (registered onto that grid).
void prepareFeatures(const cv::Mat& fgrey, const cv::Mat& depth, const PinholeIntrinsics& fK, const RgbdOptions& o,
                     Features* out) {
  const cv::Size win(o.flow_window_px, o.flow_window_px);
  cv::buildOpticalFlowPyramid(fgrey, out->pyramid, win, o.flow_levels);
  const cv::Mat mask = depth > 0.f;  // NaN compares false
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(fgrey, corners, o.max_features, o.feature_quality, o.feature_min_distance_px, mask);
  out->corners.clear();
  out->points.clear();
  for (const cv::Point2f& c : corners) {
    // The depth at the corner where its neighbourhood is smooth (a corner on a depth step takes either side's).
    const int u0 = static_cast<int>(c.x + 0.5f), v0 = static_cast<int>(c.y + 0.5f);
    const float z = depth.at<float>(v0, u0);
    if (!(z > 0.f)) continue;
    bool smooth = true;
    const int r = o.depth_smooth_px;
    for (int dv = -r; dv <= r && smooth; ++dv)
      for (int du = -r; du <= r && smooth; ++du) {
        const int u = u0 + du, v = v0 + dv;
        if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
        const float zn = depth.at<float>(v, u);
        smooth = !(zn > 0.f) || std::abs(zn - z) <= o.depth_smooth * z * (1 + std::hypot(du, dv) / r);
      }
    if (!smooth) continue;
    out->corners.push_back(c);
    out->points.emplace_back(static_cast<float>((c.x - fK.cx) / fK.fx * z),
                             static_cast<float>((c.y - fK.cy) / fK.fy * z), z);
  }
}

/// A frame prepared for the odometry and the scoring.
struct Prepared {
  int index = -1;  ///< in the window
  cv::Mat grey;    ///< CV_8UC1 on the working grid (empty for icp)
  cv::Mat depth;   ///< CV_32FC1 metres, NaN invalid
  cv::Ptr<cv::rgbd::OdometryFrame> frame;
  Features features;  ///< feature_guess only
  bool has_vio = false;
  Eigen::Isometry3d vio_world_from_camera;
};

struct FeatureStep {
  bool ok = false;
  Eigen::Isometry3d dst_from_src = Eigen::Isometry3d::Identity();
  int tracks = 0, inliers = 0;
};

/// The relative pose of two frames from the source's corners (3D) tracked into the destination (2D): PnP + RANSAC,
/// then Levenberg-Marquardt on the inliers. `guess` (dst_from_src, may be null) predicts where the corners land.
FeatureStep featureStep(const Features& src, const Features& dst, const PinholeIntrinsics& fK,
                        const Eigen::Isometry3d* guess, const RgbdOptions& o) {
  FeatureStep fs;
  if (static_cast<int>(src.corners.size()) < o.min_pnp_inliers) return fs;
  std::vector<cv::Point2f> next(src.corners.size());
  for (size_t i = 0; i < src.corners.size(); ++i) {
    next[i] = src.corners[i];
    if (!guess) continue;
    const Eigen::Vector3d Y = *guess * Eigen::Vector3d(src.points[i].x, src.points[i].y, src.points[i].z);
    if (Y.z() > 0.05)
      next[i] = cv::Point2f(static_cast<float>(fK.fx * Y.x() / Y.z() + fK.cx),
                            static_cast<float>(fK.fy * Y.y() / Y.z() + fK.cy));
  }
  const cv::Size win(o.flow_window_px, o.flow_window_px);
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
  std::vector<uint8_t> st, st_back;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(src.pyramid, dst.pyramid, src.corners, next, st, err, win, o.flow_levels, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<cv::Point2f> back = src.corners;
  cv::calcOpticalFlowPyrLK(dst.pyramid, src.pyramid, next, back, st_back, err, win, o.flow_levels, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<cv::Point3f> object;
  std::vector<cv::Point2f> image;
  const float fb2 = static_cast<float>(o.flow_backward_px * o.flow_backward_px);
  for (size_t i = 0; i < next.size(); ++i) {
    const cv::Point2f d = back[i] - src.corners[i];
    if (!st[i] || !st_back[i] || d.dot(d) > fb2) continue;
    if (next[i].x < 0 || next[i].y < 0 || next[i].x > fK.width - 1 || next[i].y > fK.height - 1) continue;
    object.push_back(src.points[i]);
    image.push_back(next[i]);
  }
  fs.tracks = static_cast<int>(object.size());
  if (fs.tracks < o.min_pnp_inliers) return fs;
  const cv::Mat camera = (cv::Mat_<double>(3, 3) << fK.fx, 0, fK.cx, 0, fK.fy, fK.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok = pnpRansacRefined(object, image, camera, o.pnp_reprojection_px, o.min_pnp_inliers, &rvec, &tvec,
                                   &inliers);
  fs.inliers = static_cast<int>(inliers.size());
  if (!ok || fs.inliers < o.min_pnp_inliers || !cv::checkRange(rvec) || !cv::checkRange(tvec)) return fs;
  fs.dst_from_src = isometryFromRvecTvec(rvec, tvec);
  fs.ok = plausibleStep(fs.dst_from_src, o);
  return fs;
}

struct StepScore {
  double cost = std::numeric_limits<double>::infinity();  ///< mean truncated residual (grey levels)
  double consistent = 0.0;                                ///< share of depth-consistent pixels
};

constexpr double kTruncation = 40.0;  ///< grey levels; also the cost of a depth-inconsistent pixel

/// Moves the source's textured pixels with depth (every second row and column) by dst_from_src into the
/// destination: depth within `consistency` -> |grey difference| (bilinear, truncated), else kTruncation. Pixels that
/// leave the image or land without depth do not count. Without images (icp), depth consistency alone:
/// cost = kTruncation x (1 - consistent).
StepScore scoreStep(const Prepared& src, const Prepared& dst, const PinholeIntrinsics& K,
                    const Eigen::Isometry3d& dst_from_src, double consistency) {
  const bool photometric = !src.grey.empty() && !dst.grey.empty();
  const Eigen::Matrix3f R = dst_from_src.linear().cast<float>();
  const Eigen::Vector3f t = dst_from_src.translation().cast<float>();
  const float fx = static_cast<float>(K.fx), fy = static_cast<float>(K.fy);
  const float cx = static_cast<float>(K.cx), cy = static_cast<float>(K.cy);
  const int W = src.depth.cols, H = src.depth.rows;
  double sum = 0.0;
  int counted = 0, consistent = 0;
  for (int v = 1; v < H - 1; v += 2) {
    const float* zrow = src.depth.ptr<float>(v);
    const uint8_t* g0 = photometric ? src.grey.ptr<uint8_t>(v) : nullptr;
    for (int u = 1; u < W - 1; u += 2) {
      const float z = zrow[u];
      if (!(z > 0.f)) continue;
      float I = 0.f;
      if (photometric) {
        const int gx = std::abs(g0[u + 1] - g0[u - 1]);
        const int gy = std::abs(src.grey.ptr<uint8_t>(v + 1)[u] - src.grey.ptr<uint8_t>(v - 1)[u]);
        if (gx + gy < 8) continue;  // flat: says nothing about the motion
        I = g0[u];
      }
      const Eigen::Vector3f X((u - cx) / fx * z, (v - cy) / fy * z, z);
      const Eigen::Vector3f Y = R * X + t;
      if (Y.z() <= 0.05f) continue;
      const float uu = fx * Y.x() / Y.z() + cx, vv = fy * Y.y() / Y.z() + cy;
      if (!(uu >= 0.f && vv >= 0.f && uu <= W - 1.001f && vv <= H - 1.001f)) continue;
      const float zd = dst.depth.at<float>(static_cast<int>(vv + 0.5f), static_cast<int>(uu + 0.5f));
      if (!(zd > 0.f)) continue;
      ++counted;
      if (std::abs(Y.z() - zd) > std::max(0.03f, static_cast<float>(consistency) * Y.z())) {
        sum += kTruncation;
        continue;
      }
      ++consistent;
      if (photometric) {
        const int u0 = static_cast<int>(uu), v0 = static_cast<int>(vv);
        const float a = uu - u0, b = vv - v0;
        const uint8_t* r0 = dst.grey.ptr<uint8_t>(v0);
        const uint8_t* r1 = dst.grey.ptr<uint8_t>(v0 + 1);
        const float Id = (1 - b) * ((1 - a) * r0[u0] + a * r0[u0 + 1]) + b * ((1 - a) * r1[u0] + a * r1[u0 + 1]);
        sum += std::min(static_cast<double>(std::abs(Id - I)), kTruncation);
      }
    }
  }
  StepScore s;
  if (counted < 50) return s;
  s.consistent = static_cast<double>(consistent) / counted;
  s.cost = photometric ? sum / counted : kTruncation * (1.0 - s.consistent);
  return s;
}

}  // namespace
Status RgbdEstimator::estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) {
  const std::string where = "rgbd window " + std::to_string(window_index) + ": ";
  Status s = beginWindow(options_.validate(), frames, where, true, out);
  if (!s) return s;
  const size_t n = frames.size();

  // The working grid of the first frame's RGB camera (checkRgbFrames: all frames have its size).
  const PinholeIntrinsics& rgb_K = frames[0].rgb_K;
  const int W = options_.work_width;
  const int H = std::max(8, static_cast<int>(std::lround(static_cast<double>(rgb_K.height) * W / rgb_K.width)));
  const PinholeIntrinsics grid_K =
      rgb_K.scaled(static_cast<double>(W) / rgb_K.width, static_cast<double>(H) / rgb_K.height, W, H);
  if (!impl_->odometry || !sameGrid(grid_K, impl_->odometry_K)) {
    impl_->odometry = makeOdometry(options_, grid_K);
    impl_->odometry_K = grid_K;
  }
  const cv::rgbd::Odometry& odometry = *impl_->odometry;
  // The feature grid (feature_guess): the RGB image, resized to at most feature_width.
  const int FW = std::min(options_.feature_width, rgb_K.width);
  const int FH = std::max(8, static_cast<int>(std::lround(static_cast<double>(rgb_K.height) * FW / rgb_K.width)));
  const PinholeIntrinsics feature_K =
      rgb_K.scaled(static_cast<double>(FW) / rgb_K.width, static_cast<double>(FH) / rgb_K.height, FW, FH);
  const bool needs_image = options_.method != RgbdMethod::kIcp;

  // Prepared frames: grey image, registered depth, mask; cached pyramids (prepareFrameCache).
  const int min_depth_pixels = static_cast<int>(std::ceil(options_.min_depth_fraction * W * H));
  std::vector<double> depth_fractions, costs, consistents;
  int with_depth = 0, failed_steps = 0, gap_steps = 0, prior_kept = 0, feature_steps = 0, refine_refused = 0;
  std::vector<double> inlier_counts;
  std::vector<Chain> chains;
  std::deque<Prepared> recent;  ///< the last tracked frames of the current chain, oldest first
  Eigen::Isometry3d last_step = Eigen::Isometry3d::Identity();
  bool have_step = false;
  cv::Mat grey, fdepth;
  for (size_t k = 0; k < n; ++k) {
    const Frame& f = frames[k];
    if (!f.hasLidar()) continue;
    Prepared cur;
    cur.index = static_cast<int>(k);
    applyRegistration(impl_->work.tableFor(f.lidar_K, grid_K), f.lidar_depth, f.lidar_confidence, grid_K,
                      options_.min_depth_m, options_.max_depth_m, options_.min_confidence, &cur.depth);
    cv::Mat mask = (cur.depth == cur.depth);  // not NaN
    const int valid = cv::countNonZero(mask);
    depth_fractions.push_back(static_cast<double>(valid) / (W * H));
    if (valid < min_depth_pixels) continue;
    ++with_depth;
    if (needs_image || options_.feature_guess) cv::cvtColor(f.rgb, grey, cv::COLOR_BGR2GRAY);
    if (needs_image) cv::resize(grey, cur.grey, cv::Size(W, H), 0, 0, cv::INTER_AREA);
    if (options_.feature_guess) {
      cv::Mat fgrey = grey;
      if (FW != grey.cols) cv::resize(grey, fgrey, cv::Size(FW, FH), 0, 0, cv::INTER_AREA);
      applyRegistration(impl_->features.tableFor(f.lidar_K, feature_K), f.lidar_depth, f.lidar_confidence,
                        feature_K, options_.min_depth_m, options_.max_depth_m, options_.min_confidence, &fdepth);
      prepareFeatures(fgrey, fdepth, feature_K, options_, &cur.features);
    }
    cur.has_vio = f.has_vio;
    cur.vio_world_from_camera = f.vio_world_from_camera;
    cur.frame = cv::rgbd::OdometryFrame::create(cur.grey, cur.depth, mask);
    try {
      odometry.prepareFrameCache(cur.frame, cv::rgbd::OdometryFrame::CACHE_ALL);
    } catch (const cv::Exception& e) {
      return Status(StatusCode::kInvalidArgument, where + "frame " + std::to_string(k) + ": " + e.what());
    }
    if (options_.output_depth) {
      out->depth[k] = cur.depth;
      out->depth_K[k] = grid_K;
      if (!f.lidar_confidence.empty()) {
        cv::Mat conf_f;
        f.lidar_confidence.convertTo(conf_f, CV_32FC1);
        applyRegistration(impl_->work.table, conf_f, cv::Mat(), grid_K, -1.0, 1e9, 0, &out->depth_confidence[k]);
      }
    }

    bool linked = false;
    if (!recent.empty()) {
      Chain& chain = chains.back();
      const Eigen::Isometry3d predicted = last_step * chain.poses.back();  // camera_from_world of k
      for (auto it = recent.rbegin(); it != recent.rend() && !linked; ++it) {
        const Prepared& src = *it;
        const size_t pos = std::find(chain.frames.begin(), chain.frames.end(), src.index) - chain.frames.begin();
        const Eigen::Isometry3d& pose_src = chain.poses[pos];
        // Guesses of dst_from_src: the VIO motion, the previous step (constant velocity), no motion.
        std::vector<Eigen::Isometry3d> guesses;
        const bool vio = options_.use_vio_prior && src.has_vio && cur.has_vio;
        if (vio) guesses.push_back(cur.vio_world_from_camera.inverse() * src.vio_world_from_camera);
        if (have_step) guesses.push_back(predicted * pose_src.inverse());
        // Where VIO and constant velocity disagree, one of them is wrong (a VIO jump or freeze; a bad last step):
        // both are aligned and the better score wins. Where they agree (or one is missing), the first is aligned
        // and kept if consistent; the others (and no motion) only when it fails.
        const bool disagree = vio && have_step && !closeMotions(guesses[0], guesses[1], options_.prior_agreement_m, options_.prior_agreement_deg);
        guesses.push_back(Eigen::Isometry3d::Identity());
        Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
        StepScore best_score;
        bool best_is_guess = false;
        // The sparse-feature pose: each guess predicts where the corners land (guesses near an earlier one are
        // skipped); on repeating texture (paving slabs) a wrong guess can track onto the next slab, so the pose with
        // the most PnP inliers wins. It is refined by the dense odometry where the refinement stays near it; the
        // dense odometry from the guesses where no feature pose is consistent.
        if (options_.feature_guess) {
          FeatureStep chosen;
          for (size_t g = 0; g < guesses.size(); ++g) {
            bool seen = false;
            for (size_t h = 0; h < g && !seen; ++h)
              seen = closeMotions(guesses[g], guesses[h], options_.prior_agreement_m, options_.prior_agreement_deg);
            if (seen) continue;
            const FeatureStep fs = featureStep(src.features, cur.features, feature_K, &guesses[g], options_);
            if (fs.ok && fs.inliers > chosen.inliers) chosen = fs;
          }
          if (chosen.ok) {
            Eigen::Isometry3d step = chosen.dst_from_src;
            if (options_.refine) {
              cv::Mat Rt;
              bool ok = false;
              try {
                ok = odometry.compute(const_cast<cv::Ptr<cv::rgbd::OdometryFrame>&>(src.frame), cur.frame, Rt,
                                      toRt(step));
              } catch (const cv::Exception&) {
                ok = false;
              }
              const Eigen::Isometry3d refined = ok && cv::checkRange(Rt) ? fromRt(Rt) : step;
              if (ok && closeMotions(refined, step, options_.refine_agreement_m, options_.refine_agreement_deg))
                step = refined;
              else
                ++refine_refused;
            }
            const StepScore sc = scoreStep(src, cur, grid_K, step, options_.consistency);
            if (sc.consistent >= options_.min_consistent_fraction) {
              best_score = sc;
              best = step;
              ++feature_steps;
              inlier_counts.push_back(chosen.inliers);
            }
          }
        }
        const bool feature_done = std::isfinite(best_score.cost);
        for (size_t g = 0; !feature_done && g < guesses.size(); ++g) {
          if (options_.keep_unrefined_guess) {
            const StepScore sg = scoreStep(src, cur, grid_K, guesses[g], options_.consistency);
            if (sg.consistent >= options_.min_consistent_fraction && sg.cost < best_score.cost) {
              best_score = sg;
              best = guesses[g];
              best_is_guess = true;
            }
          }
          cv::Mat Rt;
          bool ok = false;
          try {
            ok = odometry.compute(const_cast<cv::Ptr<cv::rgbd::OdometryFrame>&>(src.frame), cur.frame, Rt,
                                  toRt(guesses[g]));
          } catch (const cv::Exception&) {
            ok = false;
          }
          if (ok && cv::checkRange(Rt)) {
            const Eigen::Isometry3d step = fromRt(Rt);  // p_dst = step p_src
            const StepScore sc = scoreStep(src, cur, grid_K, step, options_.consistency);
            if (sc.consistent >= options_.min_consistent_fraction && sc.cost < best_score.cost) {
              best_score = sc;
              best = step;
              best_is_guess = false;
            }
          }
          const bool compared = disagree && g == 0;  // align the second guess too
          if (!compared && std::isfinite(best_score.cost)) break;
        }
        if (!std::isfinite(best_score.cost)) {
          ++failed_steps;
          continue;
        }
        const Eigen::Isometry3d pose_k = best * pose_src;
        last_step = pose_k * chain.poses.back().inverse();  // the motion since the last tracked frame
        have_step = true;
        chain.frames.push_back(static_cast<int>(k));
        chain.poses.push_back(pose_k);
        costs.push_back(best_score.cost);
        consistents.push_back(best_score.consistent);
        prior_kept += best_is_guess;
        gap_steps += src.index != chain.frames[chain.frames.size() - 2] || src.index + 1 != static_cast<int>(k);
        linked = true;
      }
    }
    if (!linked) {
      // Tracking lost (or the first frame): a new chain starts here.
      chains.push_back(Chain{{static_cast<int>(k)}, {Eigen::Isometry3d::Identity()}});
      recent.clear();
      have_step = false;
      last_step = Eigen::Isometry3d::Identity();
    }
    recent.push_back(std::move(cur));
    while (static_cast<int>(recent.size()) > options_.max_gap_frames + 1) recent.pop_front();
  }

  out->diagnostics.emplace_back("frames_with_depth", with_depth);
  out->diagnostics.emplace_back("median_depth_fraction", median(depth_fractions));
  out->diagnostics.emplace_back("chains", static_cast<double>(chains.size()));
  out->diagnostics.emplace_back("failed_steps", failed_steps);
  out->diagnostics.emplace_back("gap_steps", gap_steps);
  out->diagnostics.emplace_back("prior_kept", prior_kept);
  out->diagnostics.emplace_back("feature_steps", feature_steps);
  out->diagnostics.emplace_back("refine_refused", refine_refused);
  out->diagnostics.emplace_back("median_inliers", median(inlier_counts));
  out->diagnostics.emplace_back("median_cost", median(costs));
  out->diagnostics.emplace_back("median_consistent", median(consistents));
  const size_t needed = static_cast<size_t>(std::ceil(options_.min_tracked_fraction * n));
  if (static_cast<size_t>(with_depth) < needed)
    return Status(StatusCode::kUnsupported, where + "only " + std::to_string(with_depth) + " of " +
                                                std::to_string(n) + " frames have usable LiDAR depth (>= " +
                                                std::to_string(min_depth_pixels) + " valid pixels)");
  const Chain* best = nullptr;
  for (const Chain& c : chains)
    if (!best || c.frames.size() > best->frames.size()) best = &c;
  out->diagnostics.emplace_back("tracked", best ? static_cast<double>(best->frames.size()) : 0.0);
  if (!best || best->frames.size() < needed)
    return Status(StatusCode::kUnsupported,
                  where + "tracking lost: the longest tracked run has " +
                      std::to_string(best ? best->frames.size() : 0) + " of " + std::to_string(n) + " frames (" +
                      std::to_string(chains.size()) + " runs)");
  for (size_t i = 0; i < best->frames.size(); ++i) {
    out->camera_from_world[best->frames[i]] = best->poses[i];
    out->pose_valid[best->frames[i]] = true;
  }
  for (size_t k = 0; k < n; ++k)
    if (!out->pose_valid[k]) {
      out->depth[k] = cv::Mat();
      out->depth_confidence[k] = cv::Mat();
    }
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
