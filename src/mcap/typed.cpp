#include "uni_nav/mcap/typed.h"

#include <cmath>
#include <exception>
#include <limits>

namespace uni_nav {
namespace mcap {

namespace {

/// A place in the message: the value there (nullptr inside a null nested message: every field reads its default)
/// and its path for error messages.
struct Node {
  const Value* value = nullptr;
  std::string path;
  bool defaulted() const { return value == nullptr; }
};

/// Reads fields, keeping the first error; after an error every read returns a default and status() reports it.
class Reader {
 public:
  Reader(const char* type, const Value& root) : type_(type), root_{&root, ""} {}

  const Node& root() const { return root_; }
  const Status& status() const { return status_; }
  bool ok() const { return status_.isOk(); }

  void fail(const std::string& path, const std::string& what) {
    if (!ok()) return;
    status_ = Status(StatusCode::kInvalidRecord,
                     std::string(type_) + ": " + (path.empty() ? "message" : "field '" + path + "'") + ": " + what);
  }

  bool has(const Node& parent, const char* name) const {
    return !parent.defaulted() && parent.value->get(name) != nullptr;
  }

  Node child(const Node& parent, const char* name) {
    Node out{nullptr, parent.path.empty() ? std::string(name) : parent.path + "." + name};
    if (!ok() || parent.defaulted() || parent.value->isNull()) return out;
    if (!parent.value->isObject()) {
      fail(parent.path, std::string("expected an object, got ") + parent.value->kindName());
      return out;
    }
    out.value = parent.value->get(name);
    if (out.value == nullptr) fail(out.path, "missing");
    return out;
  }

  double number(const Node& n) {
    if (!ok() || n.defaulted()) return 0.0;
    if (n.value->isNull()) return std::numeric_limits<double>::quiet_NaN();
    double d = 0.0;
    if (!n.value->asDouble(&d)) fail(n.path, std::string("expected a number, got ") + n.value->kindName());
    return d;
  }

  uint64_t unsignedInt(const Node& n, uint64_t max) {
    if (!ok() || n.defaulted()) return 0;
    uint64_t u = 0;
    if (!n.value->asUint64(&u) || u > max) {
      double d = 0.0;
      const std::string got = n.value->asDouble(&d) ? numberText(d) : std::string(n.value->kindName());
      fail(n.path, "expected an integer in [0, " + std::to_string(max) + "], got " + got);
      return 0;
    }
    return u;
  }

  uint32_t uint32(const Node& n) { return static_cast<uint32_t>(unsignedInt(n, UINT32_MAX)); }

  std::string string(const Node& n) {
    if (!ok() || n.defaulted()) return {};
    if (const std::string* s = n.value->stringPtr()) return *s;
    fail(n.path, std::string("expected a string, got ") + n.value->kindName());
    return {};
  }

  ByteArray bytes(const Node& n) {
    ByteArray out;
    if (!ok() || n.defaulted()) return out;
    if (const ByteArray* b = n.value->bytesPtr()) return *b;
    if (const std::string* s = n.value->stringPtr()) {
      if (!base64Decode(*s, &out)) fail(n.path, "expected bytes, got a string that is not base64");
      return out;
    }
    if (const Value::Array* a = n.value->arrayPtr()) {
      out.reserve(a->size());
      for (size_t i = 0; i < a->size(); ++i) {
        uint64_t u = 0;
        if (!(*a)[i].asUint64(&u) || u > 255) {
          fail(n.path + "[" + std::to_string(i) + "]", "expected a byte value 0..255");
          return {};
        }
        out.push_back(static_cast<uint8_t>(u));
      }
      return out;
    }
    fail(n.path, std::string("expected bytes, got ") + n.value->kindName());
    return out;
  }

  Time time(const Node& n) {
    Time t;
    if (!ok() || n.defaulted() || n.value->isNull()) return t;  // null: an unset google.protobuf.Timestamp
    if (!n.value->isObject()) {
      fail(n.path, std::string("expected a time object, got ") + n.value->kindName());
      return t;
    }
    static const char* const kPairs[][2] = {{"seconds", "nanos"}, {"sec", "nsec"}, {"secs", "nsecs"}};
    for (const auto& pair : kPairs) {
      if (!has(n, pair[0])) continue;
      const Node sec = child(n, pair[0]);
      const Node nsec = child(n, pair[1]);
      if (!ok()) return t;
      if (!sec.value->asInt64(&t.sec)) {
        fail(sec.path, std::string("expected an integer, got ") + sec.value->kindName());
        return t;
      }
      int64_t ns = 0;
      if (!nsec.value->asInt64(&ns) || ns < 0 || ns >= 1000000000) {
        fail(nsec.path, "expected an integer in [0, 999999999]");
        return t;
      }
      t.nsec = static_cast<uint32_t>(ns);
      return t;
    }
    fail(n.path, "expected a time {seconds, nanos}, {sec, nsec} or {secs, nsecs}");
    return t;
  }

  template <size_t N>
  std::array<double, N> fixedArray(const Node& n) {
    std::array<double, N> out{};
    if (!ok() || n.defaulted()) return out;
    const Value::Array* a = n.value->arrayPtr();
    if (a == nullptr || a->size() != N) {
      fail(n.path, "expected an array of " + std::to_string(N) + " numbers, got " +
                       (a != nullptr ? "an array of " + std::to_string(a->size()) : std::string(n.value->kindName())));
      return out;
    }
    for (size_t i = 0; i < N; ++i) out[i] = number(Node{&(*a)[i], n.path + "[" + std::to_string(i) + "]"});
    return out;
  }

  std::vector<double> doubles(const Node& n) {
    std::vector<double> out;
    if (!ok() || n.defaulted()) return out;
    const Value::Array* a = n.value->arrayPtr();
    if (a == nullptr) {
      fail(n.path, std::string("expected an array of numbers, got ") + n.value->kindName());
      return out;
    }
    out.reserve(a->size());
    for (size_t i = 0; i < a->size(); ++i)
      out.push_back(number(Node{&(*a)[i], n.path + "[" + std::to_string(i) + "]"}));
    return out;
  }

  Vector3 vector3(const Node& n) {
    Vector3 v;
    v.x = number(child(n, "x"));
    v.y = number(child(n, "y"));
    v.z = number(child(n, "z"));
    return v;
  }

  Quaternion quaternion(const Node& n) {
    Quaternion q;
    q.x = number(child(n, "x"));
    q.y = number(child(n, "y"));
    q.z = number(child(n, "z"));
    q.w = number(child(n, "w"));
    return q;
  }

  /// Foxglove "timestamp" + `frame_field` at the top, or ROS 1 header.stamp + header.frame_id.
  void stampAndFrame(Time* stamp, std::string* frame_id, const char* frame_field = "frame_id") {
    if (has(root_, "timestamp") || !has(root_, "header")) {
      *stamp = time(child(root_, "timestamp"));
      if (frame_id != nullptr) *frame_id = string(child(root_, frame_field));
    } else {
      const Node header = child(root_, "header");
      *stamp = time(child(header, "stamp"));
      if (frame_id != nullptr) *frame_id = string(child(header, "frame_id"));
    }
  }

  static std::string numberText(double d) {
    if (std::isfinite(d) && std::trunc(d) == d && std::fabs(d) < 1e18) return std::to_string(static_cast<int64_t>(d));
    return std::to_string(d);
  }

 private:
  const char* type_;
  Node root_;
  Status status_;
};

template <typename F>
Status guarded(const char* type, F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, std::string(type) + ": " + e.what());
  }
}

}  // namespace

uint32_t bytesPerPixel(const std::string& encoding) {
  static const std::pair<const char*, uint32_t> kTable[] = {
      {"mono8", 1}, {"8UC1", 1},  {"8UC2", 2},  {"mono16", 2}, {"16UC1", 2}, {"16SC1", 2}, {"yuv422", 2},
      {"uyvy", 2},  {"yuyv", 2},  {"rgb8", 3},  {"bgr8", 3},   {"8UC3", 3},  {"rgba8", 4}, {"bgra8", 4},
      {"8UC4", 4},  {"32FC1", 4}, {"32SC1", 4}, {"16UC3", 6},  {"64FC1", 8},
  };
  for (const auto& e : kTable) {
    if (encoding == e.first) return e.second;
  }
  return 0;
}

Status fromValue(const Value& value, Time* out) {
  return guarded("Time", [&] {
    Reader r("Time", value);
    *out = r.time(r.root());
    return r.status();
  });
}

Status fromValue(const Value& value, CompressedImage* out) {
  return guarded("CompressedImage", [&] {
    Reader r("CompressedImage", value);
    r.stampAndFrame(&out->stamp, &out->frame_id);
    out->format = r.string(r.child(r.root(), "format"));
    out->data = r.bytes(r.child(r.root(), "data"));
    return r.status();
  });
}

Status fromValue(const Value& value, RawImage* out) {
  return guarded("RawImage", [&] {
    Reader r("RawImage", value);
    const Node& root = r.root();
    r.stampAndFrame(&out->stamp, &out->frame_id);
    out->width = r.uint32(r.child(root, "width"));
    out->height = r.uint32(r.child(root, "height"));
    out->encoding = r.string(r.child(root, "encoding"));
    out->step = r.uint32(r.child(root, "step"));
    out->data = r.bytes(r.child(root, "data"));
    if (!r.ok()) return r.status();
    const uint64_t needed = uint64_t{out->step} * out->height;
    if (out->data.size() < needed) {
      r.fail("data", "has " + std::to_string(out->data.size()) +
                         " bytes, fewer than step * height = " + std::to_string(out->step) + " * " +
                         std::to_string(out->height) + " = " + std::to_string(needed));
    }
    const uint32_t bpp = bytesPerPixel(out->encoding);
    if (bpp != 0 && uint64_t{out->step} < uint64_t{out->width} * bpp) {
      r.fail("step", std::to_string(out->step) + " is less than width * bytes per pixel = " +
                         std::to_string(out->width) + " * " + std::to_string(bpp) + " (" + out->encoding + ")");
    }
    return r.status();
  });
}

Status fromValue(const Value& value, CameraCalibration* out) {
  return guarded("CameraCalibration", [&] {
    Reader r("CameraCalibration", value);
    const Node& root = r.root();
    r.stampAndFrame(&out->stamp, &out->frame_id);
    out->width = r.uint32(r.child(root, "width"));
    out->height = r.uint32(r.child(root, "height"));
    out->distortion_model = r.string(r.child(root, "distortion_model"));
    out->D = r.doubles(r.child(root, "D"));
    out->K = r.fixedArray<9>(r.child(root, "K"));
    out->R = r.fixedArray<9>(r.child(root, "R"));
    out->P = r.fixedArray<12>(r.child(root, "P"));
    return r.status();
  });
}

Status fromValue(const Value& value, PoseInFrame* out) {
  return guarded("PoseInFrame", [&] {
    Reader r("PoseInFrame", value);
    r.stampAndFrame(&out->stamp, &out->frame_id);
    const Node pose = r.child(r.root(), "pose");
    out->position = r.vector3(r.child(pose, "position"));
    out->orientation = r.quaternion(r.child(pose, "orientation"));
    return r.status();
  });
}

Status fromValue(const Value& value, FrameTransform* out) {
  return guarded("FrameTransform", [&] {
    Reader r("FrameTransform", value);
    const Node& root = r.root();
    r.stampAndFrame(&out->stamp, &out->parent_frame_id, "parent_frame_id");
    out->child_frame_id = r.string(r.child(root, "child_frame_id"));
    // geometry_msgs/TransformStamped nests the pose in "transform".
    const Node pose = r.has(root, "translation") || !r.has(root, "transform") ? root : r.child(root, "transform");
    out->translation = r.vector3(r.child(pose, "translation"));
    out->rotation = r.quaternion(r.child(pose, "rotation"));
    return r.status();
  });
}

Status fromValue(const Value& value, LocationFix* out) {
  return guarded("LocationFix", [&] {
    Reader r("LocationFix", value);
    const Node& root = r.root();
    r.stampAndFrame(&out->stamp, &out->frame_id);
    out->latitude = r.number(r.child(root, "latitude"));
    out->longitude = r.number(r.child(root, "longitude"));
    out->altitude = r.number(r.child(root, "altitude"));
    out->position_covariance = r.fixedArray<9>(r.child(root, "position_covariance"));
    const Node type = r.child(root, "position_covariance_type");
    if (r.ok() && !type.defaulted() && type.value->isString()) {
      std::string name = *type.value->stringPtr();
      if (name.rfind("COVARIANCE_TYPE_", 0) == 0) name.erase(0, 16);
      static const char* const kNames[] = {"UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN"};
      bool found = false;
      for (uint8_t i = 0; i < 4; ++i) {
        if (name == kNames[i]) {
          out->position_covariance_type = i;
          found = true;
        }
      }
      if (!found) r.fail(type.path, "unknown covariance type '" + *type.value->stringPtr() + "'");
    } else {
      out->position_covariance_type = static_cast<uint8_t>(r.unsignedInt(type, 3));
    }
    return r.status();
  });
}

Status fromValue(const Value& value, RawAudio* out) {
  return guarded("RawAudio", [&] {
    Reader r("RawAudio", value);
    const Node& root = r.root();
    r.stampAndFrame(&out->stamp, nullptr);
    out->data = r.bytes(r.child(root, "data"));
    out->format = r.string(r.child(root, "format"));
    out->sample_rate = r.uint32(r.child(root, "sample_rate"));
    out->number_of_channels = r.uint32(r.child(root, "number_of_channels"));
    return r.status();
  });
}

Status fromValue(const Value& value, Imu* out) {
  return guarded("Imu", [&] {
    Reader r("Imu", value);
    const Node& root = r.root();
    if (r.has(root, "header")) {
      const Node header = r.child(root, "header");
      out->stamp = r.time(r.child(header, "stamp"));
      out->frame_id = r.string(r.child(header, "frame_id"));
    } else {
      out->stamp = r.time(r.child(root, "timestamp"));
      out->frame_id = r.has(root, "frame_id") ? r.string(r.child(root, "frame_id")) : std::string();
    }
    out->orientation = r.quaternion(r.child(root, "orientation"));
    out->orientation_covariance = r.fixedArray<9>(r.child(root, "orientation_covariance"));
    out->angular_velocity = r.vector3(r.child(root, "angular_velocity"));
    out->angular_velocity_covariance = r.fixedArray<9>(r.child(root, "angular_velocity_covariance"));
    out->linear_acceleration = r.vector3(r.child(root, "linear_acceleration"));
    out->linear_acceleration_covariance = r.fixedArray<9>(r.child(root, "linear_acceleration_covariance"));
    return r.status();
  });
}

}  // namespace mcap
}  // namespace uni_nav
