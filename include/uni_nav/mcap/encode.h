// Writing the schemas and messages a phone recording uses: Foxglove protobuf schemas (FileDescriptorSets built in
// code, with every dependency file and correct `dependency` lists), the Foxglove JSON schemas, sensor_msgs/Imu in
// ros1 encoding (ros1msg text) and a JSON IMU schema; encoders from the typed structs of typed.h. ROS-free.
//
// Round trip guarantee (tested): fromValue(decode(encode(x))) == x for every struct and encoding.
#pragma once

#include <string>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/mcap/typed.h"

namespace uni_nav {
namespace mcap {

enum class Encoding {
  kProtobuf,  ///< message_encoding "protobuf", schema encoding "protobuf" (binary FileDescriptorSet)
  kJson,      ///< message_encoding "json", schema encoding "jsonschema"
  kRos1,      ///< message_encoding "ros1", schema encoding "ros1msg" (sensor_msgs/Imu only)
};

/// Schema record (id 0: the writer assigns it) for a type in an encoding:
///   protobuf / json: "foxglove.CompressedImage", "foxglove.RawImage", "foxglove.CameraCalibration",
///                    "foxglove.PoseInFrame", "foxglove.FrameTransform", "foxglove.LocationFix", "foxglove.RawAudio";
///   json:            "uni_nav.Imu" (the JSON IMU schema: sensor_msgs/Imu field names, "timestamp" {sec,nsec});
///   ros1:            "sensor_msgs/Imu".
/// kUnsupported for other combinations.
Status makeSchema(const std::string& type_name, Encoding encoding, Schema* out);

/// The channel's message_encoding for an encoding ("protobuf", "json", "ros1").
const char* messageEncoding(Encoding encoding);

// Encoders. Protobuf and JSON use the Foxglove field names; times as google.protobuf.Timestamp / {sec, nsec}; JSON
// bytes as base64. Fixed-size arrays keep their length. Every encoder fails (kInvalidArgument, naming the field) on
// values its schema cannot carry (e.g. a RawImage whose data is shorter than step * height).
Status encode(const CompressedImage& m, Encoding e, ByteArray* out);
Status encode(const RawImage& m, Encoding e, ByteArray* out);
Status encode(const CameraCalibration& m, Encoding e, ByteArray* out);
Status encode(const PoseInFrame& m, Encoding e, ByteArray* out);
Status encode(const FrameTransform& m, Encoding e, ByteArray* out);
Status encode(const LocationFix& m, Encoding e, ByteArray* out);
Status encode(const RawAudio& m, Encoding e, ByteArray* out);
/// Imu: kJson ("uni_nav.Imu") or kRos1 (sensor_msgs/Imu, header.seq = 0).
Status encode(const Imu& m, Encoding e, ByteArray* out);

// --- Added to the contract: the schema data on its own, for writers and tests. ------------------------------------

/// The schema record's encoding for an encoding ("protobuf", "jsonschema", "ros1msg").
const char* schemaEncoding(Encoding encoding);

/// The binary google.protobuf.FileDescriptorSet of a Foxglove type ("foxglove.RawImage", ...): the type's file and
/// every file it imports (google/protobuf/timestamp.proto, foxglove/Pose.proto, ...), each file after its
/// dependencies, with complete `dependency` lists. kUnsupported for other names.
Status foxgloveFileDescriptorSet(const std::string& type_name, ByteArray* out);

/// Every file of the types above in one FileDescriptorSet (dependencies first).
Status foxgloveFileDescriptorSetAll(ByteArray* out);

/// JSON Schema text (draft 2020-12 style, as the Foxglove JSON schemas: times {sec, nsec}, bytes as strings with
/// "contentEncoding": "base64") of a Foxglove type or of "uni_nav.Imu". kUnsupported for other names.
Status jsonSchemaText(const std::string& type_name, std::string* out);

/// The ros1msg text of sensor_msgs/Imu as rosbag writes it (comments included, then the std_msgs/Header,
/// geometry_msgs/Quaternion and geometry_msgs/Vector3 sections).
const std::string& imuRos1Definition();

/// md5sum of sensor_msgs/Imu, for a ros1 channel's metadata "md5sum" (equal to ros1Md5 of imuRos1Definition()).
constexpr const char kImuRos1Md5[] = "6a62c6daae103f4ff57a132d6f95cec2";

}  // namespace mcap
}  // namespace uni_nav
