#include "uni_nav/mcap/value.h"

#include <cmath>
#include <cstdlib>
#include <limits>

#include "uni_nav/mcap/json.h"

namespace uni_nav {
namespace mcap {

namespace {

// 2^63 and 2^64 as doubles: exactly representable, the first values out of range of int64 / uint64.
constexpr double kTwoPow63 = 9223372036854775808.0;
constexpr double kTwoPow64 = 18446744073709551616.0;

bool integralDouble(double d) { return std::isfinite(d) && std::trunc(d) == d; }

}  // namespace

bool Value::asBool(bool* out) const {
  if (const bool* b = std::get_if<1>(&storage_)) {
    *out = *b;
    return true;
  }
  return false;
}

bool Value::asInt64(int64_t* out) const {
  switch (kind()) {
    case Kind::kInt:
      *out = std::get<2>(storage_);
      return true;
    case Kind::kUint: {
      const uint64_t u = std::get<3>(storage_);
      if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return false;
      *out = static_cast<int64_t>(u);
      return true;
    }
    case Kind::kDouble: {
      const double d = std::get<4>(storage_);
      if (!integralDouble(d) || d < -kTwoPow63 || d >= kTwoPow63) return false;
      *out = static_cast<int64_t>(d);
      return true;
    }
    default:
      return false;
  }
}

bool Value::asUint64(uint64_t* out) const {
  switch (kind()) {
    case Kind::kInt: {
      const int64_t i = std::get<2>(storage_);
      if (i < 0) return false;
      *out = static_cast<uint64_t>(i);
      return true;
    }
    case Kind::kUint:
      *out = std::get<3>(storage_);
      return true;
    case Kind::kDouble: {
      const double d = std::get<4>(storage_);
      if (!integralDouble(d) || d < 0.0 || d >= kTwoPow64) return false;
      *out = static_cast<uint64_t>(d);
      return true;
    }
    default:
      return false;
  }
}

bool Value::asDouble(double* out) const {
  switch (kind()) {
    case Kind::kInt:
      *out = static_cast<double>(std::get<2>(storage_));
      return true;
    case Kind::kUint:
      *out = static_cast<double>(std::get<3>(storage_));
      return true;
    case Kind::kDouble:
      *out = std::get<4>(storage_);
      return true;
    default:
      return false;
  }
}

bool Value::asString(std::string* out) const {
  if (const std::string* s = stringPtr()) {
    *out = *s;
    return true;
  }
  return false;
}

bool Value::asBytes(ByteArray* out) const {
  if (const ByteArray* b = bytesPtr()) {
    *out = *b;
    return true;
  }
  return false;
}

size_t Value::size() const {
  if (const Array* a = arrayPtr()) return a->size();
  if (const Object* o = objectPtr()) return o->size();
  return 0;
}

const Value* Value::get(const std::string& field) const {
  const Object* o = objectPtr();
  if (o == nullptr) return nullptr;
  for (const Member& m : *o) {
    if (m.first == field) return &m.second;
  }
  return nullptr;
}

Value* Value::get(const std::string& field) { return const_cast<Value*>(static_cast<const Value*>(this)->get(field)); }

const Value* Value::find(const std::string& path) const {
  const Value* cur = this;
  size_t i = 0;
  const size_t n = path.size();
  while (i < n && cur != nullptr) {
    if (path[i] == '.') {
      ++i;
      continue;
    }
    if (path[i] == '[') {
      const size_t close = path.find(']', i);
      if (close == std::string::npos || close == i + 1) return nullptr;
      const std::string digits = path.substr(i + 1, close - i - 1);
      if (digits.find_first_not_of("0123456789") != std::string::npos) return nullptr;
      const Array* a = cur->arrayPtr();
      const unsigned long long index = std::strtoull(digits.c_str(), nullptr, 10);
      if (a == nullptr || index >= a->size()) return nullptr;
      cur = &(*a)[index];
      i = close + 1;
      continue;
    }
    size_t end = path.find_first_of(".[", i);
    if (end == std::string::npos) end = n;
    const std::string segment = path.substr(i, end - i);
    if (const Array* a = cur->arrayPtr()) {
      // "K.4": a numeric segment indexes an array.
      if (segment.find_first_not_of("0123456789") != std::string::npos) return nullptr;
      const unsigned long long index = std::strtoull(segment.c_str(), nullptr, 10);
      if (index >= a->size()) return nullptr;
      cur = &(*a)[index];
    } else {
      cur = cur->get(segment);
    }
    i = end;
  }
  return cur;
}

Value& Value::add(std::string name, Value v) {
  if (!isObject()) storage_ = Object{};
  Object& o = std::get<8>(storage_);
  o.emplace_back(std::move(name), std::move(v));
  return o.back().second;
}

Value& Value::push(Value v) {
  if (!isArray()) storage_ = Array{};
  Array& a = std::get<7>(storage_);
  a.push_back(std::move(v));
  return a.back();
}

const char* Value::kindName(Kind kind) {
  switch (kind) {
    case Kind::kNull:
      return "null";
    case Kind::kBool:
      return "bool";
    case Kind::kInt:
      return "int64";
    case Kind::kUint:
      return "uint64";
    case Kind::kDouble:
      return "double";
    case Kind::kString:
      return "string";
    case Kind::kBytes:
      return "bytes";
    case Kind::kArray:
      return "array";
    case Kind::kObject:
      return "object";
  }
  return "unknown";
}

bool operator==(const Value& a, const Value& b) { return a.storage_ == b.storage_; }

// ---------------------------------------------------------------------------------------------------------------
// base64

namespace {

constexpr char kBase64Alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

int base64Digit(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

}  // namespace

std::string base64Encode(const uint8_t* data, size_t size) {
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 3 <= size; i += 3) {
    const uint32_t v = (uint32_t{data[i]} << 16) | (uint32_t{data[i + 1]} << 8) | data[i + 2];
    out += kBase64Alphabet[(v >> 18) & 63];
    out += kBase64Alphabet[(v >> 12) & 63];
    out += kBase64Alphabet[(v >> 6) & 63];
    out += kBase64Alphabet[v & 63];
  }
  const size_t rest = size - i;
  if (rest == 1) {
    const uint32_t v = uint32_t{data[i]} << 16;
    out += kBase64Alphabet[(v >> 18) & 63];
    out += kBase64Alphabet[(v >> 12) & 63];
    out += "==";
  } else if (rest == 2) {
    const uint32_t v = (uint32_t{data[i]} << 16) | (uint32_t{data[i + 1]} << 8);
    out += kBase64Alphabet[(v >> 18) & 63];
    out += kBase64Alphabet[(v >> 12) & 63];
    out += kBase64Alphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

bool base64Decode(const std::string& text, ByteArray* out) {
  size_t n = text.size();
  // Up to two '=' of padding, only as the last characters of a complete 4-character group.
  size_t padding = 0;
  while (n > 0 && text[n - 1] == '=' && padding < 2) {
    --n;
    ++padding;
  }
  if (padding > 0 && (n + padding) % 4 != 0) return false;
  if (n % 4 == 1) return false;  // one leftover character encodes less than a byte
  ByteArray result;
  result.reserve(n / 4 * 3 + 2);
  uint32_t acc = 0;
  int bits = 0;
  for (size_t i = 0; i < n; ++i) {
    const int d = base64Digit(text[i]);
    if (d < 0) return false;
    acc = (acc << 6) | static_cast<uint32_t>(d);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      result.push_back(static_cast<uint8_t>((acc >> bits) & 0xFF));
    }
  }
  // Leftover bits must be zero (canonical encoding); otherwise the text was not produced by an encoder.
  if (bits > 0 && (acc & ((1u << bits) - 1)) != 0) return false;
  *out = std::move(result);
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// JSON

nlohmann::ordered_json toJson(const Value& value) {
  switch (value.kind()) {
    case Value::Kind::kNull:
      return nullptr;
    case Value::Kind::kBool: {
      bool b = false;
      (void)value.asBool(&b);
      return b;
    }
    case Value::Kind::kInt: {
      int64_t i = 0;
      (void)value.asInt64(&i);
      return i;
    }
    case Value::Kind::kUint: {
      uint64_t u = 0;
      (void)value.asUint64(&u);
      return u;
    }
    case Value::Kind::kDouble: {
      double d = 0.0;
      (void)value.asDouble(&d);
      if (!std::isfinite(d)) return nullptr;
      return d;
    }
    case Value::Kind::kString:
      return *value.stringPtr();
    case Value::Kind::kBytes:
      return base64Encode(*value.bytesPtr());
    case Value::Kind::kArray: {
      nlohmann::ordered_json out = nlohmann::ordered_json::array();
      for (const Value& v : *value.arrayPtr()) out.push_back(toJson(v));
      return out;
    }
    case Value::Kind::kObject: {
      nlohmann::ordered_json out = nlohmann::ordered_json::object();
      for (const Value::Member& m : *value.objectPtr()) {
        // Duplicate names (possible in a Value, not in JSON): the first one wins, as in Value::get().
        if (!out.contains(m.first)) out[m.first] = toJson(m.second);
      }
      return out;
    }
  }
  return nullptr;
}

std::string toJsonString(const Value& value, int indent) {
  try {
    return toJson(value).dump(indent, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
  } catch (const std::exception&) {
    return "null";
  }
}

}  // namespace mcap
}  // namespace uni_nav
