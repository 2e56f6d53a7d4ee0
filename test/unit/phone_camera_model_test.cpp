// camera_info sources of the receiver: calibration files, the phone's intrinsics, uncalibrated; scaling; key files.
#include "uni_nav/phone/camera_model.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <string>

namespace uni_nav {
namespace phone {
namespace {

std::string writeFile(const std::string& name, const std::string& text, mode_t mode = 0600) {
  const std::string path = ::testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(path) << text;
  ::chmod(path.c_str(), mode);
  return path;
}

const char* kCalibration = R"(image_width: 1280
image_height: 720
camera_name: phone
camera_matrix:
  rows: 3
  cols: 3
  data: [912.5, 0, 639.5, 0, 910.0, 359.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1, -0.2, 0.001, 0.002, 0.05]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [900, 0, 640, 0, 0, 905, 360, 0, 0, 0, 1, 0]
)";

TEST(CameraModel, CalibrationFileReadsEveryMatrix) {
  CameraModel m;
  ASSERT_TRUE(loadCalibrationFile(writeFile("cal.yaml", kCalibration), &m).isOk());
  EXPECT_TRUE(m.calibrated());
  EXPECT_EQ(m.source, CameraModel::Source::kFile);
  EXPECT_EQ(m.width, 1280);
  EXPECT_EQ(m.height, 720);
  EXPECT_DOUBLE_EQ(m.K[0], 912.5);
  EXPECT_DOUBLE_EQ(m.K[5], 359.5);
  ASSERT_EQ(m.D.size(), 5u);
  EXPECT_DOUBLE_EQ(m.D[1], -0.2);
  EXPECT_DOUBLE_EQ(m.P[0], 900.0);
  EXPECT_DOUBLE_EQ(m.P[6], 360.0);
}

TEST(CameraModel, CalibrationFileErrorsNameTheKey) {
  CameraModel m;
  std::string bad = kCalibration;
  const std::string full_k = "data: [912.5, 0, 639.5, 0, 910.0, 359.5, 0, 0, 1]";
  bad.replace(bad.find(full_k), full_k.size(), "data: [912.5, 0, 639.5]");
  Status s = loadCalibrationFile(writeFile("bad.yaml", bad), &m);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message.find("camera_matrix"), std::string::npos) << s.message;
  s = loadCalibrationFile(writeFile("nosize.yaml", "camera_matrix: {data: [1,0,0,0,1,0,0,0,1]}\n"), &m);
  EXPECT_NE(s.message.find("image_width"), std::string::npos) << s.message;
  s = loadCalibrationFile("/nonexistent/cal.yaml", &m);
  EXPECT_EQ(s.code, StatusCode::kIoError);
  s = loadCalibrationFile(writeFile("yaml.yaml", "image_width: [\n"), &m);
  EXPECT_FALSE(s.isOk());
}

TEST(CameraModel, ScalingKeepsTheGeometryOfPixelCentres) {
  const CameraModel full = modelFromIntrinsics(1280, 720, 910.0, 912.0, 639.5, 359.5);
  EXPECT_TRUE(full.calibrated());
  const CameraModel half = full.scaledTo(640, 360);
  EXPECT_EQ(half.width, 640);
  EXPECT_DOUBLE_EQ(half.K[0], 455.0);
  EXPECT_DOUBLE_EQ(half.K[4], 456.0);
  // The image centre stays the image centre: (639.5 + 0.5) / 2 - 0.5 = 319.5.
  EXPECT_DOUBLE_EQ(half.K[2], 319.5);
  EXPECT_DOUBLE_EQ(half.K[5], 179.5);
  EXPECT_DOUBLE_EQ(half.P[2], 319.5);
  EXPECT_DOUBLE_EQ(half.P[6], 179.5);
  EXPECT_DOUBLE_EQ(half.K[8], 1.0);
  // A point projects to the same relative place: x = fx X/Z + cx at both sizes, pixel-centre mapped.
  const double X = 0.3, Z = 2.0;
  const double u_full = full.K[0] * X / Z + full.K[2], u_half = half.K[0] * X / Z + half.K[2];
  EXPECT_NEAR((u_full + 0.5) / 2.0 - 0.5, u_half, 1e-12);
  // 1/8 of 1280x720 with the ceil of the DCT scaling: 160x90.
  const CameraModel eighth = full.scaledTo(160, 90);
  EXPECT_DOUBLE_EQ(eighth.K[0], 910.0 / 8);
}

TEST(CameraModel, UncalibratedStaysUncalibrated) {
  CameraModel none;
  none.width = 1280;
  none.height = 720;
  EXPECT_FALSE(none.calibrated());
  const CameraModel s = none.scaledTo(640, 360);
  EXPECT_FALSE(s.calibrated());
  EXPECT_EQ(s.width, 640);
  EXPECT_DOUBLE_EQ(s.K[0], 0.0);
  EXPECT_DOUBLE_EQ(s.P[0], 0.0);
}

TEST(KeyFile, HexAndRawKeys) {
  std::vector<uint8_t> key;
  bool readable = true;
  ASSERT_TRUE(loadKeyFile(writeFile("k.hex", "00112233445566778899aabbccddeeff\n0011223344556677\n"), &key, &readable)
                  .isOk());
  ASSERT_EQ(key.size(), 24u);
  EXPECT_EQ(key[0], 0x00);
  EXPECT_EQ(key[15], 0xff);
  EXPECT_FALSE(readable);
  // Raw binary: the bytes exactly (here with a newline inside and at the end: taken as they are).
  std::string binary;
  for (int i = 0; i < 20; ++i) binary.push_back(static_cast<char>(0x80 + 7 * i));
  binary += "\n";
  ASSERT_TRUE(loadKeyFile(writeFile("k.raw", binary, 0644), &key, &readable).isOk());
  EXPECT_EQ(std::string(key.begin(), key.end()), binary);
  EXPECT_TRUE(readable);
  // Uppercase hex and CRLF line ends are hex text too.
  ASSERT_TRUE(loadKeyFile(writeFile("k.upper", "00112233445566778899AABBCCDDEEFF\r\n"), &key).isOk());
  EXPECT_EQ(key.size(), 16u);
  EXPECT_EQ(key[15], 0xff);
}

TEST(KeyFile, RefusesWhatNoPhoneWouldReproduce) {
  std::vector<uint8_t> key = {1, 2, 3};
  // `openssl rand -hex 8`: 16 hex digits and a newline, 8 bytes of key. Used to be taken as 17 raw bytes.
  Status s = loadKeyFile(writeFile("k.hex8", "0123456789abcdef\n"), &key);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("decodes to 8 bytes"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("openssl rand -hex 32"), std::string::npos) << s.message;
  EXPECT_EQ(key, (std::vector<uint8_t>{1, 2, 3}));  // untouched on failure
  s = loadKeyFile(writeFile("k.odd", "00112233445566778899aabbccddeeff0\n"), &key);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("odd number"), std::string::npos) << s.message;
  // Text that is not hex: a passphrase, or a hex key with a typo, would become the key with its newline.
  for (const char* text : {"a passphrase that is long enough\n", "00112233445566778899aabbccddeefg\n"}) {
    s = loadKeyFile(writeFile("k.text", text), &key);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument) << text;
    EXPECT_NE(s.message.find("neither a hex key"), std::string::npos) << s.message;
  }
  s = loadKeyFile(writeFile("k.short", std::string("\x01\x02\xff", 3)), &key);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("raw key has 3 bytes"), std::string::npos) << s.message;
  EXPECT_EQ(loadKeyFile(writeFile("k.empty", ""), &key).code, StatusCode::kInvalidArgument);
  EXPECT_EQ(loadKeyFile("/nonexistent/key", &key).code, StatusCode::kIoError);
}

}  // namespace
}  // namespace phone
}  // namespace uni_nav
