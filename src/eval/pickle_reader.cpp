#include "uni_nav/eval/pickle_reader.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace uni_nav {
namespace eval {

namespace {

using Kind = PyValue::Kind;

struct ParseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

PyValuePtr make(Kind k) {
  auto v = std::make_shared<PyValue>();
  v->kind = k;
  return v;
}
PyValuePtr makeInt(int64_t i) {
  auto v = make(Kind::kInt);
  v->integer = i;
  return v;
}
PyValuePtr makeText(Kind k, std::string s) {
  auto v = make(k);
  v->text = std::move(s);
  return v;
}

// UTF-8 -> code points -> one byte each (how protocol 2 stores bytes: _codecs.encode(str, 'latin1')).
std::string utf8ToLatin1(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    uint32_t cp = 0;
    int n = 0;
    if (c < 0x80) cp = c, n = 1;
    else if ((c & 0xE0) == 0xC0) cp = c & 0x1F, n = 2;
    else if ((c & 0xF0) == 0xE0) cp = c & 0x0F, n = 3;
    else if ((c & 0xF8) == 0xF0) cp = c & 0x07, n = 4;
    else throw ParseError("invalid UTF-8 in a latin1-encoded bytes object");
    if (i + n > s.size()) throw ParseError("truncated UTF-8 in a latin1-encoded bytes object");
    for (int k = 1; k < n; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + k]) & 0x3F);
    if (cp > 0xFF) throw ParseError("a latin1-encoded bytes object holds a character above U+00FF");
    out.push_back(static_cast<char>(cp));
    i += n;
  }
  return out;
}

struct DtypeInfo {
  char kind = 'f';  // f, i, u, b
  int size = 8;
  bool big_endian = false;
};

DtypeInfo parseDtype(const std::string& code) {
  // "<f8", "|b1", "f8", "float64", "int32", ...
  DtypeInfo d;
  std::string c = code;
  if (!c.empty() && (c[0] == '<' || c[0] == '>' || c[0] == '|' || c[0] == '=')) {
    d.big_endian = c[0] == '>';
    c = c.substr(1);
  }
  static const std::map<std::string, std::pair<char, int>> names = {
      {"float64", {'f', 8}}, {"float32", {'f', 4}}, {"float16", {'f', 2}}, {"int64", {'i', 8}}, {"int32", {'i', 4}},
      {"int16", {'i', 2}},   {"int8", {'i', 1}},    {"uint64", {'u', 8}},  {"uint32", {'u', 4}}, {"uint16", {'u', 2}},
      {"uint8", {'u', 1}},   {"bool", {'b', 1}},    {"?", {'b', 1}},       {"d", {'f', 8}},      {"f", {'f', 4}}};
  auto it = names.find(c);
  if (it != names.end()) {
    d.kind = it->second.first;
    d.size = it->second.second;
    return d;
  }
  if (c.size() >= 2 && std::string("fiub").find(c[0]) != std::string::npos) {
    d.kind = c[0];
    d.size = std::atoi(c.c_str() + 1);
    const bool ok = (d.kind == 'f' && (d.size == 2 || d.size == 4 || d.size == 8)) ||
                    ((d.kind == 'i' || d.kind == 'u') && (d.size == 1 || d.size == 2 || d.size == 4 || d.size == 8)) ||
                    (d.kind == 'b' && d.size == 1);
    if (ok) return d;
  }
  throw ParseError("unsupported numpy dtype '" + code + "' (float, integer and bool arrays only)");
}

double halfToDouble(uint16_t h) {
  const int e = (h >> 10) & 0x1F, m = h & 0x3FF;
  const double s = (h & 0x8000) ? -1.0 : 1.0;
  if (e == 0) return s * std::ldexp(m, -24);
  if (e == 31) return m ? std::nan("") : s * INFINITY;
  return s * std::ldexp(1024 + m, e - 25);
}

std::vector<double> convertData(const std::string& raw, const DtypeInfo& d, size_t count) {
  if (raw.size() != count * static_cast<size_t>(d.size))
    throw ParseError("array data has " + std::to_string(raw.size()) + " bytes, expected " +
                     std::to_string(count * d.size));
  std::vector<double> out(count);
  for (size_t i = 0; i < count; ++i) {
    unsigned char b[8];
    std::memcpy(b, raw.data() + i * d.size, d.size);
    if (d.big_endian)
      for (int k = 0; k < d.size / 2; ++k) std::swap(b[k], b[d.size - 1 - k]);
    uint64_t u = 0;
    for (int k = d.size - 1; k >= 0; --k) u = (u << 8) | b[k];
    switch (d.kind) {
      case 'f':
        if (d.size == 8) {
          double v;
          std::memcpy(&v, &u, 8);
          out[i] = v;
        } else if (d.size == 4) {
          const uint32_t u32 = static_cast<uint32_t>(u);
          float v;
          std::memcpy(&v, &u32, 4);
          out[i] = v;
        } else {
          out[i] = halfToDouble(static_cast<uint16_t>(u));
        }
        break;
      case 'i': {
        const int shift = 64 - 8 * d.size;
        out[i] = static_cast<double>(static_cast<int64_t>(u << shift) >> shift);
        break;
      }
      case 'u':
        out[i] = static_cast<double>(u);
        break;
      default:
        out[i] = u ? 1.0 : 0.0;
    }
  }
  return out;
}

// Fortran (column-major) data -> C order.
std::vector<double> fortranToC(const std::vector<double>& f, const std::vector<int64_t>& shape) {
  const size_t n = f.size(), nd = shape.size();
  std::vector<double> c(n);
  std::vector<int64_t> idx(nd, 0);
  for (size_t ci = 0; ci < n; ++ci) {
    size_t fi = 0, stride = 1;
    for (size_t d = 0; d < nd; ++d) {
      fi += static_cast<size_t>(idx[d]) * stride;
      stride *= static_cast<size_t>(shape[d]);
    }
    c[ci] = f[fi];
    for (size_t d = nd; d-- > 0;) {
      if (++idx[d] < shape[d]) break;
      idx[d] = 0;
    }
  }
  return c;
}

std::vector<int64_t> shapeOf(const PyValue& v) {
  std::vector<int64_t> s;
  if (v.kind == Kind::kInt) return {v.integer};
  if (v.kind != Kind::kTuple && v.kind != Kind::kList) throw ParseError("array shape is a " + v.describe());
  for (const auto& it : v.items) {
    if (it->kind != Kind::kInt || it->integer < 0) throw ParseError("array shape holds a non-integer");
    s.push_back(it->integer);
  }
  return s;
}

size_t countOf(const std::vector<int64_t>& shape) {
  size_t n = 1;
  for (int64_t d : shape) {
    if (d > (int64_t{1} << 40)) throw ParseError("array shape too large");
    n *= static_cast<size_t>(d);
  }
  return n;
}

std::string dtypeCode(const PyValue& dt) {
  if (dt.kind == Kind::kObject && dt.object_type == "dtype") return dt.text;
  if (dt.kind == Kind::kString) return dt.text;
  throw ParseError("expected a numpy dtype, got a " + dt.describe());
}

class Parser {
 public:
  explicit Parser(const std::string& b) : b_(b) {}

  PyValuePtr run() {
    while (true) {
      if (pos_ >= b_.size()) throw ParseError("truncated: the pickle ends without STOP");
      op_at_ = pos_;
      const unsigned char op = static_cast<unsigned char>(b_[pos_++]);
      switch (op) {
        case 0x80: read(1); break;  // PROTO
        case 0x95: read(8); break;  // FRAME
        case '.': {                 // STOP
          if (stack_.empty()) throw ParseError("STOP with an empty stack");
          return stack_.back();
        }
        case '(': marks_.push_back(stack_.size()); break;
        case '}': push(make(Kind::kDict)); break;
        case ']': push(make(Kind::kList)); break;
        case ')': push(make(Kind::kTuple)); break;
        case 0x8f: push(make(Kind::kList)); break;  // EMPTY_SET (as a list)
        case 't': push(tupleOf(popMark())); break;
        case 'l': {
          auto v = make(Kind::kList);
          v->items = popMark();
          push(v);
          break;
        }
        case 'd': {
          auto v = make(Kind::kDict);
          auto items = popMark();
          if (items.size() % 2) throw ParseError("DICT with an odd number of items");
          for (size_t i = 0; i < items.size(); i += 2) v->entries.emplace_back(items[i], items[i + 1]);
          push(v);
          break;
        }
        case 0x91: {  // FROZENSET
          auto v = make(Kind::kList);
          v->items = popMark();
          push(v);
          break;
        }
        case 0x85: { auto a = pop(); push(tupleOf({a})); break; }
        case 0x86: { auto b = pop(); auto a = pop(); push(tupleOf({a, b})); break; }
        case 0x87: { auto c = pop(); auto b = pop(); auto a = pop(); push(tupleOf({a, b, c})); break; }
        case 'a': {
          auto x = pop();
          top(Kind::kList)->items.push_back(x);
          break;
        }
        case 'e':
        case 0x90: {  // APPENDS, ADDITEMS
          auto xs = popMark();
          auto& l = top(Kind::kList)->items;
          l.insert(l.end(), xs.begin(), xs.end());
          break;
        }
        case 's': {
          auto v = pop();
          auto k = pop();
          top(Kind::kDict)->entries.emplace_back(k, v);
          break;
        }
        case 'u': {
          auto xs = popMark();
          if (xs.size() % 2) throw ParseError("SETITEMS with an odd number of items");
          auto d = top(Kind::kDict);
          for (size_t i = 0; i < xs.size(); i += 2) d->entries.emplace_back(xs[i], xs[i + 1]);
          break;
        }
        case 'J': push(makeInt(static_cast<int32_t>(le(4)))); break;
        case 'K': push(makeInt(static_cast<int64_t>(le(1)))); break;
        case 'M': push(makeInt(static_cast<int64_t>(le(2)))); break;
        case 0x8a: push(longOf(static_cast<size_t>(le(1)))); break;
        case 0x8b: push(longOf(static_cast<size_t>(le(4)))); break;
        case 'G': {
          const std::string s = read(8);
          uint64_t u = 0;
          for (int k = 0; k < 8; ++k) u = (u << 8) | static_cast<unsigned char>(s[k]);
          double d;
          std::memcpy(&d, &u, 8);
          auto v = make(Kind::kFloat);
          v->number = d;
          push(v);
          break;
        }
        case 'N': push(make(Kind::kNone)); break;
        case 0x88:
        case 0x89: {
          auto v = make(Kind::kBool);
          v->boolean = op == 0x88;
          push(v);
          break;
        }
        case 0x8c: push(makeText(Kind::kString, read(le(1)))); break;
        case 'X': push(makeText(Kind::kString, read(le(4)))); break;
        case 0x8d: push(makeText(Kind::kString, read(le(8)))); break;
        case 'C': push(makeText(Kind::kBytes, read(le(1)))); break;
        case 'B': push(makeText(Kind::kBytes, read(le(4)))); break;
        case 0x8e: push(makeText(Kind::kBytes, read(le(8)))); break;
        case 0x96: push(makeText(Kind::kBytes, read(le(8)))); break;  // BYTEARRAY8
        case 'U': push(makeText(Kind::kBytes, read(le(1)))); break;   // SHORT_BINSTRING (Python 2 str)
        case 'T': push(makeText(Kind::kBytes, read(le(4)))); break;   // BINSTRING
        case 'c': {
          const std::string module = line(), name = line();
          push(makeText(Kind::kGlobal, module + "." + name));
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          auto name = pop();
          auto module = pop();
          if (module->kind != Kind::kString || name->kind != Kind::kString)
            throw ParseError("STACK_GLOBAL without two strings");
          push(makeText(Kind::kGlobal, module->text + "." + name->text));
          break;
        }
        case 'R': {
          auto args = pop();
          auto fn = pop();
          push(reduce(*fn, *args));
          break;
        }
        case 0x81: {  // NEWOBJ
          auto args = pop();
          auto cls = pop();
          push(reduce(*cls, *args));
          break;
        }
        case 'b': {
          auto state = pop();
          build(top(), *state);
          break;
        }
        case 'q': memo_[le(1)] = top(); break;
        case 'r': memo_[le(4)] = top(); break;
        case 0x94: memo_[memo_.size()] = top(); break;  // MEMOIZE
        case 'h': push(get(le(1))); break;
        case 'j': push(get(le(4))); break;
        case '0': pop(); break;  // POP
        case '2': push(top()); break;  // DUP
        case '1': popMark(); break;  // POP_MARK
        default: {
          char hex[8];
          std::snprintf(hex, sizeof hex, "0x%02x", op);
          throw ParseError(std::string("unsupported pickle opcode ") + hex +
                           (op == 0x97 || op == 0x98 ? " (out-of-band buffer)" : " (text protocol 0?)"));
        }
      }
    }
  }

  size_t opcodeOffset() const { return op_at_; }

 private:
  std::string read(uint64_t n) {
    if (n > b_.size() - pos_) throw ParseError("truncated: " + std::to_string(n) + " bytes needed");
    std::string s = b_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  uint64_t le(int n) {
    const std::string s = read(n);
    uint64_t u = 0;
    for (int k = n - 1; k >= 0; --k) u = (u << 8) | static_cast<unsigned char>(s[k]);
    return u;
  }
  std::string line() {
    const size_t e = b_.find('\n', pos_);
    if (e == std::string::npos) throw ParseError("truncated GLOBAL");
    std::string s = b_.substr(pos_, e - pos_);
    pos_ = e + 1;
    return s;
  }
  void push(PyValuePtr v) { stack_.push_back(std::move(v)); }
  PyValuePtr pop() {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) throw ParseError("stack underflow");
    auto v = stack_.back();
    stack_.pop_back();
    return v;
  }
  PyValuePtr top() {
    if (stack_.empty()) throw ParseError("stack underflow");
    return stack_.back();
  }
  PyValuePtr top(Kind k) {
    auto v = top();
    if (v->kind != k) throw ParseError("expected a " + std::string(k == Kind::kList ? "list" : "dict") +
                                       " on the stack, found a " + v->describe());
    return v;
  }
  std::vector<PyValuePtr> popMark() {
    if (marks_.empty()) throw ParseError("no MARK");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<PyValuePtr> xs(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return xs;
  }
  PyValuePtr get(uint64_t i) {
    auto it = memo_.find(i);
    if (it == memo_.end()) throw ParseError("memo key " + std::to_string(i) + " not defined");
    return it->second;
  }
  static PyValuePtr tupleOf(std::vector<PyValuePtr> xs) {
    auto v = make(Kind::kTuple);
    v->items = std::move(xs);
    return v;
  }
  PyValuePtr longOf(size_t n) {
    if (n > 8) throw ParseError("integer wider than 64 bits");
    if (n == 0) return makeInt(0);
    const std::string s = read(n);
    uint64_t u = 0;
    for (size_t k = n; k-- > 0;) u = (u << 8) | static_cast<unsigned char>(s[k]);
    const int shift = static_cast<int>(64 - 8 * n);
    return makeInt(shift ? static_cast<int64_t>(u << shift) >> shift : static_cast<int64_t>(u));
  }

  static bool is(const std::string& g, const char* name) {
    // numpy.core.X and numpy._core.X (numpy 2)
    const std::string n(name);
    if (g == n) return true;
    if (n.rfind("numpy.core.", 0) == 0) return g == "numpy._core." + n.substr(11);
    return false;
  }

  PyValuePtr reduce(const PyValue& fn, const PyValue& args) {
    if (fn.kind != Kind::kGlobal) throw ParseError("REDUCE of a " + fn.describe() + ", not of a global");
    if (args.kind != Kind::kTuple) throw ParseError("REDUCE arguments are not a tuple");
    const std::string& g = fn.text;
    const auto& a = args.items;
    if (is(g, "numpy.core.multiarray._reconstruct")) {
      auto v = make(Kind::kObject);
      v->object_type = "ndarray";
      return v;
    }
    if (g == "numpy.dtype") {
      if (a.empty() || a[0]->kind != Kind::kString) throw ParseError("numpy.dtype without a type code");
      auto v = make(Kind::kObject);
      v->object_type = "dtype";
      v->text = a[0]->text;
      return v;
    }
    if (is(g, "numpy.core.numeric._frombuffer")) {
      if (a.size() < 3 || a[0]->kind != Kind::kBytes) throw ParseError("_frombuffer with unexpected arguments");
      const std::string code = dtypeCode(*a[1]);
      auto v = make(Kind::kArray);
      v->dtype = code;
      v->shape = shapeOf(*a[2]);
      const bool fortran = a.size() > 3 && a[3]->kind == Kind::kString && a[3]->text == "F";
      v->data = convertData(a[0]->text, parseDtype(code), countOf(v->shape));
      if (fortran) v->data = fortranToC(v->data, v->shape);
      return v;
    }
    if (is(g, "numpy.core.multiarray.scalar")) {
      if (a.size() < 2 || a[1]->kind != Kind::kBytes) throw ParseError("numpy scalar with unexpected arguments");
      const std::vector<double> d = convertData(a[1]->text, parseDtype(dtypeCode(*a[0])), 1);
      auto v = make(Kind::kFloat);
      v->number = d[0];
      return v;
    }
    if (g == "_codecs.encode") {
      if (a.empty() || a[0]->kind != Kind::kString) throw ParseError("_codecs.encode without a string");
      const std::string enc = a.size() > 1 && a[1]->kind == Kind::kString ? a[1]->text : "utf-8";
      return makeText(Kind::kBytes, enc == "latin1" || enc == "latin-1" ? utf8ToLatin1(a[0]->text) : a[0]->text);
    }
    if (g == "collections.OrderedDict" || g == "builtins.dict") {
      auto v = make(Kind::kDict);
      if (!a.empty() && (a[0]->kind == Kind::kList || a[0]->kind == Kind::kTuple))
        for (const auto& kv : a[0]->items)
          if (kv->items.size() == 2) v->entries.emplace_back(kv->items[0], kv->items[1]);
      return v;
    }
    if (g == "builtins.list" || g == "builtins.tuple") {
      auto v = make(g == "builtins.list" ? Kind::kList : Kind::kTuple);
      if (!a.empty()) v->items = a[0]->items;
      return v;
    }
    if (g == "builtins.float" && !a.empty()) {
      auto v = make(Kind::kFloat);
      v->number = a[0]->asDouble();
      return v;
    }
    throw ParseError("the pickle calls " + g + ", which this reader does not allow (numpy arrays, numbers, "
                     "strings and containers only)");
  }

  void build(const PyValuePtr& obj, const PyValue& state) {
    if (obj->kind == Kind::kObject && obj->object_type == "dtype") {
      // (version, byteorder, subdescr, names, fields, elsize, alignment, flags)
      if (state.kind == Kind::kTuple && state.items.size() >= 2 && state.items[1]->kind == Kind::kString) {
        const std::string& bo = state.items[1]->text;
        std::string code = obj->text;
        if (!code.empty() && std::string("<>|=").find(code[0]) == std::string::npos)
          obj->text = (bo == ">" ? ">" : bo == "|" ? "|" : "<") + code;
      }
      return;
    }
    if (obj->kind == Kind::kObject && obj->object_type == "ndarray") {
      // (version, shape, dtype, is_fortran, data)
      if (state.kind != Kind::kTuple || state.items.size() < 5) throw ParseError("ndarray state is not a 5-tuple");
      const auto& s = state.items;
      const std::string code = dtypeCode(*s[2]);
      const bool fortran = s[3]->kind == Kind::kBool ? s[3]->boolean : s[3]->kind == Kind::kInt && s[3]->integer;
      std::string raw;
      if (s[4]->kind == Kind::kBytes) raw = s[4]->text;
      else if (s[4]->kind == Kind::kString) raw = utf8ToLatin1(s[4]->text);
      else throw ParseError("ndarray data is a " + s[4]->describe() + " (object arrays are not supported)");
      obj->kind = Kind::kArray;
      obj->dtype = code;
      obj->shape = shapeOf(*s[1]);
      obj->data = convertData(raw, parseDtype(code), countOf(obj->shape));
      if (fortran) obj->data = fortranToC(obj->data, obj->shape);
      obj->object_type.clear();
      return;
    }
    if (obj->kind == Kind::kDict && state.kind == Kind::kDict) {
      obj->entries.insert(obj->entries.end(), state.entries.begin(), state.entries.end());
      return;
    }
    throw ParseError("BUILD on a " + obj->describe());
  }

  const std::string& b_;
  size_t pos_ = 0;
  size_t op_at_ = 0;
  std::vector<PyValuePtr> stack_;
  std::vector<size_t> marks_;
  std::map<uint64_t, PyValuePtr> memo_;
};

void flatten(const PyValue& v, size_t depth, std::vector<int64_t>* shape, std::vector<double>* out) {
  if (v.is_number()) {
    if (depth != shape->size()) throw ParseError("ragged nested list");
    out->push_back(v.asDouble());
    return;
  }
  if (v.kind == Kind::kArray) {
    if (depth + v.shape.size() != shape->size()) throw ParseError("ragged nested list of arrays");
    out->insert(out->end(), v.data.begin(), v.data.end());
    return;
  }
  if (v.kind != Kind::kList && v.kind != Kind::kTuple) throw ParseError("a " + v.describe() + " is not numeric");
  if (depth >= shape->size()) throw ParseError("ragged nested list");
  if (static_cast<int64_t>(v.items.size()) != (*shape)[depth]) throw ParseError("ragged nested list");
  for (const auto& it : v.items) flatten(*it, depth + 1, shape, out);
}

}  // namespace

double PyValue::asDouble() const {
  switch (kind) {
    case Kind::kInt: return static_cast<double>(integer);
    case Kind::kFloat: return number;
    case Kind::kBool: return boolean ? 1.0 : 0.0;
    default: throw std::invalid_argument("not a number: " + describe());
  }
}

const PyValue* PyValue::find(const std::string& key) const {
  if (kind != Kind::kDict) return nullptr;
  for (const auto& kv : entries)
    if (kv.first && (kv.first->kind == Kind::kString || kv.first->kind == Kind::kBytes) && kv.first->text == key)
      return kv.second.get();
  return nullptr;
}

std::string PyValue::describe() const {
  switch (kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "bool";
    case Kind::kInt: return "int";
    case Kind::kFloat: return "float";
    case Kind::kString: return "str";
    case Kind::kBytes: return "bytes";
    case Kind::kList: return "list";
    case Kind::kTuple: return "tuple";
    case Kind::kDict: return "dict";
    case Kind::kArray: {
      std::ostringstream s;
      s << "ndarray " << dtype << " (";
      for (size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
      s << ")";
      return s.str();
    }
    case Kind::kGlobal: return "global " + text;
    case Kind::kObject: return object_type;
  }
  return "?";
}

bool readPickle(const std::string& bytes, PyValuePtr* out, std::string* error) {
  Parser p(bytes);
  try {
    *out = p.run();
    return true;
  } catch (const std::exception& e) {
    if (error) *error = "offset " + std::to_string(p.opcodeOffset()) + ": " + e.what();
    return false;
  }
}

bool readPickleFile(const std::string& path, PyValuePtr* out, std::string* error) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    if (error) *error = path + ": cannot open";
    return false;
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  std::string e;
  if (!readPickle(ss.str(), out, &e)) {
    if (error) *error = path + ": not a readable pickle: " + e;
    return false;
  }
  return true;
}

bool numericArray(const PyValue& value, std::vector<double>* data, std::vector<int64_t>* shape, std::string* error) {
  data->clear();
  shape->clear();
  try {
    if (value.kind == Kind::kArray) {
      *data = value.data;
      *shape = value.shape;
      return true;
    }
    // shape from the first elements
    const PyValue* v = &value;
    while (v->kind == Kind::kList || v->kind == Kind::kTuple) {
      shape->push_back(static_cast<int64_t>(v->items.size()));
      if (v->items.empty()) break;
      v = v->items[0].get();
    }
    if (v->kind == Kind::kArray) shape->insert(shape->end(), v->shape.begin(), v->shape.end());
    flatten(value, 0, shape, data);
    return true;
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    return false;
  }
}

}  // namespace eval
}  // namespace uni_nav
