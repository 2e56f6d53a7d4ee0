// Recording profile: defaults, validation and the YAML loader (yaml-cpp; every exception is turned into a Status).
#include "uni_nav/recording/profile.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <map>
#include <sstream>

namespace uni_nav {
namespace recording {

namespace {

const char* const kStreamNames[kStreamCount] = {
    "rgb", "rgb_calibration", "depth", "depth_calibration", "confidence", "pose", "imu", "gps", "audio"};

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

/// Reads one YAML document, keeping the first error (with its key path and line).
class YamlReader {
 public:
  explicit YamlReader(std::string origin) : origin_(std::move(origin)) {}

  bool ok() const { return status_.isOk(); }
  const Status& status() const { return status_; }

  void fail(const YAML::Node& node, const std::string& path, const std::string& what) {
    if (!ok()) return;
    std::string where = origin_.empty() ? std::string("recording profile") : origin_;
    const YAML::Mark mark = node.Mark();
    if (mark.line >= 0) where += ":" + std::to_string(mark.line + 1);
    status_ = Status(StatusCode::kInvalidArgument, where + ": " + (path.empty() ? "" : path + ": ") + what);
  }

  /// A mapping whose keys are all in `known`; false (with the error) otherwise. A null node (empty section) is an
  /// empty mapping.
  bool mapping(const YAML::Node& node, const std::string& path, const std::vector<std::string>& known) {
    if (!ok()) return false;
    if (node.IsNull()) return true;
    if (!node.IsMap()) {
      fail(node, path, "expected a mapping");
      return false;
    }
    for (const auto& kv : node) {
      if (!kv.first.IsScalar()) {
        fail(kv.first, path, "keys must be strings");
        return false;
      }
      const std::string key = kv.first.Scalar();
      bool found = false;
      for (const std::string& k : known) found = found || k == key;
      if (!found) {
        fail(kv.first, path.empty() ? key : path + "." + key,
             "unknown key '" + key + "' (known: " + joined(known) + ")");
        return false;
      }
    }
    return true;
  }

  bool scalar(const YAML::Node& node, const std::string& path, std::string* out) {
    if (!ok()) return false;
    if (!node.IsScalar()) {
      fail(node, path, "expected a string");
      return false;
    }
    *out = node.Scalar();
    return true;
  }

  static bool parseNumber(const std::string& text, double* out) {
    if (text == "nan" || text == "NaN" || text == "NAN" || text == ".nan" || text == ".NaN" || text == ".NAN") {
      *out = std::numeric_limits<double>::quiet_NaN();
      return true;
    }
    if (text.empty()) return false;
    char* end = nullptr;
    const double d = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size()) return false;
    *out = d;
    return true;
  }

  bool number(const YAML::Node& node, const std::string& path, double* out) {
    if (!ok()) return false;
    if (!node.IsScalar() || !parseNumber(node.Scalar(), out)) {
      fail(node, path, "expected a number, got " + describe(node));
      return false;
    }
    return true;
  }

  bool integer(const YAML::Node& node, const std::string& path, int* out) {
    double d = 0.0;
    if (!number(node, path, &d)) return false;
    if (!(std::trunc(d) == d) || std::fabs(d) > 1e9) {
      fail(node, path, "expected an integer, got " + describe(node));
      return false;
    }
    *out = static_cast<int>(d);
    return true;
  }

  bool stringList(const YAML::Node& node, const std::string& path, std::vector<std::string>* out) {
    if (!ok()) return false;
    if (!node.IsSequence()) {
      fail(node, path, "expected a list of strings, got " + describe(node));
      return false;
    }
    out->clear();
    for (size_t i = 0; i < node.size(); ++i) {
      std::string s;
      if (!scalar(node[i], path + "[" + std::to_string(i) + "]", &s)) return false;
      out->push_back(s);
    }
    return true;
  }

  bool numberList(const YAML::Node& node, const std::string& path, std::vector<double>* out) {
    if (!ok()) return false;
    if (!node.IsSequence()) {
      fail(node, path, "expected a list of numbers, got " + describe(node));
      return false;
    }
    out->clear();
    for (size_t i = 0; i < node.size(); ++i) {
      double d = 0.0;
      if (!number(node[i], path + "[" + std::to_string(i) + "]", &d)) return false;
      out->push_back(d);
    }
    return true;
  }

  static std::string describe(const YAML::Node& node) {
    if (node.IsScalar()) return "'" + node.Scalar() + "'";
    if (node.IsSequence()) return "a list";
    if (node.IsMap()) return "a mapping";
    return "nothing";
  }

 private:
  std::string origin_;
  Status status_;
};

void parseStream(YamlReader& r, const YAML::Node& node, Stream stream, RecordingProfile* p) {
  const std::string path = std::string("streams.") + streamName(stream);
  std::vector<std::string> known = {"topics", "schemas"};
  if (stream == Stream::kDepth) {
    for (const char* k : {"unit", "invalid_values", "min_range", "max_range", "min_confidence", "confidence_max_dt"})
      known.push_back(k);
  } else if (stream == Stream::kPose) {
    for (const char* k : {"convention", "frame_id", "child_frame_id"}) known.push_back(k);
  } else if (stream == Stream::kImu) {
    for (const char* k : {"convention", "linear_acceleration_scale"}) known.push_back(k);
  }
  if (!r.mapping(node, path, known)) return;
  if (node.IsNull() || !node["topics"]) {
    r.fail(node, path, "'topics' is required (a list of candidate topics)");
    return;
  }
  StreamSource& source = p->source(stream);
  r.stringList(node["topics"], path + ".topics", &source.topics);
  if (node["schemas"]) r.stringList(node["schemas"], path + ".schemas", &source.schemas);

  if (stream == Stream::kDepth) {
    DepthOptions& d = p->depth;
    if (const YAML::Node unit = node["unit"]) {
      std::string text;
      if (r.scalar(unit, path + ".unit", &text)) {
        double scale = 0.0;
        if (text == "auto") {
          d.scale = 0.0;
        } else if (text == "metres" || text == "meters" || text == "m") {
          d.scale = 1.0;
        } else if (text == "millimetres" || text == "millimeters" || text == "mm") {
          d.scale = 0.001;
        } else if (YamlReader::parseNumber(text, &scale) && std::isfinite(scale) && scale > 0.0) {
          d.scale = scale;
        } else {
          r.fail(unit, path + ".unit",
                 "expected auto, metres, millimetres or a positive scale (metres per raw unit), got '" + text + "'");
        }
      }
    }
    if (node["invalid_values"]) r.numberList(node["invalid_values"], path + ".invalid_values", &d.invalid_values);
    if (node["min_range"]) r.number(node["min_range"], path + ".min_range", &d.min_range);
    if (node["max_range"]) r.number(node["max_range"], path + ".max_range", &d.max_range);
    if (node["min_confidence"]) r.integer(node["min_confidence"], path + ".min_confidence", &d.min_confidence);
    if (node["confidence_max_dt"])
      r.number(node["confidence_max_dt"], path + ".confidence_max_dt", &d.confidence_max_dt);
  }
  auto convention = [&](AxisConvention* out) {
    if (const YAML::Node c = node["convention"]) {
      std::string text;
      if (r.scalar(c, path + ".convention", &text) && !parseConvention(text, out))
        r.fail(c, path + ".convention", "expected arkit or rep103, got '" + text + "'");
    }
  };
  if (stream == Stream::kPose) {
    convention(&p->pose.convention);
    if (node["frame_id"]) r.scalar(node["frame_id"], path + ".frame_id", &p->pose.frame_id);
    if (node["child_frame_id"]) r.scalar(node["child_frame_id"], path + ".child_frame_id", &p->pose.child_frame_id);
  }
  if (stream == Stream::kImu) {
    convention(&p->imu.convention);
    if (node["linear_acceleration_scale"])
      r.number(node["linear_acceleration_scale"], path + ".linear_acceleration_scale",
               &p->imu.linear_acceleration_scale);
  }
}

void parseFrames(YamlReader& r, const YAML::Node& node, FrameNames* f) {
  const std::vector<std::pair<const char*, std::string*>> fields = {{"world", &f->world},
                                                                    {"camera", &f->camera},
                                                                    {"camera_optical", &f->camera_optical},
                                                                    {"depth_optical", &f->depth_optical},
                                                                    {"imu", &f->imu},
                                                                    {"gps", &f->gps},
                                                                    {"base", &f->base}};
  std::vector<std::string> known;
  for (const auto& kv : fields) known.push_back(kv.first);
  if (!r.mapping(node, "frames", known) || node.IsNull()) return;
  for (const auto& kv : fields) {
    if (node[kv.first]) r.scalar(node[kv.first], std::string("frames.") + kv.first, kv.second);
  }
}

Status parseDocument(const YAML::Node& root, const std::string& origin, RecordingProfile* out) {
  YamlReader r(origin);
  RecordingProfile p;  // streams empty: only the listed ones are read
  p.name.clear();
  if (!r.mapping(root, "", {"name", "streams", "frames", "mount"})) return r.status();
  if (root.IsNull() || !root["streams"]) {
    r.fail(root, "", "'streams' is required");
    return r.status();
  }
  if (root["name"]) r.scalar(root["name"], "name", &p.name);
  const YAML::Node streams = root["streams"];
  std::vector<std::string> names(std::begin(kStreamNames), std::end(kStreamNames));
  if (r.mapping(streams, "streams", names) && !streams.IsNull()) {
    for (Stream s : allStreams()) {
      if (streams[streamName(s)]) parseStream(r, streams[streamName(s)], s, &p);
    }
  }
  if (root["frames"]) parseFrames(r, root["frames"], &p.frames);
  if (const YAML::Node mount = root["mount"]) {
    if (r.mapping(mount, "mount", {"camera_height"}) && !mount.IsNull() && mount["camera_height"])
      r.number(mount["camera_height"], "mount.camera_height", &p.mount.camera_height);
  }
  if (!r.ok()) return r.status();
  Status v = p.validate();
  if (!v.isOk()) {
    v.message = (origin.empty() ? std::string("recording profile") : origin) + ": " + v.message;
    return v;
  }
  *out = std::move(p);
  return Status::ok();
}

}  // namespace

const std::array<Stream, kStreamCount>& allStreams() {
  static const std::array<Stream, kStreamCount> kAll = {
      Stream::kRgb,        Stream::kRgbCalibration, Stream::kDepth, Stream::kDepthCalibration,
      Stream::kConfidence, Stream::kPose,           Stream::kImu,   Stream::kGps,
      Stream::kAudio};
  return kAll;
}

const char* streamName(Stream stream) {
  const size_t i = static_cast<size_t>(stream);
  return i < kStreamCount ? kStreamNames[i] : "?";
}

bool parseStreamName(const std::string& name, Stream* out) {
  for (Stream s : allStreams()) {
    if (name == streamName(s)) {
      *out = s;
      return true;
    }
  }
  return false;
}

const char* conventionName(AxisConvention convention) {
  return convention == AxisConvention::kArkit ? "arkit" : "rep103";
}

bool parseConvention(const std::string& name, AxisConvention* out) {
  if (name == "arkit") {
    *out = AxisConvention::kArkit;
  } else if (name == "rep103") {
    *out = AxisConvention::kRep103;
  } else {
    return false;
  }
  return true;
}

Status RecordingProfile::validate() const {
  auto bad = [](const std::string& what) { return Status(StatusCode::kInvalidArgument, what); };
  const DepthOptions& d = depth;
  if (!std::isfinite(d.min_range) || d.min_range < 0.0)
    return bad("streams.depth.min_range: must be finite and >= 0, got " + std::to_string(d.min_range));
  if (!std::isfinite(d.max_range) || d.max_range <= d.min_range)
    return bad("streams.depth.max_range: must be finite and > min_range (" + std::to_string(d.min_range) + "), got " +
               std::to_string(d.max_range));
  if (!std::isfinite(d.scale) || d.scale < 0.0)
    return bad("streams.depth.unit: scale must be > 0 (or 0 = auto), got " + std::to_string(d.scale));
  if (d.min_confidence < 0 || d.min_confidence > 255)
    return bad("streams.depth.min_confidence: must be in [0, 255], got " + std::to_string(d.min_confidence));
  if (!std::isfinite(d.confidence_max_dt) || d.confidence_max_dt < 0.0 || d.confidence_max_dt > 1.0)
    return bad("streams.depth.confidence_max_dt: must be in [0, 1] s, got " + std::to_string(d.confidence_max_dt));
  if (!std::isfinite(imu.linear_acceleration_scale) || imu.linear_acceleration_scale == 0.0)
    return bad("streams.imu.linear_acceleration_scale: must be finite and non-zero");
  const std::vector<std::pair<const char*, const std::string*>> frame_fields = {
      {"world", &frames.world},
      {"camera", &frames.camera},
      {"camera_optical", &frames.camera_optical},
      {"depth_optical", &frames.depth_optical},
      {"imu", &frames.imu},
      {"gps", &frames.gps},
      {"base", &frames.base}};
  for (const auto& f : frame_fields) {
    if (f.second->empty()) return bad(std::string("frames.") + f.first + ": must not be empty");
  }
  if (!std::isfinite(mount.camera_height) || mount.camera_height <= 0.0 || mount.camera_height > 3.0)
    return bad("mount.camera_height: must be in (0, 3] m, got " + std::to_string(mount.camera_height));
  std::map<std::string, Stream> owner;
  for (Stream s : allStreams()) {
    for (const std::string& topic : source(s).topics) {
      if (topic.empty()) return bad(std::string("streams.") + streamName(s) + ".topics: empty topic name");
      auto it = owner.find(topic);
      if (it != owner.end() && it->second != s)
        return bad(std::string("streams.") + streamName(s) + ".topics: '" + topic + "' is also a topic of stream '" +
                   streamName(it->second) + "'");
      owner.emplace(topic, s);
    }
  }
  return Status::ok();
}

RecordingProfile defaultProfile() {
  RecordingProfile p;
  p.name = "uni_nav phone recorder";
  p.source(Stream::kRgb) = {{"/camera/rgb/compressed"}, {"foxglove.CompressedImage"}};
  p.source(Stream::kRgbCalibration) = {{"/camera/rgb/calibration"}, {"foxglove.CameraCalibration"}};
  p.source(Stream::kDepth) = {{"/camera/depth/image"}, {"foxglove.RawImage"}};
  p.source(Stream::kDepthCalibration) = {{"/camera/depth/calibration"}, {"foxglove.CameraCalibration"}};
  p.source(Stream::kConfidence) = {{"/camera/depth/confidence"}, {"foxglove.RawImage"}};
  p.source(Stream::kPose) = {{"/arkit/pose"}, {"foxglove.PoseInFrame"}};
  p.source(Stream::kImu) = {{"/imu"}, {"sensor_msgs/Imu", "uni_nav.Imu"}};
  p.source(Stream::kGps) = {{"/gps"}, {"foxglove.LocationFix"}};
  p.source(Stream::kAudio) = {{"/audio"}, {"foxglove.RawAudio"}};
  return p;
}

Status parseProfile(const std::string& yaml_text, const std::string& origin, RecordingProfile* out) {
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    return parseDocument(root, origin, out);
  } catch (const YAML::Exception& e) {
    std::string where = origin.empty() ? std::string("recording profile") : origin;
    if (e.mark.line >= 0) where += ":" + std::to_string(e.mark.line + 1);
    return Status(StatusCode::kInvalidArgument, where + ": YAML error: " + e.msg);
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidArgument,
                  (origin.empty() ? std::string("recording profile") : origin) + ": " + e.what());
  }
}

Status loadProfile(const std::string& path, RecordingProfile* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kIoError, path + ": cannot open the recording profile");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return Status(StatusCode::kIoError, path + ": cannot read the recording profile");
  return parseProfile(text.str(), path, out);
}

}  // namespace recording
}  // namespace uni_nav
