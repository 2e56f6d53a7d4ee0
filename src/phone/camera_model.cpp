#include "uni_nav/phone/camera_model.h"

#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "uni_nav/phone/protocol.h"

namespace uni_nav {
namespace phone {

CameraModel CameraModel::scaledTo(int out_width, int out_height) const {
  CameraModel m = *this;
  m.width = out_width;
  m.height = out_height;
  if (!calibrated() || width <= 0 || height <= 0) return m;
  const double sx = static_cast<double>(out_width) / width, sy = static_cast<double>(out_height) / height;
  auto scale_row = [](double* row, size_t n, double s, bool with_centre) {
    // Row 0 or 1 of K (n = 3) or P (n = 4): focal length and skew scale; the centre moves about pixel centres.
    for (size_t i = 0; i < n; ++i) row[i] *= s;
    if (with_centre) row[2] += 0.5 * s - 0.5;
  };
  scale_row(&m.K[0], 3, sx, true);
  scale_row(&m.K[3], 3, sy, true);
  scale_row(&m.P[0], 4, sx, true);
  scale_row(&m.P[4], 4, sy, true);
  return m;
}

CameraModel modelFromIntrinsics(int width, int height, double fx, double fy, double cx, double cy) {
  CameraModel m;
  m.source = CameraModel::Source::kPhone;
  m.width = width;
  m.height = height;
  m.D = {0.0, 0.0, 0.0, 0.0, 0.0};
  m.K = {fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0};
  m.P = {fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0};
  return m;
}

namespace {

Status matrix(const YAML::Node& root, const std::string& path, const char* key, size_t rows, size_t cols,
              double* out, std::vector<double>* any_size = nullptr) {
  const YAML::Node n = root[key];
  if (!n) return Status(StatusCode::kInvalidArgument, path + ": missing '" + key + "'");
  const YAML::Node data = n["data"];
  if (!data || !data.IsSequence())
    return Status(StatusCode::kInvalidArgument, path + ": '" + key + ".data' must be a list of numbers");
  if (!any_size && data.size() != rows * cols)
    return Status(StatusCode::kInvalidArgument, path + ": '" + key + ".data' has " + std::to_string(data.size()) +
                                                    " numbers, expected " + std::to_string(rows * cols));
  try {
    for (size_t i = 0; i < data.size(); ++i) {
      const double v = data[i].as<double>();
      if (!std::isfinite(v))
        return Status(StatusCode::kInvalidArgument, path + ": '" + key + ".data' holds a non-finite number");
      if (any_size)
        any_size->push_back(v);
      else
        out[i] = v;
    }
  } catch (const YAML::Exception&) {
    return Status(StatusCode::kInvalidArgument, path + ": '" + key + ".data' must hold numbers");
  }
  return Status::ok();
}

}  // namespace

Status loadCalibrationFile(const std::string& path, CameraModel* out) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return Status(StatusCode::kIoError, path + ": cannot read the calibration file");
  } catch (const YAML::Exception& e) {
    return Status(StatusCode::kInvalidArgument, path + ": " + e.what());
  }
  if (!root.IsMap()) return Status(StatusCode::kInvalidArgument, path + ": not a camera_calibration YAML map");
  CameraModel m;
  m.source = CameraModel::Source::kFile;
  try {
    if (!root["image_width"] || !root["image_height"])
      return Status(StatusCode::kInvalidArgument, path + ": missing 'image_width' / 'image_height'");
    m.width = root["image_width"].as<int>();
    m.height = root["image_height"].as<int>();
    if (root["distortion_model"]) m.distortion_model = root["distortion_model"].as<std::string>();
  } catch (const YAML::Exception&) {
    return Status(StatusCode::kInvalidArgument, path + ": image_width / image_height must be integers");
  }
  if (m.width <= 0 || m.height <= 0) return Status(StatusCode::kInvalidArgument, path + ": image size must be > 0");
  Status s = matrix(root, path, "camera_matrix", 3, 3, m.K.data());
  if (s && root["distortion_coefficients"]) s = matrix(root, path, "distortion_coefficients", 0, 0, nullptr, &m.D);
  if (s && root["rectification_matrix"]) s = matrix(root, path, "rectification_matrix", 3, 3, m.R.data());
  if (s) {
    if (root["projection_matrix"]) {
      s = matrix(root, path, "projection_matrix", 3, 4, m.P.data());
    } else {
      m.P = {m.K[0], m.K[1], m.K[2], 0.0, m.K[3], m.K[4], m.K[5], 0.0, m.K[6], m.K[7], m.K[8], 0.0};
    }
  }
  if (!s) return s;
  if (!(m.K[0] > 0.0 && m.K[4] > 0.0))
    return Status(StatusCode::kInvalidArgument, path + ": camera_matrix must have fx, fy > 0");
  *out = m;
  return Status::ok();
}

Status loadKeyFile(const std::string& path, std::vector<uint8_t>* key, bool* world_readable) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kIoError, path + ": cannot read the key file");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string raw = ss.str();
  const std::string fix = " (make one with `openssl rand -hex 32 > " + path + "`)";
  if (raw.empty()) return Status(StatusCode::kInvalidArgument, path + ": the key file is empty" + fix);
  // Hex text: hex digits and ASCII whitespace only. Anything else: the file's bytes are the key, exactly.
  std::string hex;
  bool is_hex = true, printable = true;
  for (char ch : raw) {
    const unsigned char c = static_cast<unsigned char>(ch);
    const bool space = c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
    if (!space && !std::isxdigit(c)) is_hex = false;
    if (!space && (c < 0x20 || c > 0x7e)) printable = false;
    if (!space) hex.push_back(ch);
  }
  std::vector<uint8_t> k;
  if (is_hex) {
    if (hex.size() % 2 != 0)
      return Status(StatusCode::kInvalidArgument,
                    path + ": hex key with an odd number of digits (" + std::to_string(hex.size()) + ")" + fix);
    if (hex.size() / 2 < kMinKeySize)
      return Status(StatusCode::kInvalidArgument, path + ": the hex key decodes to " + std::to_string(hex.size() / 2) +
                                                      " bytes, at least " + std::to_string(kMinKeySize) + " needed" +
                                                      fix);
    for (size_t i = 0; i < hex.size(); i += 2)
      k.push_back(static_cast<uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  } else {
    // A raw key is random bytes. Printable text that is not hex (a passphrase, a hex key with a typo, text with a
    // trailing newline) would be used with its newline, which no phone app reproduces: refused.
    if (printable)
      return Status(StatusCode::kInvalidArgument,
                    path + ": neither a hex key (only hex digits and whitespace) nor raw random bytes (the file is " +
                        "text)" + fix);
    k.assign(raw.begin(), raw.end());
    if (k.size() < kMinKeySize)
      return Status(StatusCode::kInvalidArgument, path + ": the raw key has " + std::to_string(k.size()) +
                                                      " bytes, at least " + std::to_string(kMinKeySize) + " needed" +
                                                      fix);
  }
  if (world_readable) {
    struct stat st;
    *world_readable = ::stat(path.c_str(), &st) == 0 && (st.st_mode & (S_IRGRP | S_IROTH)) != 0;
  }
  *key = std::move(k);
  return Status::ok();
}

}  // namespace phone
}  // namespace uni_nav
