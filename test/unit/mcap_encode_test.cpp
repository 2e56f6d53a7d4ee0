// Encoders and schemas (encode.h): every struct in every encoding round-trips through the existing decoders and
// typed accessors bit-exactly; schemas written by our Writer read back; the descriptor sets are complete; errors.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/timestamp.pb.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/encode.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/mcap/writer.h"

namespace uni_nav {
namespace mcap {
namespace {

namespace pb = google::protobuf;

const Encoding kAllEncodings[] = {Encoding::kProtobuf, Encoding::kJson, Encoding::kRos1};

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// --- Bit-exact comparison --------------------------------------------------------------------------------------

/// Doubles compare by their bits; NaN read from JSON (written as null) is the canonical quiet NaN, so with
/// `nan_any` any NaN matches any NaN.
struct Same {
  bool nan_any = false;
  std::vector<std::string> diffs;

  void real(const std::string& field, double a, double b) {
    if (nan_any && std::isnan(a) && std::isnan(b)) return;
    uint64_t ba, bb;
    std::memcpy(&ba, &a, 8);
    std::memcpy(&bb, &b, 8);
    if (ba != bb) diffs.push_back(field + ": " + std::to_string(a) + " != " + std::to_string(b));
  }
  template <typename T>
  void eq(const std::string& field, const T& a, const T& b) {
    if (!(a == b)) diffs.push_back(field + " differs");
  }
  template <typename C>
  void reals(const std::string& field, const C& a, const C& b) {
    if (a.size() != b.size()) {
      diffs.push_back(field + ": sizes " + std::to_string(a.size()) + " != " + std::to_string(b.size()));
      return;
    }
    for (size_t i = 0; i < a.size(); ++i) real(field + "[" + std::to_string(i) + "]", a[i], b[i]);
  }
  void time(const std::string& field, const Time& a, const Time& b) {
    eq(field + ".sec", a.sec, b.sec);
    eq(field + ".nsec", a.nsec, b.nsec);
  }
  void vector3(const std::string& field, const Vector3& a, const Vector3& b) {
    real(field + ".x", a.x, b.x);
    real(field + ".y", a.y, b.y);
    real(field + ".z", a.z, b.z);
  }
  void quaternion(const std::string& field, const Quaternion& a, const Quaternion& b) {
    real(field + ".x", a.x, b.x);
    real(field + ".y", a.y, b.y);
    real(field + ".z", a.z, b.z);
    real(field + ".w", a.w, b.w);
  }

  void operator()(const CompressedImage& a, const CompressedImage& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    eq("format", a.format, b.format);
    eq("data", a.data, b.data);
  }
  void operator()(const RawImage& a, const RawImage& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    eq("width", a.width, b.width);
    eq("height", a.height, b.height);
    eq("encoding", a.encoding, b.encoding);
    eq("step", a.step, b.step);
    eq("data", a.data, b.data);
  }
  void operator()(const CameraCalibration& a, const CameraCalibration& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    eq("width", a.width, b.width);
    eq("height", a.height, b.height);
    eq("distortion_model", a.distortion_model, b.distortion_model);
    reals("D", a.D, b.D);
    reals("K", a.K, b.K);
    reals("R", a.R, b.R);
    reals("P", a.P, b.P);
  }
  void operator()(const PoseInFrame& a, const PoseInFrame& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    vector3("position", a.position, b.position);
    quaternion("orientation", a.orientation, b.orientation);
  }
  void operator()(const FrameTransform& a, const FrameTransform& b) {
    time("stamp", a.stamp, b.stamp);
    eq("parent_frame_id", a.parent_frame_id, b.parent_frame_id);
    eq("child_frame_id", a.child_frame_id, b.child_frame_id);
    vector3("translation", a.translation, b.translation);
    quaternion("rotation", a.rotation, b.rotation);
  }
  void operator()(const LocationFix& a, const LocationFix& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    real("latitude", a.latitude, b.latitude);
    real("longitude", a.longitude, b.longitude);
    real("altitude", a.altitude, b.altitude);
    reals("position_covariance", a.position_covariance, b.position_covariance);
    eq("position_covariance_type", int{a.position_covariance_type}, int{b.position_covariance_type});
  }
  void operator()(const RawAudio& a, const RawAudio& b) {
    time("stamp", a.stamp, b.stamp);
    eq("data", a.data, b.data);
    eq("format", a.format, b.format);
    eq("sample_rate", a.sample_rate, b.sample_rate);
    eq("number_of_channels", a.number_of_channels, b.number_of_channels);
  }
  void operator()(const Imu& a, const Imu& b) {
    time("stamp", a.stamp, b.stamp);
    eq("frame_id", a.frame_id, b.frame_id);
    quaternion("orientation", a.orientation, b.orientation);
    reals("orientation_covariance", a.orientation_covariance, b.orientation_covariance);
    vector3("angular_velocity", a.angular_velocity, b.angular_velocity);
    reals("angular_velocity_covariance", a.angular_velocity_covariance, b.angular_velocity_covariance);
    vector3("linear_acceleration", a.linear_acceleration, b.linear_acceleration);
    reals("linear_acceleration_covariance", a.linear_acceleration_covariance, b.linear_acceleration_covariance);
  }

  std::string text() const {
    std::string out;
    for (const std::string& d : diffs) out += d + "\n";
    return out;
  }
};

// --- Sample values: doubles that a lossy encoding would change ---------------------------------------------------

const double kTricky[] = {0.1,
                          -0.0,
                          3.141592653589793,
                          1.0 / 3.0,
                          std::numeric_limits<double>::denorm_min(),
                          std::numeric_limits<double>::max(),
                          -std::numeric_limits<double>::min(),
                          123456789.123456789,
                          -2.5e-300,
                          9007199254740993.0};

double tricky(size_t i) { return kTricky[i % (sizeof(kTricky) / sizeof(kTricky[0]))]; }

ByteArray allBytes(size_t n) {
  ByteArray b(n);
  for (size_t i = 0; i < n; ++i) b[i] = static_cast<uint8_t>((i * 37 + 11) & 0xFF);
  return b;
}

Time stampOf(int k) { return Time{1700000000 + k, static_cast<uint32_t>(999999999 - k)}; }

CompressedImage sampleCompressedImage() {
  CompressedImage m;
  m.stamp = stampOf(1);
  m.frame_id = "camera";
  m.format = "jpeg";
  m.data = allBytes(1000);
  m.data[0] = 0xFF;
  m.data[1] = 0xD8;
  return m;
}

RawImage sampleRawImage() {
  RawImage m;
  m.stamp = stampOf(2);
  m.frame_id = "depth_optical";
  m.width = 5;
  m.height = 3;
  m.encoding = "32FC1";
  m.step = 24;  // padded rows
  m.data = allBytes(72);
  return m;
}

CameraCalibration sampleCalibration() {
  CameraCalibration m;
  m.stamp = stampOf(3);
  m.frame_id = "camera_optical";
  m.width = 1280;
  m.height = 720;
  m.distortion_model = "plumb_bob";
  m.D = {tricky(0), tricky(1), tricky(2), tricky(3), tricky(4)};
  for (size_t i = 0; i < 9; ++i) m.K[i] = tricky(i + 1);
  for (size_t i = 0; i < 9; ++i) m.R[i] = tricky(i + 2);
  for (size_t i = 0; i < 12; ++i) m.P[i] = tricky(i + 3);
  return m;
}

PoseInFrame samplePose() {
  PoseInFrame m;
  m.stamp = stampOf(4);
  m.frame_id = "arkit_world";
  m.position = {tricky(0), tricky(1), tricky(2)};
  m.orientation = {tricky(3), tricky(4), tricky(5), tricky(6)};
  return m;
}

FrameTransform sampleTransform() {
  FrameTransform m;
  m.stamp = stampOf(5);
  m.parent_frame_id = "world";
  m.child_frame_id = "phone";
  m.translation = {tricky(7), tricky(8), tricky(9)};
  m.rotation = {tricky(0), tricky(2), tricky(4), tricky(6)};
  return m;
}

LocationFix sampleFix() {
  LocationFix m;
  m.stamp = stampOf(6);
  m.frame_id = "gps";
  m.latitude = 48.13513;
  m.longitude = 11.58198;
  m.altitude = 519.25;
  for (size_t i = 0; i < 9; ++i) m.position_covariance[i] = tricky(i);
  m.position_covariance_type = 2;
  return m;
}

RawAudio sampleAudio() {
  RawAudio m;
  m.stamp = stampOf(7);
  m.data = allBytes(960);
  m.format = "pcm-s16";
  m.sample_rate = 48000;
  m.number_of_channels = 1;
  return m;
}

Imu sampleImu() {
  Imu m;
  m.stamp = stampOf(8);
  m.frame_id = "imu";
  m.orientation = {tricky(1), tricky(2), tricky(3), tricky(4)};
  m.angular_velocity = {tricky(5), tricky(6), tricky(7)};
  m.linear_acceleration = {tricky(8), tricky(9), 9.80665};
  for (size_t i = 0; i < 9; ++i) {
    m.orientation_covariance[i] = tricky(i);
    m.angular_velocity_covariance[i] = tricky(i + 1);
    m.linear_acceleration_covariance[i] = tricky(i + 2);
  }
  m.orientation_covariance[0] = -1.0;
  return m;
}

template <typename T>
struct TypeName;
template <>
struct TypeName<CompressedImage> {
  static std::string get(Encoding) { return "foxglove.CompressedImage"; }
};
template <>
struct TypeName<RawImage> {
  static std::string get(Encoding) { return "foxglove.RawImage"; }
};
template <>
struct TypeName<CameraCalibration> {
  static std::string get(Encoding) { return "foxglove.CameraCalibration"; }
};
template <>
struct TypeName<PoseInFrame> {
  static std::string get(Encoding) { return "foxglove.PoseInFrame"; }
};
template <>
struct TypeName<FrameTransform> {
  static std::string get(Encoding) { return "foxglove.FrameTransform"; }
};
template <>
struct TypeName<LocationFix> {
  static std::string get(Encoding) { return "foxglove.LocationFix"; }
};
template <>
struct TypeName<RawAudio> {
  static std::string get(Encoding) { return "foxglove.RawAudio"; }
};
template <>
struct TypeName<Imu> {
  static std::string get(Encoding e) { return e == Encoding::kRos1 ? "sensor_msgs/Imu" : "uni_nav.Imu"; }
};

template <typename T>
bool supported(Encoding e) {
  if (std::is_same<T, Imu>::value) return e != Encoding::kProtobuf;
  return e != Encoding::kRos1;
}

Channel channelFor(Encoding e, const std::string& topic, uint16_t schema_id = 1) {
  Channel c;
  c.id = 7;
  c.schema_id = schema_id;
  c.topic = topic;
  c.message_encoding = messageEncoding(e);
  if (e == Encoding::kRos1) c.metadata["md5sum"] = kImuRos1Md5;
  return c;
}

/// makeSchema + encode, then makeDecoder + decode + fromValue: the value read equals `in` bit for bit.
template <typename T>
void expectRoundTrip(const T& in, Encoding e, bool nan_any = false) {
  const std::string type = TypeName<T>::get(e);
  SCOPED_TRACE(type + " / " + messageEncoding(e));
  Schema schema;
  Status s = makeSchema(type, e, &schema);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(schema.id, 0);
  EXPECT_EQ(schema.name, type);
  EXPECT_EQ(schema.encoding, schemaEncoding(e));
  schema.id = 1;
  std::unique_ptr<MessageDecoder> decoder;
  s = makeDecoder(&schema, channelFor(e, "/t"), &decoder);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(decoder->typeName(), type);

  ByteArray bytes;
  s = encode(in, e, &bytes);
  ASSERT_TRUE(s.isOk()) << s.message;
  Value v;
  s = decoder->decode(bytes.data(), bytes.size(), &v);
  ASSERT_TRUE(s.isOk()) << s.message;
  T out;
  s = fromValue(v, &out);
  ASSERT_TRUE(s.isOk()) << s.message;
  Same same;
  same.nan_any = nan_any;
  same(in, out);
  EXPECT_TRUE(same.diffs.empty()) << same.text();
}

template <typename T>
void expectRoundTripEverywhere(const T& in) {
  for (Encoding e : kAllEncodings) {
    if (supported<T>(e)) {
      expectRoundTrip(in, e);
    } else {
      ByteArray bytes;
      Status s = encode(in, e, &bytes);
      EXPECT_EQ(s.code, StatusCode::kUnsupported) << TypeName<T>::get(e) << " " << messageEncoding(e);
    }
  }
}

TEST(Encode, EveryStructInEveryEncodingRoundTripsBitExactly) {
  expectRoundTripEverywhere(sampleCompressedImage());
  expectRoundTripEverywhere(sampleRawImage());
  expectRoundTripEverywhere(sampleCalibration());
  expectRoundTripEverywhere(samplePose());
  expectRoundTripEverywhere(sampleTransform());
  expectRoundTripEverywhere(sampleFix());
  expectRoundTripEverywhere(sampleAudio());
  expectRoundTripEverywhere(sampleImu());
}

TEST(Encode, DefaultAndEmptyValuesRoundTrip) {
  // proto3 leaves zero fields off the wire: they read back as their defaults, nested messages stay present.
  expectRoundTripEverywhere(CompressedImage{});
  expectRoundTripEverywhere(RawImage{});
  CameraCalibration c;  // K, R, P all zero; D empty
  expectRoundTripEverywhere(c);
  PoseInFrame p;
  p.orientation = {0, 0, 0, 0};  // a zero quaternion must not come back as the identity
  expectRoundTripEverywhere(p);
  FrameTransform t;
  t.rotation = {0, 0, 0, 0};
  expectRoundTripEverywhere(t);
  expectRoundTripEverywhere(LocationFix{});
  expectRoundTripEverywhere(RawAudio{});
  expectRoundTripEverywhere(Imu{});
}

TEST(Encode, ExtremeIntegersAndStrings) {
  RawImage r = sampleRawImage();
  r.stamp = Time{std::numeric_limits<int32_t>::max() + int64_t{5}, 0};  // beyond 2038 (fits uint32 for ros1 too)
  r.frame_id = "k\xC3\xB6rper / \xE2\x82\xAC";                          // UTF-8
  expectRoundTrip(r, Encoding::kProtobuf);
  expectRoundTrip(r, Encoding::kJson);
  RawImage wide;
  wide.width = UINT32_MAX;
  wide.height = 0;
  wide.step = UINT32_MAX;
  wide.encoding = "unknown_encoding";
  expectRoundTrip(wide, Encoding::kProtobuf);
  expectRoundTrip(wide, Encoding::kJson);

  PoseInFrame negative = samplePose();
  negative.stamp = Time{-5, 3};  // protobuf Timestamp carries negative seconds
  expectRoundTrip(negative, Encoding::kProtobuf);

  Imu imu = sampleImu();
  imu.stamp = Time{UINT32_MAX, 999999999};
  imu.frame_id = std::string("\xFF\x00 bytes", 8);  // ROS 1 strings are bytes
  expectRoundTrip(imu, Encoding::kRos1);
  for (uint8_t type = 0; type <= 3; ++type) {
    LocationFix f = sampleFix();
    f.position_covariance_type = type;
    expectRoundTrip(f, Encoding::kProtobuf);
    expectRoundTrip(f, Encoding::kJson);
  }
}

TEST(Encode, NaNsKeepTheirBitsInBinaryEncodingsAndReadAsNaNFromJson) {
  const double nan_payload = [] {
    uint64_t bits = 0x7FF800000000BEEFull;
    double d;
    std::memcpy(&d, &bits, 8);
    return d;
  }();
  PoseInFrame p = samplePose();
  p.position.y = nan_payload;
  expectRoundTrip(p, Encoding::kProtobuf);
  Imu imu = sampleImu();
  imu.linear_acceleration_covariance[4] = nan_payload;
  expectRoundTrip(imu, Encoding::kRos1);
  // JSON writes NaN as null (it has no NaN); null reads back as NaN.
  expectRoundTrip(p, Encoding::kJson, /*nan_any=*/true);
  expectRoundTrip(imu, Encoding::kJson, /*nan_any=*/true);
  ByteArray bytes;
  ASSERT_TRUE(encode(p, Encoding::kJson, &bytes).isOk());
  EXPECT_TRUE(contains(std::string(bytes.begin(), bytes.end()), "\"y\":null"));
}

TEST(Encode, Ros1ImuIsTheStandardSerialisation) {
  EXPECT_EQ(std::string(kImuRos1Md5), "6a62c6daae103f4ff57a132d6f95cec2");
  std::string md5;
  Status s = ros1Md5("sensor_msgs/Imu", imuRos1Definition(), &md5);
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(md5, kImuRos1Md5);
  // rosbag's text: the comments, then the sections of the types it uses.
  const std::string& text = imuRos1Definition();
  EXPECT_EQ(text.rfind("# This is a message to hold data from an IMU", 0), 0u);
  const std::string separator(80, '=');
  EXPECT_TRUE(contains(text, separator + "\nMSG: std_msgs/Header\n"));
  EXPECT_TRUE(contains(text, separator + "\nMSG: geometry_msgs/Quaternion\n"));
  EXPECT_TRUE(contains(text, separator + "\nMSG: geometry_msgs/Vector3\n"));

  Imu imu = sampleImu();
  imu.frame_id = "imu";
  ByteArray bytes;
  ASSERT_TRUE(encode(imu, Encoding::kRos1, &bytes).isOk());
  ASSERT_EQ(bytes.size(), 4u + 8u + 4u + 3u + 4 * 8 + 3 * 9 * 8 + 2 * 3 * 8);
  EXPECT_EQ(bytes[0] | bytes[1] | bytes[2] | bytes[3], 0);  // header.seq = 0
  uint32_t secs;
  std::memcpy(&secs, bytes.data() + 4, 4);  // little-endian host (x86-64 / arm64)
  EXPECT_EQ(secs, 1700000008u);
  Schema schema;
  ASSERT_TRUE(makeSchema("sensor_msgs/Imu", Encoding::kRos1, &schema).isOk());
  schema.id = 1;
  std::unique_ptr<MessageDecoder> d;
  ASSERT_TRUE(makeDecoder(&schema, channelFor(Encoding::kRos1, "/imu"), &d).isOk());
  Value v;
  ASSERT_TRUE(d->decode(bytes.data(), bytes.size(), &v).isOk());
  EXPECT_EQ(*v.find("header.seq"), Value::uint64(0));
  EXPECT_EQ(*v.find("header.frame_id"), Value::string("imu"));
}

// --- Descriptor sets ---------------------------------------------------------------------------------------------

const char* const kFoxgloveTypes[] = {
    "foxglove.CompressedImage", "foxglove.RawImage",    "foxglove.CameraCalibration", "foxglove.PoseInFrame",
    "foxglove.FrameTransform",  "foxglove.LocationFix", "foxglove.RawAudio"};

/// The full type names a file's fields reference (".foxglove.Vector3" -> "foxglove.Vector3"), minus its own.
std::set<std::string> referencedTypes(const pb::FileDescriptorProto& f) {
  std::set<std::string> out, own;
  for (const auto& m : f.message_type()) {
    own.insert(f.package() + "." + m.name());
    for (const auto& e : m.enum_type()) own.insert(f.package() + "." + m.name() + "." + e.name());
    for (const auto& field : m.field()) {
      if (!field.type_name().empty()) out.insert(field.type_name().substr(1));
    }
  }
  for (const std::string& o : own) out.erase(o);
  return out;
}

TEST(Schemas, DescriptorSetsAreCompleteWithExactDependencyLists) {
  for (const char* type : kFoxgloveTypes) {
    SCOPED_TRACE(type);
    ByteArray bytes;
    ASSERT_TRUE(foxgloveFileDescriptorSet(type, &bytes).isOk());
    pb::FileDescriptorSet set;
    ASSERT_TRUE(set.ParseFromArray(bytes.data(), static_cast<int>(bytes.size())));
    // Built strictly in order into an empty pool: every dependency is listed and comes first.
    pb::DescriptorPool pool;
    std::map<std::string, std::string> defined_in;  // type -> file
    std::set<std::string> names;
    for (const pb::FileDescriptorProto& f : set.file()) {
      EXPECT_TRUE(names.insert(f.name()).second) << "duplicate " << f.name();
      ASSERT_NE(pool.BuildFile(f), nullptr) << f.name();
      for (const auto& m : f.message_type()) defined_in[f.package() + "." + m.name()] = f.name();
    }
    for (const pb::FileDescriptorProto& f : set.file()) {
      std::set<std::string> needed;
      for (const std::string& t : referencedTypes(f)) needed.insert(defined_in.at(t));
      const std::set<std::string> listed(f.dependency().begin(), f.dependency().end());
      EXPECT_EQ(listed, needed) << f.name();
      if (f.package() == "foxglove") {
        EXPECT_EQ(f.syntax(), "proto3");
        EXPECT_EQ(f.name(), "foxglove/" + f.message_type(0).name() + ".proto");
      }
    }
    // The last file holds the type; the set has nothing it does not need.
    const std::string shortName = std::string(type).substr(9);
    EXPECT_EQ(set.file(set.file_size() - 1).name(), "foxglove/" + shortName + ".proto");
    EXPECT_NE(pool.FindMessageTypeByName(type), nullptr);
    EXPECT_TRUE(names.count("google/protobuf/timestamp.proto"));
  }
  ByteArray all;
  ASSERT_TRUE(foxgloveFileDescriptorSetAll(&all).isOk());
  pb::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromArray(all.data(), static_cast<int>(all.size())));
  EXPECT_EQ(set.file_size(), 11);  // 10 foxglove files + timestamp.proto
}

/// (name, number, type) of a field of a type in our descriptors.
void expectField(const pb::DescriptorPool& pool, const std::string& type, const std::string& name, int number,
                 pb::FieldDescriptor::Type kind, bool repeated = false) {
  const pb::Descriptor* d = pool.FindMessageTypeByName(type);
  ASSERT_NE(d, nullptr) << type;
  const pb::FieldDescriptor* f = d->FindFieldByName(name);
  ASSERT_NE(f, nullptr) << type << "." << name;
  EXPECT_EQ(f->number(), number) << type << "." << name;
  EXPECT_EQ(f->type(), kind) << type << "." << name;
  EXPECT_EQ(f->is_repeated(), repeated) << type << "." << name;
}

TEST(Schemas, FieldNumbersAndTypesAreTheFoxgloveOnes) {
  ByteArray all;
  ASSERT_TRUE(foxgloveFileDescriptorSetAll(&all).isOk());
  pb::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromArray(all.data(), static_cast<int>(all.size())));
  pb::DescriptorPool pool;
  for (const auto& f : set.file()) ASSERT_NE(pool.BuildFile(f), nullptr);
  using FD = pb::FieldDescriptor;
  const auto M = FD::TYPE_MESSAGE, S = FD::TYPE_STRING, B = FD::TYPE_BYTES, D = FD::TYPE_DOUBLE, F32 = FD::TYPE_FIXED32;
  expectField(pool, "foxglove.CompressedImage", "timestamp", 1, M);
  expectField(pool, "foxglove.CompressedImage", "frame_id", 4, S);
  expectField(pool, "foxglove.CompressedImage", "data", 2, B);
  expectField(pool, "foxglove.CompressedImage", "format", 3, S);
  expectField(pool, "foxglove.RawImage", "frame_id", 7, S);
  expectField(pool, "foxglove.RawImage", "width", 2, F32);
  expectField(pool, "foxglove.RawImage", "height", 3, F32);
  expectField(pool, "foxglove.RawImage", "encoding", 4, S);
  expectField(pool, "foxglove.RawImage", "step", 5, F32);
  expectField(pool, "foxglove.RawImage", "data", 6, B);
  expectField(pool, "foxglove.CameraCalibration", "frame_id", 9, S);
  expectField(pool, "foxglove.CameraCalibration", "width", 2, F32);
  expectField(pool, "foxglove.CameraCalibration", "distortion_model", 4, S);
  expectField(pool, "foxglove.CameraCalibration", "D", 5, D, true);
  expectField(pool, "foxglove.CameraCalibration", "K", 6, D, true);
  expectField(pool, "foxglove.CameraCalibration", "R", 7, D, true);
  expectField(pool, "foxglove.CameraCalibration", "P", 8, D, true);
  expectField(pool, "foxglove.PoseInFrame", "frame_id", 2, S);
  expectField(pool, "foxglove.PoseInFrame", "pose", 3, M);
  expectField(pool, "foxglove.Pose", "position", 1, M);
  expectField(pool, "foxglove.Pose", "orientation", 2, M);
  expectField(pool, "foxglove.Quaternion", "w", 4, D);
  expectField(pool, "foxglove.FrameTransform", "parent_frame_id", 2, S);
  expectField(pool, "foxglove.FrameTransform", "child_frame_id", 3, S);
  expectField(pool, "foxglove.FrameTransform", "translation", 4, M);
  expectField(pool, "foxglove.FrameTransform", "rotation", 5, M);
  expectField(pool, "foxglove.LocationFix", "latitude", 1, D);
  expectField(pool, "foxglove.LocationFix", "position_covariance", 4, D, true);
  expectField(pool, "foxglove.LocationFix", "position_covariance_type", 5, FD::TYPE_ENUM);
  expectField(pool, "foxglove.LocationFix", "timestamp", 6, M);
  expectField(pool, "foxglove.LocationFix", "frame_id", 7, S);
  expectField(pool, "foxglove.RawAudio", "data", 2, B);
  expectField(pool, "foxglove.RawAudio", "sample_rate", 4, F32);
  expectField(pool, "foxglove.RawAudio", "number_of_channels", 5, F32);
  // The Timestamp file is libprotobuf's own.
  const pb::FileDescriptor* ts = pool.FindFileByName("google/protobuf/timestamp.proto");
  ASSERT_NE(ts, nullptr);
  EXPECT_EQ(ts->DebugString(), pb::Timestamp::descriptor()->file()->DebugString());
}

TEST(Schemas, DecodersBuiltFromSetsWithoutDependencyListsStillWork) {
  // What a protobufjs writer would produce from the same files: the reader repairs the lists.
  ByteArray bytes;
  ASSERT_TRUE(foxgloveFileDescriptorSet("foxglove.PoseInFrame", &bytes).isOk());
  pb::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromArray(bytes.data(), static_cast<int>(bytes.size())));
  for (auto& f : *set.mutable_file()) f.clear_dependency();
  const std::string stripped = set.SerializeAsString();
  Schema schema;
  schema.id = 1;
  schema.name = "foxglove.PoseInFrame";
  schema.encoding = "protobuf";
  schema.data.assign(stripped.begin(), stripped.end());
  std::unique_ptr<MessageDecoder> d;
  Status s = makeDecoder(&schema, channelFor(Encoding::kProtobuf, "/pose"), &d);
  ASSERT_TRUE(s.isOk()) << s.message;
  ByteArray msg;
  ASSERT_TRUE(encode(samplePose(), Encoding::kProtobuf, &msg).isOk());
  Value v;
  ASSERT_TRUE(d->decode(msg.data(), msg.size(), &v).isOk());
  PoseInFrame out;
  ASSERT_TRUE(fromValue(v, &out).isOk());
  Same same;
  same(samplePose(), out);
  EXPECT_TRUE(same.diffs.empty()) << same.text();
}

TEST(Schemas, JsonSchemasMarkEveryBytesFieldBase64) {
  std::vector<std::string> types(std::begin(kFoxgloveTypes), std::end(kFoxgloveTypes));
  types.push_back("uni_nav.Imu");
  for (const std::string& type : types) {
    SCOPED_TRACE(type);
    Schema schema;
    ASSERT_TRUE(makeSchema(type, Encoding::kJson, &schema).isOk());
    const auto j = nlohmann::json::parse(schema.data.begin(), schema.data.end());
    EXPECT_EQ(j.at("title"), type);
    EXPECT_EQ(j.at("type"), "object");
    const auto& p = j.at("properties");
    EXPECT_EQ(p.at("timestamp").at("properties").count("sec"), 1u);
    EXPECT_EQ(p.at("timestamp").at("properties").count("nsec"), 1u);
    const bool has_bytes = type != "foxglove.CameraCalibration" && type != "foxglove.PoseInFrame" &&
                           type != "foxglove.FrameTransform" && type != "foxglove.LocationFix" && type != "uni_nav.Imu";
    EXPECT_EQ(p.count("data"), has_bytes ? 1u : 0u);
    if (has_bytes) {
      EXPECT_EQ(p.at("data").at("contentEncoding"), "base64");
    }
  }
  Schema image;
  ASSERT_TRUE(makeSchema("foxglove.RawImage", Encoding::kJson, &image).isOk());
  EXPECT_TRUE(contains(std::string(image.data.begin(), image.data.end()), "\"contentEncoding\": \"base64\""));
}

// --- Through the Writer and the IndexedReader -------------------------------------------------------------------

struct Written {
  std::string topic;
  std::string type;
  Encoding encoding;
  ByteArray bytes;
};

template <typename T>
void addMessage(const T& m, Encoding e, const std::string& topic, std::vector<Written>* out) {
  Written w{topic, TypeName<T>::get(e), e, {}};
  Status s = encode(m, e, &w.bytes);
  ASSERT_TRUE(s.isOk()) << s.message;
  out->push_back(std::move(w));
}

template <typename T>
void expectDecodesTo(const Value& v, const T& expected) {
  T out;
  Status s = fromValue(v, &out);
  ASSERT_TRUE(s.isOk()) << s.message;
  Same same;
  same(expected, out);
  EXPECT_TRUE(same.diffs.empty()) << same.text();
}

TEST(Schemas, WrittenByOurWriterReadByTheDecoders) {
  std::vector<Written> messages;
  for (Encoding e : {Encoding::kProtobuf, Encoding::kJson}) {
    const std::string suffix = e == Encoding::kJson ? "_json" : "";
    addMessage(sampleCompressedImage(), e, "/rgb" + suffix, &messages);
    addMessage(sampleRawImage(), e, "/depth" + suffix, &messages);
    addMessage(sampleCalibration(), e, "/calibration" + suffix, &messages);
    addMessage(samplePose(), e, "/pose" + suffix, &messages);
    addMessage(sampleTransform(), e, "/tf" + suffix, &messages);
    addMessage(sampleFix(), e, "/gps" + suffix, &messages);
    addMessage(sampleAudio(), e, "/audio" + suffix, &messages);
  }
  addMessage(sampleImu(), Encoding::kJson, "/imu_json", &messages);
  addMessage(sampleImu(), Encoding::kRos1, "/imu", &messages);

  BufferSink sink;
  Writer writer;
  WriterOptions options;
  options.chunk_size = 2048;  // several chunks
  ASSERT_TRUE(writer.open(&sink, options).isOk());
  std::map<std::string, uint16_t> schema_ids;
  for (size_t i = 0; i < messages.size(); ++i) {
    const Written& w = messages[i];
    const std::string key = w.type + "|" + schemaEncoding(w.encoding);
    if (!schema_ids.count(key)) {
      Schema schema;
      ASSERT_TRUE(makeSchema(w.type, w.encoding, &schema).isOk());
      ASSERT_TRUE(writer.addSchema(&schema).isOk());
      schema_ids[key] = schema.id;
    }
    Channel c = channelFor(w.encoding, w.topic, schema_ids[key]);
    c.id = static_cast<uint16_t>(i);
    ASSERT_TRUE(writer.addChannel(&c).isOk());
    Message m;
    m.channel_id = c.id;
    m.log_time = 1000 + i;
    m.publish_time = m.log_time;
    m.data = w.bytes.data();
    m.data_size = w.bytes.size();
    ASSERT_TRUE(writer.write(m).isOk());
  }
  ASSERT_TRUE(writer.close().isOk());

  BufferSource source(sink.bytes.data(), sink.bytes.size());
  IndexedReader reader;
  ASSERT_TRUE(reader.open(source).isOk());
  EXPECT_TRUE(reader.summary().has_summary_section);
  EXPECT_EQ(reader.summary().schemas.size(), schema_ids.size());
  size_t seen = 0;
  Status s = reader.readMessages({}, [&](const Message& m, const Channel& c, const Schema* schema) {
    std::unique_ptr<MessageDecoder> d;
    Status st = makeDecoder(schema, c, &d);
    EXPECT_TRUE(st.isOk()) << c.topic << ": " << st.message;
    if (!st.isOk()) return true;
    Value v;
    st = d->decode(m.data, m.data_size, &v);
    EXPECT_TRUE(st.isOk()) << c.topic << ": " << st.message;
    SCOPED_TRACE(c.topic);
    const std::string& t = schema->name;
    if (t == "foxglove.CompressedImage") expectDecodesTo(v, sampleCompressedImage());
    if (t == "foxglove.RawImage") expectDecodesTo(v, sampleRawImage());
    if (t == "foxglove.CameraCalibration") expectDecodesTo(v, sampleCalibration());
    if (t == "foxglove.PoseInFrame") expectDecodesTo(v, samplePose());
    if (t == "foxglove.FrameTransform") expectDecodesTo(v, sampleTransform());
    if (t == "foxglove.LocationFix") expectDecodesTo(v, sampleFix());
    if (t == "foxglove.RawAudio") expectDecodesTo(v, sampleAudio());
    if (t == "uni_nav.Imu" || t == "sensor_msgs/Imu") expectDecodesTo(v, sampleImu());
    ++seen;
    return true;
  });
  ASSERT_TRUE(s.isOk()) << s.message;
  EXPECT_EQ(seen, messages.size());
}

// --- Errors -----------------------------------------------------------------------------------------------------

TEST(Encode, ValuesTheSchemaCannotCarryAreErrorsNamingTheField) {
  ByteArray out;
  RawImage short_data = sampleRawImage();
  short_data.data.resize(71);
  for (Encoding e : {Encoding::kProtobuf, Encoding::kJson}) {
    Status s = encode(short_data, e, &out);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(contains(s.message, "RawImage: field 'data'")) << s.message;
    EXPECT_TRUE(contains(s.message, "step * height = 24 * 3 = 72")) << s.message;
  }
  RawImage narrow = sampleRawImage();
  narrow.step = 19;  // 5 * 4 = 20 bytes per row needed for 32FC1
  Status s = encode(narrow, Encoding::kProtobuf, &out);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "field 'step'")) << s.message;

  PoseInFrame bad_time = samplePose();
  bad_time.stamp.nsec = 1000000000u;
  for (Encoding e : {Encoding::kProtobuf, Encoding::kJson}) {
    s = encode(bad_time, e, &out);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(contains(s.message, "field 'timestamp.nsec'")) << s.message;
  }
  PoseInFrame negative = samplePose();
  negative.stamp.sec = -1;
  s = encode(negative, Encoding::kJson, &out);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "field 'timestamp.sec'")) << s.message;

  Imu imu = sampleImu();
  imu.stamp.sec = int64_t{UINT32_MAX} + 1;
  s = encode(imu, Encoding::kRos1, &out);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "field 'header.stamp.secs'")) << s.message;
  EXPECT_TRUE(encode(imu, Encoding::kJson, &out).isOk());  // JSON integers carry it

  Imu inf = sampleImu();
  inf.angular_velocity.z = std::numeric_limits<double>::infinity();
  s = encode(inf, Encoding::kJson, &out);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "field 'angular_velocity.z'")) << s.message;
  EXPECT_TRUE(encode(inf, Encoding::kRos1, &out).isOk());  // binary encodings carry infinities
  CameraCalibration calib = sampleCalibration();
  calib.P[11] = -std::numeric_limits<double>::infinity();
  s = encode(calib, Encoding::kJson, &out);
  EXPECT_TRUE(contains(s.message, "field 'P[11]'")) << s.message;
  expectRoundTrip(calib, Encoding::kProtobuf);

  CompressedImage not_utf8 = sampleCompressedImage();
  not_utf8.frame_id = "cam\xC3";
  for (Encoding e : {Encoding::kProtobuf, Encoding::kJson}) {
    s = encode(not_utf8, e, &out);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(contains(s.message, "field 'frame_id': string is not valid UTF-8")) << s.message;
  }
  for (const char* bad : {"\xC0\xAF", "\xED\xA0\x80", "\xF4\x90\x80\x80", "\x80"}) {
    FrameTransform t = sampleTransform();
    t.child_frame_id = bad;
    EXPECT_EQ(encode(t, Encoding::kProtobuf, &out).code, StatusCode::kInvalidArgument) << bad;
  }

  LocationFix fix = sampleFix();
  fix.position_covariance_type = 4;
  s = encode(fix, Encoding::kProtobuf, &out);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(s.message, "field 'position_covariance_type'")) << s.message;
}

TEST(Encode, UnsupportedCombinations) {
  Schema schema;
  EXPECT_EQ(makeSchema("foxglove.Nope", Encoding::kProtobuf, &schema).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeSchema("foxglove.Pose", Encoding::kProtobuf, &schema).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeSchema("sensor_msgs/Imu", Encoding::kProtobuf, &schema).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeSchema("uni_nav.Imu", Encoding::kProtobuf, &schema).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeSchema("sensor_msgs/Imu", Encoding::kJson, &schema).code, StatusCode::kUnsupported);
  EXPECT_EQ(makeSchema("foxglove.RawImage", Encoding::kRos1, &schema).code, StatusCode::kUnsupported);
  Status s = makeSchema("foxglove.Nope", Encoding::kJson, &schema);
  EXPECT_TRUE(contains(s.message, "foxglove.Nope")) << s.message;
  ByteArray out;
  EXPECT_EQ(encode(sampleImu(), Encoding::kProtobuf, &out).code, StatusCode::kUnsupported);
  EXPECT_EQ(encode(sampleRawImage(), Encoding::kRos1, &out).code, StatusCode::kUnsupported);
  EXPECT_STREQ(messageEncoding(Encoding::kProtobuf), "protobuf");
  EXPECT_STREQ(messageEncoding(Encoding::kJson), "json");
  EXPECT_STREQ(messageEncoding(Encoding::kRos1), "ros1");
  EXPECT_STREQ(schemaEncoding(Encoding::kJson), "jsonschema");
  EXPECT_STREQ(schemaEncoding(Encoding::kRos1), "ros1msg");
}

TEST(Encode, ConcurrentEncodersAgree) {
  ByteArray reference;
  ASSERT_TRUE(encode(sampleCalibration(), Encoding::kProtobuf, &reference).isOk());
  std::vector<std::thread> threads;
  std::vector<int> mismatches(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 200; ++i) {
        ByteArray out;
        if (!encode(sampleCalibration(), Encoding::kProtobuf, &out).isOk() || out != reference) ++mismatches[t];
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int m : mismatches) EXPECT_EQ(m, 0);
}

}  // namespace
}  // namespace mcap
}  // namespace uni_nav
