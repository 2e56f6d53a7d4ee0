// Message decoding (protobuf, json, ros1) into Value, and the typed accessors.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/timestamp.pb.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/json.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/mcap/value.h"

namespace uni_nav {
namespace mcap {
namespace {

namespace pb = google::protobuf;

ByteArray bytesOf(const std::string& s) { return ByteArray(s.begin(), s.end()); }

Schema makeSchema(const std::string& name, const std::string& encoding, const ByteArray& data) {
  Schema s;
  s.id = 1;
  s.name = name;
  s.encoding = encoding;
  s.data = data;
  return s;
}

Channel makeChannel(const std::string& topic, const std::string& encoding, KeyValueMap metadata = {}) {
  Channel c;
  c.id = 3;
  c.schema_id = 1;
  c.topic = topic;
  c.message_encoding = encoding;
  c.metadata = std::move(metadata);
  return c;
}

Status decodeBytes(const MessageDecoder& d, const ByteArray& bytes, Value* out) {
  return d.decode(bytes.data(), bytes.size(), out);
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// ---------------------------------------------------------------------------------------------------------------
// Value

TEST(Value, KindsAccessorsAndPaths) {
  Value pose = Value::object();
  Value& position = pose.add("position", Value::object());
  position.add("x", Value::real(1.5));
  position.add("y", Value::int64(-2));
  position.add("z", Value::uint64(3));
  Value k = Value::array();
  for (int i = 0; i < 9; ++i) k.push(Value::real(i * 10.0));
  pose.add("K", std::move(k));
  pose.add("name", Value::string("cam"));

  double d = 0.0;
  ASSERT_NE(pose.find("position.x"), nullptr);
  EXPECT_TRUE(pose.find("position.x")->asDouble(&d));
  EXPECT_EQ(d, 1.5);
  EXPECT_TRUE(pose.find("position.y")->asDouble(&d));
  EXPECT_EQ(d, -2.0);
  EXPECT_TRUE(pose.find("position.z")->asDouble(&d));
  EXPECT_EQ(d, 3.0);
  EXPECT_TRUE(pose.find("K[4]")->asDouble(&d));
  EXPECT_EQ(d, 40.0);
  EXPECT_TRUE(pose.find("K.8")->asDouble(&d));
  EXPECT_EQ(d, 80.0);
  EXPECT_EQ(pose.find("K[9]"), nullptr);
  EXPECT_EQ(pose.find("position.w"), nullptr);
  EXPECT_EQ(pose.find("name.x"), nullptr);
  EXPECT_EQ(pose.get("position")->size(), 3u);

  std::string s;
  EXPECT_FALSE(pose.get("position")->asString(&s));
  EXPECT_TRUE(pose.get("name")->asString(&s));
  EXPECT_EQ(s, "cam");
  EXPECT_FALSE(pose.get("name")->asDouble(&d));

  int64_t i = 0;
  uint64_t u = 0;
  EXPECT_FALSE(Value::int64(-1).asUint64(&u));
  EXPECT_TRUE(Value::uint64(7).asInt64(&i));
  EXPECT_EQ(i, 7);
  EXPECT_FALSE(Value::uint64(UINT64_MAX).asInt64(&i));
  EXPECT_TRUE(Value::real(640.0).asUint64(&u));
  EXPECT_EQ(u, 640u);
  EXPECT_FALSE(Value::real(0.5).asInt64(&i));
  EXPECT_FALSE(Value::real(std::nan("")).asInt64(&i));

  EXPECT_EQ(Value::int64(5), Value::int64(5));
  EXPECT_NE(Value::int64(5), Value::uint64(5));
}

TEST(Value, Base64) {
  const ByteArray data = {0x00, 0x01, 0x02, 0xFF, 0xFE};
  EXPECT_EQ(base64Encode(data), "AAEC//4=");
  EXPECT_EQ(base64Encode(ByteArray{}), "");
  EXPECT_EQ(base64Encode(bytesOf("f")), "Zg==");
  EXPECT_EQ(base64Encode(bytesOf("fo")), "Zm8=");
  EXPECT_EQ(base64Encode(bytesOf("foo")), "Zm9v");
  ByteArray out;
  ASSERT_TRUE(base64Decode("AAEC//4=", &out));
  EXPECT_EQ(out, data);
  ASSERT_TRUE(base64Decode("AAEC//4", &out));  // padding optional
  EXPECT_EQ(out, data);
  ASSERT_TRUE(base64Decode("", &out));
  EXPECT_TRUE(out.empty());
  EXPECT_FALSE(base64Decode("AAE*", &out));
  EXPECT_FALSE(base64Decode("A", &out));
  EXPECT_FALSE(base64Decode("AA=A", &out));
  EXPECT_FALSE(base64Decode("Zh==", &out));  // non-zero leftover bits
  EXPECT_FALSE(base64Decode("Zm9v Zm9v", &out));
}

TEST(Value, ToJson) {
  Value v = Value::object();
  v.add("data", Value::bytes({0x00, 0x01, 0x02, 0xFF, 0xFE}));
  v.add("nan", Value::real(std::nan("")));
  v.add("inf", Value::real(std::numeric_limits<double>::infinity()));
  v.add("big", Value::uint64(UINT64_MAX));
  v.add("neg", Value::int64(-3));
  v.add("flag", Value::boolean(true));
  v.add("list", Value::array({Value::real(0.5), Value(), Value::string("x")}));
  EXPECT_EQ(toJson(v).dump(),
            R"({"data":"AAEC//4=","nan":null,"inf":null,"big":18446744073709551615,"neg":-3,"flag":true,)"
            R"("list":[0.5,null,"x"]})");
  Value bad = Value::string(std::string("a\xff", 2));
  EXPECT_EQ(toJsonString(bad), "\"a\xEF\xBF\xBD\"");  // invalid UTF-8 replaced, no exception
}

// ---------------------------------------------------------------------------------------------------------------
// protobuf

/// Collects libprotobuf's build errors (keeps the test output quiet).
class Errors : public pb::DescriptorPool::ErrorCollector {
 public:
  void AddError(const std::string& file, const std::string& element, const pb::Message*, ErrorLocation,
                const std::string& message) override {
    text += file + ": " + element + ": " + message + "\n";
  }
  std::string text;
};

pb::FileDescriptorProto timestampFile() {
  pb::FileDescriptorProto f;
  pb::Timestamp::descriptor()->file()->CopyTo(&f);
  return f;
}

void addField(pb::DescriptorProto* m, const std::string& name, int number, pb::FieldDescriptorProto::Type type,
              const std::string& type_name = "",
              pb::FieldDescriptorProto::Label label = pb::FieldDescriptorProto::LABEL_OPTIONAL) {
  pb::FieldDescriptorProto* f = m->add_field();
  f->set_name(name);
  f->set_number(number);
  f->set_type(type);
  f->set_label(label);
  if (!type_name.empty()) f->set_type_name(type_name);
}

/// foxglove/CompressedImage.proto as in the Foxglove schemas (declaration order timestamp, frame_id, data, format).
pb::FileDescriptorProto compressedImageFile(bool with_dependency,
                                            const std::string& timestamp_type = ".google.protobuf.Timestamp") {
  pb::FileDescriptorProto f;
  f.set_name("foxglove/CompressedImage.proto");
  f.set_package("foxglove");
  f.set_syntax("proto3");
  if (with_dependency) f.add_dependency("google/protobuf/timestamp.proto");
  pb::DescriptorProto* m = f.add_message_type();
  m->set_name("CompressedImage");
  addField(m, "timestamp", 1, pb::FieldDescriptorProto::TYPE_MESSAGE, timestamp_type);
  addField(m, "frame_id", 4, pb::FieldDescriptorProto::TYPE_STRING);
  addField(m, "data", 2, pb::FieldDescriptorProto::TYPE_BYTES);
  addField(m, "format", 3, pb::FieldDescriptorProto::TYPE_STRING);
  return f;
}

pb::FileDescriptorProto rawImageFile() {
  pb::FileDescriptorProto f;
  f.set_name("foxglove/RawImage.proto");
  f.set_package("foxglove");
  f.set_syntax("proto3");
  f.add_dependency("google/protobuf/timestamp.proto");
  pb::DescriptorProto* m = f.add_message_type();
  m->set_name("RawImage");
  addField(m, "timestamp", 1, pb::FieldDescriptorProto::TYPE_MESSAGE, ".google.protobuf.Timestamp");
  addField(m, "frame_id", 7, pb::FieldDescriptorProto::TYPE_STRING);
  addField(m, "width", 2, pb::FieldDescriptorProto::TYPE_FIXED32);
  addField(m, "height", 3, pb::FieldDescriptorProto::TYPE_FIXED32);
  addField(m, "encoding", 4, pb::FieldDescriptorProto::TYPE_STRING);
  addField(m, "step", 5, pb::FieldDescriptorProto::TYPE_FIXED32);
  addField(m, "data", 6, pb::FieldDescriptorProto::TYPE_BYTES);
  return f;
}

ByteArray descriptorSet(const std::vector<pb::FileDescriptorProto>& files) {
  pb::FileDescriptorSet set;
  for (const auto& f : files) *set.add_file() = f;
  return bytesOf(set.SerializeAsString());
}

/// A message built with libprotobuf's DynamicMessage from complete descriptors, for encoding test data.
class DynamicProto {
 public:
  DynamicProto(const std::vector<pb::FileDescriptorProto>& files, const std::string& type) {
    for (const auto& f : files) {
      Errors errors;
      EXPECT_NE(pool_.BuildFileCollectingErrors(f, &errors), nullptr) << errors.text;
    }
    const pb::Descriptor* d = pool_.FindMessageTypeByName(type);
    EXPECT_NE(d, nullptr);
    message_.reset(factory_.GetPrototype(d)->New());
  }
  pb::Message& message() { return *message_; }
  ByteArray serialize() const { return bytesOf(message_->SerializeAsString()); }

  static const pb::FieldDescriptor* field(const pb::Message& m, const std::string& name) {
    const pb::FieldDescriptor* f = m.GetDescriptor()->FindFieldByName(name);
    EXPECT_NE(f, nullptr) << name;
    return f;
  }
  static void setString(pb::Message* m, const std::string& name, const std::string& v) {
    m->GetReflection()->SetString(m, field(*m, name), v);
  }
  static void setTimestamp(pb::Message* m, int64_t seconds, int32_t nanos) {
    pb::Message* ts = m->GetReflection()->MutableMessage(m, field(*m, "timestamp"));
    ts->GetReflection()->SetInt64(ts, field(*ts, "seconds"), seconds);
    ts->GetReflection()->SetInt32(ts, field(*ts, "nanos"), nanos);
  }

 private:
  pb::DescriptorPool pool_;
  pb::DynamicMessageFactory factory_;
  std::unique_ptr<pb::Message> message_;
};

const ByteArray kJpegBytes = {0xFF, 0xD8, 0xFF, 0x00, 0x01, 0x7F, 0x80, 0xD9};

ByteArray encodedCompressedImage() {
  DynamicProto p({timestampFile(), compressedImageFile(true)}, "foxglove.CompressedImage");
  pb::Message* m = &p.message();
  DynamicProto::setTimestamp(m, 1700000000, 123456789);
  DynamicProto::setString(m, "frame_id", "camera");
  DynamicProto::setString(m, "data", std::string(kJpegBytes.begin(), kJpegBytes.end()));
  DynamicProto::setString(m, "format", "jpeg");
  return p.serialize();
}

void expectCompressedImage(const Value& v) {
  ASSERT_TRUE(v.isObject());
  const Value::Object& o = *v.objectPtr();
  ASSERT_EQ(o.size(), 4u);
  EXPECT_EQ(o[0].first, "timestamp");  // .proto declaration order
  EXPECT_EQ(o[1].first, "frame_id");
  EXPECT_EQ(o[2].first, "data");
  EXPECT_EQ(o[3].first, "format");
  EXPECT_EQ(*v.find("timestamp.seconds"), Value::int64(1700000000));
  EXPECT_EQ(*v.find("timestamp.nanos"), Value::int64(123456789));
  EXPECT_EQ(*v.get("frame_id"), Value::string("camera"));
  EXPECT_EQ(*v.get("data"), Value::bytes(kJpegBytes));
  EXPECT_EQ(*v.get("format"), Value::string("jpeg"));

  CompressedImage image;
  ASSERT_TRUE(fromValue(v, &image).isOk());
  EXPECT_EQ(image.stamp.sec, 1700000000);
  EXPECT_EQ(image.stamp.nsec, 123456789u);
  EXPECT_EQ(image.frame_id, "camera");
  EXPECT_EQ(image.format, "jpeg");
  EXPECT_EQ(image.data, kJpegBytes);
}

Status protobufDecoder(const std::vector<pb::FileDescriptorProto>& files, const std::string& type,
                       std::unique_ptr<MessageDecoder>* out) {
  const Schema schema = makeSchema(type, "protobuf", descriptorSet(files));
  return makeDecoder(&schema, makeChannel("/camera/image/compressed", "protobuf"), out);
}

TEST(ProtobufDecode, CompressedImageWithDependencyLists) {
  std::unique_ptr<MessageDecoder> d;
  Status s = protobufDecoder({timestampFile(), compressedImageFile(true)}, "foxglove.CompressedImage", &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(d->typeName(), "foxglove.CompressedImage");
  Value v;
  s = decodeBytes(*d, encodedCompressedImage(), &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  expectCompressedImage(v);
}

TEST(ProtobufDecode, CompressedImageWithoutDependencyLists) {
  // The premise: libprotobuf itself refuses this set (the importing file first, no dependency entry).
  {
    pb::DescriptorPool plain;
    Errors errors;
    EXPECT_EQ(plain.BuildFileCollectingErrors(compressedImageFile(false), &errors), nullptr);
    EXPECT_TRUE(contains(errors.text, "google.protobuf.Timestamp")) << errors.text;
  }
  std::unique_ptr<MessageDecoder> d;
  Status s = protobufDecoder({compressedImageFile(false), timestampFile()}, "foxglove.CompressedImage", &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  Value v;
  s = decodeBytes(*d, encodedCompressedImage(), &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  expectCompressedImage(v);
}

TEST(ProtobufDecode, RelativeTypeNameAndTimestampMissingFromTheSet) {
  // Only the image file, no imports, a relative type name: Timestamp comes from libprotobuf's built-in copy.
  std::unique_ptr<MessageDecoder> d;
  Status s = protobufDecoder({compressedImageFile(false, "google.protobuf.Timestamp")}, "foxglove.CompressedImage", &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  Value v;
  ASSERT_TRUE(decodeBytes(*d, encodedCompressedImage(), &v).isOk());
  expectCompressedImage(v);
}

ByteArray fromHex(const std::string& hex) {
  ByteArray out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2)
    out.push_back(static_cast<uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

TEST(ProtobufDecode, DescriptorSetWrittenByProtobufjs) {
  // protobufjs 8.8.1 Root.loadSync("foxglove/CompressedImage.proto") + toDescriptor("proto3"), encoded with
  // protobuf.descriptor.FileDescriptorSet: files named after their package ("foxglove.proto",
  // "google_protobuf.proto"), the importing file first, no dependency lists, relative type names.
  const ByteArray set = fromHex(
      "0a9c010a0e666f78676c6f76652e70726f746f1208666f78676c6f766522780a0f436f6d70726573736564496d616765122c0a0974"
      "696d657374616d7018012001280b3219676f6f676c652e70726f746f6275662e54696d657374616d7012190a086672616d655f6964"
      "18042001280952076672616d654964120c0a046461746118022001280c120e0a06666f726d6174180320012809620670726f746f33"
      "0a5d0a15676f6f676c655f70726f746f6275662e70726f746f120f676f6f676c652e70726f746f627566222b0a0954696d65737461"
      "6d70120f0a077365636f6e6473180120012803120d0a056e616e6f73180220012805620670726f746f33");
  ASSERT_EQ(set.size(), 254u);
  const Schema schema = makeSchema("foxglove.CompressedImage", "protobuf", set);
  std::unique_ptr<MessageDecoder> d;
  Status s = makeDecoder(&schema, makeChannel("/cam", "protobuf"), &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  Value v;
  ASSERT_TRUE(decodeBytes(*d, encodedCompressedImage(), &v).isOk());
  expectCompressedImage(v);

  // Same set, but the image file imports "google/protobuf/timestamp.proto", which the set does not hold while
  // another of its files defines google.protobuf.Timestamp: that file is used, the built-in one would clash.
  pb::FileDescriptorSet parsed;
  ASSERT_TRUE(parsed.ParseFromArray(set.data(), static_cast<int>(set.size())));
  parsed.mutable_file(0)->add_dependency("google/protobuf/timestamp.proto");
  parsed.mutable_file(0)->add_dependency("nowhere/missing.proto");  // listed, exists nowhere: dropped
  const Schema listed = makeSchema("foxglove.CompressedImage", "protobuf", bytesOf(parsed.SerializeAsString()));
  s = makeDecoder(&listed, makeChannel("/cam", "protobuf"), &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  ASSERT_TRUE(decodeBytes(*d, encodedCompressedImage(), &v).isOk());
  expectCompressedImage(v);
}

TEST(ProtobufDecode, UnsetFieldsReadTheirDefaults) {
  DynamicProto p({timestampFile(), compressedImageFile(true)}, "foxglove.CompressedImage");
  DynamicProto::setString(&p.message(), "format", "png");
  std::unique_ptr<MessageDecoder> d;
  ASSERT_TRUE(protobufDecoder({timestampFile(), compressedImageFile(true)}, "foxglove.CompressedImage", &d).isOk());
  Value v;
  ASSERT_TRUE(decodeBytes(*d, p.serialize(), &v).isOk());
  EXPECT_EQ(*v.get("frame_id"), Value::string(""));
  EXPECT_EQ(*v.get("data"), Value::bytes({}));
  EXPECT_TRUE(v.get("timestamp")->isNull());  // unset message field
  CompressedImage image;
  ASSERT_TRUE(fromValue(v, &image).isOk());
  EXPECT_EQ(image.stamp.sec, 0);
  EXPECT_EQ(image.stamp.nsec, 0u);
  EXPECT_EQ(image.format, "png");
}

TEST(ProtobufDecode, RawImageWithFixed32Fields) {
  DynamicProto p({timestampFile(), rawImageFile()}, "foxglove.RawImage");
  pb::Message* m = &p.message();
  const pb::Reflection* r = m->GetReflection();
  DynamicProto::setTimestamp(m, 42, 7);
  DynamicProto::setString(m, "frame_id", "depth");
  r->SetUInt32(m, DynamicProto::field(*m, "width"), 4);
  r->SetUInt32(m, DynamicProto::field(*m, "height"), 2);
  DynamicProto::setString(m, "encoding", "rgb8");
  r->SetUInt32(m, DynamicProto::field(*m, "step"), 12);
  std::string pixels(24, '\0');
  for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<char>(i * 10);
  DynamicProto::setString(m, "data", pixels);

  std::unique_ptr<MessageDecoder> d;
  ASSERT_TRUE(protobufDecoder({timestampFile(), rawImageFile()}, "foxglove.RawImage", &d).isOk());
  Value v;
  ASSERT_TRUE(decodeBytes(*d, p.serialize(), &v).isOk());
  EXPECT_EQ(*v.get("width"), Value::uint64(4));
  EXPECT_EQ(*v.get("step"), Value::uint64(12));
  RawImage image;
  Status s = fromValue(v, &image);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(image.stamp.sec, 42);
  EXPECT_EQ(image.stamp.nsec, 7u);
  EXPECT_EQ(image.frame_id, "depth");
  EXPECT_EQ(image.width, 4u);
  EXPECT_EQ(image.height, 2u);
  EXPECT_EQ(image.encoding, "rgb8");
  EXPECT_EQ(image.step, 12u);
  ASSERT_EQ(image.data.size(), 24u);
  EXPECT_EQ(image.data[23], 230);

  // step < width * 3 for rgb8
  r->SetUInt32(m, DynamicProto::field(*m, "step"), 11);
  ASSERT_TRUE(decodeBytes(*d, p.serialize(), &v).isOk());
  s = fromValue(v, &image);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "RawImage: field 'step'")) << s.message;
  // data shorter than step * height
  r->SetUInt32(m, DynamicProto::field(*m, "step"), 12);
  DynamicProto::setString(m, "data", pixels.substr(0, 23));
  ASSERT_TRUE(decodeBytes(*d, p.serialize(), &v).isOk());
  s = fromValue(v, &image);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "RawImage: field 'data': has 23 bytes")) << s.message;
}

/// test.Kinds: one field of each kind the converter handles.
pb::FileDescriptorProto kindsFile() {
  using F = pb::FieldDescriptorProto;
  pb::FileDescriptorProto f;
  f.set_name("test/kinds.proto");
  f.set_package("test");
  f.set_syntax("proto3");
  pb::EnumDescriptorProto* color = f.add_enum_type();
  color->set_name("Color");
  color->add_value()->set_name("RED");
  color->mutable_value(0)->set_number(0);
  color->add_value()->set_name("GREEN");
  color->mutable_value(1)->set_number(1);
  pb::DescriptorProto* inner = f.add_message_type();
  inner->set_name("Inner");
  addField(inner, "v", 1, F::TYPE_DOUBLE);
  pb::DescriptorProto* m = f.add_message_type();
  m->set_name("Kinds");
  addField(m, "i32", 1, F::TYPE_INT32);
  addField(m, "s64", 2, F::TYPE_SINT64);
  addField(m, "u32", 3, F::TYPE_UINT32);
  addField(m, "f64", 4, F::TYPE_FIXED64);
  addField(m, "f", 5, F::TYPE_FLOAT);
  addField(m, "b", 6, F::TYPE_BOOL);
  addField(m, "color", 7, F::TYPE_ENUM, "Color");  // relative, resolved in scope test.Kinds
  addField(m, "values", 8, F::TYPE_DOUBLE, "", F::LABEL_REPEATED);
  addField(m, "inners", 9, F::TYPE_MESSAGE, ".test.Inner", F::LABEL_REPEATED);
  for (const char* entry : {"CountsEntry", "NamesEntry"}) {
    pb::DescriptorProto* e = m->add_nested_type();
    e->set_name(entry);
    e->mutable_options()->set_map_entry(true);
    const bool counts = std::string(entry) == "CountsEntry";
    addField(e, "key", 1, counts ? F::TYPE_STRING : F::TYPE_INT32);
    addField(e, "value", 2, counts ? F::TYPE_INT32 : F::TYPE_STRING);
  }
  addField(m, "counts", 10, F::TYPE_MESSAGE, ".test.Kinds.CountsEntry", F::LABEL_REPEATED);
  addField(m, "names", 11, F::TYPE_MESSAGE, ".test.Kinds.NamesEntry", F::LABEL_REPEATED);
  m->add_oneof_decl()->set_name("choice");
  addField(m, "text", 12, F::TYPE_STRING);
  m->mutable_field(m->field_size() - 1)->set_oneof_index(0);
  addField(m, "number", 13, F::TYPE_INT32);
  m->mutable_field(m->field_size() - 1)->set_oneof_index(0);
  addField(m, "unknown_color", 14, F::TYPE_ENUM, ".test.Color");
  addField(m, "blobs", 15, F::TYPE_BYTES, "", F::LABEL_REPEATED);
  addField(m, "child", 16, F::TYPE_MESSAGE, ".test.Inner");
  return f;
}

TEST(ProtobufDecode, EveryFieldKind) {
  DynamicProto p({kindsFile()}, "test.Kinds");
  pb::Message* m = &p.message();
  const pb::Reflection* r = m->GetReflection();
  auto field = [&](const char* name) { return DynamicProto::field(*m, name); };
  r->SetInt32(m, field("i32"), -5);
  r->SetInt64(m, field("s64"), -1234567890123LL);
  r->SetUInt32(m, field("u32"), 4000000000u);
  r->SetUInt64(m, field("f64"), UINT64_MAX);
  r->SetFloat(m, field("f"), 0.5f);
  r->SetBool(m, field("b"), true);
  r->SetEnumValue(m, field("color"), 1);
  r->AddDouble(m, field("values"), 1.5);
  r->AddDouble(m, field("values"), -2.0);
  for (double x : {1.0, 2.0}) {
    pb::Message* in = r->AddMessage(m, field("inners"));
    in->GetReflection()->SetDouble(in, DynamicProto::field(*in, "v"), x);
  }
  for (auto kv : std::vector<std::pair<std::string, int>>{{"b", 2}, {"a", 1}}) {
    pb::Message* e = r->AddMessage(m, field("counts"));
    e->GetReflection()->SetString(e, DynamicProto::field(*e, "key"), kv.first);
    e->GetReflection()->SetInt32(e, DynamicProto::field(*e, "value"), kv.second);
  }
  for (auto kv : std::vector<std::pair<int, std::string>>{{2, "two"}, {1, "one"}}) {
    pb::Message* e = r->AddMessage(m, field("names"));
    e->GetReflection()->SetInt32(e, DynamicProto::field(*e, "key"), kv.first);
    e->GetReflection()->SetString(e, DynamicProto::field(*e, "value"), kv.second);
  }
  r->SetInt32(m, field("number"), 7);
  r->SetEnumValue(m, field("unknown_color"), 99);
  r->AddString(m, field("blobs"), std::string("\x01\x02", 2));
  r->AddString(m, field("blobs"), "");

  std::unique_ptr<MessageDecoder> d;
  Status s = protobufDecoder({kindsFile()}, "test.Kinds", &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  Value v;
  s = decodeBytes(*d, p.serialize(), &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(*v.get("i32"), Value::int64(-5));
  EXPECT_EQ(*v.get("s64"), Value::int64(-1234567890123LL));
  EXPECT_EQ(*v.get("u32"), Value::uint64(4000000000u));
  EXPECT_EQ(*v.get("f64"), Value::uint64(UINT64_MAX));
  EXPECT_EQ(*v.get("f"), Value::real(0.5));
  EXPECT_EQ(*v.get("b"), Value::boolean(true));
  EXPECT_EQ(*v.get("color"), Value::string("GREEN"));
  EXPECT_EQ(*v.get("values"), Value::array({Value::real(1.5), Value::real(-2.0)}));
  EXPECT_EQ(*v.find("inners[1].v"), Value::real(2.0));
  EXPECT_EQ(toJson(*v.get("counts")).dump(), R"({"a":1,"b":2})");
  EXPECT_EQ(toJson(*v.get("names")).dump(), R"([{"key":1,"value":"one"},{"key":2,"value":"two"}])");
  EXPECT_EQ(v.get("text"), nullptr);  // the oneof holds "number"
  EXPECT_EQ(*v.get("number"), Value::int64(7));
  EXPECT_EQ(*v.get("unknown_color"), Value::int64(99));  // no name for 99
  EXPECT_EQ(*v.get("blobs"), Value::array({Value::bytes({1, 2}), Value::bytes({})}));
  EXPECT_TRUE(v.get("child")->isNull());
}

TEST(ProtobufDecode, MalformedAndTruncatedMessagesAreErrors) {
  std::unique_ptr<MessageDecoder> d;
  ASSERT_TRUE(protobufDecoder({timestampFile(), compressedImageFile(true)}, "foxglove.CompressedImage", &d).isOk());
  const ByteArray good = encodedCompressedImage();
  Value v;
  // The wire order is by field number; frame_id (4) is last, "camera" its last 6 bytes.
  for (size_t n = 0; n < good.size(); ++n) {
    Status s = d->decode(good.data(), n, &v);
    if (!s) {
      EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
      EXPECT_TRUE(contains(s.message, "/camera/image/compressed")) << s.message;
      EXPECT_TRUE(contains(s.message, "foxglove.CompressedImage")) << s.message;
    }
    if (n > good.size() - 8) {  // cut inside frame_id (tag, length, "camera")
      EXPECT_FALSE(s.isOk()) << n;
      EXPECT_TRUE(contains(s.message, "field 'frame_id' (number 4)")) << s.message;
    }
  }
  // A cut inside the Timestamp: names the nested field.
  Status s = d->decode(good.data(), 5, &v);
  ASSERT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message, "timestamp")) << s.message;
  // A length that runs past the end.
  const ByteArray lying = {0x12, 0xFF, 0xFF, 0x03, 0x00};  // data, length 65535
  s = decodeBytes(*d, lying, &v);
  ASSERT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message, "field 'data' (number 2) at offset 0: length 65535 exceeds the 1 bytes left"))
      << s.message;
  // Random garbage: never a crash, errors carry the topic.
  std::mt19937 rng(1234);
  int errors = 0;
  for (int i = 0; i < 2000; ++i) {
    ByteArray junk(rng() % 64);
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    Status r = decodeBytes(*d, junk, &v);
    if (!r) {
      ++errors;
      EXPECT_TRUE(contains(r.message, "topic '/camera/image/compressed': foxglove.CompressedImage")) << r.message;
    }
  }
  EXPECT_GT(errors, 0);
}

TEST(ProtobufDecode, BadSchemasAreErrors) {
  std::unique_ptr<MessageDecoder> d;
  const Schema junk = makeSchema("foxglove.CompressedImage", "protobuf", {0xFF, 0xFF, 0xFF});
  Status s = makeDecoder(&junk, makeChannel("/cam", "protobuf"), &d);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "not a binary google.protobuf.FileDescriptorSet")) << s.message;

  s = protobufDecoder({timestampFile(), compressedImageFile(true)}, "foxglove.RawImage", &d);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "'foxglove.RawImage' is not defined")) << s.message;

  // A type that is defined nowhere: the build error names it.
  pb::FileDescriptorProto broken = compressedImageFile(false, ".foxglove.Nowhere");
  s = protobufDecoder({broken}, "foxglove.CompressedImage", &d);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "foxglove.Nowhere")) << s.message;
}

// ---------------------------------------------------------------------------------------------------------------
// json

const char* const kCompressedImageJsonSchema = R"({
  "title": "foxglove.CompressedImage",
  "type": "object",
  "$defs": {"Blob": {"type": "string", "contentEncoding": "base64"}},
  "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
    "frame_id": {"type": "string"},
    "data": {"type": "string", "contentEncoding": "base64"},
    "format": {"type": "string"},
    "frames": {"type": "array", "items": {"type": "object",
               "properties": {"data": {"type": "string", "contentEncoding": "base64"}}}},
    "chunks": {"type": "array", "items": {"type": "string", "contentEncoding": "base64"}},
    "blob": {"$ref": "#/$defs/Blob"},
    "note": {"type": "string"}
  }
})";

const char* const kCompressedImageJson =
    R"({"timestamp":{"sec":1700000000,"nsec":5},"frame_id":"cam","data":"AAEC//4=","format":"png",)"
    R"("frames":[{"data":"3q2+7w=="},{"data":""}],"chunks":["AQ==","AgM="],"blob":"Zm9v","note":"AAEC",)"
    R"("n":[-3,18446744073709551615,1.5,null,true]})";

std::unique_ptr<MessageDecoder> jsonDecoder(const char* schema_text) {
  std::unique_ptr<MessageDecoder> d;
  if (schema_text == nullptr) {
    Status s = makeDecoder(nullptr, makeChannel("/cam/json", "json"), &d);
    EXPECT_TRUE(s.isOk()) << s.message;
  } else {
    const Schema schema = makeSchema("foxglove.CompressedImage", "jsonschema", bytesOf(schema_text));
    Status s = makeDecoder(&schema, makeChannel("/cam/json", "json"), &d);
    EXPECT_TRUE(s.isOk()) << s.message;
  }
  return d;
}

TEST(JsonDecode, SchemaBase64FieldsBecomeBytesAtAnyDepth) {
  auto d = jsonDecoder(kCompressedImageJsonSchema);
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->typeName(), "foxglove.CompressedImage");
  Value v;
  Status s = decodeBytes(*d, bytesOf(kCompressedImageJson), &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(*v.get("data"), Value::bytes({0x00, 0x01, 0x02, 0xFF, 0xFE}));
  EXPECT_EQ(*v.find("frames[0].data"), Value::bytes({0xDE, 0xAD, 0xBE, 0xEF}));
  EXPECT_EQ(*v.find("frames[1].data"), Value::bytes({}));
  EXPECT_EQ(*v.get("chunks"), Value::array({Value::bytes({1}), Value::bytes({2, 3})}));
  EXPECT_EQ(*v.get("blob"), Value::bytes(bytesOf("foo")));
  EXPECT_EQ(*v.get("note"), Value::string("AAEC"));  // no contentEncoding: stays a string
  EXPECT_EQ(*v.find("timestamp.sec"), Value::int64(1700000000));
  EXPECT_EQ(*v.get("n"), Value::array({Value::int64(-3), Value::uint64(UINT64_MAX), Value::real(1.5), Value(),
                                       Value::boolean(true)}));
  EXPECT_EQ(v.objectPtr()->front().first, "timestamp");  // member order kept

  CompressedImage image;
  ASSERT_TRUE(fromValue(v, &image).isOk());
  EXPECT_EQ(image.stamp.sec, 1700000000);
  EXPECT_EQ(image.stamp.nsec, 5u);
  EXPECT_EQ(image.frame_id, "cam");
  EXPECT_EQ(image.format, "png");
  EXPECT_EQ(image.data, (ByteArray{0x00, 0x01, 0x02, 0xFF, 0xFE}));
}

TEST(JsonDecode, InvalidBase64WhereTheSchemaSaysBase64) {
  auto d = jsonDecoder(kCompressedImageJsonSchema);
  Value v;
  Status s = decodeBytes(*d, bytesOf(R"({"frames":[{"data":"AQ=="},{"data":"not base64!"}]})"), &v);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "topic '/cam/json'")) << s.message;
  EXPECT_TRUE(contains(s.message, "field 'frames[1].data'")) << s.message;
}

TEST(JsonDecode, WithoutSchemaStringsStayStrings) {
  auto d = jsonDecoder(nullptr);
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->typeName(), "");
  Value v;
  ASSERT_TRUE(decodeBytes(*d, bytesOf(kCompressedImageJson), &v).isOk());
  EXPECT_EQ(*v.get("data"), Value::string("AAEC//4="));
  CompressedImage image;  // the typed accessor still reads a base64 string as bytes
  ASSERT_TRUE(fromValue(v, &image).isOk());
  EXPECT_EQ(image.data, (ByteArray{0x00, 0x01, 0x02, 0xFF, 0xFE}));
}

TEST(JsonDecode, GarbageAndEveryTruncationAreErrors) {
  auto d = jsonDecoder(kCompressedImageJsonSchema);
  const ByteArray good = bytesOf(kCompressedImageJson);
  Value v;
  ASSERT_TRUE(decodeBytes(*d, good, &v).isOk());
  for (size_t n = 0; n < good.size(); ++n) {
    Status s = d->decode(good.data(), n, &v);
    ASSERT_FALSE(s.isOk()) << n;
    EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
    EXPECT_TRUE(contains(s.message, "at byte")) << s.message;
  }
  Status s = decodeBytes(*d, {0xFF, 0x00, 0x7B}, &v);
  EXPECT_FALSE(s.isOk());
  // Nesting deep enough to overflow a recursive converter is refused, not crashed on.
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  s = decodeBytes(*d, bytesOf(deep), &v);
  EXPECT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message, "nesting deeper than")) << s.message;
  // A bad schema is an error when the decoder is made.
  const Schema bad = makeSchema("x", "jsonschema", bytesOf("{\"type\":"));
  std::unique_ptr<MessageDecoder> none;
  s = makeDecoder(&bad, makeChannel("/j", "json"), &none);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "topic '/j'")) << s.message;
}

// ---------------------------------------------------------------------------------------------------------------
// ros1

const std::string kSeparator(80, '=');

const std::string kHeaderMsg =
    "# Standard metadata for higher-level stamped data types.\n"
    "uint32 seq # sequence ID\n"
    "time stamp\n"
    "string frame_id\n";

const std::string kImuDefinition =
    "Header header\n"
    "\n"
    "geometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance # Row major about x, y, z axes\n"
    "\n"
    "geometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance # Row major about x, y, z axes\n"
    "\n"
    "geometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance # Row major x, y z \n" +
    kSeparator + "\nMSG: std_msgs/Header\n" + kHeaderMsg + kSeparator +
    "\nMSG: geometry_msgs/Quaternion\n"
    "# This represents an orientation in free space in quaternion form.\n"
    "\n"
    "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n" +
    kSeparator + "\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z";

TEST(Ros1Md5, KnownValues) {
  std::string md5;
  ASSERT_TRUE(ros1Md5("std_msgs/String", "string data\n", &md5).isOk());
  EXPECT_EQ(md5, "992ce8a1687cec8c8bd883ec73ca41d1");
  ASSERT_TRUE(ros1Md5("std_msgs/Header", kHeaderMsg, &md5).isOk());
  EXPECT_EQ(md5, "2176decaecbce78abc3b96ef049fabed");
  ASSERT_TRUE(ros1Md5("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w", &md5).isOk());
  EXPECT_EQ(md5, "a779879fadf0160734f906b8c19c7004");
  Status s = ros1Md5("sensor_msgs/Imu", kImuDefinition, &md5);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(md5, "6a62c6daae103f4ff57a132d6f95cec2");
  // Without the std_msgs/Header section (it is built in) and with CRLF line ends.
  std::string crlf;
  for (char c : "Header header\nstring x\n") {
    if (c == '\n') crlf += '\r';
    if (c != '\0') crlf += c;
  }
  std::string with, without;
  ASSERT_TRUE(ros1Md5("a/B", crlf, &without).isOk());
  ASSERT_TRUE(
      ros1Md5("a/B", "Header header\nstring x\n" + kSeparator + "\nMSG: std_msgs/Header\n" + kHeaderMsg, &with).isOk());
  EXPECT_EQ(with, without);
}

TEST(Ros1Md5, ConstantsComesFirstAndStringConstantsKeepTheirHash) {
  // Constants go first whatever their place, values as written (trimmed); the values below are
  // sensor_msgs/NavSatStatus and NavSatFix.
  const std::string status =
      "int8 STATUS_NO_FIX =  -1        # unable to fix position\n"
      "int8 STATUS_FIX =      0        # unaugmented fix\n"
      "int8 STATUS_SBAS_FIX = 1        # with satellite-based augmentation\n"
      "int8 STATUS_GBAS_FIX = 2        # with ground-based augmentation\n"
      "int8 status\n"
      "uint16 SERVICE_GPS =     1\n"
      "uint16 SERVICE_GLONASS = 2\n"
      "uint16 SERVICE_COMPASS = 4      # includes BeiDou.\n"
      "uint16 SERVICE_GALILEO = 8\n"
      "uint16 service\n";
  std::string md5;
  ASSERT_TRUE(ros1Md5("sensor_msgs/NavSatStatus", status, &md5).isOk());
  EXPECT_EQ(md5, "331cdbddfa4bc96ffc3b9ad98900a54c");
  const std::string fix =
      "Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\n"
      "float64 altitude\nfloat64[9] position_covariance\n"
      "uint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\n"
      "uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n"
      "uint8 position_covariance_type\n" +
      kSeparator + "\nMSG: std_msgs/Header\n" + kHeaderMsg + kSeparator + "\nMSG: sensor_msgs/NavSatStatus\n" + status;
  ASSERT_TRUE(ros1Md5("sensor_msgs/NavSatFix", fix, &md5).isOk());
  EXPECT_EQ(md5, "2d3a8cd499b9b4a0249fb98fd05cfa48");
  // A string constant takes the rest of the line, '#' included: md5("string FOO=bar # not a comment\nint32 x").
  ASSERT_TRUE(ros1Md5("a/B", "int32 x\nstring FOO = bar # not a comment\n", &md5).isOk());
  EXPECT_EQ(md5, "091deebdeb5a6a484cd71e15082f7a87");
  // The deprecated byte / char stay as written (std_msgs/Byte and std_msgs/Char).
  ASSERT_TRUE(ros1Md5("std_msgs/Byte", "byte data\n", &md5).isOk());
  EXPECT_EQ(md5, "ad736a2e8818154c487bb80fe42ce43b");
  ASSERT_TRUE(ros1Md5("std_msgs/Char", "char data\n", &md5).isOk());
  EXPECT_EQ(md5, "1bf77f25acecdedba0e224b162199717");
  // Arrays of messages hash as "md5 name"; an unqualified type outside its package resolves to the only section of
  // that short name. Expected: md5("byte[] b\nchar[4] c\n4a842b65f413084dc2b10fb484ea7f17 points\n"
  // "4a842b65f413084dc2b10fb484ea7f17 pair\nduration d"), 4a84... being geometry_msgs/Point.
  const std::string arrays = "byte[] b\nchar[4] c\nPoint[] points\ngeometry_msgs/Point[2] pair\nduration d\n" +
                             kSeparator + "\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z";
  ASSERT_TRUE(ros1Md5("test_msgs/Arrays", arrays, &md5).isOk());
  EXPECT_EQ(md5, "327eb18c2712efc071e27f08bd00279c");
}

TEST(Ros1Md5, AcceptsTheMd5OfFoxgloveRosmsgForByteAndChar) {
  // @foxglove/rosmsg 5.0.5 md5() spells byte / char as int8 / uint8 (fields and constants, nested types too);
  // a channel whose writer used it still opens. Values from that md5().
  std::unique_ptr<Ros1Decoder> foo;
  ASSERT_TRUE(Ros1Decoder::create("/t", "p/Foo", "byte[] x\n", &foo).isOk());
  EXPECT_TRUE(foo->matchesMd5("f06f5b7b421bec459895067bef76c138"));  // md5("int8[] x")
  EXPECT_TRUE(foo->matchesMd5(foo->md5()));
  EXPECT_NE(foo->md5(), "f06f5b7b421bec459895067bef76c138");
  std::unique_ptr<Ros1Decoder> consts;
  ASSERT_TRUE(Ros1Decoder::create("/t", "p/C", "byte A=1\nchar B=2\nbyte x\n", &consts).isOk());
  EXPECT_TRUE(consts->matchesMd5("7ef4d693d6472eb70cde81b331adace0"));
  EXPECT_FALSE(consts->matchesMd5("0863f5236a56d0e9acb879e5e0755098"));  // half-normalised: no
  std::unique_ptr<Ros1Decoder> nested;
  ASSERT_TRUE(Ros1Decoder::create("/t", "p/N", "Foo f\n" + kSeparator + "\nMSG: p/Foo\nbyte[] x\n", &nested).isOk());
  EXPECT_TRUE(nested->matchesMd5("677a2713118810dc8f541a79f9a38209"));
  EXPECT_TRUE(nested->matchesMd5("*"));
  EXPECT_FALSE(nested->matchesMd5("677a2713118810dc8f541a79f9a38208"));
}

TEST(Ros1Md5, BadDefinitionsAreErrors) {
  std::string md5;
  Status s = ros1Md5("a/B", "geometry_msgs/Pose pose\n", &md5);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "a/B: a/B: field 'pose': type 'geometry_msgs/Pose' is not defined")) << s.message;
  s = ros1Md5("a/B", "a/C c\n" + kSeparator + "\nMSG: a/C\nB[] loop\n", &md5);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "contains itself")) << s.message;
  s = ros1Md5("a/B", "int32 x y\n", &md5);
  EXPECT_TRUE(contains(s.message, "line 1")) << s.message;
  s = ros1Md5("a/B", "int32[x] v\n", &md5);
  EXPECT_TRUE(contains(s.message, "bad array length")) << s.message;
  s = ros1Md5("a/B", "time T=3\n", &md5);
  EXPECT_TRUE(contains(s.message, "not a constant type")) << s.message;
  s = ros1Md5("a/B", "int32 x\n" + kSeparator + "\nint32 y\n", &md5);
  EXPECT_TRUE(contains(s.message, "expected 'MSG: pkg/Type'")) << s.message;
}

/// ROS 1 wire format by hand.
class Ros1Bytes {
 public:
  Ros1Bytes& u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<uint8_t>(v >> (8 * i)));
    return *this;
  }
  Ros1Bytes& f64(double d) {
    uint64_t v = 0;
    std::memcpy(&v, &d, sizeof(v));
    for (int i = 0; i < 8; ++i) bytes.push_back(static_cast<uint8_t>(v >> (8 * i)));
    return *this;
  }
  Ros1Bytes& str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    bytes.insert(bytes.end(), s.begin(), s.end());
    return *this;
  }
  ByteArray bytes;
};

ByteArray imuBytes() {
  Ros1Bytes b;
  b.u32(17).u32(1700000000).u32(250000000).str("imu_link");  // header
  b.f64(0.0).f64(0.0).f64(0.70710678).f64(0.70710678);       // orientation x y z w
  for (int i = 0; i < 9; ++i) b.f64(i == 0 || i == 4 || i == 8 ? 0.01 : 0.0);
  b.f64(0.1).f64(-0.2).f64(0.3);  // angular velocity
  for (int i = 0; i < 9; ++i) b.f64(i * 1.0);
  b.f64(0.5).f64(0.25).f64(9.81);  // linear acceleration
  for (int i = 0; i < 9; ++i) b.f64(-i * 1.0);
  return b.bytes;
}

std::unique_ptr<MessageDecoder> imuDecoder(KeyValueMap metadata = {}) {
  const Schema schema = makeSchema("sensor_msgs/Imu", "ros1msg", bytesOf(kImuDefinition));
  std::unique_ptr<MessageDecoder> d;
  Status s = makeDecoder(&schema, makeChannel("/imu", "ros1", std::move(metadata)), &d);
  EXPECT_TRUE(s.isOk()) << s.message;
  return d;
}

TEST(Ros1Decode, SensorMsgsImu) {
  auto d = imuDecoder({{"md5sum", "6a62c6daae103f4ff57a132d6f95cec2"}, {"callerid", "/phone"}});
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->typeName(), "sensor_msgs/Imu");
  const auto* ros1 = dynamic_cast<const Ros1Decoder*>(d.get());
  ASSERT_NE(ros1, nullptr);
  EXPECT_EQ(ros1->md5(), "6a62c6daae103f4ff57a132d6f95cec2");

  const ByteArray bytes = imuBytes();
  ASSERT_EQ(bytes.size(), 12u + 12u + 4 * 8 + 3 * 9 * 8 + 2 * 3 * 8);
  Value v;
  Status s = decodeBytes(*d, bytes, &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(*v.find("header.seq"), Value::uint64(17));
  EXPECT_EQ(*v.find("header.stamp.secs"), Value::uint64(1700000000));
  EXPECT_EQ(*v.find("header.stamp.nsecs"), Value::uint64(250000000));
  EXPECT_EQ(*v.find("header.frame_id"), Value::string("imu_link"));
  EXPECT_EQ(*v.find("orientation.w"), Value::real(0.70710678));
  EXPECT_EQ(v.get("orientation_covariance")->size(), 9u);
  EXPECT_EQ(*v.find("linear_acceleration.z"), Value::real(9.81));

  Imu imu;
  s = fromValue(v, &imu);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(imu.stamp.sec, 1700000000);
  EXPECT_EQ(imu.stamp.nsec, 250000000u);
  EXPECT_EQ(imu.frame_id, "imu_link");
  EXPECT_EQ(imu.orientation.z, 0.70710678);
  EXPECT_EQ(imu.orientation.w, 0.70710678);
  EXPECT_EQ(imu.orientation.x, 0.0);
  EXPECT_EQ(imu.orientation_covariance[4], 0.01);
  EXPECT_EQ(imu.orientation_covariance[5], 0.0);
  EXPECT_EQ(imu.angular_velocity.y, -0.2);
  EXPECT_EQ(imu.angular_velocity_covariance[8], 8.0);
  EXPECT_EQ(imu.linear_acceleration.x, 0.5);
  EXPECT_EQ(imu.linear_acceleration_covariance[3], -3.0);
}

TEST(Ros1Decode, StdMsgsStringAndByteArrays) {
  const Schema schema = makeSchema("std_msgs/String", "ros1msg", bytesOf("string data\n"));
  std::unique_ptr<MessageDecoder> d;
  ASSERT_TRUE(
      makeDecoder(&schema, makeChannel("/chatter", "ros1", {{"md5sum", "992CE8A1687CEC8C8BD883EC73CA41D1"}}), &d)
          .isOk());
  Value v;
  ASSERT_TRUE(decodeBytes(*d, Ros1Bytes().str("hello").bytes, &v).isOk());
  EXPECT_EQ(toJson(v).dump(), R"({"data":"hello"})");

  const Schema arrays =
      makeSchema("test_msgs/Arrays", "ros1msg",
                 bytesOf("uint8[] blob\nchar[2] pair\nint8[] signed_bytes\nduration d\nbool ok\nint16 i\nfloat32 f\n"));
  ASSERT_TRUE(makeDecoder(&arrays, makeChannel("/arrays", "ros1"), &d).isOk());
  Ros1Bytes b;
  b.u32(3);
  b.bytes.insert(b.bytes.end(), {0x00, 0xFF, 0x10, 'h', 'i'});
  b.u32(2);
  b.bytes.insert(b.bytes.end(), {0xFF, 0x01});
  b.u32(static_cast<uint32_t>(-2)).u32(static_cast<uint32_t>(-500));
  b.bytes.insert(b.bytes.end(), {0x01, 0xFE, 0xFF});  // bool true, int16 -2
  const float f = 0.25f;
  uint32_t bits = 0;
  std::memcpy(&bits, &f, sizeof(bits));
  b.u32(bits);
  Status s = decodeBytes(*d, b.bytes, &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(*v.get("blob"), Value::bytes({0x00, 0xFF, 0x10}));
  EXPECT_EQ(*v.get("pair"), Value::bytes({'h', 'i'}));
  EXPECT_EQ(*v.get("signed_bytes"), Value::array({Value::int64(-1), Value::int64(1)}));
  EXPECT_EQ(*v.find("d.secs"), Value::int64(-2));
  EXPECT_EQ(*v.find("d.nsecs"), Value::int64(-500));
  EXPECT_EQ(*v.get("ok"), Value::boolean(true));
  EXPECT_EQ(*v.get("i"), Value::int64(-2));
  EXPECT_EQ(*v.get("f"), Value::real(0.25));
}

TEST(Ros1Decode, Md5MismatchIsAnError) {
  const Schema schema = makeSchema("sensor_msgs/Imu", "ros1msg", bytesOf(kImuDefinition));
  std::unique_ptr<MessageDecoder> d;
  Status s = makeDecoder(&schema, makeChannel("/imu", "ros1", {{"md5sum", "0123456789abcdef0123456789abcdef"}}), &d);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "topic '/imu'")) << s.message;
  EXPECT_TRUE(contains(s.message, "0123456789abcdef0123456789abcdef")) << s.message;
  EXPECT_TRUE(contains(s.message, "6a62c6daae103f4ff57a132d6f95cec2")) << s.message;
  s = makeDecoder(&schema, makeChannel("/imu", "ros1", {{"md5sum", "*"}}), &d);
  EXPECT_TRUE(s.isOk()) << s.message;
}

TEST(Ros1Decode, EveryTruncationTrailingBytesAndGarbageAreErrors) {
  auto d = imuDecoder();
  const ByteArray good = imuBytes();
  Value v;
  for (size_t n = 0; n < good.size(); ++n) {
    Status s = d->decode(good.data(), n, &v);
    ASSERT_FALSE(s.isOk()) << n;
    EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
    EXPECT_TRUE(contains(s.message, "topic '/imu': sensor_msgs/Imu (ros1): field '")) << s.message;
  }
  Status s = d->decode(good.data(), 10, &v);  // inside the stamp (bytes 4..11)
  EXPECT_TRUE(contains(s.message, "field 'header.stamp' at offset 4 of 10: time needs 8 bytes, 6 left")) << s.message;
  s = d->decode(good.data(), good.size() - 1, &v);
  EXPECT_TRUE(contains(s.message, "field 'linear_acceleration_covariance' at offset")) << s.message;

  ByteArray longer = good;
  longer.push_back(0);
  s = decodeBytes(*d, longer, &v);
  EXPECT_TRUE(contains(s.message, "1 bytes left over")) << s.message;

  // A string length far beyond the buffer: refused before allocating.
  Ros1Bytes huge;
  huge.u32(1).u32(2).u32(3).u32(0xFFFFFFF0u);
  s = decodeBytes(*d, huge.bytes, &v);
  EXPECT_TRUE(contains(s.message, "field 'header.frame_id' at offset 12")) << s.message;
  EXPECT_TRUE(contains(s.message, "string length 4294967280 exceeds the 0 bytes left")) << s.message;

  // An array count far beyond the buffer (each element takes at least 4 + 8 bytes).
  const Schema named =
      makeSchema("a/List", "ros1msg", bytesOf("Named[] v\n" + kSeparator + "\nMSG: a/Named\nstring name\nfloat64 x\n"));
  std::unique_ptr<MessageDecoder> pd;
  ASSERT_TRUE(makeDecoder(&named, makeChannel("/list", "ros1"), &pd).isOk());
  s = decodeBytes(*pd, Ros1Bytes().u32(0x7FFFFFFF).str("ab").f64(1).bytes, &v);
  EXPECT_TRUE(contains(s.message,
                       "topic '/list': a/List (ros1): field 'v' at offset 0 of 18: array of 2147483647 "
                       "elements (at least 12 bytes each) exceeds the 14 bytes left"))
      << s.message;
  s = decodeBytes(*pd, Ros1Bytes().u32(2).str("ab").f64(1).str("cdefgh").bytes, &v);
  EXPECT_TRUE(contains(s.message, "field 'v[1].x' at offset 28 of 28: float64 needs 8 bytes, 0 left")) << s.message;
  ASSERT_TRUE(decodeBytes(*pd, Ros1Bytes().u32(2).str("ab").f64(1).str("cdefgh").f64(2).bytes, &v).isOk());
  EXPECT_EQ(*v.find("v[1].name"), Value::string("cdefgh"));

  std::mt19937 rng(99);
  for (int i = 0; i < 2000; ++i) {
    ByteArray junk(rng() % 400);
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    EXPECT_FALSE(decodeBytes(*d, junk, &v).isOk());  // the size never matches by chance here
    (void)decodeBytes(*pd, junk, &v);                // never a crash
  }
}

// ---------------------------------------------------------------------------------------------------------------
// makeDecoder dispatch

TEST(MakeDecoder, UnsupportedCombinations) {
  std::unique_ptr<MessageDecoder> d;
  const Schema ros2 = makeSchema("sensor_msgs/msg/Imu", "ros2msg", bytesOf("float64 x"));
  Status s = makeDecoder(&ros2, makeChannel("/imu2", "cdr"), &d);
  EXPECT_EQ(s.code, StatusCode::kUnsupported);
  EXPECT_TRUE(contains(s.message, "topic '/imu2'")) << s.message;
  EXPECT_TRUE(contains(s.message, "'cdr'")) << s.message;
  EXPECT_TRUE(contains(s.message, "sensor_msgs/msg/Imu")) << s.message;
  EXPECT_TRUE(contains(s.message, "'ros2msg'")) << s.message;

  EXPECT_EQ(makeDecoder(nullptr, makeChannel("/p", "protobuf"), &d).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeDecoder(nullptr, makeChannel("/r", "ros1"), &d).code, StatusCode::kUnsupported);
  const Schema json_schema = makeSchema("x", "jsonschema", bytesOf("{}"));
  EXPECT_EQ(makeDecoder(&json_schema, makeChannel("/p", "protobuf"), &d).code, StatusCode::kUnsupported);
  const Schema proto_schema = makeSchema("x", "protobuf", {});
  EXPECT_EQ(makeDecoder(&proto_schema, makeChannel("/j", "json"), &d).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeDecoder(nullptr, makeChannel("/c", "cbor"), &d).code, StatusCode::kUnsupported);
}

// ---------------------------------------------------------------------------------------------------------------
// typed accessors

Value parseJson(const std::string& text) {
  std::unique_ptr<MessageDecoder> d;
  EXPECT_TRUE(makeDecoder(nullptr, makeChannel("/t", "json"), &d).isOk());
  Value v;
  Status s = decodeBytes(*d, bytesOf(text), &v);
  EXPECT_TRUE(s.isOk()) << s.message;
  return v;
}

TEST(Typed, TimeForms) {
  Time t;
  ASSERT_TRUE(fromValue(parseJson(R"({"seconds":-5,"nanos":7})"), &t).isOk());
  EXPECT_EQ(t.sec, -5);
  EXPECT_EQ(t.nsec, 7u);
  ASSERT_TRUE(fromValue(parseJson(R"({"sec":10,"nsec":999999999})"), &t).isOk());
  EXPECT_EQ(t.sec, 10);
  EXPECT_EQ(t.nsec, 999999999u);
  ASSERT_TRUE(fromValue(parseJson(R"({"secs":3,"nsecs":4})"), &t).isOk());
  EXPECT_EQ(t.sec, 3);
  EXPECT_EQ(t.nsec, 4u);
  Status s = fromValue(parseJson(R"({"sec":1,"nsec":1000000000})"), &t);
  EXPECT_TRUE(contains(s.message, "Time: field 'nsec'")) << s.message;
  s = fromValue(parseJson(R"({"sec":1})"), &t);
  EXPECT_TRUE(contains(s.message, "Time: field 'nsec': missing")) << s.message;
  s = fromValue(parseJson(R"({"s":1})"), &t);
  EXPECT_FALSE(s.isOk());
}

TEST(Typed, CameraCalibrationChecksArrayLengths) {
  const std::string base =
      R"({"timestamp":{"sec":1,"nsec":2},"frame_id":"cam","width":640,"height":480,"distortion_model":"plumb_bob",)"
      R"("D":[0.1,-0.2,0,0,0],"K":[500,0,320,0,500,240,0,0,1],"R":[1,0,0,0,1,0,0,0,1],)";
  CameraCalibration c;
  Status s = fromValue(parseJson(base + R"("P":[500,0,320,0,0,500,240,0,0,0,1,0]})"), &c);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(c.width, 640u);
  EXPECT_EQ(c.height, 480u);
  EXPECT_EQ(c.distortion_model, "plumb_bob");
  EXPECT_EQ(c.D, (std::vector<double>{0.1, -0.2, 0, 0, 0}));
  EXPECT_EQ(c.K[2], 320.0);
  EXPECT_EQ(c.K[8], 1.0);
  EXPECT_EQ(c.P[6], 240.0);
  s = fromValue(parseJson(base + R"("P":[500,0,320,0,0,500,240,0,0,0,1]})"), &c);
  EXPECT_EQ(s.code, StatusCode::kInvalidRecord);
  EXPECT_TRUE(contains(s.message, "CameraCalibration: field 'P': expected an array of 12 numbers, got an array of 11"))
      << s.message;
  s = fromValue(parseJson(base + R"("P":[500,0,320,0,0,500,240,0,0,0,1,"x"]})"), &c);
  EXPECT_TRUE(contains(s.message, "field 'P[11]': expected a number, got string")) << s.message;
  s = fromValue(parseJson(R"({"timestamp":{"sec":1,"nsec":2},"frame_id":"cam","width":-1})"), &c);
  EXPECT_TRUE(contains(s.message, "field 'width': expected an integer in [0, 4294967295], got -1")) << s.message;
}

TEST(Typed, PoseTransformLocationAudio) {
  PoseInFrame pose;
  Status s = fromValue(parseJson(R"({"timestamp":{"sec":5,"nsec":6},"frame_id":"map","pose":{)"
                                 R"("position":{"x":1,"y":2,"z":3},"orientation":{"x":0,"y":0,"z":0,"w":1}}})"),
                       &pose);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(pose.frame_id, "map");
  EXPECT_EQ(pose.position.y, 2.0);
  EXPECT_EQ(pose.orientation.w, 1.0);
  s = fromValue(parseJson(R"({"timestamp":{"sec":5,"nsec":6},"frame_id":"map","pose":{"position":{"x":1,"y":2}}})"),
                &pose);
  EXPECT_TRUE(contains(s.message, "PoseInFrame: field 'pose.position.z': missing")) << s.message;

  // Foxglove form and ROS 1 geometry_msgs/TransformStamped form.
  FrameTransform tf;
  s = fromValue(parseJson(R"({"timestamp":{"sec":1,"nsec":0},"parent_frame_id":"world","child_frame_id":"phone",)"
                          R"("translation":{"x":1,"y":0,"z":0},"rotation":{"x":0,"y":0,"z":1,"w":0}})"),
                &tf);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(tf.parent_frame_id, "world");
  EXPECT_EQ(tf.child_frame_id, "phone");
  EXPECT_EQ(tf.rotation.z, 1.0);
  EXPECT_EQ(tf.rotation.w, 0.0);
  s = fromValue(parseJson(R"({"header":{"seq":1,"stamp":{"secs":9,"nsecs":8},"frame_id":"odom"},)"
                          R"("child_frame_id":"base","transform":{"translation":{"x":0,"y":2,"z":0},)"
                          R"("rotation":{"x":0,"y":0,"z":0,"w":1}}})"),
                &tf);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(tf.stamp.sec, 9);
  EXPECT_EQ(tf.stamp.nsec, 8u);
  EXPECT_EQ(tf.parent_frame_id, "odom");
  EXPECT_EQ(tf.translation.y, 2.0);

  LocationFix fix;
  const std::string fix_json =
      R"({"timestamp":{"sec":1,"nsec":0},"frame_id":"gps","latitude":48.1,"longitude":11.5,"altitude":520,)"
      R"("position_covariance":[1,0,0,0,1,0,0,0,4],"position_covariance_type":)";
  s = fromValue(parseJson(fix_json + "2}"), &fix);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(fix.latitude, 48.1);
  EXPECT_EQ(fix.altitude, 520.0);
  EXPECT_EQ(fix.position_covariance[8], 4.0);
  EXPECT_EQ(fix.position_covariance_type, 2);
  s = fromValue(parseJson(fix_json + "\"KNOWN\"}"), &fix);  // the protobuf enum decodes to its name
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(fix.position_covariance_type, 3);
  s = fromValue(parseJson(fix_json + "7}"), &fix);
  EXPECT_TRUE(contains(s.message, "field 'position_covariance_type'")) << s.message;

  RawAudio audio;
  s = fromValue(parseJson(R"({"timestamp":{"sec":1,"nsec":0},"data":"AAEC","format":"pcm-s16",)"
                          R"("sample_rate":48000,"number_of_channels":2})"),
                &audio);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(audio.data, (ByteArray{0, 1, 2}));
  EXPECT_EQ(audio.sample_rate, 48000u);
  EXPECT_EQ(audio.number_of_channels, 2u);
}

TEST(Typed, ImuFromJsonWithTimestamp) {
  const std::string nine = "[0,0,0,0,0,0,0,0,0]";
  Imu imu;
  Status s =
      fromValue(parseJson(R"({"timestamp":{"sec":2,"nsec":3},"orientation":{"x":0,"y":0,"z":0,"w":1},)"
                          R"("orientation_covariance":)" +
                          nine + R"(,"angular_velocity":{"x":1,"y":2,"z":3},"angular_velocity_covariance":)" + nine +
                          R"(,"linear_acceleration":{"x":0,"y":0,"z":9.8},"linear_acceleration_covariance":)" +
                          "[-1,0,0,0,0,0,0,0,null]}"),
                &imu);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(imu.stamp.sec, 2);
  EXPECT_EQ(imu.frame_id, "");
  EXPECT_EQ(imu.angular_velocity.z, 3.0);
  EXPECT_EQ(imu.linear_acceleration.z, 9.8);
  EXPECT_EQ(imu.linear_acceleration_covariance[0], -1.0);
  EXPECT_TRUE(std::isnan(imu.linear_acceleration_covariance[8]));  // JSON null: NaN
  s = fromValue(parseJson(R"({"timestamp":{"sec":2,"nsec":3}})"), &imu);
  EXPECT_TRUE(contains(s.message, "Imu: field 'orientation': missing")) << s.message;
  s = fromValue(parseJson("[1,2]"), &imu);
  EXPECT_TRUE(contains(s.message, "Imu: message: expected an object, got array")) << s.message;
}

}  // namespace
}  // namespace mcap
}  // namespace uni_nav
