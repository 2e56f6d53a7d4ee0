// Encoders for the typed structs of typed.h: protobuf (DynamicMessage over the Foxglove descriptors of
// foxglove_schemas.cpp), JSON (nlohmann, Foxglove field names) and ros1 (sensor_msgs/Imu, serialised by hand).
#include "uni_nav/mcap/encode.h"
#include "uni_nav/mcap/wire.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/message.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

namespace uni_nav {
namespace mcap {

namespace {

namespace pb = google::protobuf;
using Json = nlohmann::ordered_json;

// ---------------------------------------------------------------------------------------------------------------
// Checks shared by the encodings

bool validUtf8(const std::string& s) {
  return uni_nav::mcap::validUtf8(reinterpret_cast<const uint8_t*>(s.data()), s.size());
}

/// Collects the first problem of a message being encoded: "RawImage: field 'data': ..." (kInvalidArgument).
class Check {
 public:
  Check(const char* type, Encoding encoding) : type_(type), encoding_(encoding) {}

  void fail(const std::string& field, const std::string& what) {
    if (!status_.isOk()) return;
    status_ = Status(StatusCode::kInvalidArgument, std::string(type_) + ": field '" + field + "': " + what + " (" +
                                                       messageEncoding(encoding_) + " encoding)");
  }

  void time(const std::string& field, const Time& t) {
    if (t.nsec >= 1000000000u) fail(field + ".nsec", "nanoseconds " + std::to_string(t.nsec) + " not below 1e9");
    if (encoding_ == Encoding::kJson && t.sec < 0)
      fail(field + ".sec", "negative seconds " + std::to_string(t.sec) + " (the JSON schema has minimum 0)");
    if (encoding_ == Encoding::kRos1 && (t.sec < 0 || t.sec > int64_t{UINT32_MAX}))
      fail(field + ".secs", "seconds " + std::to_string(t.sec) + " outside the uint32 of a ROS 1 time");
  }

  void text(const std::string& field, const std::string& s) {
    if (encoding_ != Encoding::kRos1 && !validUtf8(s)) fail(field, "string is not valid UTF-8");
  }

  /// JSON has no Infinity (NaN is written as null, which reads back as NaN).
  void number(const std::string& field, double d) {
    if (encoding_ == Encoding::kJson && std::isinf(d)) fail(field, "infinite value cannot be written in JSON");
  }
  void vector3(const std::string& field, const Vector3& v) {
    number(field + ".x", v.x);
    number(field + ".y", v.y);
    number(field + ".z", v.z);
  }
  void quaternion(const std::string& field, const Quaternion& q) {
    number(field + ".x", q.x);
    number(field + ".y", q.y);
    number(field + ".z", q.z);
    number(field + ".w", q.w);
  }
  template <typename C>
  void numbers(const std::string& field, const C& values) {
    size_t i = 0;
    for (double d : values) number(field + "[" + std::to_string(i++) + "]", d);
  }

  const Status& status() const { return status_; }

 private:
  const char* type_;
  Encoding encoding_;
  Status status_;
};

void checkRawImage(const RawImage& m, Check* c) {
  const uint64_t needed = uint64_t{m.step} * m.height;
  if (m.data.size() < needed) {
    c->fail("data", "has " + std::to_string(m.data.size()) + " bytes, fewer than step * height = " +
                        std::to_string(m.step) + " * " + std::to_string(m.height) + " = " + std::to_string(needed));
  }
  const uint32_t bpp = bytesPerPixel(m.encoding);
  if (bpp != 0 && uint64_t{m.step} < uint64_t{m.width} * bpp) {
    c->fail("step", std::to_string(m.step) + " is less than width * bytes per pixel = " + std::to_string(m.width) +
                        " * " + std::to_string(bpp) + " (" + m.encoding + ")");
  }
}

Status unsupported(const char* type, Encoding e) {
  return Status(StatusCode::kUnsupported,
                std::string("no ") + messageEncoding(e) + " encoding of " + type +
                    (e == Encoding::kRos1 ? " (ros1: sensor_msgs/Imu only)" : " (Imu: json or ros1)"));
}

// ---------------------------------------------------------------------------------------------------------------
// protobuf

/// One pool holding every Foxglove file, and a prototype per message type (built once; New() on a prototype is
/// thread-safe).
class ProtoTypes {
 public:
  static const ProtoTypes& get() {
    static const ProtoTypes kTypes;
    return kTypes;
  }

  /// nullptr if the pool could not be built (never expected: the descriptors are ours).
  std::unique_ptr<pb::Message> create(const std::string& full_name) const {
    auto it = prototypes_.find(full_name);
    if (it == prototypes_.end()) return nullptr;
    return std::unique_ptr<pb::Message>(it->second->New());
  }
  const std::string& error() const { return error_; }

 private:
  ProtoTypes() : factory_(&pool_) {
    ByteArray bytes;
    if (!foxgloveFileDescriptorSetAll(&bytes).isOk()) return;
    pb::FileDescriptorSet set;
    if (!set.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) {
      error_ = "the built-in FileDescriptorSet does not parse";
      return;
    }
    for (const pb::FileDescriptorProto& f : set.file()) {
      const pb::FileDescriptor* fd = pool_.BuildFile(f);
      if (fd == nullptr) {
        error_ = "the built-in descriptor " + f.name() + " does not build";
        return;
      }
      for (int i = 0; i < fd->message_type_count(); ++i) {
        const pb::Descriptor* d = fd->message_type(i);
        prototypes_[d->full_name()] = factory_.GetPrototype(d);
      }
    }
  }

  pb::DescriptorPool pool_;
  pb::DynamicMessageFactory factory_;
  std::map<std::string, const pb::Message*> prototypes_;
  std::string error_;
};

/// Reflection setters by field name. The names are ours and exist; a missing one (a bug) makes ok() false and the
/// encoder return kUnsupported.
class ProtoSetter {
 public:
  explicit ProtoSetter(pb::Message* m) : m_(m), r_(m->GetReflection()), d_(m->GetDescriptor()) {}

  void string(const char* name, const std::string& v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetString(m_, f, v);
  }
  void bytes(const char* name, const ByteArray& v) {
    if (const pb::FieldDescriptor* f = field(name))
      r_->SetString(m_, f, std::string(reinterpret_cast<const char*>(v.data()), v.size()));
  }
  void real(const char* name, double v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetDouble(m_, f, v);
  }
  void uint32(const char* name, uint32_t v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetUInt32(m_, f, v);
  }
  void int64(const char* name, int64_t v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetInt64(m_, f, v);
  }
  void int32(const char* name, int32_t v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetInt32(m_, f, v);
  }
  void enumValue(const char* name, int v) {
    if (const pb::FieldDescriptor* f = field(name)) r_->SetEnumValue(m_, f, v);
  }
  template <typename C>
  void reals(const char* name, const C& values) {
    if (const pb::FieldDescriptor* f = field(name)) {
      for (double d : values) r_->AddDouble(m_, f, d);
    }
  }
  /// The nested message (always set, so that it is present on the wire even when all its fields are 0).
  ProtoSetter child(const char* name) {
    const pb::FieldDescriptor* f = field(name);
    return ProtoSetter(f != nullptr ? r_->MutableMessage(m_, f) : m_, f != nullptr ? ok_ : false);
  }
  void time(const char* name, const Time& t) {
    ProtoSetter ts = child(name);
    ts.int64("seconds", t.sec);
    ts.int32("nanos", static_cast<int32_t>(t.nsec));
    merge(ts);
  }
  void vector3(const char* name, const Vector3& v) {
    ProtoSetter c = child(name);
    c.real("x", v.x);
    c.real("y", v.y);
    c.real("z", v.z);
    merge(c);
  }
  void quaternion(const char* name, const Quaternion& q) {
    ProtoSetter c = child(name);
    c.real("x", q.x);
    c.real("y", q.y);
    c.real("z", q.z);
    c.real("w", q.w);
    merge(c);
  }
  /// Takes over the failure of a child setter.
  void merge(const ProtoSetter& child) { ok_ = ok_ && child.ok_; }
  bool ok() const { return ok_; }

 private:
  ProtoSetter(pb::Message* m, bool ok) : m_(m), r_(m->GetReflection()), d_(m->GetDescriptor()), ok_(ok) {}
  const pb::FieldDescriptor* field(const char* name) {
    const pb::FieldDescriptor* f = d_->FindFieldByName(name);
    if (f == nullptr) ok_ = false;
    return f;
  }
  pb::Message* m_;
  const pb::Reflection* r_;
  const pb::Descriptor* d_;
  bool ok_ = true;
};

template <typename Fill>
Status encodeProtobuf(const char* full_name, Fill&& fill, ByteArray* out) {
  std::unique_ptr<pb::Message> m = ProtoTypes::get().create(full_name);
  if (!m) {
    return Status(StatusCode::kUnsupported,
                  std::string("protobuf type ") + full_name + " unavailable: " + ProtoTypes::get().error());
  }
  ProtoSetter s(m.get());
  fill(s);
  if (!s.ok()) return Status(StatusCode::kUnsupported, std::string(full_name) + ": descriptor lacks a field");
  const size_t size = m->ByteSizeLong();
  if (size > static_cast<size_t>(INT32_MAX))
    return Status(StatusCode::kInvalidArgument, std::string(full_name) + ": message larger than 2 GiB");
  out->resize(size);
  if (size > 0 && !m->SerializeToArray(out->data(), static_cast<int>(size)))
    return Status(StatusCode::kInvalidArgument, std::string(full_name) + ": protobuf serialisation failed");
  return Status::ok();
}

// ---------------------------------------------------------------------------------------------------------------
// JSON

Json jsonTime(const Time& t) { return Json{{"sec", t.sec}, {"nsec", t.nsec}}; }
Json jsonNumber(double d) { return std::isnan(d) ? Json(nullptr) : Json(d); }
Json jsonVector3(const Vector3& v) {
  return Json{{"x", jsonNumber(v.x)}, {"y", jsonNumber(v.y)}, {"z", jsonNumber(v.z)}};
}
Json jsonQuaternion(const Quaternion& q) {
  return Json{{"x", jsonNumber(q.x)}, {"y", jsonNumber(q.y)}, {"z", jsonNumber(q.z)}, {"w", jsonNumber(q.w)}};
}
template <typename C>
Json jsonNumbers(const C& values) {
  Json a = Json::array();
  for (double d : values) a.push_back(jsonNumber(d));
  return a;
}
Json jsonBytes(const ByteArray& b) { return Json(base64Encode(b)); }

Status dumpJson(const Json& j, ByteArray* out) {
  try {
    const std::string text = j.dump();
    out->assign(text.begin(), text.end());
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidArgument, std::string("JSON encoding failed: ") + e.what());
  }
}

// ---------------------------------------------------------------------------------------------------------------
// ros1

class Ros1Writer {
 public:
  explicit Ros1Writer(ByteArray* out) : out_(out) { out_->clear(); }
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) out_->push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void f64(double d) {
    uint64_t v;
    std::memcpy(&v, &d, 8);
    for (int i = 0; i < 8; ++i) out_->push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void string(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    out_->insert(out_->end(), s.begin(), s.end());
  }
  void vector3(const Vector3& v) {
    f64(v.x);
    f64(v.y);
    f64(v.z);
  }
  void quaternion(const Quaternion& q) {
    f64(q.x);
    f64(q.y);
    f64(q.z);
    f64(q.w);
  }
  void covariance(const std::array<double, 9>& c) {
    for (double d : c) f64(d);
  }

 private:
  ByteArray* out_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------------

const char* messageEncoding(Encoding encoding) {
  switch (encoding) {
    case Encoding::kProtobuf:
      return "protobuf";
    case Encoding::kJson:
      return "json";
    case Encoding::kRos1:
      return "ros1";
  }
  return "";
}

const char* schemaEncoding(Encoding encoding) {
  switch (encoding) {
    case Encoding::kProtobuf:
      return "protobuf";
    case Encoding::kJson:
      return "jsonschema";
    case Encoding::kRos1:
      return "ros1msg";
  }
  return "";
}

Status makeSchema(const std::string& type_name, Encoding encoding, Schema* out) {
  Schema s;
  s.id = 0;
  s.name = type_name;
  s.encoding = schemaEncoding(encoding);
  Status status;
  switch (encoding) {
    case Encoding::kProtobuf:
      status = foxgloveFileDescriptorSet(type_name, &s.data);
      break;
    case Encoding::kJson: {
      std::string text;
      status = jsonSchemaText(type_name, &text);
      s.data.assign(text.begin(), text.end());
      break;
    }
    case Encoding::kRos1:
      if (type_name == "sensor_msgs/Imu") {
        const std::string& text = imuRos1Definition();
        s.data.assign(text.begin(), text.end());
      } else {
        status = Status(StatusCode::kUnsupported, "no ros1msg schema for '" + type_name + "'");
      }
      break;
  }
  if (!status.isOk()) {
    status.message = "makeSchema: " + status.message + " (" + messageEncoding(encoding) +
                     "; supported: foxglove.CompressedImage, RawImage, CameraCalibration, PoseInFrame, "
                     "FrameTransform, LocationFix, RawAudio in protobuf and json, uni_nav.Imu in json, "
                     "sensor_msgs/Imu in ros1)";
    return status;
  }
  *out = std::move(s);
  return Status::ok();
}

Status encode(const CompressedImage& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("CompressedImage", e);
  Check c("CompressedImage", e);
  c.time("timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.text("format", m.format);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.CompressedImage",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("frame_id", m.frame_id);
          s.bytes("data", m.data);
          s.string("format", m.format);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"frame_id", m.frame_id},
                       {"data", jsonBytes(m.data)},
                       {"format", m.format}},
                  out);
}

Status encode(const RawImage& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("RawImage", e);
  Check c("RawImage", e);
  c.time("timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.text("encoding", m.encoding);
  checkRawImage(m, &c);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.RawImage",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("frame_id", m.frame_id);
          s.uint32("width", m.width);
          s.uint32("height", m.height);
          s.string("encoding", m.encoding);
          s.uint32("step", m.step);
          s.bytes("data", m.data);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"frame_id", m.frame_id},
                       {"width", m.width},
                       {"height", m.height},
                       {"encoding", m.encoding},
                       {"step", m.step},
                       {"data", jsonBytes(m.data)}},
                  out);
}

Status encode(const CameraCalibration& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("CameraCalibration", e);
  Check c("CameraCalibration", e);
  c.time("timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.text("distortion_model", m.distortion_model);
  c.numbers("D", m.D);
  c.numbers("K", m.K);
  c.numbers("R", m.R);
  c.numbers("P", m.P);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.CameraCalibration",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("frame_id", m.frame_id);
          s.uint32("width", m.width);
          s.uint32("height", m.height);
          s.string("distortion_model", m.distortion_model);
          s.reals("D", m.D);
          s.reals("K", m.K);
          s.reals("R", m.R);
          s.reals("P", m.P);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"frame_id", m.frame_id},
                       {"width", m.width},
                       {"height", m.height},
                       {"distortion_model", m.distortion_model},
                       {"D", jsonNumbers(m.D)},
                       {"K", jsonNumbers(m.K)},
                       {"R", jsonNumbers(m.R)},
                       {"P", jsonNumbers(m.P)}},
                  out);
}

Status encode(const PoseInFrame& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("PoseInFrame", e);
  Check c("PoseInFrame", e);
  c.time("timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.vector3("pose.position", m.position);
  c.quaternion("pose.orientation", m.orientation);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.PoseInFrame",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("frame_id", m.frame_id);
          ProtoSetter pose = s.child("pose");
          pose.vector3("position", m.position);
          pose.quaternion("orientation", m.orientation);
          s.merge(pose);
        },
        out);
  }
  return dumpJson(
      Json{{"timestamp", jsonTime(m.stamp)},
           {"frame_id", m.frame_id},
           {"pose", {{"position", jsonVector3(m.position)}, {"orientation", jsonQuaternion(m.orientation)}}}},
      out);
}

Status encode(const FrameTransform& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("FrameTransform", e);
  Check c("FrameTransform", e);
  c.time("timestamp", m.stamp);
  c.text("parent_frame_id", m.parent_frame_id);
  c.text("child_frame_id", m.child_frame_id);
  c.vector3("translation", m.translation);
  c.quaternion("rotation", m.rotation);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.FrameTransform",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("parent_frame_id", m.parent_frame_id);
          s.string("child_frame_id", m.child_frame_id);
          s.vector3("translation", m.translation);
          s.quaternion("rotation", m.rotation);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"parent_frame_id", m.parent_frame_id},
                       {"child_frame_id", m.child_frame_id},
                       {"translation", jsonVector3(m.translation)},
                       {"rotation", jsonQuaternion(m.rotation)}},
                  out);
}

Status encode(const LocationFix& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("LocationFix", e);
  Check c("LocationFix", e);
  c.time("timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.number("latitude", m.latitude);
  c.number("longitude", m.longitude);
  c.number("altitude", m.altitude);
  c.numbers("position_covariance", m.position_covariance);
  if (m.position_covariance_type > 3)
    c.fail("position_covariance_type", std::to_string(m.position_covariance_type) + " is not in 0..3");
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.LocationFix",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.string("frame_id", m.frame_id);
          s.real("latitude", m.latitude);
          s.real("longitude", m.longitude);
          s.real("altitude", m.altitude);
          s.reals("position_covariance", m.position_covariance);
          s.enumValue("position_covariance_type", m.position_covariance_type);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"frame_id", m.frame_id},
                       {"latitude", jsonNumber(m.latitude)},
                       {"longitude", jsonNumber(m.longitude)},
                       {"altitude", jsonNumber(m.altitude)},
                       {"position_covariance", jsonNumbers(m.position_covariance)},
                       {"position_covariance_type", m.position_covariance_type}},
                  out);
}

Status encode(const RawAudio& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kRos1) return unsupported("RawAudio", e);
  Check c("RawAudio", e);
  c.time("timestamp", m.stamp);
  c.text("format", m.format);
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kProtobuf) {
    return encodeProtobuf(
        "foxglove.RawAudio",
        [&](ProtoSetter& s) {
          s.time("timestamp", m.stamp);
          s.bytes("data", m.data);
          s.string("format", m.format);
          s.uint32("sample_rate", m.sample_rate);
          s.uint32("number_of_channels", m.number_of_channels);
        },
        out);
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"data", jsonBytes(m.data)},
                       {"format", m.format},
                       {"sample_rate", m.sample_rate},
                       {"number_of_channels", m.number_of_channels}},
                  out);
}

Status encode(const Imu& m, Encoding e, ByteArray* out) {
  if (e == Encoding::kProtobuf) return unsupported("Imu", e);
  Check c("Imu", e);
  c.time(e == Encoding::kRos1 ? "header.stamp" : "timestamp", m.stamp);
  c.text("frame_id", m.frame_id);
  c.quaternion("orientation", m.orientation);
  c.numbers("orientation_covariance", m.orientation_covariance);
  c.vector3("angular_velocity", m.angular_velocity);
  c.numbers("angular_velocity_covariance", m.angular_velocity_covariance);
  c.vector3("linear_acceleration", m.linear_acceleration);
  c.numbers("linear_acceleration_covariance", m.linear_acceleration_covariance);
  if (e == Encoding::kRos1 && m.frame_id.size() > UINT32_MAX) c.fail("header.frame_id", "longer than 4 GiB");
  if (!c.status().isOk()) return c.status();
  if (e == Encoding::kRos1) {
    Ros1Writer w(out);
    w.u32(0);  // header.seq
    w.u32(static_cast<uint32_t>(m.stamp.sec));
    w.u32(m.stamp.nsec);
    w.string(m.frame_id);
    w.quaternion(m.orientation);
    w.covariance(m.orientation_covariance);
    w.vector3(m.angular_velocity);
    w.covariance(m.angular_velocity_covariance);
    w.vector3(m.linear_acceleration);
    w.covariance(m.linear_acceleration_covariance);
    return Status::ok();
  }
  return dumpJson(Json{{"timestamp", jsonTime(m.stamp)},
                       {"frame_id", m.frame_id},
                       {"orientation", jsonQuaternion(m.orientation)},
                       {"orientation_covariance", jsonNumbers(m.orientation_covariance)},
                       {"angular_velocity", jsonVector3(m.angular_velocity)},
                       {"angular_velocity_covariance", jsonNumbers(m.angular_velocity_covariance)},
                       {"linear_acceleration", jsonVector3(m.linear_acceleration)},
                       {"linear_acceleration_covariance", jsonNumbers(m.linear_acceleration_covariance)}},
                  out);
}

}  // namespace mcap
}  // namespace uni_nav
