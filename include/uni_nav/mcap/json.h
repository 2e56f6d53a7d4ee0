// Value -> JSON (nlohmann). Kept apart from value.h so that users of Value and the decoders need no nlohmann headers.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "uni_nav/mcap/value.h"

namespace uni_nav {
namespace mcap {

/// JSON form of a Value, members in their order: bytes become base64 strings, non-finite doubles become null (JSON has
/// no NaN / Infinity), int64 / uint64 stay integers. Strings are copied as they are: dump() of a string that is not
/// UTF-8 (ROS 1 strings are bytes) throws unless dumped with error_handler_t::replace; toJsonString() does that.
nlohmann::ordered_json toJson(const Value& value);

/// toJson(value).dump(indent) with invalid UTF-8 replaced by U+FFFD; never throws (returns "null" if even that fails).
std::string toJsonString(const Value& value, int indent = -1);

}  // namespace mcap
}  // namespace uni_nav
