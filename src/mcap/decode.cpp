#include "uni_nav/mcap/decode.h"

#include <exception>

namespace uni_nav {
namespace mcap {

MessageDecoder::~MessageDecoder() = default;

namespace {

std::string describeSchema(const Schema* schema) {
  if (schema == nullptr) return "no schema";
  return "schema '" + schema->name + "' (id " + std::to_string(schema->id) + ", encoding '" + schema->encoding + "')";
}

Status makeDecoderUnchecked(const Schema* schema, const Channel& channel, std::unique_ptr<MessageDecoder>* out) {
  const std::string& encoding = channel.message_encoding;
  const std::string schema_encoding = schema != nullptr ? schema->encoding : std::string();
  const std::string where = "topic '" + channel.topic + "' (channel " + std::to_string(channel.id) + ")";
  auto unsupported = [&]() {
    return Status(StatusCode::kUnsupported,
                  where + ": message encoding '" + encoding + "' with " + describeSchema(schema) +
                      " is not supported (supported: protobuf + protobuf schema, json + jsonschema or no schema, "
                      "ros1 + ros1msg schema)");
  };

  if (encoding == "protobuf") {
    if (schema == nullptr || schema_encoding != "protobuf") return unsupported();
    return makeProtobufDecoder(channel.topic, *schema, out);
  }
  if (encoding == "json") {
    if (schema != nullptr && schema_encoding != "jsonschema" && !schema_encoding.empty()) return unsupported();
    return makeJsonDecoder(channel.topic, schema != nullptr && schema_encoding == "jsonschema" ? schema : nullptr, out);
  }
  if (encoding == "ros1") {
    if (schema == nullptr || schema_encoding != "ros1msg") return unsupported();
    std::unique_ptr<Ros1Decoder> ros1;
    const std::string definition(schema->data.begin(), schema->data.end());
    Status s = Ros1Decoder::create(channel.topic, schema->name, definition, &ros1);
    if (!s) return s;
    // The ROS 1 profile's md5sum, when the writer recorded one, must match the definition the data is decoded with.
    auto md5 = channel.metadata.find("md5sum");
    if (md5 != channel.metadata.end() && !ros1->matchesMd5(md5->second)) {
      return Status(StatusCode::kInvalidRecord, where + ": " + schema->name + ": channel metadata md5sum " +
                                                    md5->second + " differs from the md5 " + ros1->md5() +
                                                    " computed from the schema's definition text");
    }
    *out = std::move(ros1);
    return Status::ok();
  }
  return unsupported();
}

}  // namespace

Status makeDecoder(const Schema* schema, const Channel& channel, std::unique_ptr<MessageDecoder>* out) {
  if (out == nullptr) return Status(StatusCode::kInvalidArgument, "makeDecoder: out is null");
  try {
    return makeDecoderUnchecked(schema, channel, out);
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord,
                  "topic '" + channel.topic + "': building the decoder failed: " + e.what());
  }
}

}  // namespace mcap
}  // namespace uni_nav
