#include "uni_nav/synth/recording.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>

#include "uni_nav/mcap/encode.h"
#include "uni_nav/mcap/writer.h"
#include "uni_nav/synth/random.h"
#include "uni_nav/synth/route.h"
#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/sensors.h"
#include "uni_nav/synth/view.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace synth {

using json = nlohmann::ordered_json;
using mcap::Encoding;
using mcap::Status;
using mcap::StatusCode;

namespace {

constexpr uint64_t kImuPeriodNs = 10000000;     // 100 Hz
constexpr uint64_t kGpsPeriodNs = 1000000000;   // 1 Hz
constexpr uint64_t kGpsOffsetNs = 500000000;    // first fix 0.5 s in
constexpr uint64_t kAudioPeriodNs = 100000000;  // 100 ms packets
constexpr uint64_t kCalibrationPeriodNs = 10000000000ull;
constexpr int kAudioRate = 16000;
constexpr uint64_t kNever = std::numeric_limits<uint64_t>::max();

mcap::Time toTime(uint64_t ns) {
  mcap::Time t;
  t.sec = static_cast<int64_t>(ns / 1000000000ull);
  t.nsec = static_cast<uint32_t>(ns % 1000000000ull);
  return t;
}

mcap::CameraCalibration calibration(const Intrinsics& k, uint64_t ns) {
  mcap::CameraCalibration c;
  c.stamp = toTime(ns);
  c.frame_id = "camera";
  c.width = static_cast<uint32_t>(k.width);
  c.height = static_cast<uint32_t>(k.height);
  c.distortion_model = "plumb_bob";
  c.D = {0.0, 0.0, 0.0, 0.0, 0.0};
  c.K = {k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0};
  c.R = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
  c.P = {k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0};
  return c;
}

json intrinsicsJson(const Intrinsics& k) {
  json j;
  j["width"] = k.width;
  j["height"] = k.height;
  j["fx"] = k.fx;
  j["fy"] = k.fy;
  j["cx"] = k.cx;
  j["cy"] = k.cy;
  j["model"] = "pinhole, no distortion (plumb_bob, D = 0); pixel centres at integer coordinates";
  return j;
}

// The writer plus per-channel sequence numbers and one reused encode buffer.
class Output {
 public:
  Status open(const std::string& path) {
    mcap::WriterOptions o;
    o.library = std::string("uni_synth ") + kSynthVersion;
    o.compression = "zstd";
    return writer_.open(path, o);
  }
  Status channel(const std::string& topic, const std::string& type, Encoding e, uint16_t* id) {
    mcap::Schema s;
    Status st = mcap::makeSchema(type, e, &s);
    if (!st) return st;
    st = writer_.addSchema(&s);
    if (!st) return st;
    mcap::Channel c;
    c.id = writer_.unusedChannelId();
    c.schema_id = s.id;
    c.topic = topic;
    c.message_encoding = mcap::messageEncoding(e);
    st = writer_.addChannel(&c);
    if (!st) return st;
    *id = c.id;
    encodings_[c.id] = e;
    return Status::ok();
  }
  template <typename T>
  Status put(uint16_t channel, uint64_t ns, const T& msg) {
    Status st = mcap::encode(msg, encodings_[channel], &buf_);
    if (!st) return st;
    mcap::Message m;
    m.channel_id = channel;
    m.sequence = seq_[channel]++;
    m.log_time = ns;
    m.publish_time = ns;
    m.data = buf_.data();
    m.data_size = buf_.size();
    ++messages_;
    return writer_.write(m);
  }
  mcap::Writer& writer() { return writer_; }
  uint64_t messages() const { return messages_; }

 private:
  mcap::Writer writer_;
  std::map<uint16_t, uint32_t> seq_;
  std::map<uint16_t, Encoding> encodings_;
  mcap::ByteArray buf_;
  uint64_t messages_ = 0;
};

// A hand over the lens: the image nearly black with a little light leaking in at one edge (of skin colour).
void occludeRgb(cv::Mat* bgr) {
  const int W = bgr->cols, H = bgr->rows;
  for (int v = 0; v < H; ++v) {
    uint8_t* p = bgr->ptr<uint8_t>(v);
    for (int u = 0; u < W; ++u) {
      const double leak = std::max(0.0, 1.0 - 6.0 * static_cast<double>(u) / W);  // the left sixth
      const double g = 0.03 * (p[3 * u] + p[3 * u + 1] + p[3 * u + 2]) / 3.0;
      p[3 * u + 0] = static_cast<uint8_t>(std::lround(std::min(255.0, 6.0 + g + 20.0 * leak)));
      p[3 * u + 1] = static_cast<uint8_t>(std::lround(std::min(255.0, 8.0 + g + 32.0 * leak)));
      p[3 * u + 2] = static_cast<uint8_t>(std::lround(std::min(255.0, 12.0 + g + 55.0 * leak)));
    }
  }
}

// ... and over the LiDAR: near-range returns (2-9 cm) of medium confidence, a tenth of the pixels without one.
void occludeDepth(uint64_t seed, uint64_t frame, cv::Mat* depth, cv::Mat* confidence) {
  const int W = depth->cols, H = depth->rows;
  for (int v = 0; v < H; ++v) {
    float* d = depth->ptr<float>(v);
    uint8_t* c = confidence->ptr<uint8_t>(v);
    for (int u = 0; u < W; ++u) {
      const uint64_t h = hashCombine(seed ^ 0x0CC1DEDull, frame, static_cast<uint64_t>(v) * W + u);
      if (unitFromBits(h) < 0.1) {
        d[u] = 0.0f;
        c[u] = 0;
        continue;
      }
      const double z = 0.02 + 0.05 * static_cast<double>(u) / W + 0.02 * static_cast<double>(v) / H;
      d[u] = static_cast<float>(std::round(z * 1000.0) / 1000.0);
      c[u] = 1;
    }
  }
}

// "staircase", "curb" or "staircase,curb" (the options' protocol violations).
std::string violationList(const SynthOptions& o) {
  std::string v = o.violation_staircase ? "staircase" : "";
  if (o.violation_curb) v += v.empty() ? "curb" : ",curb";
  return v;
}

#define UNI_SYNTH_TRY(expr)      \
  do {                           \
    Status st_ = (expr);         \
    if (!st_) return st_;        \
  } while (0)

}  // namespace

Status SynthOptions::validate() const {
  auto bad = [](const std::string& m) { return Status(StatusCode::kInvalidArgument, m); };
  if (!(duration_s > 0.0) || duration_s > 86400.0) return bad("duration must be in (0, 86400] s");
  if (out_path.empty()) return bad("no output path");
  if (!(camera_height_m >= 0.2 && camera_height_m <= 2.0)) return bad("camera height must be in [0.2, 2.0] m");
  if (width < 32 || height < 32 || width > 7680 || height > 4320) return bad("image size must be 32x32 .. 7680x4320");
  if (!(fps >= 1.0 && fps <= 60.0)) return bad("fps must be in [1, 60]");
  if (!(render_scale > 0.0 && render_scale <= 1.0)) return bad("render scale must be in (0, 1]");
  if (jpeg_quality < 1 || jpeg_quality > 100) return bad("JPEG quality must be in [1, 100]");
  for (const auto* list : {&occlusions, &carries}) {
    const char* what = list == &occlusions ? "occlusion" : "carry";
    for (const TimeSpan& sp : *list) {
      if (!(sp.start_s >= 0.0) || !(sp.duration_s > 0.0) || !std::isfinite(sp.end_s()) || sp.end_s() > duration_s)
        return bad(std::string(what) + " spans must have start >= 0, duration > 0 and end within the duration");
    }
  }
  if (!(vio_failures_per_minute >= 0.0 && vio_failures_per_minute <= 30.0))
    return bad("VIO failures per minute must be in [0, 30]");
  return Status::ok();
}

bool parseSpans(const std::string& text, std::vector<TimeSpan>* out) {
  out->clear();
  if (text.empty()) return true;
  size_t a = 0;
  while (a <= text.size()) {
    const size_t b = std::min(text.find(',', a), text.size());
    const std::string item = text.substr(a, b - a);
    const size_t c = item.find(':');
    if (c == std::string::npos) return false;
    char* end = nullptr;
    TimeSpan sp;
    const std::string s0 = item.substr(0, c), s1 = item.substr(c + 1);
    sp.start_s = std::strtod(s0.c_str(), &end);
    if (s0.empty() || *end != '\0') return false;
    sp.duration_s = std::strtod(s1.c_str(), &end);
    if (s1.empty() || *end != '\0') return false;
    out->push_back(sp);
    a = b + 1;
  }
  return true;
}

std::string formatSpans(const std::vector<TimeSpan>& spans) {
  std::string t;
  char buf[64];
  for (const TimeSpan& sp : spans) {
    std::snprintf(buf, sizeof(buf), "%s%.17g:%.17g", t.empty() ? "" : ",", sp.start_s, sp.duration_s);
    t += buf;
  }
  return t;
}

namespace {
RouteOptions routeOptions(const SynthOptions& o) {
  RouteOptions ro;
  ro.camera_height_m = o.camera_height_m;
  ro.duration_s = o.duration_s;
  ro.carries = o.carries;
  ro.violation_staircase = o.violation_staircase;
  ro.violation_curb = o.violation_curb;
  return ro;
}
}  // namespace

SynthWorld::SynthWorld(const SynthOptions& o)
    : with_pedestrians_(o.pedestrians),
      scene_(o.seed, o.duration_s * 1.35 + 60.0),
      route_(scene_, o.seed, routeOptions(o)),
      pedestrians_(o.seed, scene_, route_, o.duration_s) {}

void SynthWorld::frame(double t, const Eigen::Vector3d& camera, FrameScene* out) const {
  scene_.frame(camera, kRenderRadius, out);
  if (with_pedestrians_) pedestrians_.addTo(t, camera, kRenderRadius, out);
}

Status optionsFromMetadata(const mcap::KeyValueMap& rec, const mcap::KeyValueMap& syn, SynthOptions* out) {
  SynthOptions o;
  auto get = [](const mcap::KeyValueMap& m, const std::string& k, std::string* v) {
    auto it = m.find(k);
    if (it == m.end()) return false;
    *v = it->second;
    return true;
  };
  auto bad = [](const std::string& k) {
    return Status(StatusCode::kInvalidArgument, "uni_synth metadata: key '" + k + "' is missing or unreadable");
  };
  std::string v;
  char* end = nullptr;
  if (!get(rec, "seed", &v)) return bad("recording.seed");
  o.seed = std::strtoull(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0') return bad("recording.seed");
  for (const auto& kv : std::vector<std::pair<std::string, double*>>{{"duration_s", &o.duration_s},
                                                                      {"fps", &o.fps},
                                                                      {"render_scale", &o.render_scale},
                                                                      {"camera_height_m", &o.camera_height_m}}) {
    if (!get(syn, kv.first, &v)) return bad(kv.first);
    *kv.second = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0') return bad(kv.first);
  }
  for (const auto& kv : std::vector<std::pair<std::string, int*>>{
           {"width", &o.width}, {"height", &o.height}, {"jpeg_quality", &o.jpeg_quality}}) {
    if (!get(syn, kv.first, &v)) return bad(kv.first);
    *kv.second = static_cast<int>(std::strtol(v.c_str(), &end, 10));
    if (v.empty() || *end != '\0') return bad(kv.first);
  }
  for (const auto& kv : std::vector<std::pair<std::string, bool*>>{{"pedestrians", &o.pedestrians}, {"audio", &o.audio}}) {
    if (!get(syn, kv.first, &v) || (v != "true" && v != "false")) return bad(kv.first);
    *kv.second = v == "true";
  }
  if (get(syn, "occlusions", &v) && !parseSpans(v, &o.occlusions)) return bad("occlusions");
  if (get(syn, "carries", &v) && !parseSpans(v, &o.carries)) return bad("carries");
  if (get(syn, "violations", &v)) {
    o.violation_staircase = v.find("staircase") != std::string::npos;
    o.violation_curb = v.find("curb") != std::string::npos;
  }
  if (get(syn, "vio_failures_per_minute", &v)) {
    o.vio_failures_per_minute = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0') return bad("vio_failures_per_minute");
  }
  o.out_path = "(from metadata)";
  *out = o;
  return o.validate();
}

std::string tumPathFor(const std::string& p) {
  const std::string ext = ".mcap";
  if (p.size() > ext.size() && p.compare(p.size() - ext.size(), ext.size(), ext) == 0) {
    return p.substr(0, p.size() - ext.size()) + ".tum";
  }
  return p + ".tum";
}

Intrinsics rgbIntrinsics(const SynthOptions& o) {
  Rng rng(o.seed, Stream::kCamera);
  const double f = 910.0 * rng.uniform(0.985, 1.015);
  const double dcx = rng.uniform(-4.0, 4.0), dcy = rng.uniform(-4.0, 4.0);
  const double s = o.width / 1280.0;
  Intrinsics k;
  k.width = o.width;
  k.height = o.height;
  k.fx = k.fy = f * s;
  k.cx = s * (639.5 + dcx + 0.5) - 0.5;
  k.cy = 0.5 * o.height - 0.5 + dcy * s;
  return k;
}

Intrinsics depthIntrinsics(const Intrinsics& rgb) {
  // The RGB image is the 16:9 centre crop of a 4:3 sensor image (width x 3/4 width); depth is that sensor at 256x192.
  const double full_h = rgb.width * 0.75;
  Intrinsics sensor = rgb;
  sensor.cy = rgb.cy + 0.5 * (full_h - rgb.height);
  const double s = 256.0 / rgb.width;
  return sensor.scaled(s, s, 256, 192);
}

Status writeRecording(const SynthOptions& o, const ProgressCallback& progress, SynthReport* report) {
  UNI_SYNTH_TRY(o.validate());
  const uint64_t duration_ns = static_cast<uint64_t>(std::llround(o.duration_s * 1e9));
  const double clock_start_s = kClockStartNs * 1e-9;

  // The world and everything in it.
  const SynthWorld world(o);
  const StreetScene& scene = world.scene();
  const Route& route = world.route();
  const Pedestrians& pedestrians = world.pedestrians();
  VioSimulator vio(o.seed, route, o.duration_s, o.fps, o.vio_failures_per_minute);
  for (const char* v : {"staircase", "curb"}) {
    if (!(std::string(v) == "staircase" ? o.violation_staircase : o.violation_curb)) continue;
    bool scripted = false;
    for (const RouteEvent& e : route.events()) scripted = scripted || e.type == std::string("violation_") + v;
    if (!scripted)
      return Status(StatusCode::kInvalidArgument, std::string("seed ") + std::to_string(o.seed) + ": block 0 has no " +
                                                      v + " for the requested violation (another seed has)");
  }
  ImuSimulator imu(o.seed);
  GpsSimulator gps(o.seed);
  AudioSynth audio(o.seed, kAudioRate);
  const DepthModel depth_model;
  const Intrinsics K = rgbIntrinsics(o);
  const Intrinsics Kd = depthIntrinsics(K);
  const Intrinsics Kr = renderIntrinsics(K, o.render_scale);

  Output out;
  UNI_SYNTH_TRY(out.open(o.out_path));
  uint16_t ch_rgb, ch_rgb_cal, ch_depth, ch_depth_cal, ch_conf, ch_pose, ch_imu, ch_gps, ch_audio = 0;
  UNI_SYNTH_TRY(out.channel("/camera/rgb/compressed", "foxglove.CompressedImage", Encoding::kProtobuf, &ch_rgb));
  UNI_SYNTH_TRY(out.channel("/camera/rgb/calibration", "foxglove.CameraCalibration", Encoding::kProtobuf, &ch_rgb_cal));
  UNI_SYNTH_TRY(out.channel("/camera/depth/image", "foxglove.RawImage", Encoding::kProtobuf, &ch_depth));
  UNI_SYNTH_TRY(
      out.channel("/camera/depth/calibration", "foxglove.CameraCalibration", Encoding::kProtobuf, &ch_depth_cal));
  UNI_SYNTH_TRY(out.channel("/camera/depth/confidence", "foxglove.RawImage", Encoding::kProtobuf, &ch_conf));
  UNI_SYNTH_TRY(out.channel("/arkit/pose", "foxglove.PoseInFrame", Encoding::kProtobuf, &ch_pose));
  UNI_SYNTH_TRY(out.channel("/imu", "sensor_msgs/Imu", Encoding::kRos1, &ch_imu));
  UNI_SYNTH_TRY(out.channel("/gps", "foxglove.LocationFix", Encoding::kProtobuf, &ch_gps));
  if (o.audio) UNI_SYNTH_TRY(out.channel("/audio", "foxglove.RawAudio", Encoding::kProtobuf, &ch_audio));

  const std::string app = std::string("uni_synth ") + kSynthVersion;
  mcap::Metadata meta;
  meta.name = "recording";
  meta.metadata = {{"device", "synthetic"},
                   {"app", app},
                   {"seed", std::to_string(o.seed)},
                   {"start_unix_time_ns", std::to_string(kStartUnixTimeNs)},
                   {"profile", "default"}};
  UNI_SYNTH_TRY(out.writer().writeMetadata(meta));
  mcap::Metadata opts;
  opts.name = "uni_synth";
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof(buf), "%.17g", v);
    return std::string(buf);
  };
  opts.metadata = {{"duration_s", num(o.duration_s)},
                   {"fps", num(o.fps)},
                   {"width", std::to_string(o.width)},
                   {"height", std::to_string(o.height)},
                   {"render_scale", num(o.render_scale)},
                   {"camera_height_m", num(o.camera_height_m)},
                   {"pedestrians", o.pedestrians ? "true" : "false"},
                   {"audio", o.audio ? "true" : "false"},
                   {"jpeg_quality", std::to_string(o.jpeg_quality)},
                   {"ground_truth", "attachments ground_truth.tum and scene.json"}};
  if (!o.occlusions.empty()) opts.metadata["occlusions"] = formatSpans(o.occlusions);
  if (!o.carries.empty()) opts.metadata["carries"] = formatSpans(o.carries);
  if (o.vio_failures_per_minute > 0.0) opts.metadata["vio_failures_per_minute"] = num(o.vio_failures_per_minute);
  if (o.violation_staircase || o.violation_curb) opts.metadata["violations"] = violationList(o);
  UNI_SYNTH_TRY(out.writer().writeMetadata(opts));

  std::string tum;
  tum += "# uni_synth " + std::string(kSynthVersion) + " seed " + std::to_string(o.seed) +
         ": ground truth, pose of the camera optical frame (x right, y down, z forward) in the world (REP-103: x "
         "forward along the route start, y left, z up), t in seconds of the recording clock\n";
  tum += "# timestamp tx ty tz qx qy qz qw\n";

  FrameScene frame_scene;
  RayCaster caster;
  cv::Mat small, full, clean, incidence, depth, confidence;
  mcap::CompressedImage jpeg;
  mcap::RawImage depth_msg, conf_msg;
  const std::vector<int> jpeg_params = {cv::IMWRITE_JPEG_QUALITY, o.jpeg_quality};
  std::vector<int16_t> pcm;

  uint64_t k = 0, j = 0, m = 0, a = 0, next_cal = 0;
  auto frameNs = [&](uint64_t i) { return static_cast<uint64_t>(std::llround(static_cast<double>(i) * 1e9 / o.fps)); };
  for (;;) {
    const uint64_t tf = frameNs(k), ti = j * kImuPeriodNs, tg = kGpsOffsetNs + m * kGpsPeriodNs;
    const uint64_t ta = o.audio ? a * kAudioPeriodNs : kNever;
    const uint64_t tmin = std::min(std::min(tf, ti), std::min(tg, ta));
    if (tmin >= duration_ns) break;
    const uint64_t ns = kClockStartNs + tmin;
    const double t = tmin * 1e-9;
    if (tf == tmin) {
      const Eigen::Isometry3d pose = route.pose(t);
      world.frame(t, pose.translation(), &frame_scene);
      bool occluded = false;
      for (const TimeSpan& sp : o.occlusions) occluded = occluded || (t >= sp.start_s && t < sp.end_s());
      if (tf >= next_cal) {
        UNI_SYNTH_TRY(out.put(ch_rgb_cal, ns, calibration(K, ns)));
        UNI_SYNTH_TRY(out.put(ch_depth_cal, ns, calibration(Kd, ns)));
        next_cal += kCalibrationPeriodNs;
      }
      // RGB.
      renderRgbFrame(frame_scene, pose, K, Kr, &caster, &small, &full);
      if (occluded) occludeRgb(&full);
      jpeg.stamp = toTime(ns);
      jpeg.frame_id = "camera";
      jpeg.format = "jpeg";
      if (!cv::imencode(".jpg", full, jpeg.data, jpeg_params)) {
        return Status(StatusCode::kIoError, "JPEG encoding failed at frame " + std::to_string(k));
      }
      UNI_SYNTH_TRY(out.put(ch_rgb, ns, jpeg));
      // Depth and confidence.
      renderDepth(frame_scene, pose, Kd, &clean, &incidence, &caster);
      applyDepthModel(depth_model, o.seed, k, clean, incidence, &depth, &confidence);
      if (occluded) occludeDepth(o.seed, k, &depth, &confidence);
      depth_msg.stamp = toTime(ns);
      depth_msg.frame_id = "camera";
      depth_msg.width = static_cast<uint32_t>(Kd.width);
      depth_msg.height = static_cast<uint32_t>(Kd.height);
      depth_msg.encoding = "32FC1";
      depth_msg.step = depth_msg.width * 4;
      depth_msg.data.resize(static_cast<size_t>(depth_msg.step) * depth_msg.height);
      for (int v = 0; v < Kd.height; ++v) {
        std::memcpy(depth_msg.data.data() + static_cast<size_t>(v) * depth_msg.step, depth.ptr<float>(v),
                    depth_msg.step);  // little-endian IEEE floats (x86-64, ARM64)
      }
      UNI_SYNTH_TRY(out.put(ch_depth, ns, depth_msg));
      conf_msg.stamp = toTime(ns);
      conf_msg.frame_id = "camera";
      conf_msg.width = depth_msg.width;
      conf_msg.height = depth_msg.height;
      conf_msg.encoding = "mono8";
      conf_msg.step = conf_msg.width;
      conf_msg.data.resize(static_cast<size_t>(conf_msg.step) * conf_msg.height);
      for (int v = 0; v < Kd.height; ++v) {
        std::memcpy(conf_msg.data.data() + static_cast<size_t>(v) * conf_msg.step, confidence.ptr<uint8_t>(v),
                    conf_msg.step);
      }
      UNI_SYNTH_TRY(out.put(ch_conf, ns, conf_msg));
      // VIO.
      const Eigen::Isometry3d vp = vio.step(static_cast<int64_t>(k), t, pose);
      mcap::PoseInFrame pm;
      pm.stamp = toTime(ns);
      pm.frame_id = "arkit_world";
      pm.position = {vp.translation().x(), vp.translation().y(), vp.translation().z()};
      Eigen::Quaterniond vq(vp.linear());
      vq.normalize();
      pm.orientation = {vq.x(), vq.y(), vq.z(), vq.w()};
      UNI_SYNTH_TRY(out.put(ch_pose, ns, pm));
      // Ground truth.
      tum += trajectory::tumLine(ns, pose);
      ++k;
      if (progress) progress(t, o.duration_s);
    } else if (ti == tmin) {
      const ImuSample s = imu.measure(route, t);
      mcap::Imu msg;
      msg.stamp = toTime(ns);
      msg.frame_id = "imu";
      msg.orientation = {0.0, 0.0, 0.0, 1.0};
      msg.orientation_covariance = {-1.0, 0, 0, 0, 0, 0, 0, 0, 0};
      msg.angular_velocity = {s.gyro.x(), s.gyro.y(), s.gyro.z()};
      msg.linear_acceleration = {s.accel.x(), s.accel.y(), s.accel.z()};
      const double vg = imu.gyroNoise() * imu.gyroNoise(), va = imu.accelNoise() * imu.accelNoise();
      msg.angular_velocity_covariance = {vg, 0, 0, 0, vg, 0, 0, 0, vg};
      msg.linear_acceleration_covariance = {va, 0, 0, 0, va, 0, 0, 0, va};
      UNI_SYNTH_TRY(out.put(ch_imu, ns, msg));
      ++j;
    } else if (tg == tmin) {
      const GeoFix f = gps.fix(t, route.position(t));
      mcap::LocationFix msg;
      msg.stamp = toTime(ns);
      msg.frame_id = "gps";
      msg.latitude = f.latitude;
      msg.longitude = f.longitude;
      msg.altitude = f.altitude;
      msg.position_covariance = {f.cov_east, 0, 0, 0, f.cov_north, 0, 0, 0, f.cov_up};
      msg.position_covariance_type = 2;
      UNI_SYNTH_TRY(out.put(ch_gps, ns, msg));
      ++m;
    } else {
      const uint64_t end = std::min(duration_ns, tmin + kAudioPeriodNs);
      const int n = static_cast<int>((end - tmin) * kAudioRate / 1000000000ull);
      pcm.clear();
      audio.generate(route, t, n, &pcm);
      mcap::RawAudio msg;
      msg.stamp = toTime(ns);
      msg.format = "pcm-s16";
      msg.sample_rate = kAudioRate;
      msg.number_of_channels = 1;
      msg.data.resize(pcm.size() * 2);
      for (size_t i = 0; i < pcm.size(); ++i) {  // little-endian
        const uint16_t u = static_cast<uint16_t>(pcm[i]);
        msg.data[2 * i] = static_cast<uint8_t>(u & 0xFF);
        msg.data[2 * i + 1] = static_cast<uint8_t>(u >> 8);
      }
      if (n > 0) UNI_SYNTH_TRY(out.put(ch_audio, ns, msg));
      ++a;
    }
  }

  // Ground truth attachments.
  json sj;
  sj["format"] = "uni_synth scene 1";
  sj["generator"] = app;
  sj["seed"] = o.seed;
  json jo;
  jo["duration_s"] = o.duration_s;
  jo["fps"] = o.fps;
  jo["width"] = o.width;
  jo["height"] = o.height;
  jo["render_scale"] = o.render_scale;
  jo["camera_height_m"] = o.camera_height_m;
  jo["pedestrians"] = o.pedestrians;
  jo["audio"] = o.audio;
  jo["jpeg_quality"] = o.jpeg_quality;
  if (!o.occlusions.empty()) jo["occlusions"] = formatSpans(o.occlusions);
  if (!o.carries.empty()) jo["carries"] = formatSpans(o.carries);
  if (o.vio_failures_per_minute > 0.0) jo["vio_failures_per_minute"] = o.vio_failures_per_minute;
  if (o.violation_staircase || o.violation_curb) jo["violations"] = violationList(o);
  sj["options"] = jo;
  json clock;
  clock["start_ns"] = kClockStartNs;
  clock["start_s"] = clock_start_s;
  clock["start_unix_time_ns"] = kStartUnixTimeNs;
  clock["note"] = "every time is the phone's monotonic clock: log_time = publish_time = the message stamp; "
                  "'t' values are seconds of that clock, '_rel' values seconds since start_s";
  clock["frames"] = k;
  clock["camera_rate_hz"] = o.fps;
  clock["imu_rate_hz"] = 1e9 / kImuPeriodNs;
  clock["gps_rate_hz"] = 1e9 / kGpsPeriodNs;
  clock["gps_first_fix_rel_s"] = kGpsOffsetNs * 1e-9;
  sj["clock"] = clock;
  json frames;
  frames["world"] = "REP-103: x forward along the route start, y left, z up; z = 0 is the sidewalk surface; origin "
                    "= the ground point below the camera at t = 0";
  frames["ground_truth"] = "ground_truth.tum (attachment, and <recording>.tum beside the file): t tx ty tz qx qy "
                           "qz qw, world_from_camera_optical at each camera frame";
  frames["camera_optical"] = "frame_id 'camera' of the images and calibrations: x right, y down, z forward";
  frames["arkit_camera"] = "device axes of /arkit/pose and /imu: x right, y up, z backward";
  sj["frames"] = frames;
  json cam;
  cam["rgb"] = intrinsicsJson(K);
  cam["rgb_rendered_at"] = json::array({Kr.width, Kr.height});
  cam["rgb_upscaling"] =
      (Kr.width != o.width || Kr.height != o.height) ? "bilinear (cv::resize INTER_LINEAR)" : "none";
  cam["depth"] = intrinsicsJson(Kd);
  cam["depth_geometry"] = "same optical centre and orientation as RGB; the 256x192 depth covers the 4:3 sensor "
                          "whose 16:9 centre crop the RGB image is";
  cam["frame_id"] = "camera";
  sj["camera"] = cam;
  json dm;
  dm["stored"] = "z-depth (along the optical axis), float32 metres rounded to 1 mm, 0 = invalid";
  dm["max_range_m"] = depth_model.max_range_m;
  dm["far_range_m"] = depth_model.far_range_m;
  dm["noise_multiplicative"] = depth_model.noise;
  dm["edge_inverse_depth_curvature"] = depth_model.edge_curvature;
  dm["ring_dropout"] = depth_model.ring_dropout;
  dm["speckle_dropout"] = depth_model.speckle_dropout;
  dm["confidence"] = "0: invalid (no return, beyond max range, depth edge, dropout); 1: next to an edge, beyond "
                     "far range or grazing; 2: otherwise";
  sj["depth"] = dm;
  double x_min = 0.0, x_max = 0.0;
  for (double tt = 0.0; tt <= o.duration_s + 1e-9; tt += 1.0) {
    const double x = route.position(tt).x();
    x_min = std::min(x_min, x);
    x_max = std::max(x_max, x);
  }
  sj["street"] = scene.describe(x_min - 10.0, x_max + 60.0);
  sj["route"] = route.describe(clock_start_s, o.duration_s);
  sj["vio"] = vio.describe(clock_start_s);
  sj["imu"] = imu.describe();
  sj["gps"] = gps.describe();
  if (o.pedestrians) sj["pedestrians"] = pedestrians.describe(clock_start_s);
  // Events that make parts of the recording unusable for trajectory recovery (only when asked for).
  auto spans = [&](const std::vector<TimeSpan>& list, const char* what) {
    json a = json::array();
    for (const TimeSpan& sp : list) {
      json e;
      e["t_start"] = sp.start_s + clock_start_s;
      e["t_end"] = sp.end_s() + clock_start_s;
      e["t_start_rel"] = sp.start_s;
      e["t_end_rel"] = sp.end_s();
      e["what"] = what;
      a.push_back(e);
    }
    return a;
  };
  if (!o.occlusions.empty()) {
    sj["occlusions"] = spans(o.occlusions, "camera covered: RGB dark (a little skin-coloured light at the left edge); "
                                           "LiDAR near-range 2-9 cm at confidence 1, 10% without return");
  }
  if (!o.carries.empty()) {
    sj["carries"] = spans(o.carries, "rollator carried (no wheel contact): see route.carries for the motion");
  }
  if (o.audio) {
    sj["audio"] = {{"topic", "/audio"},
                   {"format", "pcm-s16"},
                   {"sample_rate", kAudioRate},
                   {"channels", 1},
                   {"packet_s", kAudioPeriodNs * 1e-9},
                   {"content", "traffic rumble with passing cars, rollator wheels, footsteps, crossing-signal ticks"}};
  }
  const std::string scene_text = sj.dump(1) + "\n";

  mcap::Attachment at;
  at.log_time = kClockStartNs;
  at.create_time = kClockStartNs;
  at.name = "ground_truth.tum";
  at.media_type = "text/plain";
  at.data.assign(tum.begin(), tum.end());
  UNI_SYNTH_TRY(out.writer().writeAttachment(at));
  at.name = "scene.json";
  at.media_type = "application/json";
  at.data.assign(scene_text.begin(), scene_text.end());
  UNI_SYNTH_TRY(out.writer().writeAttachment(at));

  // The TUM beside the file: written as .partial, renamed after the MCAP is complete.
  const std::string tum_path = tumPathFor(o.out_path), tum_partial = tum_path + ".partial";
  if (o.write_tum) {
    FILE* f = std::fopen(tum_partial.c_str(), "wb");
    if (!f) return Status(StatusCode::kIoError, tum_partial + ": cannot create: " + std::strerror(errno));
    const bool ok = std::fwrite(tum.data(), 1, tum.size(), f) == tum.size();
    if (std::fclose(f) != 0 || !ok) return Status(StatusCode::kIoError, tum_partial + ": write failed");
  }
  UNI_SYNTH_TRY(out.writer().close());
  if (o.write_tum && std::rename(tum_partial.c_str(), tum_path.c_str()) != 0) {
    return Status(StatusCode::kIoError, "cannot rename " + tum_partial + " to " + tum_path + ": " + std::strerror(errno));
  }
  if (report) {
    report->frames = k;
    report->messages = out.messages();
    report->mcap_path = o.out_path;
    report->tum_path = o.write_tum ? tum_path : "";
  }
  return Status::ok();
}

}  // namespace synth
}  // namespace uni_nav
