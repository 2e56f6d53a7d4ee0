// Deserialising ros1-encoded MCAP messages into the ROS C++ message types (header-only: the MCAP library itself has
// no ROS dependency; include this where roscpp_serialization and the message headers are available).
#pragma once

#include <ros/message_traits.h>
#include <ros/serialization.h>

#include <string>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

/// True when `channel` (with `schema`) carries ROS 1 messages of type T: message encoding "ros1", schema name equal
/// to T's data type, and an md5 (the channel's "md5sum" metadata, or computed from the schema text) equal to T's.
template <typename T>
Status checkRos1Type(const Channel& channel, const Schema* schema) {
  const std::string type = ros::message_traits::DataType<T>::value();
  const std::string md5 = ros::message_traits::MD5Sum<T>::value();
  if (channel.message_encoding != "ros1")
    return Status(StatusCode::kInvalidArgument, "topic '" + channel.topic + "' is " + channel.message_encoding +
                                                    ", not ros1");
  if (!schema || schema->name != type)
    return Status(StatusCode::kInvalidArgument, "topic '" + channel.topic + "' carries " +
                                                    (schema ? schema->name : std::string("no schema")) + ", not " +
                                                    type);
  std::string have;
  const auto it = channel.metadata.find("md5sum");
  if (it != channel.metadata.end() && it->second != "*") {
    have = it->second;
  } else {
    Status s = ros1Md5(schema->name, std::string(schema->data.begin(), schema->data.end()), &have);
    if (!s) return s;
  }
  if (have != md5)
    return Status(StatusCode::kInvalidArgument, "topic '" + channel.topic + "': " + type + " md5 " + have +
                                                    " differs from this build's " + md5);
  return Status::ok();
}

/// Deserialises one message of a channel that passed checkRos1Type<T>().
template <typename T>
Status deserializeRos1(const Message& message, T* out) {
  try {
    ros::serialization::IStream stream(const_cast<uint8_t*>(message.data), static_cast<uint32_t>(message.data_size));
    ros::serialization::deserialize(stream, *out);
    if (stream.getLength() != 0)
      return Status(StatusCode::kInvalidRecord, std::to_string(stream.getLength()) + " bytes left after the message");
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, std::string("ros1 deserialisation failed: ") + e.what());
  }
}

}  // namespace mcap
}  // namespace uni_nav
