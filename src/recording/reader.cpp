// RecordingReader: channel binding through the profile, typed and converted samples in log-time order, depth matched
// with confidence by log time.
#include "uni_nav/recording/reader.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>

#include "uni_nav/mcap/decode.h"

namespace uni_nav {
namespace recording {

using mcap::Timestamp;

// ---------------------------------------------------------------------------------------------------------------
// Conventions

namespace {

using Q = mcap::Quaternion;

Q mul(const Q& a, const Q& b) {
  Q r;
  r.w = a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z;
  r.x = a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y;
  r.y = a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x;
  r.z = a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w;
  return r;
}

/// The rotation M taking ARKit axes to REP-103 axes (columns: ARKit x -> -y, ARKit y -> z, ARKit z -> -x).
const Q kArkitToRos{0.5, -0.5, -0.5, 0.5};
const Q kRosToArkit{-0.5, 0.5, 0.5, 0.5};
/// Camera optical axes in the camera body frame (REP-103 body -> optical): the usual "-0.5 0.5 -0.5 0.5".
const Q kBodyToOptical{-0.5, 0.5, -0.5, 0.5};

/// REP-103 component i = kSign[i] * ARKit component kIndex[i].
constexpr int kIndex[3] = {2, 0, 1};
constexpr double kSign[3] = {-1.0, -1.0, 1.0};

std::array<double, 9> rotateCovariance(const std::array<double, 9>& c) {
  std::array<double, 9> out{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[i * 3 + j] = kSign[i] * kSign[j] * c[kIndex[i] * 3 + kIndex[j]];
  }
  return out;
}

bool finite(const mcap::Vector3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

double norm(const Q& q) { return std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w); }

}  // namespace

mcap::Vector3 arkitToRep103(const mcap::Vector3& v) {
  mcap::Vector3 out;
  out.x = -v.z;
  out.y = -v.x;
  out.z = v.y;
  return out;
}

void cameraPoses(const Pose& in, AxisConvention c, Pose* body, Pose* optical) {
  Pose b;
  if (c == AxisConvention::kArkit) {
    b.position = arkitToRep103(in.position);
    b.orientation = mul(mul(kArkitToRos, in.orientation), kRosToArkit);
  } else {
    b = in;
  }
  if (optical != nullptr) {
    optical->position = b.position;
    optical->orientation = mul(b.orientation, kBodyToOptical);
  }
  if (body != nullptr) *body = b;
}

mcap::Imu imuToRep103(const mcap::Imu& in, AxisConvention c, double linear_acceleration_scale) {
  mcap::Imu out = in;
  if (c == AxisConvention::kArkit) {
    out.angular_velocity = arkitToRep103(in.angular_velocity);
    out.linear_acceleration = arkitToRep103(in.linear_acceleration);
    out.angular_velocity_covariance = rotateCovariance(in.angular_velocity_covariance);
    out.linear_acceleration_covariance = rotateCovariance(in.linear_acceleration_covariance);
    if (in.orientation_covariance[0] != -1.0) {
      out.orientation = mul(mul(kArkitToRos, in.orientation), kRosToArkit);
      out.orientation_covariance = rotateCovariance(in.orientation_covariance);
    }
  }
  if (linear_acceleration_scale != 1.0) {
    const double s = linear_acceleration_scale;
    out.linear_acceleration.x *= s;
    out.linear_acceleration.y *= s;
    out.linear_acceleration.z *= s;
    for (double& v : out.linear_acceleration_covariance) v *= s * s;
  }
  return out;
}

Status convertDepth(const mcap::RawImage& depth, const mcap::RawImage* confidence, const DepthOptions& options,
                    DepthImage* out) {
  const std::string& enc = depth.encoding;
  const bool is_float = enc == "32FC1";
  const bool is_u16 = enc == "16UC1" || enc == "mono16";
  if (!is_float && !is_u16)
    return Status(StatusCode::kUnsupported, "depth encoding '" + enc + "' is not supported (32FC1, 16UC1, mono16)");
  const uint32_t bpp = is_float ? 4 : 2;
  const uint64_t w = depth.width, h = depth.height;
  if (uint64_t{depth.step} < w * bpp || depth.data.size() < uint64_t{depth.step} * h)
    return Status(StatusCode::kInvalidArgument, "depth image " + std::to_string(w) + "x" + std::to_string(h) +
                                                    " has step " + std::to_string(depth.step) + " and " +
                                                    std::to_string(depth.data.size()) + " bytes: too few");
  const bool use_confidence = confidence != nullptr && options.min_confidence > 0;
  if (use_confidence) {
    if (confidence->encoding != "mono8" && confidence->encoding != "8UC1")
      return Status(StatusCode::kInvalidArgument,
                    "confidence encoding '" + confidence->encoding + "' is not mono8 / 8UC1");
    if (confidence->width != depth.width || confidence->height != depth.height)
      return Status(StatusCode::kInvalidArgument,
                    "confidence image " + std::to_string(confidence->width) + "x" + std::to_string(confidence->height) +
                        " does not match the depth image " + std::to_string(w) + "x" + std::to_string(h));
    if (uint64_t{confidence->step} < w || confidence->data.size() < uint64_t{confidence->step} * h)
      return Status(StatusCode::kInvalidArgument, "confidence image data is shorter than step * height");
  }
  const double scale = options.scale > 0.0 ? options.scale : (is_float ? 1.0 : 0.001);
  // NaN (and infinity) is always invalid; listing NaN in invalid_values only documents the recording.
  std::vector<double> invalid;
  for (double v : options.invalid_values) {
    if (!std::isnan(v)) invalid.push_back(v);
  }

  out->width = depth.width;
  out->height = depth.height;
  out->source_encoding = enc;
  out->scale = scale;
  out->confidence_applied = use_confidence;
  out->metres.assign(static_cast<size_t>(w * h), std::numeric_limits<float>::quiet_NaN());
  uint32_t valid = 0;
  for (uint64_t y = 0; y < h; ++y) {
    const uint8_t* row = depth.data.data() + y * depth.step;
    const uint8_t* conf_row = use_confidence ? confidence->data.data() + y * confidence->step : nullptr;
    for (uint64_t x = 0; x < w; ++x) {
      double raw;
      if (is_float) {
        uint32_t bits = uint32_t{row[4 * x]} | uint32_t{row[4 * x + 1]} << 8 | uint32_t{row[4 * x + 2]} << 16 |
                        uint32_t{row[4 * x + 3]} << 24;
        float f;
        std::memcpy(&f, &bits, 4);
        raw = f;
      } else {
        raw = static_cast<double>(uint32_t{row[2 * x]} | uint32_t{row[2 * x + 1]} << 8);
      }
      if (!std::isfinite(raw)) continue;
      if (std::find(invalid.begin(), invalid.end(), raw) != invalid.end()) continue;
      const double metres = raw * scale;
      if (!(metres >= options.min_range && metres <= options.max_range)) continue;
      if (use_confidence && conf_row[x] < options.min_confidence) continue;
      out->metres[static_cast<size_t>(y * w + x)] = static_cast<float>(metres);
      ++valid;
    }
  }
  out->valid_pixels = valid;
  return Status::ok();
}

// ---------------------------------------------------------------------------------------------------------------
// Reader

struct RecordingReader::ChannelState {
  Stream stream = Stream::kRgb;
  mcap::Channel channel;
  std::unique_ptr<mcap::MessageDecoder> decoder;
};

namespace {

const std::string& schemaNameOf(const mcap::Summary& summary, const mcap::Channel& c) {
  static const std::string kNone;
  auto it = summary.schemas.find(c.schema_id);
  return it == summary.schemas.end() ? kNone : it->second.name;
}

/// The frame a stream's samples are published in (docs/recording-profile.md, "Frames").
std::string outputFrame(const FrameNames& f, Stream s) {
  switch (s) {
    case Stream::kRgb:
    case Stream::kRgbCalibration:
      return f.camera_optical;
    case Stream::kDepth:
    case Stream::kDepthCalibration:
    case Stream::kConfidence:
      return f.depth_optical;
    case Stream::kPose:
      return f.world;
    case Stream::kImu:
      return f.imu;
    case Stream::kGps:
      return f.gps;
    case Stream::kAudio:
      return {};
  }
  return {};
}

bool parseInt64(const std::string& text, int64_t* out) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (errno != 0 || end != text.c_str() + text.size()) return false;
  *out = v;
  return true;
}

Timestamp addSat(Timestamp a, Timestamp b) {
  return a > std::numeric_limits<Timestamp>::max() - b ? std::numeric_limits<Timestamp>::max() : a + b;
}

}  // namespace

RecordingReader::RecordingReader() = default;
RecordingReader::~RecordingReader() = default;

const mcap::Summary& RecordingReader::summary() const {
  static const mcap::Summary kEmpty;
  return reader_ ? reader_->summary() : kEmpty;
}

const StreamBinding* RecordingReader::binding(Stream stream) const {
  for (const StreamBinding& b : bindings_) {
    if (b.stream == stream) return &b;
  }
  return nullptr;
}

Status RecordingReader::open(const std::string& path, const RecordingProfile& profile) {
  file_.reset();
  std::unique_ptr<mcap::FileSource> file;
  Status s = mcap::FileSource::open(path, &file);
  if (!s.isOk()) return s;
  s = open(*file, profile);
  file_ = std::move(file);  // source_ points into it; keep it alive even after a failed open
  return s;
}

Status RecordingReader::open(const mcap::Source& source, const RecordingProfile& profile) {
  bindings_.clear();
  skipped_.clear();
  channels_.clear();
  open_problems_.clear();
  info_ = RecordingInfo{};
  stats_ = ReadStats{};
  reader_.reset();
  source_ = &source;
  Status s = profile.validate();
  if (!s.isOk()) return Status(s.code, "recording profile: " + s.message);
  profile_ = profile;
  reader_.reset(new mcap::IndexedReader);
  s = reader_->open(source);
  if (!s.isOk()) {
    reader_.reset();
    return s;
  }
  const mcap::Summary& sum = reader_->summary();
  open_problems_ = sum.problems;
  if (!sum.has_summary_section && !sum.scan_status.isOk()) open_problems_.push_back(sum.scan_status);
  readInfo();
  return bind();
}

void RecordingReader::readInfo() {
  const mcap::Summary& sum = reader_->summary();
  for (const mcap::AttachmentIndex& a : sum.attachment_indexes) info_.attachments.push_back(a.name);
  // Message time span.
  bool any = false;
  Timestamp first = 0, last = 0;
  auto see = [&](Timestamp a, Timestamp b) {
    if (!any || a < first) first = a;
    if (!any || b > last) last = b;
    any = true;
  };
  if (sum.has_statistics && sum.statistics.message_count > 0) {
    see(sum.statistics.message_start_time, sum.statistics.message_end_time);
  } else {
    for (const mcap::ChunkIndex& ci : sum.chunk_indexes) see(ci.message_start_time, ci.message_end_time);
    for (const mcap::MessageLocation& m : sum.unchunked_messages) see(m.log_time, m.log_time);
  }
  info_.start_log_time = first;
  info_.end_log_time = last;

  for (const mcap::MetadataIndex& mi : sum.metadata_indexes) {
    if (mi.name != "recording") continue;
    mcap::Metadata m;
    Status s = reader_->readMetadata(mi, &m);
    if (!s.isOk()) {
      open_problems_.push_back(Status(s.code, "metadata 'recording': " + s.message, s.offset, s.opcode));
      continue;
    }
    info_.has_metadata = true;
    info_.metadata = m.metadata;
    break;
  }
  const mcap::KeyValueMap& md = info_.metadata;
  auto get = [&](const char* key) -> const std::string* {
    auto it = md.find(key);
    return it == md.end() ? nullptr : &it->second;
  };
  if (const std::string* v = get("device")) info_.device = *v;
  if (const std::string* v = get("app")) info_.app = *v;
  if (const std::string* v = get("start_unix_time_ns")) {
    int64_t t = 0;
    if (parseInt64(*v, &t)) {
      info_.has_start_unix_time = true;
      info_.start_unix_time_ns = t;
    } else {
      open_problems_.push_back(Status(StatusCode::kInvalidRecord,
                                      "metadata 'recording': start_unix_time_ns '" + *v + "' is not an integer"));
    }
  }
  if (const std::string* v = get("start_log_time_ns")) {
    int64_t t = 0;
    if (parseInt64(*v, &t) && t >= 0) {
      info_.start_log_time = static_cast<Timestamp>(t);
    } else {
      open_problems_.push_back(Status(StatusCode::kInvalidRecord, "metadata 'recording': start_log_time_ns '" + *v +
                                                                      "' is not a non-negative integer"));
    }
  }
}

bool RecordingReader::unixTimeNs(Timestamp log_time, int64_t* out) const {
  if (!info_.has_start_unix_time) return false;
  const int64_t delta = log_time >= info_.start_log_time ? static_cast<int64_t>(log_time - info_.start_log_time)
                                                         : -static_cast<int64_t>(info_.start_log_time - log_time);
  *out = info_.start_unix_time_ns + delta;
  return true;
}

Status RecordingReader::readAttachment(const std::string& name, mcap::Attachment* out) const {
  if (!reader_) return Status(StatusCode::kInvalidArgument, "readAttachment before open");
  for (const mcap::AttachmentIndex& a : reader_->summary().attachment_indexes) {
    if (a.name == name) return reader_->readAttachment(a, out);
  }
  return Status(StatusCode::kInvalidArgument, "no attachment named '" + name + "'");
}

Status RecordingReader::bind() {
  const mcap::Summary& sum = reader_->summary();
  // Channels by topic, in id order.
  std::map<std::string, std::vector<const mcap::Channel*>> by_topic;
  for (const auto& kv : sum.channels) by_topic[kv.second.topic].push_back(&kv.second);
  std::map<uint16_t, std::string> skip_reason;
  std::set<uint16_t> bound;

  for (Stream stream : allStreams()) {
    const StreamSource& src = profile_.source(stream);
    std::string chosen;  // the topic serving the stream
    for (const std::string& topic : src.topics) {
      auto it = by_topic.find(topic);
      if (it == by_topic.end()) continue;
      if (!chosen.empty()) {
        for (const mcap::Channel* c : it->second) {
          skip_reason[c->id] =
              std::string("stream '") + streamName(stream) + "' is served by '" + chosen + "' (earlier in its topics)";
        }
        continue;
      }
      StreamBinding b;
      b.stream = stream;
      b.topic = topic;
      for (const mcap::Channel* c : it->second) {
        const std::string& schema_name = schemaNameOf(sum, *c);
        if (!src.schemas.empty() &&
            std::find(src.schemas.begin(), src.schemas.end(), schema_name) == src.schemas.end()) {
          std::string accepted;
          for (const std::string& s : src.schemas) accepted += (accepted.empty() ? "" : ", ") + s;
          skip_reason[c->id] = "schema '" + schema_name + "' not accepted by stream '" + streamName(stream) +
                               "' (schemas: " + accepted + ")";
          continue;
        }
        auto schema_it = sum.schemas.find(c->schema_id);
        const mcap::Schema* schema = schema_it == sum.schemas.end() ? nullptr : &schema_it->second;
        if (c->schema_id != 0 && schema == nullptr) {
          skip_reason[c->id] = "undecodable: schema id " + std::to_string(c->schema_id) + " is not in the file";
          continue;
        }
        auto state = std::make_unique<ChannelState>();
        Status s = mcap::makeDecoder(schema, *c, &state->decoder);
        if (!s.isOk()) {
          skip_reason[c->id] = "undecodable: " + s.message;
          continue;
        }
        state->stream = stream;
        state->channel = *c;
        if (b.channel_ids.empty()) {
          b.schema_name = schema_name;
          b.message_encoding = c->message_encoding;
        }
        b.channel_ids.push_back(c->id);
        bound.insert(c->id);
        skip_reason.erase(c->id);
        channels_.push_back(std::move(state));
      }
      if (!b.channel_ids.empty()) {
        chosen = b.topic;
        bindings_.push_back(std::move(b));
      }
    }
  }
  for (const auto& kv : sum.channels) {
    const mcap::Channel& c = kv.second;
    if (bound.count(c.id)) continue;
    SkippedChannel sk;
    sk.channel_id = c.id;
    sk.topic = c.topic;
    sk.schema_name = schemaNameOf(sum, c);
    sk.message_encoding = c.message_encoding;
    auto it = skip_reason.find(c.id);
    sk.reason = it != skip_reason.end() ? it->second : "no stream: topic not in the profile";
    skipped_.push_back(sk);
  }
  return Status::ok();
}

namespace {

/// One sample waiting for delivery (depth waits for its confidence image).
struct Pending {
  Sample sample;
  bool resolved = true;
  bool dropped = false;
  mcap::RawImage depth_raw;
};

}  // namespace

Status RecordingReader::read(const ReadOptions& options, const SampleCallback& on_sample,
                             const ProblemCallback& on_problem) {
  stats_ = ReadStats{};
  if (!reader_) return Status(StatusCode::kInvalidArgument, "read before a successful open");
  if (options.start > options.end) return Status(StatusCode::kInvalidArgument, "read: start after end");

  std::set<Stream> wanted;
  for (const StreamBinding& b : bindings_) {
    if (options.streams.empty() || options.streams.count(b.stream)) wanted.insert(b.stream);
  }
  const DepthOptions& dopt = profile_.depth;
  const bool need_conf =
      wanted.count(Stream::kDepth) && binding(Stream::kConfidence) != nullptr && dopt.min_confidence > 0;
  const Timestamp dt = need_conf ? static_cast<Timestamp>(std::llround(dopt.confidence_max_dt * 1e9)) : 0;

  std::map<uint16_t, const ChannelState*> by_id;
  std::set<std::string> topics;
  for (const auto& cs : channels_) {
    const bool use = wanted.count(cs->stream) || (cs->stream == Stream::kConfidence && need_conf);
    if (!use) continue;
    by_id[cs->channel.id] = cs.get();
    topics.insert(cs->channel.topic);
  }
  if (topics.empty()) return Status::ok();

  auto report = [&](const Status& s) {
    ++stats_.problems;
    if (on_problem) on_problem(s);
  };
  auto messageProblem = [&](const ChannelState& cs, Timestamp t, const Status& s) {
    report(Status(s.code == StatusCode::kOk ? StatusCode::kInvalidRecord : s.code,
                  "topic '" + cs.channel.topic + "' (stream " + streamName(cs.stream) + ", channel " +
                      std::to_string(cs.channel.id) + ") at log_time " + std::to_string(t) + ": " + s.message));
  };

  const FrameNames& frames = profile_.frames;
  auto makeSample = [&](const ChannelState& cs, const mcap::Message& m) {
    Sample s;
    s.stream = cs.stream;
    s.log_time = m.log_time;
    s.publish_time = m.publish_time;
    s.topic = cs.channel.topic;
    s.channel_id = cs.channel.id;
    s.frame_id = outputFrame(frames, cs.stream);
    return s;
  };

  // Decodes a message into samples (several for a pose message carrying several transforms). Depth comes back
  // unresolved with its raw image. Problems are reported; nothing is returned for them.
  auto decodeMessage = [&](const ChannelState& cs, const mcap::Message& m, std::vector<Pending>* out) {
    mcap::Value v;
    Status st = cs.decoder->decode(m.data, static_cast<size_t>(m.data_size), &v);
    if (!st.isOk()) return messageProblem(cs, m.log_time, st);
    Pending p;
    p.sample = makeSample(cs, m);
    switch (cs.stream) {
      case Stream::kRgb: {
        mcap::CompressedImage x;
        st = mcap::fromValue(v, &x);
        p.sample.stamp = x.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kRgbCalibration:
      case Stream::kDepthCalibration: {
        mcap::CameraCalibration x;
        st = mcap::fromValue(v, &x);
        p.sample.stamp = x.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kDepth: {
        st = mcap::fromValue(v, &p.depth_raw);
        p.sample.stamp = p.depth_raw.stamp;
        p.resolved = false;
        break;
      }
      case Stream::kConfidence: {
        mcap::RawImage x;
        st = mcap::fromValue(v, &x);
        p.sample.stamp = x.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kImu: {
        ImuSample x;
        st = mcap::fromValue(v, &x.raw);
        x.imu = imuToRep103(x.raw, profile_.imu.convention, profile_.imu.linear_acceleration_scale);
        x.imu.frame_id = frames.imu;
        p.sample.stamp = x.raw.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kGps: {
        mcap::LocationFix x;
        st = mcap::fromValue(v, &x);
        p.sample.stamp = x.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kAudio: {
        mcap::RawAudio x;
        st = mcap::fromValue(v, &x);
        p.sample.stamp = x.stamp;
        p.sample.data = std::move(x);
        break;
      }
      case Stream::kPose: {
        // PoseInFrame (or PoseStamped), FrameTransform (or TransformStamped), or an array of transforms
        // ("transforms": foxglove.FrameTransforms, tf2_msgs/TFMessage).
        const PoseOptions& po = profile_.pose;
        std::vector<std::pair<Pose, std::pair<std::string, std::string>>> poses;  // pose, (parent, child)
        std::vector<mcap::Time> stamps;
        auto addTransform = [&](const mcap::Value& tv) {
          mcap::FrameTransform t;
          Status ts = mcap::fromValue(tv, &t);
          if (!ts.isOk()) return messageProblem(cs, m.log_time, ts);
          if (!po.child_frame_id.empty() && t.child_frame_id != po.child_frame_id) {
            ++stats_.poses_ignored;
            return;
          }
          if (!po.frame_id.empty() && t.parent_frame_id != po.frame_id) {
            return messageProblem(cs, m.log_time,
                                  Status(StatusCode::kInvalidRecord, "transform parent frame '" + t.parent_frame_id +
                                                                         "' is not the profile's '" + po.frame_id +
                                                                         "' (streams.pose.frame_id)"));
          }
          poses.push_back({Pose{t.translation, t.rotation}, {t.parent_frame_id, t.child_frame_id}});
          stamps.push_back(t.stamp);
        };
        const mcap::Value* transforms = v.get("transforms");
        if (transforms != nullptr && transforms->isArray()) {
          for (const mcap::Value& tv : *transforms->arrayPtr()) addTransform(tv);
        } else if (v.get("child_frame_id") || v.get("parent_frame_id") || v.get("transform") || v.get("translation")) {
          addTransform(v);
        } else {
          mcap::PoseInFrame x;
          Status ps = mcap::fromValue(v, &x);
          if (!ps.isOk()) return messageProblem(cs, m.log_time, ps);
          if (!po.frame_id.empty() && x.frame_id != po.frame_id) {
            return messageProblem(
                cs, m.log_time,
                Status(StatusCode::kInvalidRecord, "pose frame '" + x.frame_id + "' is not the profile's '" +
                                                       po.frame_id + "' (streams.pose.frame_id)"));
          }
          poses.push_back({Pose{x.position, x.orientation}, {x.frame_id, std::string()}});
          stamps.push_back(x.stamp);
        }
        for (size_t i = 0; i < poses.size(); ++i) {
          const Pose& raw = poses[i].first;
          const double n = norm(raw.orientation);
          if (!finite(raw.position) || !std::isfinite(n) || std::fabs(n - 1.0) > 1e-2) {
            messageProblem(cs, m.log_time,
                           Status(StatusCode::kInvalidRecord,
                                  "pose is not finite or its orientation is not a unit quaternion (norm " +
                                      std::to_string(n) + ")"));
            continue;
          }
          Pending q;
          q.sample = makeSample(cs, m);
          q.sample.stamp = stamps[i];
          PoseSample x;
          x.raw = raw;
          x.source_frame_id = poses[i].second.first;
          x.source_child_frame_id = poses[i].second.second;
          cameraPoses(raw, po.convention, &x.body, &x.optical);
          q.sample.data = std::move(x);
          out->push_back(std::move(q));
        }
        return;
      }
    }
    if (!st.isOk()) return messageProblem(cs, m.log_time, st);
    out->push_back(std::move(p));
  };

  bool stopped = false;
  auto deliver = [&](const Sample& s) {
    if (stopped) return;
    ++stats_.samples[static_cast<size_t>(s.stream)];
    if (!on_sample(s)) stopped = true;
  };

  Status not_delivered;  // kMissingRecord from a pass: reported at the end

  // 1. The calibrations in force at `start`.
  if (options.start > 0 && options.calibrations_before_start) {
    std::set<std::string> calib_topics;
    for (const auto& cs : channels_) {
      if ((cs->stream == Stream::kRgbCalibration || cs->stream == Stream::kDepthCalibration) &&
          wanted.count(cs->stream))
        calib_topics.insert(cs->channel.topic);
    }
    if (!calib_topics.empty()) {
      std::map<Stream, Pending> last;
      mcap::ReadMessageOptions ro;
      ro.topics = calib_topics;
      ro.start = 0;
      ro.end = options.start;
      ro.verify_crcs = options.verify_crcs;
      ro.read_ahead = options.read_ahead;
      Status s = reader_->readMessages(
          ro,
          [&](const mcap::Message& m, const mcap::Channel&, const mcap::Schema*) {
            auto it = by_id.find(m.channel_id);
            if (it == by_id.end()) return true;
            std::vector<Pending> got;
            decodeMessage(*it->second, m, &got);
            for (Pending& p : got) last[p.sample.stream] = std::move(p);
            return true;
          },
          report);
      // Messages without a Channel record were reported; the rest of the read goes on.
      if (s.code == StatusCode::kMissingRecord) not_delivered = s;
      else if (!s.isOk()) return s;
      std::vector<const Pending*> order;
      for (const auto& kv : last) order.push_back(&kv.second);
      std::stable_sort(order.begin(), order.end(),
                       [](const Pending* a, const Pending* b) { return a->sample.log_time < b->sample.log_time; });
      for (const Pending* p : order) deliver(p->sample);
      if (stopped) return Status::ok();
    }
  }

  // 2. The range, with confidence images up to dt beyond it.
  std::deque<Pending> pending;
  std::deque<std::pair<Timestamp, mcap::RawImage>> confidences;

  auto resolve = [&](Pending& p) {
    const Timestamp t = p.sample.log_time;
    const mcap::RawImage* conf = nullptr;
    Timestamp conf_time = 0;
    if (need_conf) {
      Timestamp best = 0;
      for (const auto& c : confidences) {
        const Timestamp d = c.first > t ? c.first - t : t - c.first;
        if (d <= dt && (conf == nullptr || d < best)) {
          conf = &c.second;
          conf_time = c.first;
          best = d;
        }
      }
    }
    DepthImage depth;
    Status s = convertDepth(p.depth_raw, conf, dopt, &depth);
    if (!s.isOk() && conf != nullptr && s.code == StatusCode::kInvalidArgument) {
      // The confidence image does not fit: report it and use the depth alone.
      const ChannelState* cs = by_id.at(p.sample.channel_id);
      messageProblem(*cs, t,
                     Status(s.code, s.message + " (confidence at log_time " + std::to_string(conf_time) +
                                        ") ; depth used without confidence"));
      conf = nullptr;
      s = convertDepth(p.depth_raw, nullptr, dopt, &depth);
    }
    p.resolved = true;
    if (!s.isOk()) {
      messageProblem(*by_id.at(p.sample.channel_id), t, s);
      p.dropped = true;
      return;
    }
    if (conf != nullptr) {
      depth.confidence_log_time = conf_time;
    } else if (need_conf) {
      ++stats_.depth_without_confidence;
    }
    p.depth_raw = mcap::RawImage{};
    p.sample.data = std::move(depth);
  };
  // Depth images whose confidence window closed before `now` (all messages up to their time + dt were read).
  auto resolveBefore = [&](Timestamp now, bool all) {
    for (Pending& p : pending) {
      if (!p.resolved && (all || addSat(p.sample.log_time, dt) < now)) resolve(p);
    }
  };
  auto flush = [&]() {
    while (!pending.empty() && pending.front().resolved && !stopped) {
      if (!pending.front().dropped) deliver(pending.front().sample);
      pending.pop_front();
    }
  };
  auto prune = [&](Timestamp now) {
    Timestamp oldest = now;
    for (const Pending& p : pending) {
      if (!p.resolved) {
        oldest = std::min(oldest, p.sample.log_time);
        break;
      }
    }
    while (!confidences.empty() && addSat(confidences.front().first, dt) < oldest) confidences.pop_front();
  };

  mcap::ReadMessageOptions ro;
  ro.topics = topics;
  ro.start = need_conf && options.start > dt ? options.start - dt : (need_conf ? 0 : options.start);
  ro.end = need_conf ? addSat(options.end, dt) : options.end;
  ro.verify_crcs = options.verify_crcs;
  ro.read_ahead = options.read_ahead;
  auto in_range = [&](Timestamp t) { return t >= options.start && t < options.end; };

  Status s = reader_->readMessages(
      ro,
      [&](const mcap::Message& m, const mcap::Channel&, const mcap::Schema*) {
        auto it = by_id.find(m.channel_id);
        if (it == by_id.end()) return true;
        const ChannelState& cs = *it->second;
        const Timestamp t = m.log_time;
        resolveBefore(t, false);
        flush();
        if (stopped) return false;
        const bool deliver_it = in_range(t) && wanted.count(cs.stream);
        if (cs.stream == Stream::kConfidence) {
          if (!deliver_it && !need_conf) return true;
          std::vector<Pending> got;
          decodeMessage(cs, m, &got);
          for (Pending& p : got) {
            if (need_conf) confidences.emplace_back(t, *p.sample.confidence());
            if (deliver_it) pending.push_back(std::move(p));
          }
        } else {
          if (!deliver_it) return true;
          std::vector<Pending> got;
          decodeMessage(cs, m, &got);
          for (Pending& p : got) {
            pending.push_back(std::move(p));
            if (!pending.back().resolved && !need_conf) resolve(pending.back());
          }
        }
        prune(t);
        flush();
        return !stopped;
      },
      report);
  if (!stopped) {
    resolveBefore(0, true);
    flush();
  }
  return s.isOk() ? not_delivered : s;
}

}  // namespace recording
}  // namespace uni_nav
