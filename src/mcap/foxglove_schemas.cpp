// The schemas a phone recording uses, as data: Foxglove .proto files as FileDescriptorProtos (built with
// libprotobuf's descriptor API; field numbers and types as in the Foxglove schemas), the Foxglove JSON schemas, the
// JSON IMU schema "uni_nav.Imu" and sensor_msgs/Imu as rosbag writes its definition.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/timestamp.pb.h>

#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <vector>

#include "uni_nav/mcap/encode.h"

namespace uni_nav {
namespace mcap {

namespace {

namespace pb = google::protobuf;
using FDP = pb::FieldDescriptorProto;
using Json = nlohmann::ordered_json;

constexpr const char* kTimestampFile = "google/protobuf/timestamp.proto";

void addField(pb::DescriptorProto* m, const char* name, int number, FDP::Type type, const char* type_name = nullptr,
              FDP::Label label = FDP::LABEL_OPTIONAL) {
  FDP* f = m->add_field();
  f->set_name(name);
  f->set_number(number);
  f->set_type(type);
  f->set_label(label);
  if (type_name != nullptr) f->set_type_name(type_name);
}

void addRepeated(pb::DescriptorProto* m, const char* name, int number, FDP::Type type) {
  addField(m, name, number, type, nullptr, FDP::LABEL_REPEATED);
}

pb::DescriptorProto* foxgloveFile(pb::FileDescriptorProto* f, const char* message, std::vector<const char*> deps) {
  f->set_name(std::string("foxglove/") + message + ".proto");
  f->set_package("foxglove");
  f->set_syntax("proto3");
  for (const char* d : deps) f->add_dependency(d);
  pb::DescriptorProto* m = f->add_message_type();
  m->set_name(message);
  return m;
}

constexpr const char* kTimestampType = ".google.protobuf.Timestamp";

/// Every file, keyed by file name.
std::map<std::string, pb::FileDescriptorProto> buildFiles() {
  std::map<std::string, pb::FileDescriptorProto> files;
  {
    pb::FileDescriptorProto f;
    pb::Timestamp::descriptor()->file()->CopyTo(&f);  // libprotobuf's own google/protobuf/timestamp.proto
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "Vector3", {});
    addField(m, "x", 1, FDP::TYPE_DOUBLE);
    addField(m, "y", 2, FDP::TYPE_DOUBLE);
    addField(m, "z", 3, FDP::TYPE_DOUBLE);
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "Quaternion", {});
    addField(m, "x", 1, FDP::TYPE_DOUBLE);
    addField(m, "y", 2, FDP::TYPE_DOUBLE);
    addField(m, "z", 3, FDP::TYPE_DOUBLE);
    addField(m, "w", 4, FDP::TYPE_DOUBLE);
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "Pose", {"foxglove/Quaternion.proto", "foxglove/Vector3.proto"});
    addField(m, "position", 1, FDP::TYPE_MESSAGE, ".foxglove.Vector3");
    addField(m, "orientation", 2, FDP::TYPE_MESSAGE, ".foxglove.Quaternion");
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "CompressedImage", {kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "frame_id", 4, FDP::TYPE_STRING);
    addField(m, "data", 2, FDP::TYPE_BYTES);
    addField(m, "format", 3, FDP::TYPE_STRING);
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "RawImage", {kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "frame_id", 7, FDP::TYPE_STRING);
    addField(m, "width", 2, FDP::TYPE_FIXED32);
    addField(m, "height", 3, FDP::TYPE_FIXED32);
    addField(m, "encoding", 4, FDP::TYPE_STRING);
    addField(m, "step", 5, FDP::TYPE_FIXED32);
    addField(m, "data", 6, FDP::TYPE_BYTES);
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "CameraCalibration", {kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "frame_id", 9, FDP::TYPE_STRING);
    addField(m, "width", 2, FDP::TYPE_FIXED32);
    addField(m, "height", 3, FDP::TYPE_FIXED32);
    addField(m, "distortion_model", 4, FDP::TYPE_STRING);
    addRepeated(m, "D", 5, FDP::TYPE_DOUBLE);
    addRepeated(m, "K", 6, FDP::TYPE_DOUBLE);
    addRepeated(m, "R", 7, FDP::TYPE_DOUBLE);
    addRepeated(m, "P", 8, FDP::TYPE_DOUBLE);
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "PoseInFrame", {"foxglove/Pose.proto", kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "frame_id", 2, FDP::TYPE_STRING);
    addField(m, "pose", 3, FDP::TYPE_MESSAGE, ".foxglove.Pose");
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m =
        foxgloveFile(&f, "FrameTransform", {"foxglove/Quaternion.proto", "foxglove/Vector3.proto", kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "parent_frame_id", 2, FDP::TYPE_STRING);
    addField(m, "child_frame_id", 3, FDP::TYPE_STRING);
    addField(m, "translation", 4, FDP::TYPE_MESSAGE, ".foxglove.Vector3");
    addField(m, "rotation", 5, FDP::TYPE_MESSAGE, ".foxglove.Quaternion");
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "LocationFix", {kTimestampFile});
    pb::EnumDescriptorProto* e = m->add_enum_type();
    e->set_name("PositionCovarianceType");
    const char* const names[] = {"UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN"};
    for (int i = 0; i < 4; ++i) {
      pb::EnumValueDescriptorProto* v = e->add_value();
      v->set_name(names[i]);
      v->set_number(i);
    }
    addField(m, "timestamp", 6, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "frame_id", 7, FDP::TYPE_STRING);
    addField(m, "latitude", 1, FDP::TYPE_DOUBLE);
    addField(m, "longitude", 2, FDP::TYPE_DOUBLE);
    addField(m, "altitude", 3, FDP::TYPE_DOUBLE);
    addRepeated(m, "position_covariance", 4, FDP::TYPE_DOUBLE);
    addField(m, "position_covariance_type", 5, FDP::TYPE_ENUM, ".foxglove.LocationFix.PositionCovarianceType");
    files[f.name()] = f;
  }
  {
    pb::FileDescriptorProto f;
    pb::DescriptorProto* m = foxgloveFile(&f, "RawAudio", {kTimestampFile});
    addField(m, "timestamp", 1, FDP::TYPE_MESSAGE, kTimestampType);
    addField(m, "data", 2, FDP::TYPE_BYTES);
    addField(m, "format", 3, FDP::TYPE_STRING);
    addField(m, "sample_rate", 4, FDP::TYPE_FIXED32);
    addField(m, "number_of_channels", 5, FDP::TYPE_FIXED32);
    files[f.name()] = f;
  }
  return files;
}

const std::map<std::string, pb::FileDescriptorProto>& files() {
  static const std::map<std::string, pb::FileDescriptorProto> kFiles = buildFiles();
  return kFiles;
}

/// Appends `name` after its dependencies (depth first, each once).
void addWithDependencies(const std::string& name, std::set<std::string>* done, pb::FileDescriptorSet* set) {
  if (!done->insert(name).second) return;
  const pb::FileDescriptorProto& f = files().at(name);
  for (const std::string& d : f.dependency()) addWithDependencies(d, done, set);
  *set->add_file() = f;
}

const char* const kFoxgloveTypes[] = {"CompressedImage", "RawImage",    "CameraCalibration", "PoseInFrame",
                                      "FrameTransform",  "LocationFix", "RawAudio"};

/// "foxglove.RawImage" -> "RawImage" when it is one of the types above; "" otherwise.
std::string foxgloveShortName(const std::string& type_name) {
  if (type_name.rfind("foxglove.", 0) != 0) return {};
  const std::string shortName = type_name.substr(9);
  for (const char* t : kFoxgloveTypes) {
    if (shortName == t) return shortName;
  }
  return {};
}

// --- JSON schemas ------------------------------------------------------------------------------------------------

Json described(Json schema, const char* description) {
  schema["description"] = description;
  return schema;
}

Json timeSchema(const char* description) {
  Json t;
  t["type"] = "object";
  t["title"] = "time";
  t["properties"]["sec"] = {{"type", "integer"}, {"minimum", 0}};
  t["properties"]["nsec"] = {{"type", "integer"}, {"minimum", 0}, {"maximum", 999999999}};
  t["required"] = {"sec", "nsec"};
  t["description"] = description;
  return t;
}

Json stringSchema(const char* description) { return described(Json{{"type", "string"}}, description); }
Json numberSchema(const char* description) { return described(Json{{"type", "number"}}, description); }
Json integerSchema(const char* description) {
  return described(Json{{"type", "integer"}, {"minimum", 0}}, description);
}
Json bytesSchema(const char* description) {
  return described(Json{{"type", "string"}, {"contentEncoding", "base64"}}, description);
}
Json numberArray(const char* description, int length = -1) {
  Json a{{"type", "array"}, {"items", {{"type", "number"}}}};
  if (length >= 0) {
    a["minItems"] = length;
    a["maxItems"] = length;
  }
  return described(a, description);
}

Json vector3Schema(const char* description) {
  Json v{{"type", "object"}, {"title", "foxglove.Vector3"}};
  v["properties"]["x"] = numberSchema("x coordinate length");
  v["properties"]["y"] = numberSchema("y coordinate length");
  v["properties"]["z"] = numberSchema("z coordinate length");
  return described(v, description);
}

Json quaternionSchema(const char* description) {
  Json q{{"type", "object"}, {"title", "foxglove.Quaternion"}};
  q["properties"]["x"] = numberSchema("x value");
  q["properties"]["y"] = numberSchema("y value");
  q["properties"]["z"] = numberSchema("z value");
  q["properties"]["w"] = numberSchema("w value");
  return described(q, description);
}

Json messageSchema(const std::string& title, const char* description) {
  Json s;
  s["title"] = title;
  s["description"] = description;
  s["$comment"] = "Written by uni_nav (field names and types of the Foxglove schemas)";
  s["type"] = "object";
  s["properties"] = Json::object();
  return s;
}

Json jsonSchemaFor(const std::string& shortName) {
  if (shortName == "CompressedImage") {
    Json s = messageSchema("foxglove.CompressedImage", "A compressed image");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of image");
    p["frame_id"] = stringSchema(
        "Frame of reference for the image. The origin of the frame is the optical center "
        "of the camera. +x points to the right in the image, +y points down, and +z "
        "points into the plane of the image.");
    p["data"] = bytesSchema("Compressed image data");
    p["format"] = stringSchema("Image format: jpeg, png, webp or avif");
    return s;
  }
  if (shortName == "RawImage") {
    Json s = messageSchema("foxglove.RawImage", "A raw image");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of image");
    p["frame_id"] = stringSchema("Frame of reference for the image (optical frame)");
    p["width"] = integerSchema("Image width");
    p["height"] = integerSchema("Image height");
    p["encoding"] = stringSchema("Encoding of the raw image data (rgb8, mono8, 16UC1, 32FC1, ...)");
    p["step"] = integerSchema("Byte length of a single row");
    p["data"] = bytesSchema("Raw image data");
    return s;
  }
  if (shortName == "CameraCalibration") {
    Json s = messageSchema("foxglove.CameraCalibration", "Camera calibration parameters");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of calibration data");
    p["frame_id"] = stringSchema("Frame of reference for the camera (optical frame)");
    p["width"] = integerSchema("Image width");
    p["height"] = integerSchema("Image height");
    p["distortion_model"] = stringSchema("Name of distortion model");
    p["D"] = numberArray("Distortion parameters");
    p["K"] = numberArray("Intrinsic camera matrix (3x3 row-major matrix)", 9);
    p["R"] = numberArray("Rectification matrix (3x3 row-major matrix)", 9);
    p["P"] = numberArray("Projection/camera matrix (3x4 row-major matrix)", 12);
    return s;
  }
  if (shortName == "PoseInFrame") {
    Json s = messageSchema("foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of pose");
    p["frame_id"] = stringSchema("Frame of reference for pose position and orientation");
    Json pose{{"type", "object"}, {"title", "foxglove.Pose"}};
    pose["properties"]["position"] = vector3Schema("Point denoting position in 3D space");
    pose["properties"]["orientation"] = quaternionSchema("Quaternion denoting orientation in 3D space");
    p["pose"] = described(pose, "Pose in 3D space");
    return s;
  }
  if (shortName == "FrameTransform") {
    Json s = messageSchema("foxglove.FrameTransform", "A transform between two reference frames in 3D space");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of transform");
    p["parent_frame_id"] = stringSchema("Name of the parent frame");
    p["child_frame_id"] = stringSchema("Name of the child frame");
    p["translation"] = vector3Schema("Translation component of the transform");
    p["rotation"] = quaternionSchema("Rotation component of the transform");
    return s;
  }
  if (shortName == "LocationFix") {
    Json s = messageSchema("foxglove.LocationFix",
                           "A navigation satellite fix for any Global Navigation Satellite "
                           "System");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of the message");
    p["frame_id"] = stringSchema("Frame for the sensor");
    p["latitude"] = numberSchema("Latitude in degrees");
    p["longitude"] = numberSchema("Longitude in degrees");
    p["altitude"] = numberSchema("Altitude in meters");
    p["position_covariance"] = numberArray("Position covariance (m^2), ENU, row-major", 9);
    Json type{{"title", "foxglove.PositionCovarianceType"}, {"type", "integer"}};
    type["oneOf"] = Json::array({{{"title", "UNKNOWN"}, {"const", 0}},
                                 {{"title", "APPROXIMATED"}, {"const", 1}},
                                 {{"title", "DIAGONAL_KNOWN"}, {"const", 2}},
                                 {{"title", "KNOWN"}, {"const", 3}}});
    p["position_covariance_type"] = described(type, "Type of the position covariance");
    return s;
  }
  if (shortName == "RawAudio") {
    Json s = messageSchema("foxglove.RawAudio", "A single block of an audio bitstream");
    Json& p = s["properties"];
    p["timestamp"] = timeSchema("Timestamp of the start of the audio block");
    p["data"] = bytesSchema("Audio data: interleaved little-endian samples");
    p["format"] = stringSchema("Audio format: pcm-s16");
    p["sample_rate"] = integerSchema("Sample rate in Hz");
    p["number_of_channels"] = integerSchema("Number of channels in the audio block");
    return s;
  }
  return Json();
}

Json imuJsonSchema() {
  Json s = messageSchema("uni_nav.Imu",
                         "IMU sample with the field names of sensor_msgs/Imu and a Foxglove-style "
                         "timestamp (no header)");
  s["$comment"] = "uni_nav JSON IMU schema (docs/recording-profile.md)";
  Json& p = s["properties"];
  p["timestamp"] = timeSchema("Time of the sample");
  p["frame_id"] = stringSchema("Frame of the sensor");
  p["orientation"] = quaternionSchema("Orientation estimate (all zero: none)");
  p["orientation_covariance"] = numberArray("Row major about x, y, z axes; element 0 = -1: no orientation", 9);
  p["angular_velocity"] = vector3Schema("Angular velocity in rad/s");
  p["angular_velocity_covariance"] = numberArray("Row major about x, y, z axes", 9);
  p["linear_acceleration"] = vector3Schema("Linear acceleration (specific force, gravity included) in m/s^2");
  p["linear_acceleration_covariance"] = numberArray("Row major x, y, z", 9);
  return s;
}

}  // namespace

Status foxgloveFileDescriptorSet(const std::string& type_name, ByteArray* out) {
  const std::string shortName = foxgloveShortName(type_name);
  if (shortName.empty()) return Status(StatusCode::kUnsupported, "no Foxglove protobuf schema for '" + type_name + "'");
  pb::FileDescriptorSet set;
  std::set<std::string> done;
  addWithDependencies("foxglove/" + shortName + ".proto", &done, &set);
  const std::string bytes = set.SerializeAsString();
  out->assign(bytes.begin(), bytes.end());
  return Status::ok();
}

Status foxgloveFileDescriptorSetAll(ByteArray* out) {
  pb::FileDescriptorSet set;
  std::set<std::string> done;
  for (const auto& kv : files()) addWithDependencies(kv.first, &done, &set);
  const std::string bytes = set.SerializeAsString();
  out->assign(bytes.begin(), bytes.end());
  return Status::ok();
}

Status jsonSchemaText(const std::string& type_name, std::string* out) {
  Json schema;
  if (type_name == "uni_nav.Imu") {
    schema = imuJsonSchema();
  } else {
    const std::string shortName = foxgloveShortName(type_name);
    if (shortName.empty()) return Status(StatusCode::kUnsupported, "no JSON schema for '" + type_name + "'");
    schema = jsonSchemaFor(shortName);
  }
  *out = schema.dump(2);
  return Status::ok();
}

const std::string& imuRos1Definition() {
  // sensor_msgs/Imu as rosbag (genmsg's full text) writes it: the message, then every type it uses.
  static const std::string kSeparator(80, '=');
  static const std::string kText =
      "# This is a message to hold data from an IMU (Inertial Measurement Unit)\n"
      "#\n"
      "# Accelerations should be in m/s^2 (not in g's), and rotational velocity should be in rad/sec\n"
      "#\n"
      "# If the covariance of the measurement is known, it should be filled in (if all you know is the \n"
      "# variance of each measurement, e.g. from the datasheet, just put those along the diagonal)\n"
      "# A covariance matrix of all zeros will be interpreted as \"covariance unknown\", and to use the\n"
      "# data a covariance will have to be assumed or gotten from some other source\n"
      "#\n"
      "# If you have no estimate for one of the data elements (e.g. your IMU doesn't produce an orientation \n"
      "# estimate), please set element 0 of the associated covariance matrix to -1\n"
      "# If you are interpreting this message, please check for a value of -1 in the first element of each \n"
      "# covariance matrix, and disregard the associated estimate.\n"
      "\n"
      "Header header\n"
      "\n"
      "geometry_msgs/Quaternion orientation\n"
      "float64[9] orientation_covariance # Row major about x, y, z axes\n"
      "\n"
      "geometry_msgs/Vector3 angular_velocity\n"
      "float64[9] angular_velocity_covariance # Row major about x, y, z axes\n"
      "\n"
      "geometry_msgs/Vector3 linear_acceleration\n"
      "float64[9] linear_acceleration_covariance # Row major x, y z \n"
      "\n" +
      kSeparator +
      "\n"
      "MSG: std_msgs/Header\n"
      "# Standard metadata for higher-level stamped data types.\n"
      "# This is generally used to communicate timestamped data \n"
      "# in a particular coordinate frame.\n"
      "# \n"
      "# sequence ID: consecutively increasing ID \n"
      "uint32 seq\n"
      "#Two-integer timestamp that is expressed as:\n"
      "# * stamp.sec: seconds (stamp_secs) since epoch (in Python the variable is called 'secs')\n"
      "# * stamp.nsec: nanoseconds since stamp_secs (in Python the variable is called 'nsecs')\n"
      "# time-handling sugar is provided by the client library\n"
      "time stamp\n"
      "#Frame this data is associated with\n"
      "string frame_id\n"
      "\n" +
      kSeparator +
      "\n"
      "MSG: geometry_msgs/Quaternion\n"
      "# This represents an orientation in free space in quaternion form.\n"
      "\n"
      "float64 x\n"
      "float64 y\n"
      "float64 z\n"
      "float64 w\n"
      "\n" +
      kSeparator +
      "\n"
      "MSG: geometry_msgs/Vector3\n"
      "# This represents a vector in free space. \n"
      "# It is only meant to represent a direction. Therefore, it does not\n"
      "# make sense to apply a translation to it (e.g., when applying a \n"
      "# generic rigid transformation to a Vector3, tf2 will only apply the\n"
      "# rotation). If you want your data to be translatable too, use the\n"
      "# geometry_msgs/Point message instead.\n"
      "\n"
      "float64 x\n"
      "float64 y\n"
      "float64 z\n";
  return kText;
}

}  // namespace mcap
}  // namespace uni_nav
