// Message decoding: MCAP message bytes -> Value, for the encodings a phone / ROS 1 recording uses:
//
//   channel message_encoding | schema encoding          | schema data
//   -------------------------+--------------------------+-------------------------------------------------------
//   "protobuf"               | "protobuf"               | binary google.protobuf.FileDescriptorSet, name = full
//                            |                          | message name ("foxglove.CompressedImage")
//   "json"                   | "jsonschema", "" or none | JSON Schema text (optional)
//   "ros1"                   | "ros1msg"                | concatenated .msg text, name = "pkg/Type"
//
// A decoder is built once per channel (makeDecoder: schema parsing, descriptor pool, md5) and then decodes every
// message of that channel. decode() is const and may be called from several threads at once. No exception leaves
// this library (std::bad_alloc aside); every error is a Status whose message names the topic, the type and the
// field or byte offset. No protobuf or nlohmann header is needed to use this one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/mcap/value.h"

namespace uni_nav {
namespace mcap {

class MessageDecoder {
 public:
  virtual ~MessageDecoder();
  /// Decodes one message. On error *out is unspecified (it may hold a partial value).
  virtual Status decode(const uint8_t* data, size_t size, Value* out) const = 0;
  /// The schema name ("foxglove.CompressedImage", "sensor_msgs/Imu"); "" for JSON without a schema.
  virtual const std::string& typeName() const = 0;
};

/// Builds the decoder for a channel. `schema` is nullptr when the channel has none (schema_id 0).
///   kUnsupported:   an encoding / schema-encoding combination not in the table above (message names the topic,
///                   both encodings and the schema).
///   kInvalidRecord: the schema does not parse (bad FileDescriptorSet, unknown type, bad JSON Schema, bad .msg
///                   text), or a ros1 channel's metadata "md5sum" does not match the md5 computed from the
///                   definition (Ros1Decoder::matchesMd5; "*" matches anything).
Status makeDecoder(const Schema* schema, const Channel& channel, std::unique_ptr<MessageDecoder>* out);

// --- Per-encoding factories (what makeDecoder calls); `topic` only names the channel in messages. --------------------

/// protobuf: builds a DescriptorPool from schema.data (a FileDescriptorSet) and looks up schema.name.
///
/// Descriptor sets whose FileDescriptorProto dependency lists are empty or incomplete (protobufjs
/// Root.toDescriptor() writes them that way) are repaired: each file's dependencies are computed from the type names
/// its fields, extensions and methods reference, resolved against the other files of the set; references to
/// google.protobuf.* types that no file of the set defines (Timestamp, Duration, ...) are served from libprotobuf's
/// built-in copies of google/protobuf/*.proto; listed dependencies that are neither in the set nor built in are
/// dropped. Files are built in dependency order (the set's order does not matter).
///
/// Decoding (reflection over a DynamicMessage): field names as in the .proto; repeated -> array; bytes -> bytes;
/// 32/64-bit signed integers -> int64, unsigned -> uint64, float / double -> double; enums -> the value's name
/// (its number as int64 when the number has no name); map<string, V> -> object, other maps -> array of
/// {key, value} objects; nested messages -> object (google.protobuf.Timestamp stays {seconds, nanos}).
/// Unset singular scalar, string, bytes and enum fields read as their default (proto3 semantics), so every field
/// of the schema is present; unset singular message fields are null (a message may contain itself); members of a
/// oneof that is not set to them are left out. Unknown fields are ignored. A proto2 message missing required fields
/// is an error.
Status makeProtobufDecoder(const std::string& topic, const Schema& schema, std::unique_ptr<MessageDecoder>* out);

/// json: parses each message as JSON (any JSON value; Foxglove messages are objects). Integers become int64
/// (uint64 above INT64_MAX), other numbers double; times such as {sec, nsec} stay objects. With a JSON Schema
/// (`schema` non-null with non-empty data), string values whose schema has "contentEncoding": "base64" become
/// bytes, at any depth: the schema is followed through "properties", "additionalProperties", "items" (object or
/// tuple form), "prefixItems", "allOf" / "anyOf" / "oneOf" and local "$ref"s ("#/$defs/X", "#/definitions/X").
/// A string that is not valid base64 where the schema says base64 is an error naming the field. The schema is not
/// otherwise validated against (types, required members).
Status makeJsonDecoder(const std::string& topic, const Schema* schema, std::unique_ptr<MessageDecoder>* out);

/// ros1: the ROS 1 serialisation of the message type `type_name` ("pkg/Type") whose definition is `definition`
/// (the ros1msg text: the main type, then sections "=" * 80 / "MSG: pkg/Type" / text for every type it uses).
///
/// Definition text: `#` comments, constants `type NAME=value` (string constants take the rest of the line, '#'
/// included), fields `type name`, `T[n]` fixed and `T[]` variable arrays; builtins bool, int8..int64, uint8..uint64,
/// float32, float64, string, time, duration, and the deprecated byte (= int8) and char (= uint8); `Header` means
/// std_msgs/Header (built in if the text lacks its section); unqualified names resolve in the same package first,
/// then to the only section of that short name. Recursive types are refused.
///
/// Decoding: little-endian; object members in definition order (constants are not members); integers -> int64 /
/// uint64, float32 / float64 -> double, bool -> bool, string -> string (bytes as sent, not checked for UTF-8),
/// time -> {secs: uint32, nsecs: uint32}, duration -> {secs: int32, nsecs: int32}; uint8[] / char[] (fixed or
/// variable) -> bytes, other arrays -> array. Every length is checked against the bytes that remain before anything
/// is allocated; bytes left over after the message are an error.
class Ros1Decoder : public MessageDecoder {
 public:
  static Status create(const std::string& topic, const std::string& type_name, const std::string& definition,
                       std::unique_ptr<Ros1Decoder>* out);
  ~Ros1Decoder() override;

  Status decode(const uint8_t* data, size_t size, Value* out) const override;
  const std::string& typeName() const override;
  /// The ROS 1 md5sum of the type (32 lowercase hex digits), computed from the definition as genmsg does.
  const std::string& md5() const;
  /// True when a recorded md5sum (channel metadata) fits the definition: "*", md5() (case-insensitive), or the md5
  /// with the deprecated byte / char spelled int8 / uint8, which is what @foxglove/rosmsg 5 md5() computes (genmsg
  /// keeps them as written: std_msgs/Byte is ad736a2e8818154c487bb80fe42ce43b, not the md5 of "int8 data").
  bool matchesMd5(const std::string& md5sum) const;

  struct Impl;

 private:
  explicit Ros1Decoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The standard ROS 1 md5sum of `type_name` given its ros1msg definition text (as above): md5 of the constants
/// ("type NAME=value") then the fields ("type name" for builtins, arrays included, "md5 name" for message types and
/// arrays of them, Header -> std_msgs/Header's md5), one per line, without a trailing newline.
/// kInvalidRecord when the text does not parse or a type it uses is not defined.
Status ros1Md5(const std::string& type_name, const std::string& definition_text, std::string* md5);

}  // namespace mcap
}  // namespace uni_nav
