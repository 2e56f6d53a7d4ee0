// protobuf decoding: FileDescriptorSet -> DescriptorPool (repairing incomplete dependency lists), message bytes ->
// DynamicMessage -> Value through reflection.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/message.h>
#include <google/protobuf/stubs/logging.h>

#include <algorithm>
#include <climits>
#include <exception>
#include <map>
#include <set>
#include <unordered_map>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/wire.h"

namespace uni_nav {
namespace mcap {

namespace {

namespace pb = google::protobuf;

// ---------------------------------------------------------------------------------------------------------------
// Descriptor set -> pool

class CollectingErrors : public pb::DescriptorPool::ErrorCollector {
 public:
  void AddError(const std::string& filename, const std::string& element_name, const pb::Message* /*descriptor*/,
                ErrorLocation /*location*/, const std::string& message) override {
    if (errors_.size() < kMaxErrors) errors_.push_back(filename + ": " + element_name + ": " + message);
  }
  std::string joined() const {
    std::string out;
    for (const std::string& e : errors_) out += (out.empty() ? "" : "; ") + e;
    return out;
  }
  void clear() { errors_.clear(); }

 private:
  static constexpr size_t kMaxErrors = 8;
  std::vector<std::string> errors_;
};

/// The files of a descriptor set, indexed by file name and by the full names of the types they define.
class FileSet {
 public:
  /// Adds a file unless one of that name is present (the first wins). Returns its index.
  size_t add(pb::FileDescriptorProto file) {
    auto it = by_name_.find(file.name());
    if (it != by_name_.end()) return it->second;
    const size_t index = files_.size();
    by_name_[file.name()] = index;
    const std::string prefix = file.package().empty() ? std::string() : file.package() + ".";
    for (const auto& m : file.message_type()) indexMessage(m, prefix, index);
    for (const auto& e : file.enum_type()) types_.emplace(prefix + e.name(), index);
    files_.push_back(std::move(file));
    return index;
  }

  /// Adds libprotobuf's built-in copy of `name` (google/protobuf/*.proto) and its imports. False if not built in.
  bool addBuiltin(const std::string& name) {
    if (by_name_.count(name) != 0) return true;
    const pb::FileDescriptor* f = pb::DescriptorPool::generated_pool()->FindFileByName(name);
    if (f == nullptr) return false;
    // A set that defines these types in a file of another name (protobufjs: "google_protobuf.proto") keeps its own:
    // the built-in copy would clash with it ("already defined").
    for (int i = 0; i < f->message_type_count(); ++i) {
      if (types_.count(f->message_type(i)->full_name()) != 0) return false;
    }
    for (int i = 0; i < f->enum_type_count(); ++i) {
      if (types_.count(f->enum_type(i)->full_name()) != 0) return false;
    }
    pb::FileDescriptorProto proto;
    f->CopyTo(&proto);
    add(std::move(proto));
    for (int i = 0; i < f->dependency_count(); ++i) addBuiltin(f->dependency(i)->name());
    return true;
  }

  /// Index of the file defining the type `full_name` (no leading dot), or -1.
  long fileOfType(const std::string& full_name) const {
    auto it = types_.find(full_name);
    return it == types_.end() ? -1 : static_cast<long>(it->second);
  }
  long fileOfName(const std::string& name) const {
    auto it = by_name_.find(name);
    return it == by_name_.end() ? -1 : static_cast<long>(it->second);
  }

  /// Resolves a type reference as protobuf does: ".a.b.C" is absolute; "b.C" written in scope "pkg.Outer" is tried
  /// as "pkg.Outer.b.C", "pkg.b.C", "b.C". Returns the file index (-1 if no file of the set defines it) and the full
  /// name it resolved to (the name as written, without a leading dot, when unresolved).
  long resolve(const std::string& scope, const std::string& name, std::string* full) const {
    if (!name.empty() && name[0] == '.') {
      *full = name.substr(1);
      return fileOfType(*full);
    }
    std::string s = scope;
    while (true) {
      const std::string candidate = s.empty() ? name : s + "." + name;
      const long f = fileOfType(candidate);
      if (f >= 0) {
        *full = candidate;
        return f;
      }
      if (s.empty()) break;
      const size_t dot = s.rfind('.');
      s = dot == std::string::npos ? std::string() : s.substr(0, dot);
    }
    *full = name;
    return -1;
  }

  size_t size() const { return files_.size(); }
  pb::FileDescriptorProto& file(size_t i) { return files_[i]; }

 private:
  void indexMessage(const pb::DescriptorProto& m, const std::string& prefix, size_t index) {
    const std::string full = prefix + m.name();
    types_.emplace(full, index);
    for (const auto& n : m.nested_type()) indexMessage(n, full + ".", index);
    for (const auto& e : m.enum_type()) types_.emplace(full + "." + e.name(), index);
  }

  std::vector<pb::FileDescriptorProto> files_;
  std::map<std::string, size_t> by_name_;
  std::unordered_map<std::string, size_t> types_;
};

struct TypeRef {
  std::string scope;
  std::string name;
};

void collectRefs(const pb::FieldDescriptorProto& f, const std::string& scope, std::vector<TypeRef>* refs) {
  if (!f.type_name().empty()) refs->push_back({scope, f.type_name()});
  if (!f.extendee().empty()) refs->push_back({scope, f.extendee()});
}

void collectRefs(const pb::DescriptorProto& m, const std::string& scope, std::vector<TypeRef>* refs) {
  const std::string full = scope.empty() ? m.name() : scope + "." + m.name();
  for (const auto& f : m.field()) collectRefs(f, full, refs);
  for (const auto& f : m.extension()) collectRefs(f, full, refs);
  for (const auto& n : m.nested_type()) collectRefs(n, full, refs);
}

std::vector<TypeRef> typeRefs(const pb::FileDescriptorProto& file) {
  std::vector<TypeRef> refs;
  for (const auto& m : file.message_type()) collectRefs(m, file.package(), &refs);
  for (const auto& f : file.extension()) collectRefs(f, file.package(), &refs);
  for (const auto& s : file.service()) {
    for (const auto& method : s.method()) {
      refs.push_back({file.package(), method.input_type()});
      refs.push_back({file.package(), method.output_type()});
    }
  }
  return refs;
}

/// Makes every file's dependency list complete: listed imports that exist nowhere are dropped, built-in
/// google/protobuf imports are added to the set, and the files defining each referenced type are imported.
void repairDependencies(FileSet* set) {
  // Pass 1: listed dependencies. Built-ins join the set (growing it while we iterate: index loop).
  for (size_t i = 0; i < set->size(); ++i) {
    const std::string file_name = set->file(i).name();
    const std::vector<std::string> deps(set->file(i).dependency().begin(), set->file(i).dependency().end());
    std::vector<int> old_to_new(deps.size(), -1);
    std::vector<std::string> kept;
    for (size_t d = 0; d < deps.size(); ++d) {
      if (deps[d] == file_name) continue;
      if (set->fileOfName(deps[d]) >= 0 || set->addBuiltin(deps[d])) {
        if (std::find(kept.begin(), kept.end(), deps[d]) != kept.end()) continue;
        old_to_new[d] = static_cast<int>(kept.size());
        kept.push_back(deps[d]);
      }
    }
    pb::FileDescriptorProto& f = set->file(i);  // only now: addBuiltin may have reallocated the files
    if (kept.size() != deps.size()) {
      auto remap = [&](pb::RepeatedField<int32_t>* indices) {
        pb::RepeatedField<int32_t> out;
        for (int32_t idx : *indices) {
          if (idx >= 0 && static_cast<size_t>(idx) < old_to_new.size() && old_to_new[idx] >= 0)
            out.Add(old_to_new[idx]);
        }
        *indices = out;
      };
      f.clear_dependency();
      for (const std::string& k : kept) f.add_dependency(k);
      remap(f.mutable_public_dependency());
      remap(f.mutable_weak_dependency());
    }
  }
  // Pass 2: references to google.protobuf.* types that no file defines come from the built-in files.
  for (size_t i = 0; i < set->size(); ++i) {
    for (const TypeRef& ref : typeRefs(set->file(i))) {
      std::string full;
      if (set->resolve(ref.scope, ref.name, &full) >= 0) continue;
      if (full.rfind("google.protobuf.", 0) != 0) continue;
      const pb::DescriptorPool* generated = pb::DescriptorPool::generated_pool();
      const pb::FileDescriptor* f = nullptr;
      if (const pb::Descriptor* d = generated->FindMessageTypeByName(full))
        f = d->file();
      else if (const pb::EnumDescriptor* e = generated->FindEnumTypeByName(full))
        f = e->file();
      if (f != nullptr) set->addBuiltin(f->name());
    }
  }
  // Pass 3: import the file defining each referenced type.
  for (size_t i = 0; i < set->size(); ++i) {
    const std::vector<TypeRef> refs = typeRefs(set->file(i));
    pb::FileDescriptorProto& file = set->file(i);
    std::set<std::string> deps(file.dependency().begin(), file.dependency().end());
    for (const TypeRef& ref : refs) {
      std::string full;
      const long f = set->resolve(ref.scope, ref.name, &full);
      if (f < 0 || static_cast<size_t>(f) == i) continue;
      const std::string& dep = set->file(static_cast<size_t>(f)).name();
      if (deps.insert(dep).second) file.add_dependency(dep);
    }
  }
}

/// Builds every file of the set into `pool`, each after the files it imports. Files that fail (and the files that
/// import them) are skipped; their errors are collected. Import cycles are reported.
void buildAll(FileSet* set, pb::DescriptorPool* pool, std::string* errors) {
  std::vector<int> state(set->size(), 0);  // 0 pending, 1 built or failed
  CollectingErrors collector;
  size_t done = 0;
  while (done < set->size()) {
    bool progress = false;
    for (size_t i = 0; i < set->size(); ++i) {
      if (state[i] != 0) continue;
      const pb::FileDescriptorProto& file = set->file(i);
      bool ready = true;
      for (const std::string& dep : file.dependency()) {
        const long d = set->fileOfName(dep);
        if (d >= 0 && state[static_cast<size_t>(d)] == 0) ready = false;
      }
      if (!ready) continue;
      collector.clear();
      if (pool->BuildFileCollectingErrors(file, &collector) == nullptr) {
        if (!errors->empty()) *errors += "; ";
        *errors += collector.joined().empty() ? file.name() + ": does not build" : collector.joined();
      }
      state[i] = 1;
      ++done;
      progress = true;
    }
    if (!progress) {
      std::string cycle;
      for (size_t i = 0; i < set->size(); ++i) {
        if (state[i] == 0) cycle += (cycle.empty() ? "" : ", ") + set->file(i).name();
      }
      if (!errors->empty()) *errors += "; ";
      *errors += "import cycle between " + cycle;
      return;
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Message -> Value

Value scalarToValue(const pb::Message& m, const pb::Reflection* r, const pb::FieldDescriptor* f) {
  using FD = pb::FieldDescriptor;
  switch (f->cpp_type()) {
    case FD::CPPTYPE_INT32:
      return Value::int64(r->GetInt32(m, f));
    case FD::CPPTYPE_INT64:
      return Value::int64(r->GetInt64(m, f));
    case FD::CPPTYPE_UINT32:
      return Value::uint64(r->GetUInt32(m, f));
    case FD::CPPTYPE_UINT64:
      return Value::uint64(r->GetUInt64(m, f));
    case FD::CPPTYPE_FLOAT:
      return Value::real(r->GetFloat(m, f));
    case FD::CPPTYPE_DOUBLE:
      return Value::real(r->GetDouble(m, f));
    case FD::CPPTYPE_BOOL:
      return Value::boolean(r->GetBool(m, f));
    case FD::CPPTYPE_ENUM: {
      const int number = r->GetEnumValue(m, f);
      const pb::EnumValueDescriptor* v = f->enum_type()->FindValueByNumber(number);
      return v != nullptr ? Value::string(v->name()) : Value::int64(number);
    }
    case FD::CPPTYPE_STRING: {
      std::string s = r->GetString(m, f);
      if (f->type() == FD::TYPE_BYTES) return Value::bytes(ByteArray(s.begin(), s.end()));
      return Value::string(std::move(s));
    }
    case FD::CPPTYPE_MESSAGE:
      break;
  }
  return Value();
}

Value repeatedElementToValue(const pb::Message& m, const pb::Reflection* r, const pb::FieldDescriptor* f, int j);
Value messageToValue(const pb::Message& m);

Value repeatedElementToValue(const pb::Message& m, const pb::Reflection* r, const pb::FieldDescriptor* f, int j) {
  using FD = pb::FieldDescriptor;
  switch (f->cpp_type()) {
    case FD::CPPTYPE_INT32:
      return Value::int64(r->GetRepeatedInt32(m, f, j));
    case FD::CPPTYPE_INT64:
      return Value::int64(r->GetRepeatedInt64(m, f, j));
    case FD::CPPTYPE_UINT32:
      return Value::uint64(r->GetRepeatedUInt32(m, f, j));
    case FD::CPPTYPE_UINT64:
      return Value::uint64(r->GetRepeatedUInt64(m, f, j));
    case FD::CPPTYPE_FLOAT:
      return Value::real(r->GetRepeatedFloat(m, f, j));
    case FD::CPPTYPE_DOUBLE:
      return Value::real(r->GetRepeatedDouble(m, f, j));
    case FD::CPPTYPE_BOOL:
      return Value::boolean(r->GetRepeatedBool(m, f, j));
    case FD::CPPTYPE_ENUM: {
      const int number = r->GetRepeatedEnumValue(m, f, j);
      const pb::EnumValueDescriptor* v = f->enum_type()->FindValueByNumber(number);
      return v != nullptr ? Value::string(v->name()) : Value::int64(number);
    }
    case FD::CPPTYPE_STRING: {
      std::string s = r->GetRepeatedString(m, f, j);
      if (f->type() == FD::TYPE_BYTES) return Value::bytes(ByteArray(s.begin(), s.end()));
      return Value::string(std::move(s));
    }
    case FD::CPPTYPE_MESSAGE:
      return messageToValue(r->GetRepeatedMessage(m, f, j));
  }
  return Value();
}

/// Value of a map entry's key or value field.
Value entryFieldToValue(const pb::Message& entry, const pb::FieldDescriptor* f) {
  const pb::Reflection* r = entry.GetReflection();
  if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) return messageToValue(r->GetMessage(entry, f));
  return scalarToValue(entry, r, f);
}

/// Orders map keys: strings lexicographically, integers numerically, false before true (the wire order of a map is
/// not meaningful, and libprotobuf iterates its hash map in no particular order).
bool keyLess(const Value& a, const Value& b) {
  if (a.stringPtr() != nullptr && b.stringPtr() != nullptr) return *a.stringPtr() < *b.stringPtr();
  int64_t ia = 0, ib = 0;
  uint64_t ua = 0, ub = 0;
  bool ba = false, bb = false;
  if (a.kind() == Value::Kind::kInt && a.asInt64(&ia) && b.asInt64(&ib)) return ia < ib;
  if (a.kind() == Value::Kind::kUint && a.asUint64(&ua) && b.asUint64(&ub)) return ua < ub;
  if (a.asBool(&ba) && b.asBool(&bb)) return !ba && bb;
  return false;
}

Value mapToValue(const pb::Message& m, const pb::Reflection* r, const pb::FieldDescriptor* f) {
  const pb::FieldDescriptor* key_field = f->message_type()->map_key();
  const pb::FieldDescriptor* value_field = f->message_type()->map_value();
  const int n = r->FieldSize(m, f);
  std::vector<std::pair<Value, Value>> entries;
  entries.reserve(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    const pb::Message& entry = r->GetRepeatedMessage(m, f, j);
    entries.emplace_back(entryFieldToValue(entry, key_field), entryFieldToValue(entry, value_field));
  }
  std::stable_sort(entries.begin(), entries.end(),
                   [](const auto& a, const auto& b) { return keyLess(a.first, b.first); });
  if (key_field->cpp_type() == pb::FieldDescriptor::CPPTYPE_STRING) {
    Value out = Value::object();
    out.mutableObject()->reserve(entries.size());
    for (auto& e : entries) out.add(*e.first.stringPtr(), std::move(e.second));
    return out;
  }
  Value out = Value::array();
  out.mutableArray()->reserve(entries.size());
  for (auto& e : entries) {
    Value kv = Value::object();
    kv.add("key", std::move(e.first));
    kv.add("value", std::move(e.second));
    out.push(std::move(kv));
  }
  return out;
}

Value messageToValue(const pb::Message& m) {
  const pb::Descriptor* d = m.GetDescriptor();
  const pb::Reflection* r = m.GetReflection();
  Value out = Value::object();
  out.mutableObject()->reserve(static_cast<size_t>(d->field_count()));
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    if (f->is_map()) {
      out.add(f->name(), mapToValue(m, r, f));
    } else if (f->is_repeated()) {
      const int n = r->FieldSize(m, f);
      Value array = Value::array();
      array.mutableArray()->reserve(static_cast<size_t>(n));
      for (int j = 0; j < n; ++j) array.push(repeatedElementToValue(m, r, f, j));
      out.add(f->name(), std::move(array));
    } else if (f->real_containing_oneof() != nullptr && !r->HasField(m, f)) {
      continue;  // another member of the oneof (or none) is set
    } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      out.add(f->name(), r->HasField(m, f) ? messageToValue(r->GetMessage(m, f)) : Value());
    } else {
      out.add(f->name(), scalarToValue(m, r, f));
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// Locating a parse error: libprotobuf only says "failed". Walk the wire format along the descriptor to name the
// first field that does not parse and its offset.

bool readVarint(const uint8_t* data, size_t size, size_t* pos, uint64_t* out) {
  uint64_t v = 0;
  for (int shift = 0; shift < 70; shift += 7) {
    if (*pos >= size) return false;
    const uint8_t b = data[(*pos)++];
    if (shift == 63 && b > 1) return false;
    v |= uint64_t{static_cast<uint8_t>(b & 0x7F)} << shift;
    if ((b & 0x80) == 0) {
      *out = v;
      return true;
    }
  }
  return false;
}


/// Returns "" when [begin, end) scans cleanly as message `d`, else "field 'a.b' (number N) at offset K: reason".
std::string locateError(const uint8_t* data, size_t begin, size_t end, const pb::Descriptor* d,
                        const std::string& prefix, int depth) {
  size_t pos = begin;
  while (pos < end) {
    const size_t tag_at = pos;
    uint64_t tag = 0;
    if (!readVarint(data, end, &pos, &tag)) return "offset " + std::to_string(tag_at) + ": truncated or bad field tag";
    const uint64_t number = tag >> 3;
    const int wire = static_cast<int>(tag & 7);
    const pb::FieldDescriptor* f =
        number <= INT_MAX && d != nullptr ? d->FindFieldByNumber(static_cast<int>(number)) : nullptr;
    const std::string name = f != nullptr ? "field '" + prefix + f->name() + "'" : "unknown field";
    const std::string where = name + " (number " + std::to_string(number) + ") at offset " + std::to_string(tag_at);
    if (number == 0) return "offset " + std::to_string(tag_at) + ": field number 0";
    switch (wire) {
      case 0: {
        uint64_t v = 0;
        if (!readVarint(data, end, &pos, &v)) return where + ": truncated varint";
        break;
      }
      case 1:
        if (end - pos < 8) return where + ": truncated fixed64 (" + std::to_string(end - pos) + " bytes left)";
        pos += 8;
        break;
      case 5:
        if (end - pos < 4) return where + ": truncated fixed32 (" + std::to_string(end - pos) + " bytes left)";
        pos += 4;
        break;
      case 2: {
        uint64_t len = 0;
        if (!readVarint(data, end, &pos, &len)) return where + ": truncated length";
        if (len > end - pos) {
          return where + ": length " + std::to_string(len) + " exceeds the " + std::to_string(end - pos) +
                 " bytes left";
        }
        const size_t content = pos;
        pos += static_cast<size_t>(len);
        if (f == nullptr || depth > 100) break;
        if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE && !f->is_map()) {
          const std::string inner =
              locateError(data, content, pos, f->message_type(), prefix + f->name() + ".", depth + 1);
          if (!inner.empty()) return inner;
        } else if (f->type() == pb::FieldDescriptor::TYPE_STRING &&
                   f->file()->syntax() == pb::FileDescriptor::SYNTAX_PROTO3 && !validUtf8(data + content, len)) {
          return where + ": string is not valid UTF-8";
        }
        break;
      }
      case 3:
      case 4:
        return "";  // groups: give up locating (rare, proto2 only)
      default:
        return where + ": invalid wire type " + std::to_string(wire);
    }
  }
  return "";
}

// ---------------------------------------------------------------------------------------------------------------

class ProtobufDecoder final : public MessageDecoder {
 public:
  ProtobufDecoder(std::string topic, std::string type_name, std::unique_ptr<pb::DescriptorPool> pool)
      : topic_(std::move(topic)), type_name_(std::move(type_name)), pool_(std::move(pool)) {}

  Status init() {
    descriptor_ = pool_->FindMessageTypeByName(type_name_);
    if (descriptor_ == nullptr) return Status(StatusCode::kInvalidRecord, "not found");
    prototype_ = factory_.GetPrototype(descriptor_);
    if (prototype_ == nullptr) return Status(StatusCode::kInvalidRecord, "no prototype");
    return Status::ok();
  }

  Status decode(const uint8_t* data, size_t size, Value* out) const override {
    pb::LogSilencer silence;  // errors are returned as Status, not printed by libprotobuf
    try {
      if (size > static_cast<size_t>(INT_MAX)) {
        return error("message of " + std::to_string(size) + " bytes exceeds protobuf's 2 GiB limit");
      }
      std::unique_ptr<pb::Message> message(prototype_->New());
      if (!message->ParsePartialFromArray(data, static_cast<int>(size))) {
        std::string where = locateError(data, 0, size, descriptor_, "", 0);
        if (where.empty()) where = "error inside the content (nesting deeper than 100 or a wrongly typed field)";
        return error(std::to_string(size) + " bytes do not parse: " + where);
      }
      if (!message->IsInitialized()) {
        return error("missing required fields: " + message->InitializationErrorString());
      }
      *out = messageToValue(*message);
      return Status::ok();
    } catch (const std::exception& e) {
      return error(std::string("decoding failed: ") + e.what());
    }
  }

  const std::string& typeName() const override { return type_name_; }

 private:
  Status error(const std::string& what) const {
    return Status(StatusCode::kInvalidRecord, "topic '" + topic_ + "': " + type_name_ + " (protobuf): " + what);
  }

  std::string topic_;
  std::string type_name_;
  std::unique_ptr<pb::DescriptorPool> pool_;
  pb::DynamicMessageFactory factory_;  // after pool_: destroyed first
  const pb::Descriptor* descriptor_ = nullptr;
  const pb::Message* prototype_ = nullptr;
};

}  // namespace

Status makeProtobufDecoder(const std::string& topic, const Schema& schema, std::unique_ptr<MessageDecoder>* out) {
  const std::string where = "topic '" + topic + "': schema '" + schema.name + "' (protobuf)";
  pb::LogSilencer silence;  // errors are returned as Status, not printed by libprotobuf
  try {
    if (schema.data.size() > static_cast<size_t>(INT_MAX)) {
      return Status(StatusCode::kInvalidRecord, where + ": FileDescriptorSet too large");
    }
    pb::FileDescriptorSet descriptor_set;
    if (!descriptor_set.ParseFromArray(schema.data.data(), static_cast<int>(schema.data.size()))) {
      return Status(StatusCode::kInvalidRecord, where + ": schema data (" + std::to_string(schema.data.size()) +
                                                    " bytes) is not a binary google.protobuf.FileDescriptorSet");
    }
    if (descriptor_set.file_size() == 0) {
      return Status(StatusCode::kInvalidRecord, where + ": the FileDescriptorSet holds no file");
    }
    FileSet set;
    for (pb::FileDescriptorProto& file : *descriptor_set.mutable_file()) set.add(std::move(file));
    repairDependencies(&set);

    auto pool = std::make_unique<pb::DescriptorPool>();
    std::string build_errors;
    buildAll(&set, pool.get(), &build_errors);

    std::string type_name = schema.name;
    if (!type_name.empty() && type_name[0] == '.') type_name.erase(0, 1);
    if (pool->FindMessageTypeByName(type_name) == nullptr) {
      std::string files;
      for (size_t i = 0; i < set.size(); ++i) files += (i == 0 ? "" : ", ") + set.file(i).name();
      return Status(StatusCode::kInvalidRecord, where + ": message type '" + type_name +
                                                    "' is not defined by the FileDescriptorSet (files: " + files + ")" +
                                                    (build_errors.empty() ? "" : "; build errors: " + build_errors));
    }
    auto decoder = std::make_unique<ProtobufDecoder>(topic, type_name, std::move(pool));
    Status s = decoder->init();
    if (!s) return Status(StatusCode::kInvalidRecord, where + ": " + s.message);
    *out = std::move(decoder);
    return Status::ok();
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidRecord, where + ": building the descriptor pool failed: " + e.what());
  }
}

}  // namespace mcap
}  // namespace uni_nav
