#include "uni_nav/trajectory/source.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "uni_nav/recording/reader.h"
#include "uni_nav/trajectory/anchor.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;
using recording::Stream;

namespace {

constexpr double kGravity = 9.80665;
constexpr size_t kMaxProblems = 20;

// Problems of a source: the first few in full, all counted.
struct Problems {
  std::vector<std::string> list;
  uint64_t count = 0;
  void add(const std::string& p) {
    if (list.size() < kMaxProblems) list.push_back(p);
    ++count;
  }
  void into(json* j) const {
    (*j)["problems"] = list;
    (*j)["problem_count"] = count;
  }
};

// Counts of what was delivered.
struct Counts {
  uint64_t rgb = 0, selected = 0, with_lidar = 0, with_confidence = 0, with_vio = 0, at_rest = 0;
  uint64_t no_rgb_intrinsics = 0, no_lidar_intrinsics = 0, undecodable = 0, skipped_ticks = 0;
  void into(json* j) const {
    (*j)["rgb_frames"] = rgb;
    (*j)["selected"] = selected;
    (*j)["with_lidar"] = with_lidar;
    (*j)["with_confidence"] = with_confidence;
    (*j)["with_vio"] = with_vio;
    (*j)["imu_at_rest"] = at_rest;
    (*j)["without_rgb_intrinsics"] = no_rgb_intrinsics;
    (*j)["without_lidar_intrinsics"] = no_lidar_intrinsics;
    (*j)["undecodable_images"] = undecodable;
    (*j)["skipped_ticks"] = skipped_ticks;
  }
};

std::string clockText(uint64_t ns) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%" PRIu64 ".%03" PRIu64, ns / 1000000000u, (ns % 1000000000u) / 1000000u);
  return buf;
}

PinholeIntrinsics fromCalibration(const mcap::CameraCalibration& c) {
  PinholeIntrinsics k{static_cast<int>(c.width), static_cast<int>(c.height), c.K[0], c.K[4], c.K[2], c.K[5]};
  return k;
}

// The intrinsics for an image of another size than the calibration's (a scaled stream).
PinholeIntrinsics fitTo(const PinholeIntrinsics& k, int w, int h) {
  if (!k.valid() || (k.width == w && k.height == h)) return k;
  return k.scaled(static_cast<double>(w) / k.width, static_cast<double>(h) / k.height, w, h);
}

// Up vector in the camera optical frame from a specific force in the REP-103 body frame (x forward, y left, z up):
// optical x = -body y, optical y = -body z, optical z = body x.
Eigen::Vector3d bodyToOptical(const Eigen::Vector3d& b) { return Eigen::Vector3d(-b.y(), -b.z(), b.x()); }

template <typename T>
const T* nearest(const std::deque<std::pair<uint64_t, T>>& q, uint64_t t, double tol_ns) {
  const T* best = nullptr;
  double bd = tol_ns;
  for (const auto& e : q) {
    const double d = std::fabs(static_cast<double>(e.first) - static_cast<double>(t));
    if (d <= bd) {
      bd = d;
      best = &e.second;
    }
  }
  return best;
}

template <typename T>
void dropBefore(std::deque<std::pair<uint64_t, T>>* q, uint64_t t) {
  while (!q->empty() && q->front().first < t) q->pop_front();
}

struct Candidate {
  uint64_t stamp = 0;
  std::shared_ptr<const std::vector<uint8_t>> bytes;
  std::string format;
  PinholeIntrinsics K;
};

struct ImuReading {
  Eigen::Vector3d accel, gyro;
};

// IMU at rest around t: steady and ~g.
bool imuRest(const std::deque<std::pair<uint64_t, ImuReading>>& imu, uint64_t t, const SourceOptions& o,
             Eigen::Vector3d* up_optical) {
  const double half = 0.5 * o.imu_rest_window_s * 1e9;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double gyro = 0.0;
  int n = 0;
  for (const auto& e : imu) {
    if (std::fabs(static_cast<double>(e.first) - static_cast<double>(t)) > half) continue;
    sum += e.second.accel;
    gyro += e.second.gyro.norm();
    ++n;
  }
  if (n < 10) return false;
  const Eigen::Vector3d mean = sum / n;
  double var = 0.0;
  for (const auto& e : imu) {
    if (std::fabs(static_cast<double>(e.first) - static_cast<double>(t)) > half) continue;
    var += (e.second.accel - mean).squaredNorm();
  }
  if (gyro / n > o.imu_rest_max_gyro || std::sqrt(var / n) > o.imu_rest_max_accel_std ||
      std::fabs(mean.norm() - kGravity) > o.imu_rest_gravity_tolerance)
    return false;
  *up_optical = bodyToOptical(mean.normalized());
  return true;
}

// --- MCAP ---------------------------------------------------------------------------------------------------------

class McapSource : public FrameSource {
 public:
  McapSource(std::string path, SourceOptions o) : path_(std::move(path)), o_(std::move(o)) {}

  Status open() {
    recording::RecordingProfile profile = recording::defaultProfile();
    if (!o_.profile_path.empty()) {
      Status s = recording::loadProfile(o_.profile_path, &profile);
      if (!s) return s;
    }
    // Raw depth: the anchor and the backends apply their own range and confidence rules.
    profile.depth.min_range = 0.0;
    profile.depth.max_range = 1e6;
    profile.depth.min_confidence = 0;
    Status s = reader_.open(path_, profile);
    if (!s) return Status(s.code, s.describe(path_));
    for (const auto& p : reader_.openProblems()) problems_.add(p.describe(path_));
    if (!reader_.binding(Stream::kRgb)) {
      std::string wanted;
      for (const auto& t : profile.source(Stream::kRgb).topics) wanted += " " + t;
      return Status(StatusCode::kInvalidArgument,
                    path_ + ": no RGB stream (topics of the profile:" + (wanted.empty() ? " none" : wanted) + ")");
    }
    const mcap::Summary& sum = reader_.summary();
    const bool stats = sum.has_statistics && sum.statistics.message_count > 0;
    start_s = static_cast<double>(stats ? sum.statistics.message_start_time : reader_.info().start_log_time) * 1e-9;
    end_s = static_cast<double>(stats ? sum.statistics.message_end_time : reader_.info().end_log_time) * 1e-9;
    return Status::ok();
  }

  json describe() const override {
    json j;
    j["kind"] = "mcap";
    j["path"] = path_;
    json streams = json::object();
    for (Stream s : {Stream::kRgb, Stream::kRgbCalibration, Stream::kDepth, Stream::kDepthCalibration,
                     Stream::kConfidence, Stream::kPose, Stream::kImu}) {
      const recording::StreamBinding* b = reader_.binding(s);
      streams[recording::streamName(s)] = b ? json(b->topic) : json(nullptr);
    }
    j["streams"] = streams;
    counts_.into(&j);
    j["read_status"] = read_status_;
    problems_.into(&j);
    return j;
  }

  Status read(const std::function<Status(Frame&&)>& on_frame) override {
    recording::ReadOptions ro;
    for (Stream s : {Stream::kRgb, Stream::kRgbCalibration, Stream::kDepth, Stream::kDepthCalibration,
                     Stream::kConfidence, Stream::kPose, Stream::kImu})
      if (reader_.binding(s)) ro.streams.insert(s);
    FrameSelector selector(o_.selection.rate_hz);
    const double tol = o_.selection.pair_tolerance_s * 1e9;
    const bool has_imu = reader_.binding(Stream::kImu) != nullptr;
    const uint64_t wait = static_cast<uint64_t>(std::max(tol, has_imu ? 0.5 * o_.imu_rest_window_s * 1e9 : 0.0)) + 1;
    std::deque<std::pair<uint64_t, cv::Mat>> depth, conf;
    std::deque<std::pair<uint64_t, Eigen::Isometry3d>> pose;
    std::deque<std::pair<uint64_t, ImuReading>> imu;
    std::deque<Candidate> pending;
    Candidate cand;
    PinholeIntrinsics rgb_K, depth_K;
    bool have_rgb_K = false, have_depth_K = false;
    Status user;
    uint64_t last_time = 0;

    auto finalize = [&](const Candidate& c) -> Status {
      Frame f;
      f.index = static_cast<int64_t>(counts_.selected);
      f.stamp_ns = c.stamp;
      f.rgb_format = c.format;
      if (o_.keep_encoded) f.rgb_encoded = c.bytes;
      f.rgb_K = c.K;
      if (o_.decode_rgb) {
        f.rgb = cv::imdecode(cv::Mat(1, static_cast<int>(c.bytes->size()), CV_8UC1,
                                     const_cast<uint8_t*>(c.bytes->data())),
                             cv::IMREAD_COLOR);
        if (f.rgb.empty()) {
          ++counts_.undecodable;
          problems_.add(path_ + ": the RGB image at t=" + clockText(c.stamp) + " s does not decode; frame skipped");
          return Status::ok();
        }
        if (f.rgb_K.valid()) f.rgb_K = fitTo(f.rgb_K, f.rgb.cols, f.rgb.rows);
      }
      if (!f.rgb_K.valid()) ++counts_.no_rgb_intrinsics;
      if (const cv::Mat* d = nearest(depth, c.stamp, tol)) {
        f.lidar_depth = *d;
        f.lidar_K = have_depth_K ? fitTo(depth_K, d->cols, d->rows) : PinholeIntrinsics();
        if (!f.lidar_K.valid()) ++counts_.no_lidar_intrinsics;
        if (const cv::Mat* k = nearest(conf, c.stamp, tol)) {
          if (k->size() == d->size()) {
            f.lidar_confidence = *k;
            ++counts_.with_confidence;
          }
        }
        if (f.hasLidar()) ++counts_.with_lidar;
      }
      if (const Eigen::Isometry3d* p = nearest(pose, c.stamp, tol)) {
        f.has_vio = true;
        f.vio_world_from_camera = *p;
        ++counts_.with_vio;
      }
      Eigen::Vector3d up;
      if (has_imu && imuRest(imu, c.stamp, o_, &up)) {
        f.imu_at_rest = true;
        f.imu_up_camera = up;
        ++counts_.at_rest;
      }
      ++counts_.selected;
      return on_frame(std::move(f));
    };
    auto flushPending = [&](uint64_t now, bool all) -> bool {
      while (!pending.empty() && (all || now > pending.front().stamp + wait)) {
        user = finalize(pending.front());
        pending.pop_front();
        if (!user) return false;
      }
      return true;
    };

    const Status rs = reader_.read(
        ro,
        [&](const recording::Sample& s) {
          const uint64_t t = s.log_time;
          last_time = std::max(last_time, t);
          if (!flushPending(t, false)) return false;
          switch (s.stream) {
            case Stream::kRgbCalibration:
              if (const auto* c = s.calibration()) {
                rgb_K = fromCalibration(*c);
                have_rgb_K = rgb_K.valid();
              }
              break;
            case Stream::kDepthCalibration:
              if (const auto* c = s.calibration()) {
                depth_K = fromCalibration(*c);
                have_depth_K = depth_K.valid();
              }
              break;
            case Stream::kDepth:
              if (const auto* d = s.depth()) {
                cv::Mat m(static_cast<int>(d->height), static_cast<int>(d->width), CV_32FC1);
                std::memcpy(m.data, d->metres.data(), d->metres.size() * sizeof(float));
                depth.emplace_back(t, m);
              }
              break;
            case Stream::kConfidence:
              if (const auto* c = s.confidence()) {
                if ((c->encoding == "mono8" || c->encoding == "8UC1") && c->data.size() >= size_t(c->step) * c->height) {
                  cv::Mat m(static_cast<int>(c->height), static_cast<int>(c->width), CV_8UC1);
                  for (uint32_t r = 0; r < c->height; ++r)
                    std::memcpy(m.ptr<uint8_t>(static_cast<int>(r)), c->data.data() + size_t(r) * c->step, c->width);
                  conf.emplace_back(t, m);
                } else {
                  problems_.add(path_ + ": confidence image at t=" + clockText(t) + " s: encoding " + c->encoding +
                                " not used");
                }
              }
              break;
            case Stream::kPose:
              if (const auto* p = s.pose()) {
                Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
                const auto& o = p->optical;
                T.linear() = Eigen::Quaterniond(o.orientation.w, o.orientation.x, o.orientation.y, o.orientation.z)
                                 .normalized()
                                 .toRotationMatrix();
                T.translation() = Eigen::Vector3d(o.position.x, o.position.y, o.position.z);
                pose.emplace_back(t, T);
              }
              break;
            case Stream::kImu:
              if (const auto* m = s.imu()) {
                ImuReading r;
                r.accel = Eigen::Vector3d(m->imu.linear_acceleration.x, m->imu.linear_acceleration.y,
                                          m->imu.linear_acceleration.z);
                r.gyro = Eigen::Vector3d(m->imu.angular_velocity.x, m->imu.angular_velocity.y,
                                         m->imu.angular_velocity.z);
                imu.emplace_back(t, r);
              }
              break;
            case Stream::kRgb:
              if (const auto* img = s.rgb()) {
                ++counts_.rgb;
                Candidate c;
                c.stamp = t;
                c.bytes = std::make_shared<const std::vector<uint8_t>>(img->data.begin(), img->data.end());
                c.format = img->format;
                c.K = have_rgb_K ? rgb_K : PinholeIntrinsics();
                if (o_.all_frames) {
                  pending.push_back(std::move(c));
                } else {
                  const FrameSelector::Decision d = selector.offer(t);
                  if (d.emit_candidate) pending.push_back(cand);
                  if (d.take) cand = std::move(c);
                }
              }
              break;
            default:
              break;
          }
          // Keep about two seconds of each stream.
          const uint64_t keep = t > 2000000000ull ? t - 2000000000ull : 0;
          dropBefore(&depth, keep);
          dropBefore(&conf, keep);
          dropBefore(&pose, keep);
          dropBefore(&imu, keep);
          return true;
        },
        [&](const recording::Status& p) { problems_.add(p.describe(path_)); });
    if (!user) return user;
    if (!o_.all_frames && selector.finish()) pending.push_back(cand);
    counts_.skipped_ticks = selector.skippedTicks();
    if (!flushPending(0, true)) return user;
    read_status_ = rs ? "ok" : rs.describe(path_);
    if (!rs) problems_.add(read_status_);
    (void)last_time;
    return Status::ok();
  }

  recording::RecordingReader& reader() { return reader_; }

 private:
  std::string path_;
  SourceOptions o_;
  recording::RecordingReader reader_;
  mutable Problems problems_;
  Counts counts_;
  std::string read_status_ = "not read";
};

// --- TUM RGB-D folder -------------------------------------------------------------------------------------------------

struct ListEntry {
  uint64_t stamp = 0;
  std::string file;
};

Status readList(const std::string& path, std::vector<ListEntry>* out) {
  Status st = forEachDataLine(path, [&](const std::string& line, int no) -> Status {
    std::istringstream ss(line);
    std::string t;
    ListEntry e;
    if (!(ss >> t >> e.file) || !parseStampNs(t, &e.stamp))
      return Status(StatusCode::kInvalidRecord, path + ": line " + std::to_string(no) + ": expected 'timestamp file'");
    out->push_back(e);
    return Status::ok();
  });
  std::stable_sort(out->begin(), out->end(), [](const ListEntry& x, const ListEntry& y) { return x.stamp < y.stamp; });
  return st;
}

class TumSource : public FrameSource {
 public:
  TumSource(std::string dir, SourceOptions o) : dir_(std::move(dir)), o_(std::move(o)) {}

  Status open() {
    Status s = readList(dir_ + "/rgb.txt", &rgb_);
    if (!s) return s;
    if (fs::exists(dir_ + "/depth.txt")) {
      if (!(s = readList(dir_ + "/depth.txt", &depth_))) return s;
    } else {
      problems_.add(dir_ + ": no depth.txt: frames have no depth");
    }
    K_ = o_.tum_rgb_K;
    if (!K_.valid()) {
      std::ifstream in(dir_ + "/intrinsics.txt");
      std::string line;
      while (in && std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        if (ss >> K_.fx >> K_.fy >> K_.cx >> K_.cy) {
          K_.width = K_.height = 1;  // sizes come from the images
          break;
        }
      }
      if (!(K_.fx > 0 && K_.fy > 0)) {
        return Status(StatusCode::kInvalidArgument,
                      dir_ + ": a TUM RGB-D folder needs the camera intrinsics: --tum-intrinsics fx,fy,cx,cy (TUM fr1: "
                             "517.3,516.5,318.6,255.3; fr2: 520.9,521.0,325.1,249.7; fr3: 535.4,539.2,320.1,247.6) "
                             "or DIR/intrinsics.txt");
      }
      intrinsics_from_ = "intrinsics.txt";
    } else {
      intrinsics_from_ = "options";
    }
    if (rgb_.empty()) return Status(StatusCode::kInvalidArgument, dir_ + "/rgb.txt: no images listed");
    start_s = static_cast<double>(rgb_.front().stamp) * 1e-9;
    end_s = static_cast<double>(rgb_.back().stamp) * 1e-9;
    return Status::ok();
  }

  json describe() const override {
    json j;
    j["kind"] = "tum_rgbd";
    j["path"] = dir_;
    j["intrinsics"] = {{"fx", K_.fx}, {"fy", K_.fy}, {"cx", K_.cx}, {"cy", K_.cy}, {"from", intrinsics_from_}};
    j["depth_scale"] = o_.tum_depth_scale;
    counts_.into(&j);
    problems_.into(&j);
    return j;
  }

  Status read(const std::function<Status(Frame&&)>& on_frame) override {
    FrameSelector selector(o_.selection.rate_hz);
    std::vector<size_t> chosen;
    size_t cand = 0;
    for (size_t i = 0; i < rgb_.size(); ++i) {
      ++counts_.rgb;
      if (o_.all_frames) {
        chosen.push_back(i);
        continue;
      }
      const FrameSelector::Decision d = selector.offer(rgb_[i].stamp);
      if (d.emit_candidate) chosen.push_back(cand);
      if (d.take) cand = i;
    }
    if (!o_.all_frames && selector.finish()) chosen.push_back(cand);
    counts_.skipped_ticks = selector.skippedTicks();
    const double tol = o_.selection.pair_tolerance_s * 1e9;
    size_t dk = 0;
    for (size_t i : chosen) {
      const ListEntry& e = rgb_[i];
      Frame f;
      f.index = static_cast<int64_t>(counts_.selected);
      f.stamp_ns = e.stamp;
      const std::string path = dir_ + "/" + e.file;
      std::ifstream in(path, std::ios::binary);
      std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      cv::Mat img;
      if (!bytes.empty()) img = cv::imdecode(bytes, cv::IMREAD_COLOR);
      if (img.empty()) {
        ++counts_.undecodable;
        problems_.add(path + ": cannot read the image; frame skipped");
        continue;
      }
      f.rgb_format = e.file.size() > 4 && e.file.substr(e.file.size() - 4) == ".png" ? "png" : "jpeg";
      if (o_.keep_encoded) f.rgb_encoded = std::make_shared<const std::vector<uint8_t>>(std::move(bytes));
      if (o_.decode_rgb) f.rgb = img;
      f.rgb_K = K_;
      f.rgb_K.width = img.cols;
      f.rgb_K.height = img.rows;
      // Depth: the nearest within the tolerance (lists are sorted).
      while (dk + 1 < depth_.size() &&
             std::fabs(static_cast<double>(depth_[dk + 1].stamp) - static_cast<double>(e.stamp)) <=
                 std::fabs(static_cast<double>(depth_[dk].stamp) - static_cast<double>(e.stamp)))
        ++dk;
      if (!depth_.empty() &&
          std::fabs(static_cast<double>(depth_[dk].stamp) - static_cast<double>(e.stamp)) <= tol) {
        const std::string dp = dir_ + "/" + depth_[dk].file;
        const cv::Mat raw = cv::imread(dp, cv::IMREAD_UNCHANGED);
        if (raw.empty() || raw.type() != CV_16UC1) {
          problems_.add(dp + ": not a 16-bit depth PNG; frame without depth");
        } else {
          cv::Mat m(raw.rows, raw.cols, CV_32FC1);
          for (int r = 0; r < raw.rows; ++r) {
            const uint16_t* s = raw.ptr<uint16_t>(r);
            float* d = m.ptr<float>(r);
            for (int c = 0; c < raw.cols; ++c)
              d[c] = s[c] == 0 ? std::numeric_limits<float>::quiet_NaN()
                               : static_cast<float>(s[c] / o_.tum_depth_scale);
          }
          f.lidar_depth = m;
          f.lidar_K = fitTo(f.rgb_K, m.cols, m.rows);
          ++counts_.with_lidar;
        }
      }
      ++counts_.selected;
      Status st = on_frame(std::move(f));
      if (!st) return st;
    }
    return Status::ok();
  }

 private:
  std::string dir_;
  SourceOptions o_;
  std::vector<ListEntry> rgb_, depth_;
  PinholeIntrinsics K_;
  std::string intrinsics_from_;
  mutable Problems problems_;
  Counts counts_;
};

}  // namespace

std::vector<std::string> SourceOptions::validate() const {
  std::vector<std::string> p = selection.validate();
  if (!(tum_depth_scale > 0.0) || !std::isfinite(tum_depth_scale)) p.push_back("source.tum_depth_scale must be positive");
  if (!(imu_rest_window_s > 0.0 && imu_rest_window_s <= 10.0)) p.push_back("source.imu_rest_window_s must be in (0, 10]");
  if (!(imu_rest_max_gyro > 0.0)) p.push_back("source.imu_rest_max_gyro must be positive");
  if (!(imu_rest_max_accel_std > 0.0)) p.push_back("source.imu_rest_max_accel_std must be positive");
  if (!(imu_rest_gravity_tolerance > 0.0)) p.push_back("source.imu_rest_gravity_tolerance must be positive");
  if (tum_rgb_K.fx != 0.0 && !(tum_rgb_K.fx > 0.0 && tum_rgb_K.fy > 0.0 && std::isfinite(tum_rgb_K.cx) &&
                               std::isfinite(tum_rgb_K.cy)))
    p.push_back("source.tum_rgb_K: fx and fy must be positive, cx and cy finite");
  return p;
}

Status openFrameSource(const std::string& path, const SourceOptions& options, std::unique_ptr<FrameSource>* out) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    if (!fs::exists(path + "/rgb.txt"))
      return Status(StatusCode::kInvalidArgument, path + ": a folder without rgb.txt is not a TUM RGB-D dataset");
    auto s = std::make_unique<TumSource>(path, options);
    Status st = s->open();
    if (!st) return st;
    *out = std::move(s);
    return Status::ok();
  }
  auto s = std::make_unique<McapSource>(path, options);
  Status st = s->open();
  if (!st) return st;
  *out = std::move(s);
  return Status::ok();
}

Status exportTumRgbd(const std::string& recording, const std::string& dir, double rate_hz, int* frames_out) {
  SourceOptions so;
  so.all_frames = !(rate_hz > 0.0);
  if (rate_hz > 0.0) so.selection.rate_hz = rate_hz;
  so.decode_rgb = true;
  auto src = std::make_unique<McapSource>(recording, so);
  Status st = src->open();
  if (!st) return st;
  const std::string partial = dir + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial + "/rgb", ec);
  if (!ec) fs::create_directories(partial + "/depth", ec);
  if (ec) return Status(StatusCode::kIoError, partial + ": cannot create: " + ec.message());
  std::string rgb_txt = "# color images\n# file: '" + recording + "' (uni_nav exportTumRgbd)\n# timestamp filename\n";
  std::string depth_txt =
      "# depth maps: the LiDAR registered onto the RGB grid, 16 bits, 5000 per metre, 0 = none\n# file: '" + recording +
      "'\n# timestamp filename\n";
  PinholeIntrinsics K;
  int n = 0;
  st = src->read([&](Frame&& f) -> Status {
    char name[64];
    std::snprintf(name, sizeof(name), "%" PRIu64 ".%06" PRIu64, f.stamp_ns / 1000000000u,
                  (f.stamp_ns % 1000000000u) / 1000u);
    const std::string rgb_rel = std::string("rgb/") + name + ".png", depth_rel = std::string("depth/") + name + ".png";
    if (!cv::imwrite(partial + "/" + rgb_rel, f.rgb)) return Status(StatusCode::kIoError, partial + "/" + rgb_rel + ": write failed");
    rgb_txt += std::string(name) + " " + rgb_rel + "\n";
    if (f.rgb_K.valid()) K = f.rgb_K;
    if (f.hasLidar() && f.rgb_K.valid()) {
      cv::Mat reg;
      resampleDepth(f.lidar_depth, f.lidar_K, f.lidar_confidence, 1, f.rgb_K, &reg);
      cv::Mat d16(reg.rows, reg.cols, CV_16UC1);
      for (int r = 0; r < reg.rows; ++r) {
        const float* s = reg.ptr<float>(r);
        uint16_t* d = d16.ptr<uint16_t>(r);
        for (int c = 0; c < reg.cols; ++c)
          d[c] = std::isfinite(s[c]) && s[c] > 0.0f ? static_cast<uint16_t>(std::min(65535.0, std::round(s[c] * 5000.0))) : 0;
      }
      if (!cv::imwrite(partial + "/" + depth_rel, d16))
        return Status(StatusCode::kIoError, partial + "/" + depth_rel + ": write failed");
      depth_txt += std::string(name) + " " + depth_rel + "\n";
    }
    ++n;
    return Status::ok();
  });
  if (!st) return st;
  if (!K.valid()) return Status(StatusCode::kInvalidArgument, recording + ": no RGB intrinsics: cannot write intrinsics.txt");
  char buf[256];
  std::snprintf(buf, sizeof(buf), "# uni_nav: pinhole intrinsics of rgb/ and depth/ (registered): fx fy cx cy width height\n%.9g %.9g %.9g %.9g %d %d\n",
                K.fx, K.fy, K.cx, K.cy, K.width, K.height);
  if (!(st = writeFileAtomically(partial + "/intrinsics.txt", buf))) return st;
  if (!(st = writeFileAtomically(partial + "/rgb.txt", rgb_txt))) return st;
  if (!(st = writeFileAtomically(partial + "/depth.txt", depth_txt))) return st;
  mcap::Attachment gt;
  if (src->reader().readAttachment("ground_truth.tum", &gt)) {
    std::string text = "# ground truth trajectory (uni_synth ground_truth.tum): world_from_camera_optical\n";
    text.append(gt.data.begin(), gt.data.end());
    if (!(st = writeFileAtomically(partial + "/groundtruth.txt", text))) return st;
  }
  fs::remove_all(dir, ec);
  fs::rename(partial, dir, ec);
  if (ec) return Status(StatusCode::kIoError, "cannot rename " + partial + " to " + dir + ": " + ec.message());
  if (frames_out) *frames_out = n;
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
