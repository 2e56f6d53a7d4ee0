// A generic decoded message value (what a MessageDecoder produces from protobuf, JSON or ROS 1 bytes). ROS-free and
// free of protobuf / nlohmann headers; `json.h` converts a Value to nlohmann JSON.
//
// A Value is one of: null, bool, int64, uint64, double, string, bytes, array (of Values) or object (an ordered list
// of (name, Value) members, in the order of the schema or of the JSON text). Objects keep duplicate names as they
// come; lookup by name returns the first.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "uni_nav/mcap/records.h"

namespace uni_nav {
namespace mcap {

class Value {
 public:
  enum class Kind { kNull, kBool, kInt, kUint, kDouble, kString, kBytes, kArray, kObject };
  using Array = std::vector<Value>;
  using Member = std::pair<std::string, Value>;
  using Object = std::vector<Member>;

  Value() = default;  ///< null

  // Named constructors: no implicit conversions (a `const char*` must not silently become a bool).
  static Value null() { return Value(); }
  static Value boolean(bool v) { return Value(Storage(std::in_place_index<1>, v)); }
  static Value int64(int64_t v) { return Value(Storage(std::in_place_index<2>, v)); }
  static Value uint64(uint64_t v) { return Value(Storage(std::in_place_index<3>, v)); }
  static Value real(double v) { return Value(Storage(std::in_place_index<4>, v)); }
  static Value string(std::string v) { return Value(Storage(std::in_place_index<5>, std::move(v))); }
  static Value bytes(ByteArray v) { return Value(Storage(std::in_place_index<6>, std::move(v))); }
  static Value array(Array v = {}) { return Value(Storage(std::in_place_index<7>, std::move(v))); }
  static Value object(Object v = {}) { return Value(Storage(std::in_place_index<8>, std::move(v))); }

  Kind kind() const { return static_cast<Kind>(storage_.index()); }
  bool isNull() const { return kind() == Kind::kNull; }
  bool isNumber() const { return kind() == Kind::kInt || kind() == Kind::kUint || kind() == Kind::kDouble; }
  bool isString() const { return kind() == Kind::kString; }
  bool isBytes() const { return kind() == Kind::kBytes; }
  bool isArray() const { return kind() == Kind::kArray; }
  bool isObject() const { return kind() == Kind::kObject; }

  // Typed reads. Each returns false (leaving *out unchanged) when the value is of another kind or out of range.
  bool asBool(bool* out) const;
  /// int64; also uint64 <= INT64_MAX and doubles that are integral and in range.
  bool asInt64(int64_t* out) const;
  /// uint64; also non-negative int64 and doubles that are integral, >= 0 and in range.
  bool asUint64(uint64_t* out) const;
  /// Any numeric kind (int64 / uint64 converted, possibly rounding above 2^53).
  bool asDouble(double* out) const;
  bool asString(std::string* out) const;
  bool asBytes(ByteArray* out) const;

  // Borrowing access: nullptr when the value is of another kind.
  const std::string* stringPtr() const { return std::get_if<5>(&storage_); }
  const ByteArray* bytesPtr() const { return std::get_if<6>(&storage_); }
  const Array* arrayPtr() const { return std::get_if<7>(&storage_); }
  const Object* objectPtr() const { return std::get_if<8>(&storage_); }
  Array* mutableArray() { return std::get_if<7>(&storage_); }
  Object* mutableObject() { return std::get_if<8>(&storage_); }

  /// Elements of an array or members of an object; 0 for other kinds.
  size_t size() const;

  /// Member `field` of an object (the first one of that name); nullptr if absent or not an object.
  const Value* get(const std::string& field) const;
  Value* get(const std::string& field);
  /// Path lookup through objects and arrays: "pose.position.x", "K[4]" or "K.4", "poses[2].position".
  /// nullptr when any step is missing.
  const Value* find(const std::string& path) const;

  /// Appends a member to an object (a null value becomes an empty object first; any other kind is replaced by an
  /// empty object). Returns the added value.
  Value& add(std::string name, Value v);
  /// Appends an element to an array (a value of another kind is replaced by an empty array first). Returns the
  /// added value.
  Value& push(Value v);

  /// "null", "bool", "int64", "uint64", "double", "string", "bytes", "array", "object".
  static const char* kindName(Kind kind);
  const char* kindName() const { return kindName(kind()); }

  /// Deep equality (doubles compare with ==, so NaN != NaN; int64 5 != uint64 5: kinds must match).
  friend bool operator==(const Value& a, const Value& b);
  friend bool operator!=(const Value& a, const Value& b) { return !(a == b); }

 private:
  using Storage = std::variant<std::monostate, bool, int64_t, uint64_t, double, std::string, ByteArray, Array, Object>;
  explicit Value(Storage s) : storage_(std::move(s)) {}
  Storage storage_;
};

/// Standard base64 (RFC 4648, '+' '/', '=' padding).
std::string base64Encode(const uint8_t* data, size_t size);
inline std::string base64Encode(const ByteArray& data) { return base64Encode(data.data(), data.size()); }
/// Decodes standard base64; padding is optional, whitespace and other characters are rejected. Returns false (and
/// leaves *out unchanged) on invalid input.
bool base64Decode(const std::string& text, ByteArray* out);

}  // namespace mcap
}  // namespace uni_nav
