// json decoding: nlohmann parse -> Value, with "contentEncoding": "base64" strings of the JSON Schema turned into
// bytes.
#include <exception>
#include <limits>
#include <nlohmann/json.hpp>

#include "uni_nav/mcap/decode.h"

namespace uni_nav {
namespace mcap {

namespace {

using Json = nlohmann::ordered_json;

constexpr int kMaxDepth = 256;      // nesting of the message; deeper is refused (the conversion recurses)
constexpr int kMaxSchemaHops = 16;  // $ref chains and allOf/anyOf/oneOf nesting followed per value

/// Where a value sits in the message, rendered only for error messages: "images[1].data".
struct PathFrame {
  const PathFrame* parent = nullptr;
  const std::string* key = nullptr;  // member name, or nullptr for an array index
  size_t index = 0;
};

std::string renderPath(const PathFrame* frame) {
  std::vector<const PathFrame*> frames;
  for (const PathFrame* f = frame; f != nullptr; f = f->parent) frames.push_back(f);
  std::string out;
  for (auto it = frames.rbegin(); it != frames.rend(); ++it) {
    if ((*it)->key != nullptr) {
      if (!out.empty()) out += '.';
      out += *(*it)->key;
    } else {
      out += "[" + std::to_string((*it)->index) + "]";
    }
  }
  return out.empty() ? "(message)" : out;
}

/// The sub-schemas that apply to one value (a value may be described by several through allOf / anyOf / oneOf).
using Schemas = std::vector<const Json*>;

class JsonDecoder final : public MessageDecoder {
 public:
  JsonDecoder(std::string topic, std::string type_name, Json schema, bool has_schema)
      : topic_(std::move(topic)), type_name_(std::move(type_name)), schema_(std::move(schema)) {
    // Walking the schema along every value only matters if it asks for base64 somewhere.
    use_schema_ = has_schema && mentionsBase64(schema_, 0);
  }

  Status decode(const uint8_t* data, size_t size, Value* out) const override {
    try {
      Json j;
      try {
        j = Json::parse(data, data + size);
      } catch (const Json::parse_error& e) {
        return error("message of " + std::to_string(size) + " bytes does not parse as JSON at byte " +
                     std::to_string(e.byte) + ": " + e.what());
      }
      Schemas root;
      if (use_schema_) expand(&schema_, 0, &root);
      return convert(j, root, nullptr, 0, out);
    } catch (const std::exception& e) {
      return error(std::string("decoding failed: ") + e.what());
    }
  }

  const std::string& typeName() const override { return type_name_; }

 private:
  Status error(const std::string& what) const {
    return Status(StatusCode::kInvalidRecord,
                  "topic '" + topic_ + "': " + (type_name_.empty() ? std::string("(no schema)") : type_name_) +
                      " (json): " + what);
  }

  static bool mentionsBase64(const Json& node, int depth) {
    if (depth > kMaxDepth) return false;
    if (node.is_object()) {
      auto it = node.find("contentEncoding");
      if (it != node.end() && it->is_string() && it->get_ref<const std::string&>() == "base64") return true;
      for (const auto& item : node.items()) {
        if (mentionsBase64(item.value(), depth + 1)) return true;
      }
    } else if (node.is_array()) {
      for (const Json& item : node) {
        if (mentionsBase64(item, depth + 1)) return true;
      }
    }
    return false;
  }

  /// Follows a local "$ref" ("#/$defs/X", "#/definitions/X", any JSON pointer into the schema); nullptr if it
  /// does not resolve.
  const Json* deref(const Json* node) const {
    for (int hop = 0; node != nullptr && hop < kMaxSchemaHops; ++hop) {
      if (!node->is_object()) return node;
      auto it = node->find("$ref");
      if (it == node->end() || !it->is_string()) return node;
      const std::string& ref = it->get_ref<const std::string&>();
      if (ref.empty() || ref[0] != '#') return nullptr;
      try {
        node = &schema_.at(Json::json_pointer(ref.substr(1)));
      } catch (const std::exception&) {
        return nullptr;
      }
    }
    return nullptr;
  }

  /// Adds `node` (dereferenced) and the members of its allOf / anyOf / oneOf to `out`.
  void expand(const Json* node, int depth, Schemas* out) const {
    node = deref(node);
    if (node == nullptr || !node->is_object() || depth > kMaxSchemaHops) return;
    out->push_back(node);
    for (const char* key : {"allOf", "anyOf", "oneOf"}) {
      auto it = node->find(key);
      if (it == node->end() || !it->is_array()) continue;
      for (const Json& sub : *it) expand(&sub, depth + 1, out);
    }
  }

  static bool saysBase64(const Schemas& schemas) {
    for (const Json* s : schemas) {
      auto it = s->find("contentEncoding");
      if (it != s->end() && it->is_string() && it->get_ref<const std::string&>() == "base64") return true;
    }
    return false;
  }

  Schemas memberSchemas(const Schemas& parent, const std::string& name) const {
    Schemas out;
    for (const Json* s : parent) {
      auto props = s->find("properties");
      if (props != s->end() && props->is_object()) {
        auto p = props->find(name);
        if (p != props->end()) {
          expand(&*p, 0, &out);
          continue;
        }
      }
      auto extra = s->find("additionalProperties");
      if (extra != s->end() && extra->is_object()) expand(&*extra, 0, &out);
    }
    return out;
  }

  Schemas itemSchemas(const Schemas& parent, size_t index) const {
    Schemas out;
    for (const Json* s : parent) {
      auto prefix = s->find("prefixItems");
      size_t prefix_size = 0;
      if (prefix != s->end() && prefix->is_array()) {
        prefix_size = prefix->size();
        if (index < prefix_size) {
          expand(&(*prefix)[index], 0, &out);
          continue;
        }
      }
      auto items = s->find("items");
      if (items == s->end()) continue;
      if (items->is_object()) {
        expand(&*items, 0, &out);
      } else if (items->is_array() && index < items->size()) {  // draft-07 tuple form
        expand(&(*items)[index], 0, &out);
      }
    }
    return out;
  }

  Status convert(const Json& j, const Schemas& schemas, const PathFrame* path, int depth, Value* out) const {
    if (depth > kMaxDepth) {
      return error("field '" + renderPath(path) + "': nesting deeper than " + std::to_string(kMaxDepth));
    }
    switch (j.type()) {
      case Json::value_t::null:
      case Json::value_t::discarded:
        *out = Value();
        return Status::ok();
      case Json::value_t::boolean:
        *out = Value::boolean(j.get<bool>());
        return Status::ok();
      case Json::value_t::number_integer:
        *out = Value::int64(j.get<int64_t>());
        return Status::ok();
      case Json::value_t::number_unsigned: {
        const uint64_t u = j.get<uint64_t>();
        *out = u <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) ? Value::int64(static_cast<int64_t>(u))
                                                                               : Value::uint64(u);
        return Status::ok();
      }
      case Json::value_t::number_float:
        *out = Value::real(j.get<double>());
        return Status::ok();
      case Json::value_t::string: {
        const std::string& s = j.get_ref<const std::string&>();
        if (!schemas.empty() && saysBase64(schemas)) {
          ByteArray bytes;
          if (!base64Decode(s, &bytes)) {
            return error("field '" + renderPath(path) + "': the schema says base64, but the string (" +
                         std::to_string(s.size()) + " characters) is not valid base64");
          }
          *out = Value::bytes(std::move(bytes));
        } else {
          *out = Value::string(s);
        }
        return Status::ok();
      }
      case Json::value_t::binary: {
        const auto& b = j.get_binary();
        *out = Value::bytes(ByteArray(b.begin(), b.end()));
        return Status::ok();
      }
      case Json::value_t::array: {
        *out = Value::array();
        Value::Array& array = *out->mutableArray();
        array.resize(j.size());
        size_t i = 0;
        for (const Json& item : j) {
          PathFrame frame{path, nullptr, i};
          Schemas sub;
          if (!schemas.empty() && (item.is_string() || item.is_structured())) sub = itemSchemas(schemas, i);
          Status s = convert(item, sub, &frame, depth + 1, &array[i]);
          if (!s) return s;
          ++i;
        }
        return Status::ok();
      }
      case Json::value_t::object: {
        *out = Value::object();
        Value::Object& object = *out->mutableObject();
        object.reserve(j.size());
        for (const auto& item : j.items()) {
          const std::string& key = item.key();
          PathFrame frame{path, &key, 0};
          Schemas sub;
          if (!schemas.empty() && (item.value().is_string() || item.value().is_structured())) {
            sub = memberSchemas(schemas, key);
          }
          object.emplace_back(key, Value());
          Status s = convert(item.value(), sub, &frame, depth + 1, &object.back().second);
          if (!s) return s;
        }
        return Status::ok();
      }
    }
    return error("field '" + renderPath(path) + "': unexpected JSON value type");
  }

  std::string topic_;
  std::string type_name_;
  Json schema_;
  bool use_schema_ = false;
};

}  // namespace

Status makeJsonDecoder(const std::string& topic, const Schema* schema, std::unique_ptr<MessageDecoder>* out) {
  const std::string name = schema != nullptr ? schema->name : std::string();
  const std::string where = "topic '" + topic + "': schema '" + name + "' (jsonschema)";
  try {
    Json parsed;
    bool has_schema = false;
    if (schema != nullptr && !schema->data.empty()) {
      try {
        parsed = Json::parse(schema->data.begin(), schema->data.end());
      } catch (const Json::parse_error& e) {
        return Status(StatusCode::kInvalidRecord, where + ": schema data does not parse as JSON at byte " +
                                                      std::to_string(e.byte) + ": " + e.what());
      }
      if (!parsed.is_object() && !parsed.is_boolean()) {
        return Status(StatusCode::kInvalidRecord,
                      where + ": a JSON Schema is an object or a boolean, not " + std::string(parsed.type_name()));
      }
      has_schema = parsed.is_object();
    }
    *out = std::make_unique<JsonDecoder>(topic, name, std::move(parsed), has_schema);
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, where + ": building the decoder failed: " + e.what());
  }
}

}  // namespace mcap
}  // namespace uni_nav
