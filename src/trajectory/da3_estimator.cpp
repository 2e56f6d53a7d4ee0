#include "uni_nav/trajectory/da3_estimator.h"

#include <opencv2/imgcodecs.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "uni_nav/trajectory/npy.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

namespace {

Status makeDirs(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Status(StatusCode::kIoError, dir + ": cannot create: " + ec.message());
  return Status::ok();
}

json intrinsicsJson(const PinholeIntrinsics& k) {
  return {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
}

}  // namespace

std::string da3WindowDir(const std::string& root, int64_t window) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "window_%06lld", static_cast<long long>(window));
  return (fs::path(root) / buf).string();
}

Status writeDa3WindowInput(const std::string& root, const Window& w, bool images) {
  const std::string dir = da3WindowDir(root, w.index);
  Status st = makeDirs(images ? dir + "/frames" : dir);
  if (!st) return st;
  json j;
  j["format"] = "uni_nav da3 window 1";
  j["window"] = w.index;
  j["overlap"] = w.overlap;
  json frames = json::array();
  for (size_t i = 0; i < w.frames.size(); ++i) {
    const Frame& f = w.frames[i];
    json fj;
    fj["index"] = f.index;
    fj["stamp_ns"] = f.stamp_ns;
    if (images) {
      char name[32];
      const bool raw = f.rgb_encoded && !f.rgb_encoded->empty();
      const std::string ext = raw ? (f.rgb_format == "png" ? "png" : "jpg") : "png";
      std::snprintf(name, sizeof(name), "frames/%03zu.%s", i, ext.c_str());
      const std::string path = dir + "/" + name;
      if (raw) {
        const std::string bytes(f.rgb_encoded->begin(), f.rgb_encoded->end());
        if (!(st = writeFileAtomically(path, bytes))) return st;
      } else if (!f.rgb.empty()) {
        if (!cv::imwrite(path, f.rgb)) return Status(StatusCode::kIoError, path + ": cannot write the image");
      } else {
        return Status(StatusCode::kInvalidArgument, "frame " + std::to_string(f.index) + " has no image");
      }
      fj["image"] = name;
    }
    frames.push_back(fj);
  }
  j["frames"] = frames;
  j["rgb_intrinsics"] = w.frames.empty() || !w.frames.front().rgb_K.valid() ? json(nullptr)
                                                                            : intrinsicsJson(w.frames.front().rgb_K);
  return writeFileAtomically(dir + "/window.json", j.dump(1) + "\n");
}

Status writeDa3Prediction(const std::string& root, int64_t window, const Da3Prediction& p) {
  const std::string dir = da3WindowDir(root, window);
  Status st = makeDirs(dir);
  if (!st) return st;
  const size_t n = p.depth.size();
  if (n == 0 || p.camera_from_world.size() != n || p.K.size() != n || p.stamps_ns.size() != n)
    return Status(StatusCode::kInvalidArgument, "a DA3 prediction needs depth, pose, intrinsics and stamp per frame");
  const int H = p.depth[0].rows, W = p.depth[0].cols;
  std::vector<float> buf(n * static_cast<size_t>(H) * W);
  auto stack = [&](const std::vector<cv::Mat>& maps, const char* name) -> Status {
    for (size_t i = 0; i < n; ++i) {
      if (maps[i].rows != H || maps[i].cols != W || maps[i].type() != CV_32FC1)
        return Status(StatusCode::kInvalidArgument, std::string(name) + " maps differ in size or type");
      for (int r = 0; r < H; ++r)
        std::memcpy(&buf[(i * H + r) * W], maps[i].ptr<float>(r), sizeof(float) * static_cast<size_t>(W));
    }
    return writeNpy(dir + "/" + name + ".npy", {n, static_cast<size_t>(H), static_cast<size_t>(W)}, buf.data());
  };
  if (!(st = stack(p.depth, "depth"))) return st;
  if (!p.confidence.empty() && !(st = stack(p.confidence, "conf"))) return st;
  std::vector<float> ext(n * 12), intr(n * 9);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Matrix4d m = p.camera_from_world[i].matrix();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) ext[i * 12 + r * 4 + c] = static_cast<float>(m(r, c));
    const PinholeIntrinsics& k = p.K[i];
    const double K[9] = {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1};
    for (int a = 0; a < 9; ++a) intr[i * 9 + a] = static_cast<float>(K[a]);
  }
  if (!(st = writeNpy(dir + "/extrinsics.npy", {n, 3, 4}, ext.data()))) return st;
  if (!(st = writeNpy(dir + "/intrinsics.npy", {n, 3, 3}, intr.data()))) return st;
  json j;
  j["format"] = "uni_nav da3 prediction 1";
  j["window"] = window;
  j["stamps_ns"] = p.stamps_ns;
  for (auto it = p.meta.begin(); it != p.meta.end(); ++it) j[it.key()] = it.value();
  return writeFileAtomically(dir + "/prediction.json", j.dump(1) + "\n");
}

Status readDa3Prediction(const std::string& root, int64_t window, Da3Prediction* out) {
  *out = Da3Prediction();
  const std::string dir = da3WindowDir(root, window);
  const std::string pj = dir + "/prediction.json";
  std::ifstream in(pj);
  if (!in) return Status(StatusCode::kIoError, "no DA3 prediction for window " + std::to_string(window) + " (" + pj + ")");
  json j;
  try {
    std::stringstream ss;
    ss << in.rdbuf();
    j = json::parse(ss.str());
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, pj + ": " + e.what());
  }
  if (!j.is_object() || !j.contains("stamps_ns") || !j["stamps_ns"].is_array())
    return Status(StatusCode::kInvalidRecord, pj + ": no \"stamps_ns\" array");
  for (const auto& s : j["stamps_ns"]) {
    if (!s.is_number_unsigned() && !s.is_number_integer())
      return Status(StatusCode::kInvalidRecord, pj + ": \"stamps_ns\" must hold integers (ns)");
    out->stamps_ns.push_back(s.get<uint64_t>());
  }
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "stamps_ns") out->meta[it.key()] = it.value();
  const size_t n = out->stamps_ns.size();
  NpyArray depth, ext, intr, conf;
  Status st;
  if (!(st = readNpy(dir + "/depth.npy", &depth))) return st;
  if (!(st = readNpy(dir + "/extrinsics.npy", &ext))) return st;
  if (!(st = readNpy(dir + "/intrinsics.npy", &intr))) return st;
  const bool has_conf = fs::exists(dir + "/conf.npy");
  if (has_conf && !(st = readNpy(dir + "/conf.npy", &conf))) return st;
  auto bad = [&](const std::string& file, const std::string& why) {
    return Status(StatusCode::kInvalidRecord, dir + "/" + file + ": " + why);
  };
  if (depth.shape.size() != 3 || depth.shape[0] != n)
    return bad("depth.npy", "shape must be (N, H, W) with N = " + std::to_string(n) + " (prediction.json stamps)");
  const size_t H = depth.shape[1], W = depth.shape[2];
  if (H == 0 || W == 0 || H > 8192 || W > 8192) return bad("depth.npy", "bad image size");
  if (has_conf && (conf.shape != depth.shape)) return bad("conf.npy", "shape differs from depth.npy");
  const bool e44 = ext.shape.size() == 3 && ext.shape[0] == n && ext.shape[1] == 4 && ext.shape[2] == 4;
  if (!(ext.shape.size() == 3 && ext.shape[0] == n && ext.shape[1] == 3 && ext.shape[2] == 4) && !e44)
    return bad("extrinsics.npy", "shape must be (N, 3, 4) or (N, 4, 4)");
  if (!(intr.shape.size() == 3 && intr.shape[0] == n && intr.shape[1] == 3 && intr.shape[2] == 3))
    return bad("intrinsics.npy", "shape must be (N, 3, 3)");
  for (size_t i = 0; i < n; ++i) {
    cv::Mat d(static_cast<int>(H), static_cast<int>(W), CV_32FC1), c;
    for (size_t r = 0; r < H; ++r) {
      float* p = d.ptr<float>(static_cast<int>(r));
      for (size_t x = 0; x < W; ++x) p[x] = static_cast<float>(depth.data[(i * H + r) * W + x]);
    }
    out->depth.push_back(d);
    if (has_conf) {
      c.create(static_cast<int>(H), static_cast<int>(W), CV_32FC1);
      for (size_t r = 0; r < H; ++r) {
        float* p = c.ptr<float>(static_cast<int>(r));
        for (size_t x = 0; x < W; ++x) p[x] = static_cast<float>(conf.data[(i * H + r) * W + x]);
      }
      out->confidence.push_back(c);
    }
    const size_t stride = e44 ? 16 : 12;
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int cc = 0; cc < 4; ++cc) m(r, cc) = ext.data[i * stride + r * 4 + cc];
    if (!m.allFinite()) return bad("extrinsics.npy", "pose " + std::to_string(i) + " is not finite");
    // Re-orthonormalise (float32 storage).
    Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
    const Eigen::Quaterniond q(R);
    if (std::fabs(R.determinant() - 1.0) > 1e-2) return bad("extrinsics.npy", "pose " + std::to_string(i) + " is not a rotation");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = m.topRightCorner<3, 1>();
    out->camera_from_world.push_back(T);
    const double* k = &intr.data[i * 9];
    PinholeIntrinsics K{static_cast<int>(W), static_cast<int>(H), k[0], k[4], k[2], k[5]};
    if (!K.valid() || !std::isfinite(K.cx) || !std::isfinite(K.cy))
      return bad("intrinsics.npy", "intrinsics " + std::to_string(i) + " are not valid");
    out->K.push_back(K);
  }
  return Status::ok();
}

Da3Estimator::Da3Estimator(std::string root, double stamp_tolerance_s)
    : root_(std::move(root)), tolerance_ns_(stamp_tolerance_s * 1e9) {}

Status Da3Estimator::estimate(const std::vector<Frame>& frames, int64_t window_index, WindowEstimate* out) {
  *out = WindowEstimate();
  Da3Prediction p;
  Status st = readDa3Prediction(root_, window_index, &p);
  if (!st) return st;
  out->diagnostics = {{"predicted_frames", static_cast<double>(p.stamps_ns.size())},
                      {"depth_width", p.depth.empty() ? 0.0 : p.depth[0].cols},
                      {"depth_height", p.depth.empty() ? 0.0 : p.depth[0].rows}};
  size_t k = 0;
  for (const Frame& f : frames) {
    // Stamps are in order in both: advance to the nearest.
    while (k + 1 < p.stamps_ns.size() &&
           std::fabs(static_cast<double>(p.stamps_ns[k + 1]) - static_cast<double>(f.stamp_ns)) <=
               std::fabs(static_cast<double>(p.stamps_ns[k]) - static_cast<double>(f.stamp_ns)))
      ++k;
    if (p.stamps_ns.empty() ||
        std::fabs(static_cast<double>(p.stamps_ns[k]) - static_cast<double>(f.stamp_ns)) > tolerance_ns_) {
      char buf[160];
      std::snprintf(buf, sizeof(buf), "the DA3 prediction of window %lld has no frame at t=%.3f s (%s)",
                    static_cast<long long>(window_index), static_cast<double>(f.stamp_ns) * 1e-9,
                    da3WindowDir(root_, window_index).c_str());
      return Status(StatusCode::kInvalidArgument, buf);
    }
    out->camera_from_world.push_back(p.camera_from_world[k]);
    out->pose_valid.push_back(true);
    out->depth.push_back(p.depth[k]);
    out->depth_K.push_back(p.K[k]);
    if (!p.confidence.empty()) out->depth_confidence.push_back(p.confidence[k]);
  }
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
