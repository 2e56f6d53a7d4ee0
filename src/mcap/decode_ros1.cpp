// ros1 decoding: ros1msg definition text -> type table (+ the genmsg md5), ROS 1 serialised bytes -> Value.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <map>

#include "uni_nav/mcap/decode.h"

namespace uni_nav {
namespace mcap {

namespace {

// ---------------------------------------------------------------------------------------------------------------
// MD5 (RFC 1321)

std::string md5Hex(const std::string& text) {
  static const auto kSine = [] {
    std::array<uint32_t, 64> k{};
    for (int i = 0; i < 64; ++i) k[i] = static_cast<uint32_t>(std::floor(std::fabs(std::sin(i + 1.0)) * 4294967296.0));
    return k;
  }();
  static constexpr int kShift[64] = {7, 12, 17, 22, 7, 12, 17, 22, 7, 12, 17, 22, 7, 12, 17, 22,
                                     5, 9,  14, 20, 5, 9,  14, 20, 5, 9,  14, 20, 5, 9,  14, 20,
                                     4, 11, 16, 23, 4, 11, 16, 23, 4, 11, 16, 23, 4, 11, 16, 23,
                                     6, 10, 15, 21, 6, 10, 15, 21, 6, 10, 15, 21, 6, 10, 15, 21};
  std::string msg = text;
  const uint64_t bit_length = static_cast<uint64_t>(text.size()) * 8;
  msg += static_cast<char>(0x80);
  while (msg.size() % 64 != 56) msg += '\0';
  for (int i = 0; i < 8; ++i) msg += static_cast<char>((bit_length >> (8 * i)) & 0xFF);

  uint32_t h[4] = {0x67452301u, 0xefcdab89u, 0x98badcfeu, 0x10325476u};
  for (size_t block = 0; block < msg.size(); block += 64) {
    uint32_t m[16];
    for (int i = 0; i < 16; ++i) {
      const auto* p = reinterpret_cast<const uint8_t*>(msg.data() + block + 4 * i);
      m[i] = uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
    }
    uint32_t a = h[0], b = h[1], c = h[2], d = h[3];
    for (int i = 0; i < 64; ++i) {
      uint32_t f = 0;
      int g = 0;
      if (i < 16) {
        f = (b & c) | (~b & d);
        g = i;
      } else if (i < 32) {
        f = (d & b) | (~d & c);
        g = (5 * i + 1) % 16;
      } else if (i < 48) {
        f = b ^ c ^ d;
        g = (3 * i + 5) % 16;
      } else {
        f = c ^ (b | ~d);
        g = (7 * i) % 16;
      }
      f += a + kSine[i] + m[g];
      a = d;
      d = c;
      c = b;
      b += (f << kShift[i]) | (f >> (32 - kShift[i]));
    }
    h[0] += a;
    h[1] += b;
    h[2] += c;
    h[3] += d;
  }
  static const char kHex[] = "0123456789abcdef";
  std::string out;
  for (uint32_t word : h) {
    for (int i = 0; i < 4; ++i) {
      const uint8_t byte = (word >> (8 * i)) & 0xFF;
      out += kHex[byte >> 4];
      out += kHex[byte & 15];
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// Definitions

enum class Prim {
  kBool,
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kInt64,
  kUint64,
  kFloat32,
  kFloat64,
  kString,
  kTime,
  kDuration,
  kMessage
};

struct Builtin {
  const char* name;
  Prim prim;
  size_t size;  // wire size; 4 (the length) for string
};

constexpr Builtin kBuiltins[] = {
    {"bool", Prim::kBool, 1},         {"int8", Prim::kInt8, 1},     {"uint8", Prim::kUint8, 1},
    {"byte", Prim::kInt8, 1},         {"char", Prim::kUint8, 1},    {"int16", Prim::kInt16, 2},
    {"uint16", Prim::kUint16, 2},     {"int32", Prim::kInt32, 4},   {"uint32", Prim::kUint32, 4},
    {"int64", Prim::kInt64, 8},       {"uint64", Prim::kUint64, 8}, {"float32", Prim::kFloat32, 4},
    {"float64", Prim::kFloat64, 8},   {"string", Prim::kString, 4}, {"time", Prim::kTime, 8},
    {"duration", Prim::kDuration, 8},
};

const Builtin* findBuiltin(const std::string& name) {
  for (const Builtin& b : kBuiltins) {
    if (name == b.name) return &b;
  }
  return nullptr;
}

constexpr char kHeaderType[] = "std_msgs/Header";
constexpr char kHeaderDefinition[] = "uint32 seq\ntime stamp\nstring frame_id\n";

/// Elements of zero wire size (empty messages) are allowed this many times per array: such an array costs no bytes,
/// so the buffer cannot bound it.
constexpr uint64_t kMaxZeroSizeElements = 1 << 16;
constexpr int kMaxNesting = 100;

enum class ArrayKind { kNone, kFixed, kVariable };

struct FieldDef {
  std::string type_text;  // as written ("float64[9]", "Header"): builtins keep it in the md5 text
  std::string base;       // without the array suffix
  std::string name;
  Prim prim = Prim::kMessage;
  size_t prim_size = 0;
  std::string msg_type;  // resolved full name, for kMessage
  size_t msg_index = 0;
  ArrayKind array = ArrayKind::kNone;
  uint32_t length = 0;    // for kFixed
  bool as_bytes = false;  // uint8[] / char[]
};

struct ConstantDef {
  std::string type, name, value_text;
};

struct TypeDef {
  std::string full_name;
  std::string package;
  std::vector<ConstantDef> constants;
  std::vector<FieldDef> fields;
  uint64_t min_size = 0;  // wire bytes of the smallest instance (saturating)
  std::string md5;
  std::string md5_aliased;  // with byte / char written int8 / uint8, as @foxglove/rosmsg 5 computes it
};

/// "byte[4]" -> "int8[4]", "char" -> "uint8"; other types unchanged.
std::string unaliased(const std::string& type_text) {
  const size_t bracket = type_text.find('[');
  const std::string base = type_text.substr(0, bracket);
  const std::string suffix = bracket == std::string::npos ? std::string() : type_text.substr(bracket);
  if (base == "byte") return "int8" + suffix;
  if (base == "char") return "uint8" + suffix;
  return type_text;
}

uint64_t satAdd(uint64_t a, uint64_t b) { return a > UINT64_MAX - b ? UINT64_MAX : a + b; }
uint64_t satMul(uint64_t a, uint64_t b) { return b != 0 && a > UINT64_MAX / b ? UINT64_MAX : a * b; }

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> splitWhitespace(const std::string& s) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const size_t start = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
  return out;
}

bool isIdentifier(const std::string& s) {
  if (s.empty() || !std::isalpha(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

/// "pkg/Type" or "Type" with identifier parts.
bool isTypeName(const std::string& s) {
  const size_t slash = s.find('/');
  if (slash == std::string::npos) return isIdentifier(s);
  return isIdentifier(s.substr(0, slash)) && isIdentifier(s.substr(slash + 1));
}

std::string packageOf(const std::string& full) {
  const size_t slash = full.find('/');
  return slash == std::string::npos ? std::string() : full.substr(0, slash);
}

std::string shortOf(const std::string& full) {
  const size_t slash = full.find('/');
  return slash == std::string::npos ? full : full.substr(slash + 1);
}

class Definitions {
 public:
  /// Parses the ros1msg text of `type_name`. Errors name the type, the section and the line.
  Status parse(const std::string& type_name, const std::string& text) {
    std::string clean;
    clean.reserve(text.size());
    for (char c : text) {
      if (c != '\r') clean += c;
    }
    // Split into sections: the main type, then "====...", "MSG: pkg/Type", text.
    struct Section {
      std::string name;
      std::vector<std::pair<size_t, std::string>> lines;  // (line number, text)
    };
    std::vector<Section> sections;
    sections.push_back({type_name, {}});
    size_t line_no = 0;
    size_t start = 0;
    bool expect_msg = false;
    while (start <= clean.size()) {
      size_t end = clean.find('\n', start);
      if (end == std::string::npos) end = clean.size();
      const std::string line = clean.substr(start, end - start);
      start = end + 1;
      ++line_no;
      const std::string t = trim(line);
      if (t.size() >= 3 && t.find_first_not_of('=') == std::string::npos) {
        expect_msg = true;
        continue;
      }
      if (expect_msg) {
        if (t.empty()) continue;
        if (t.rfind("MSG:", 0) != 0) {
          return Status(StatusCode::kInvalidRecord, type_name + ": line " + std::to_string(line_no) +
                                                        ": expected 'MSG: pkg/Type' after a separator line, got '" + t +
                                                        "'");
        }
        const std::string name = trim(t.substr(4));
        if (!isTypeName(name)) {
          return Status(StatusCode::kInvalidRecord,
                        type_name + ": line " + std::to_string(line_no) + ": '" + name + "' is not a type name");
        }
        sections.push_back({name, {}});
        expect_msg = false;
        continue;
      }
      sections.back().lines.emplace_back(line_no, line);
    }
    for (const Section& s : sections) {
      if (index_.count(s.name) != 0) continue;  // a repeated section: the first one counts
      TypeDef def;
      def.full_name = s.name;
      def.package = packageOf(s.name);
      for (const auto& line : s.lines) {
        Status st = parseLine(line.second, &def);
        if (!st) {
          return Status(StatusCode::kInvalidRecord, type_name + ": line " + std::to_string(line.first) +
                                                        (s.name == type_name ? "" : " (in " + s.name + ")") + ": " +
                                                        st.message);
        }
      }
      index_[s.name] = types_.size();
      types_.push_back(std::move(def));
    }
    // Resolve field types, then md5 and sizes (depth-first from the main type, refusing cycles).
    for (size_t i = 0; i < types_.size(); ++i) {
      for (size_t f = 0; f < types_[i].fields.size(); ++f) {
        Status st = resolveField(i, f);
        if (!st) return Status(StatusCode::kInvalidRecord, type_name + ": " + st.message);
      }
    }
    std::vector<int> state(types_.size(), 0);
    Status st = finish(0, &state, 0);
    if (!st) return Status(StatusCode::kInvalidRecord, type_name + ": " + st.message);
    return Status::ok();
  }

  const TypeDef& type(size_t i) const { return types_[i]; }
  const TypeDef& main() const { return types_[0]; }

 private:
  static Status parseLine(const std::string& line, TypeDef* def) {
    const std::string code = trim(line.substr(0, line.find('#')));
    if (code.empty()) return Status::ok();
    if (code.find('=') != std::string::npos) return parseConstant(line, code, def);
    const std::vector<std::string> tokens = splitWhitespace(code);
    if (tokens.size() != 2) return Status(StatusCode::kInvalidRecord, "expected 'type name', got '" + code + "'");
    FieldDef field;
    field.type_text = tokens[0];
    field.name = tokens[1];
    if (!isIdentifier(field.name)) {
      return Status(StatusCode::kInvalidRecord, "'" + field.name + "' is not a valid field name");
    }
    const size_t bracket = field.type_text.find('[');
    field.base = field.type_text.substr(0, bracket);
    if (bracket != std::string::npos) {
      const std::string suffix = field.type_text.substr(bracket);
      if (suffix.size() < 2 || suffix.back() != ']') {
        return Status(StatusCode::kInvalidRecord,
                      "field '" + field.name + "': bad array type '" + field.type_text + "'");
      }
      const std::string digits = suffix.substr(1, suffix.size() - 2);
      if (digits.empty()) {
        field.array = ArrayKind::kVariable;
      } else {
        if (digits.size() > 10 || digits.find_first_not_of("0123456789") != std::string::npos ||
            std::stoull(digits) > UINT32_MAX) {
          return Status(StatusCode::kInvalidRecord,
                        "field '" + field.name + "': bad array length in '" + field.type_text + "'");
        }
        field.array = ArrayKind::kFixed;
        field.length = static_cast<uint32_t>(std::stoull(digits));
      }
    }
    if (!isTypeName(field.base)) {
      return Status(StatusCode::kInvalidRecord, "field '" + field.name + "': '" + field.base + "' is not a type name");
    }
    def->fields.push_back(std::move(field));
    return Status::ok();
  }

  // As genmsg: a string constant's value is the rest of the line after '=' ('#' included), trimmed; other values
  // are the comment-stripped text after '=', trimmed.
  static Status parseConstant(const std::string& line, const std::string& code, TypeDef* def) {
    const std::vector<std::string> tokens = splitWhitespace(code.substr(0, code.find('=')));
    if (tokens.empty()) return Status(StatusCode::kInvalidRecord, "constant without a type: '" + code + "'");
    ConstantDef c;
    c.type = tokens[0];
    const Builtin* b = findBuiltin(c.type);
    if (b == nullptr || b->prim == Prim::kTime || b->prim == Prim::kDuration) {
      return Status(StatusCode::kInvalidRecord, "'" + c.type + "' is not a constant type in '" + code + "'");
    }
    if (c.type == "string") {
      const size_t type_at = line.find(c.type);
      const size_t eq = line.find('=', type_at);
      c.name = trim(line.substr(type_at + c.type.size(), eq - type_at - c.type.size()));
      c.value_text = trim(line.substr(eq + 1));
    } else {
      const size_t eq = code.find('=');
      if (code.find('=', eq + 1) != std::string::npos) {
        return Status(StatusCode::kInvalidRecord, "invalid constant declaration '" + code + "'");
      }
      c.name = trim(code.substr(c.type.size(), eq - c.type.size()));
      c.value_text = trim(code.substr(eq + 1));
      if (c.value_text.empty()) return Status(StatusCode::kInvalidRecord, "constant '" + c.name + "' has no value");
    }
    if (!isIdentifier(c.name)) {
      return Status(StatusCode::kInvalidRecord, "'" + c.name + "' is not a valid constant name in '" + code + "'");
    }
    def->constants.push_back(std::move(c));
    return Status::ok();
  }

  Status resolveField(size_t type_index, size_t field_index) {
    const std::string package = types_[type_index].package;
    FieldDef& f = types_[type_index].fields[field_index];
    if (const Builtin* b = findBuiltin(f.base)) {
      f.prim = b->prim;
      f.prim_size = b->size;
      f.as_bytes = f.array != ArrayKind::kNone && (f.base == "uint8" || f.base == "char");
      return Status::ok();
    }
    f.prim = Prim::kMessage;
    std::string full;
    if (f.base == "Header") {
      full = kHeaderType;
    } else if (f.base.find('/') != std::string::npos) {
      full = f.base;
    } else {
      full = package.empty() ? f.base : package + "/" + f.base;
      if (index_.count(full) == 0) {
        // Not in the same package: the only section of that short name, if there is exactly one.
        std::string match;
        int matches = 0;
        for (const TypeDef& t : types_) {
          if (shortOf(t.full_name) == f.base) {
            match = t.full_name;
            ++matches;
          }
        }
        if (matches == 1) full = match;
      }
    }
    auto it = index_.find(full);
    if (it == index_.end() && full == kHeaderType) {
      // std_msgs/Header is frozen; writers that leave its section out still mean this one.
      TypeDef header;
      header.full_name = kHeaderType;
      header.package = "std_msgs";
      std::string text = kHeaderDefinition;
      size_t pos = 0;
      while (pos < text.size()) {
        const size_t nl = text.find('\n', pos);
        Status st = parseLine(text.substr(pos, nl - pos), &header);
        if (!st) return st;
        pos = nl + 1;
      }
      index_[kHeaderType] = types_.size();
      types_.push_back(std::move(header));  // its fields are resolved when parse() reaches it
      it = index_.find(full);
    }
    FieldDef& field = types_[type_index].fields[field_index];  // types_ may have grown
    if (it == index_.end()) {
      return Status(StatusCode::kInvalidRecord, types_[type_index].full_name + ": field '" + field.name + "': type '" +
                                                    full + "' is not defined in the definition text");
    }
    field.msg_type = full;
    field.msg_index = it->second;
    return Status::ok();
  }

  /// md5 and minimum size of type i (after those of the types it uses); state 1 = in progress (a cycle).
  Status finish(size_t i, std::vector<int>* state, int depth) {
    if ((*state)[i] == 2) return Status::ok();
    if ((*state)[i] == 1) {
      return Status(StatusCode::kInvalidRecord, "type " + types_[i].full_name +
                                                    " contains itself (recursive types "
                                                    "cannot be serialised)");
    }
    if (depth > kMaxNesting) {
      return Status(StatusCode::kInvalidRecord, "types nest deeper than " + std::to_string(kMaxNesting));
    }
    (*state)[i] = 1;
    std::string text, aliased;
    for (const ConstantDef& c : types_[i].constants) {
      text += c.type + " " + c.name + "=" + c.value_text + "\n";
      aliased += unaliased(c.type) + " " + c.name + "=" + c.value_text + "\n";
    }
    uint64_t min_size = 0;
    for (size_t f = 0; f < types_[i].fields.size(); ++f) {
      const FieldDef& field = types_[i].fields[f];
      uint64_t element = field.prim_size;
      if (field.prim == Prim::kMessage) {
        Status st = finish(field.msg_index, state, depth + 1);
        if (!st) return st;
        text += types_[field.msg_index].md5 + " " + field.name + "\n";
        aliased += types_[field.msg_index].md5_aliased + " " + field.name + "\n";
        element = types_[field.msg_index].min_size;
      } else {
        text += field.type_text + " " + field.name + "\n";
        aliased += unaliased(field.type_text) + " " + field.name + "\n";
      }
      switch (field.array) {
        case ArrayKind::kNone:
          min_size = satAdd(min_size, element);
          break;
        case ArrayKind::kFixed:
          min_size = satAdd(min_size, satMul(element, field.length));
          break;
        case ArrayKind::kVariable:
          min_size = satAdd(min_size, 4);
          break;
      }
    }
    if (!text.empty()) text.pop_back();  // no trailing newline
    if (!aliased.empty()) aliased.pop_back();
    types_[i].md5 = md5Hex(text);
    types_[i].md5_aliased = aliased == text ? types_[i].md5 : md5Hex(aliased);
    types_[i].min_size = min_size;
    (*state)[i] = 2;
    return Status::ok();
  }

  std::vector<TypeDef> types_;
  std::map<std::string, size_t> index_;
};

// ---------------------------------------------------------------------------------------------------------------
// Wire format

struct DecodeError {
  size_t offset = 0;
  std::string what;
  std::vector<std::string> path;  // innermost first
};

class WireReader {
 public:
  WireReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  size_t pos() const { return pos_; }
  size_t left() const { return size_ - pos_; }

  bool need(size_t n, const char* what, DecodeError* err) const {
    if (left() >= n) return true;
    err->offset = pos_;
    err->what = std::string(what) + " needs " + std::to_string(n) + " bytes, " + std::to_string(left()) + " left";
    return false;
  }
  uint64_t readUnsigned(size_t n) {  // caller checked need(n)
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= uint64_t{data_[pos_ + i]} << (8 * i);
    pos_ += n;
    return v;
  }
  const uint8_t* take(size_t n) {
    const uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

template <typename T>
T asSigned(uint64_t v) {
  return static_cast<T>(v);  // two's complement narrowing (well defined since C++20, and what g++ does)
}

const char* primName(Prim prim) {
  switch (prim) {
    case Prim::kBool:
      return "bool";
    case Prim::kInt8:
      return "int8";
    case Prim::kUint8:
      return "uint8";
    case Prim::kInt16:
      return "int16";
    case Prim::kUint16:
      return "uint16";
    case Prim::kInt32:
      return "int32";
    case Prim::kUint32:
      return "uint32";
    case Prim::kInt64:
      return "int64";
    case Prim::kUint64:
      return "uint64";
    case Prim::kFloat32:
      return "float32";
    case Prim::kFloat64:
      return "float64";
    case Prim::kString:
      return "string length";
    case Prim::kTime:
      return "time";
    case Prim::kDuration:
      return "duration";
    case Prim::kMessage:
      break;
  }
  return "message";
}

bool readPrimitive(Prim prim, size_t size, WireReader* r, Value* out, DecodeError* err) {
  if (!r->need(size, primName(prim), err)) return false;
  switch (prim) {
    case Prim::kBool:
      *out = Value::boolean(r->readUnsigned(1) != 0);
      return true;
    case Prim::kInt8:
      *out = Value::int64(asSigned<int8_t>(r->readUnsigned(1)));
      return true;
    case Prim::kUint8:
      *out = Value::uint64(r->readUnsigned(1));
      return true;
    case Prim::kInt16:
      *out = Value::int64(asSigned<int16_t>(r->readUnsigned(2)));
      return true;
    case Prim::kUint16:
      *out = Value::uint64(r->readUnsigned(2));
      return true;
    case Prim::kInt32:
      *out = Value::int64(asSigned<int32_t>(r->readUnsigned(4)));
      return true;
    case Prim::kUint32:
      *out = Value::uint64(r->readUnsigned(4));
      return true;
    case Prim::kInt64:
      *out = Value::int64(asSigned<int64_t>(r->readUnsigned(8)));
      return true;
    case Prim::kUint64:
      *out = Value::uint64(r->readUnsigned(8));
      return true;
    case Prim::kFloat32: {
      const auto bits = static_cast<uint32_t>(r->readUnsigned(4));
      float f = 0;
      std::memcpy(&f, &bits, sizeof(f));
      *out = Value::real(f);
      return true;
    }
    case Prim::kFloat64: {
      const uint64_t bits = r->readUnsigned(8);
      double d = 0;
      std::memcpy(&d, &bits, sizeof(d));
      *out = Value::real(d);
      return true;
    }
    case Prim::kString: {
      const size_t at = r->pos();
      const uint64_t n = r->readUnsigned(4);
      if (n > r->left()) {
        err->offset = at;
        err->what = "string length " + std::to_string(n) + " exceeds the " + std::to_string(r->left()) + " bytes left";
        return false;
      }
      const uint8_t* p = r->take(static_cast<size_t>(n));
      *out = Value::string(std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(n)));
      return true;
    }
    case Prim::kTime: {
      const uint64_t secs = r->readUnsigned(4);
      const uint64_t nsecs = r->readUnsigned(4);
      *out = Value::object();
      out->add("secs", Value::uint64(secs));
      out->add("nsecs", Value::uint64(nsecs));
      return true;
    }
    case Prim::kDuration: {
      const int32_t secs = asSigned<int32_t>(r->readUnsigned(4));
      const int32_t nsecs = asSigned<int32_t>(r->readUnsigned(4));
      *out = Value::object();
      out->add("secs", Value::int64(secs));
      out->add("nsecs", Value::int64(nsecs));
      return true;
    }
    case Prim::kMessage:
      break;
  }
  err->offset = r->pos();
  err->what = "internal: not a primitive";
  return false;
}

class Ros1Wire {
 public:
  explicit Ros1Wire(const Definitions* defs) : defs_(defs) {}

  bool readMessage(size_t type_index, WireReader* r, Value* out, DecodeError* err) const {
    const TypeDef& t = defs_->type(type_index);
    *out = Value::object();
    Value::Object& object = *out->mutableObject();
    object.reserve(t.fields.size());
    for (const FieldDef& f : t.fields) {
      object.emplace_back(f.name, Value());
      if (!readField(f, r, &object.back().second, err)) {
        err->path.push_back(f.name);
        return false;
      }
    }
    return true;
  }

 private:
  bool readOne(const FieldDef& f, WireReader* r, Value* out, DecodeError* err) const {
    if (f.prim == Prim::kMessage) return readMessage(f.msg_index, r, out, err);
    return readPrimitive(f.prim, f.prim_size, r, out, err);
  }

  bool readField(const FieldDef& f, WireReader* r, Value* out, DecodeError* err) const {
    if (f.array == ArrayKind::kNone) return readOne(f, r, out, err);
    uint64_t count = f.length;
    const size_t count_at = r->pos();
    if (f.array == ArrayKind::kVariable) {
      if (!r->need(4, "array length", err)) return false;
      count = r->readUnsigned(4);
    }
    // Bound the element count by the bytes left before allocating anything.
    const uint64_t element = f.prim == Prim::kMessage ? defs_->type(f.msg_index).min_size : f.prim_size;
    if (element == 0 ? count > kMaxZeroSizeElements : count > r->left() / element) {
      err->offset = count_at;
      err->what = "array of " + std::to_string(count) + " elements (at least " + std::to_string(element) +
                  " bytes each) exceeds the " + std::to_string(r->left()) + " bytes left";
      return false;
    }
    if (f.as_bytes) {
      const uint8_t* p = r->take(static_cast<size_t>(count));
      *out = Value::bytes(ByteArray(p, p + count));
      return true;
    }
    *out = Value::array();
    Value::Array& array = *out->mutableArray();
    array.resize(static_cast<size_t>(count));
    for (size_t i = 0; i < array.size(); ++i) {
      if (!readOne(f, r, &array[i], err)) {
        err->path.push_back("[" + std::to_string(i) + "]");
        return false;
      }
    }
    return true;
  }

  const Definitions* defs_;
};

std::string renderPath(const std::vector<std::string>& innermost_first) {
  std::string out;
  for (auto it = innermost_first.rbegin(); it != innermost_first.rend(); ++it) {
    if (!out.empty() && (*it)[0] != '[') out += '.';
    out += *it;
  }
  return out;
}

}  // namespace

struct Ros1Decoder::Impl {
  std::string topic;
  std::string type_name;
  Definitions defs;
};

Ros1Decoder::Ros1Decoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Ros1Decoder::~Ros1Decoder() = default;

Status Ros1Decoder::create(const std::string& topic, const std::string& type_name, const std::string& definition,
                           std::unique_ptr<Ros1Decoder>* out) {
  try {
    auto impl = std::make_unique<Impl>();
    impl->topic = topic;
    impl->type_name = type_name;
    Status s = impl->defs.parse(type_name, definition);
    if (!s) return Status(s.code, "topic '" + topic + "': ros1msg schema " + s.message);
    out->reset(new Ros1Decoder(std::move(impl)));
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord,
                  "topic '" + topic + "': ros1msg schema " + type_name + ": parsing failed: " + e.what());
  }
}

Status Ros1Decoder::decode(const uint8_t* data, size_t size, Value* out) const {
  try {
    WireReader reader(data, size);
    DecodeError err;
    const std::string prefix = "topic '" + impl_->topic + "': " + impl_->type_name + " (ros1): ";
    if (!Ros1Wire(&impl_->defs).readMessage(0, &reader, out, &err)) {
      return Status(StatusCode::kInvalidRecord, prefix + "field '" + renderPath(err.path) + "' at offset " +
                                                    std::to_string(err.offset) + " of " + std::to_string(size) + ": " +
                                                    err.what);
    }
    if (reader.left() != 0) {
      return Status(StatusCode::kInvalidRecord, prefix + std::to_string(reader.left()) +
                                                    " bytes left over after the message at offset " +
                                                    std::to_string(reader.pos()) + " of " + std::to_string(size) +
                                                    " (the definition does not match the data)");
    }
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord,
                  "topic '" + impl_->topic + "': " + impl_->type_name + " (ros1): decoding failed: " + e.what());
  }
}

const std::string& Ros1Decoder::typeName() const { return impl_->type_name; }
const std::string& Ros1Decoder::md5() const { return impl_->defs.main().md5; }

bool Ros1Decoder::matchesMd5(const std::string& md5sum) const {
  if (md5sum == "*") return true;
  std::string lower = md5sum;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return lower == impl_->defs.main().md5 || lower == impl_->defs.main().md5_aliased;
}

Status ros1Md5(const std::string& type_name, const std::string& definition_text, std::string* md5) {
  try {
    Definitions defs;
    Status s = defs.parse(type_name, definition_text);
    if (!s) return s;
    *md5 = defs.main().md5;
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, type_name + ": parsing failed: " + e.what());
  }
}

}  // namespace mcap
}  // namespace uni_nav
