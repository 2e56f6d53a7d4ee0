// Preprocessing against Pillow itself: every resize case is run through test/policy/pillow_resize.py with Debian's
// /usr/bin/python3 + python3-pil (Pillow 9.4) and compared pixel by pixel. The test fails (it does not skip) when
// UNI_NAV_SOURCE_DIR is unset or Python / Pillow is missing.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/core.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "uni_nav/policy/preprocess.h"

namespace uni_nav {
namespace policy {
namespace {

namespace fs = std::filesystem;

// --- Test images. ---------------------------------------------------------------------------------------------------

enum class Pattern { kNoise, kGradient, kEdges, kBlobs };

const char* patternName(Pattern p) {
  switch (p) {
    case Pattern::kNoise: return "noise";
    case Pattern::kGradient: return "gradient";
    case Pattern::kEdges: return "edges";
    case Pattern::kBlobs: return "blobs";
  }
  return "?";
}

cv::Mat makeImage(Pattern pattern, int width, int height, uint32_t seed) {
  cv::Mat img(height, width, CV_8UC3);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      uint8_t* p = img.ptr<uint8_t>(y) + 3 * x;
      switch (pattern) {
        case Pattern::kNoise:
          for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>(byte(rng));
          break;
        case Pattern::kGradient:
          p[0] = static_cast<uint8_t>(width > 1 ? 255 * x / (width - 1) : 128);
          p[1] = static_cast<uint8_t>(height > 1 ? 255 * y / (height - 1) : 128);
          p[2] = static_cast<uint8_t>((x + y) * 255 / std::max(1, width + height - 2));
          break;
        case Pattern::kEdges: {
          // 7-pixel checkerboard, 1-pixel lines and a hard diagonal: maximal ringing and clipping.
          const bool check = ((x / 7) + (y / 7)) % 2 == 0;
          const bool line = x % 13 == 0 || y % 11 == 0;
          const bool diag = x > y;
          p[0] = check ? 255 : 0;
          p[1] = line ? 255 : 0;
          p[2] = diag ? 250 : 5;
          break;
        }
        case Pattern::kBlobs: {
          const double fx = static_cast<double>(x) / width;
          const double fy = static_cast<double>(y) / height;
          for (int c = 0; c < 3; ++c) {
            const double v = 127.5 + 90.0 * std::sin(6.0 * fx + 2.0 * c) * std::cos(5.0 * fy - c) +
                             static_cast<double>(byte(rng) % 31) - 15.0;
            p[c] = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
          }
          break;
        }
      }
    }
  }
  return img;
}

// --- Binary PPM (P6) I/O: Pillow reads and writes it, and it needs no image codec library here. -------------------

void writePpm(const std::string& path, const cv::Mat& rgb) {
  std::ofstream f(path, std::ios::binary);
  f << "P6\n" << rgb.cols << " " << rgb.rows << "\n255\n";
  for (int y = 0; y < rgb.rows; ++y) f.write(reinterpret_cast<const char*>(rgb.ptr<uint8_t>(y)), rgb.cols * 3);
  if (!f) throw std::runtime_error("cannot write " + path);
}

cv::Mat readPpm(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + path);
  auto token = [&f]() {
    std::string t;
    while (t.empty()) {
      const int c = f.get();
      if (c == EOF) throw std::runtime_error("truncated PPM header");
      if (c == '#') {
        std::string comment;
        std::getline(f, comment);
        continue;
      }
      if (std::isspace(c)) continue;
      t.push_back(static_cast<char>(c));
      while (f && !std::isspace(f.peek())) t.push_back(static_cast<char>(f.get()));
    }
    return t;
  };
  if (token() != "P6") throw std::runtime_error(path + " is not a binary PPM");
  const int w = std::stoi(token());
  const int h = std::stoi(token());
  const int maxval = std::stoi(token());
  if (maxval != 255) throw std::runtime_error(path + ": maxval is not 255");
  f.get();  // the single whitespace after maxval
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) f.read(reinterpret_cast<char*>(img.ptr<uint8_t>(y)), w * 3);
  if (!f) throw std::runtime_error(path + ": truncated pixel data");
  return img;
}

// --- The Pillow helper. -------------------------------------------------------------------------------------------

class PillowTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const char* src = std::getenv("UNI_NAV_SOURCE_DIR");
    if (src == nullptr || *src == '\0') {
      setup_error_ = "UNI_NAV_SOURCE_DIR is not set (the ctest registration sets it to the package source folder)";
      return;
    }
    helper_ = std::string(src) + "/test/policy/pillow_resize.py";
    if (!fs::exists(helper_)) {
      setup_error_ = "the Pillow helper " + helper_ + " does not exist";
      return;
    }
    char tmpl[] = "/tmp/uni_nav_policy_preprocess_XXXXXX";
    if (mkdtemp(tmpl) == nullptr) {
      setup_error_ = "mkdtemp failed";
      return;
    }
    dir_ = tmpl;
    const std::string version_file = dir_ + "/version.txt";
    const std::string cmd = "/usr/bin/python3 '" + helper_ + "' --version > '" + version_file + "' 2>&1";
    const int rc = std::system(cmd.c_str());
    std::ifstream vf(version_file);
    std::getline(vf, pil_version_);
    if (rc != 0) {
      setup_error_ = "Debian's /usr/bin/python3 with Pillow is required (apt-get install python3-pil): '" + cmd +
                     "' exited with " + std::to_string(rc) + ": " + pil_version_;
    }
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) {
      std::error_code ec;
      fs::remove_all(dir_, ec);
    }
    if (total_values_ > 0) {
      std::cout << "[ pillow   ] Pillow " << pil_version_ << ": " << exact_values_ << " of " << total_values_
                << " values exact (" << 100.0 * static_cast<double>(exact_values_) / static_cast<double>(total_values_)
                << " %), max |diff| " << max_diff_ << ", over " << cases_ << " cases\n";
    }
  }

  void SetUp() override { ASSERT_TRUE(setup_error_.empty()) << setup_error_; }

  struct Job {
    cv::Mat input;  ///< RGB
    int width = 0;
    int height = 0;
    bool crop = false;
    bool has_box = false;
    ResampleBox box;
  };

  // Pillow's results for the jobs, in one run of the helper (--batch).
  static std::vector<cv::Mat> pillow(const std::vector<Job>& jobs) {
    const std::string list = dir_ + "/jobs.txt";
    std::ofstream lf(list);
    for (size_t i = 0; i < jobs.size(); ++i) {
      const Job& j = jobs[i];
      const std::string in = dir_ + "/in" + std::to_string(i) + ".ppm";
      writePpm(in, j.input);
      lf << in << " " << dir_ << "/out" << i << ".ppm " << j.width << " " << j.height;
      if (j.crop) lf << " --crop";
      if (j.has_box) {
        char buf[200];
        std::snprintf(buf, sizeof(buf), " --box %.9g %.9g %.9g %.9g", static_cast<double>(j.box.x0),
                      static_cast<double>(j.box.y0), static_cast<double>(j.box.x1), static_cast<double>(j.box.y1));
        lf << buf;
      }
      lf << "\n";
    }
    lf.close();
    const std::string cmd = "/usr/bin/python3 '" + helper_ + "' --batch '" + list + "'";
    const int rc = std::system(cmd.c_str());
    if (rc != 0) throw std::runtime_error("'" + cmd + "' exited with " + std::to_string(rc));
    std::vector<cv::Mat> out;
    for (size_t i = 0; i < jobs.size(); ++i) out.push_back(readPpm(dir_ + "/out" + std::to_string(i) + ".ppm"));
    return out;
  }

  // Compares ours with Pillow's; returns the max abs difference and accumulates the statistics.
  static int compare(const cv::Mat& ours, const cv::Mat& ref, const std::string& label) {
    EXPECT_EQ(ours.cols, ref.cols) << label;
    EXPECT_EQ(ours.rows, ref.rows) << label;
    if (ours.size() != ref.size()) return 256;
    int max_diff = 0;
    long exact = 0;
    long total = 0;
    for (int y = 0; y < ref.rows; ++y) {
      for (int i = 0; i < ref.cols * 3; ++i) {
        const int d = std::abs(static_cast<int>(ours.ptr<uint8_t>(y)[i]) - static_cast<int>(ref.ptr<uint8_t>(y)[i]));
        max_diff = std::max(max_diff, d);
        exact += d == 0;
        ++total;
      }
    }
    exact_values_ += exact;
    total_values_ += total;
    max_diff_ = std::max(max_diff_, max_diff);
    ++cases_;
    if (exact != total) std::cout << "[ pillow   ] " << label << ": " << exact << "/" << total << " exact\n";
    return max_diff;
  }

  static std::string setup_error_;
  static std::string helper_;
  static std::string dir_;
  static std::string pil_version_;
  static long exact_values_;
  static long total_values_;
  static int max_diff_;
  static int cases_;
};

std::string PillowTest::setup_error_;
std::string PillowTest::helper_;
std::string PillowTest::dir_;
std::string PillowTest::pil_version_;
long PillowTest::exact_values_ = 0;
long PillowTest::total_values_ = 0;
int PillowTest::max_diff_ = 0;
int PillowTest::cases_ = 0;

struct ResizeCase {
  int src_w, src_h, dst_w, dst_h;
  bool crop;
};

TEST_F(PillowTest, MatchesPillowOnManySizesAndPatterns) {
  const std::vector<ResizeCase> cases = {
      // Camera sizes to the model sizes (85x64 GNM/ViNT, 96x96 NoMaD), with and without the 4:3 crop.
      {1280, 720, 85, 64, false},
      {1280, 720, 85, 64, true},
      {1280, 720, 96, 96, false},
      {1280, 720, 96, 96, true},
      {160, 120, 85, 64, false},
      {160, 120, 85, 64, true},
      {160, 120, 96, 96, false},
      {160, 120, 96, 96, true},
      {640, 480, 85, 64, false},
      {640, 480, 96, 96, true},
      // Odd sizes and odd factors.
      {333, 257, 85, 64, false},
      {333, 257, 85, 64, true},
      {97, 61, 17, 13, false},
      {1001, 751, 96, 96, true},
      {401, 300, 85, 64, true},
      {403, 300, 85, 64, true},
      // Upscaling, and mixed (down in x, up in y).
      {40, 30, 85, 64, false},
      {50, 37, 96, 96, true},
      {7, 5, 85, 64, false},
      {100, 50, 85, 64, false},
      {1, 1, 85, 64, false},
      {3, 2, 96, 96, false},
      // Portrait (crop the height) and a landscape image narrower than 4:3 (the reference zero-pads the sides).
      {120, 200, 85, 64, true},
      {1000, 900, 96, 96, true},
      {1001, 900, 85, 64, true},
      // Same size (a copy) and one axis unchanged.
      {85, 64, 85, 64, false},
      {85, 200, 85, 64, false},
      {300, 64, 85, 64, false},
  };
  const std::vector<Pattern> patterns = {Pattern::kNoise, Pattern::kGradient, Pattern::kEdges, Pattern::kBlobs};
  uint32_t seed = 1;
  std::vector<Job> jobs;
  std::vector<cv::Mat> ours;
  std::vector<std::string> labels;
  for (const ResizeCase& c : cases) {
    for (Pattern p : patterns) {
      // The large sources only with two patterns, to keep the run short.
      if (c.src_w * c.src_h > 400000 && (p == Pattern::kGradient || p == Pattern::kBlobs)) continue;
      Job j;
      j.input = makeImage(p, c.src_w, c.src_h, seed++);
      j.width = c.dst_w;
      j.height = c.dst_h;
      j.crop = c.crop;
      PreprocessOptions o;
      o.width = c.dst_w;
      o.height = c.dst_h;
      o.center_crop_4_3 = c.crop;
      ours.push_back(preprocessRgb8(j.input, o));
      jobs.push_back(j);
      std::ostringstream label;
      label << c.src_w << "x" << c.src_h << " -> " << c.dst_w << "x" << c.dst_h << (c.crop ? " crop " : " ")
            << patternName(p);
      labels.push_back(label.str());
    }
  }
  const std::vector<cv::Mat> ref = pillow(jobs);
  const long exact_before = exact_values_;
  const long total_before = total_values_;
  for (size_t i = 0; i < jobs.size(); ++i) EXPECT_LE(compare(ours[i], ref[i], labels[i]), 1) << labels[i];
  // The requirement is +-1; the implementation follows Pillow's integer arithmetic and is in fact bit-exact (100 %
  // with Debian 12's Pillow 9.4). A rate below 99 % would mean the algorithm drifted, not rounding noise.
  const double rate =
      static_cast<double>(exact_values_ - exact_before) / static_cast<double>(total_values_ - total_before);
  EXPECT_GE(rate, 0.99);
}

TEST_F(PillowTest, MatchesPillowWithBox) {
  const cv::Mat img = makeImage(Pattern::kNoise, 640, 480, 77);
  const std::vector<ResampleBox> boxes = {
      {10.5f, 20.25f, 600.0f, 470.0f}, {0.0f, 0.0f, 640.0f, 480.0f}, {100.0f, 50.0f, 185.0f, 114.0f},  // crop path
      {0.0f, 0.0f, 85.0f, 480.0f},     {3.75f, 0.0f, 30.0f, 20.0f},
  };
  std::vector<Job> jobs;
  for (const ResampleBox& b : boxes) {
    Job j;
    j.input = img;
    j.width = 85;
    j.height = 64;
    j.has_box = true;
    j.box = b;
    jobs.push_back(j);
  }
  const std::vector<cv::Mat> ref = pillow(jobs);
  for (size_t i = 0; i < boxes.size(); ++i) {
    const ResampleBox& b = boxes[i];
    std::ostringstream label;
    label << "box " << b.x0 << "," << b.y0 << "," << b.x1 << "," << b.y1;
    EXPECT_LE(compare(pillowResizeBicubic(img, 85, 64, b), ref[i], label.str()), 1) << label.str();
  }
}

TEST_F(PillowTest, NonContinuousRoiInput) {
  // A view into a larger image (step != cols * 3) gives the same result as a copy of it.
  const cv::Mat big = makeImage(Pattern::kBlobs, 700, 500, 5);
  const cv::Mat roi = big(cv::Rect(13, 7, 640, 480));
  ASSERT_FALSE(roi.isContinuous());
  PreprocessOptions o;
  o.width = 85;
  o.height = 64;
  const cv::Mat ours = preprocessRgb8(roi, o);
  Job j;
  j.input = roi.clone();
  j.width = 85;
  j.height = 64;
  const cv::Mat ref = pillow({j})[0];
  EXPECT_LE(compare(ours, ref, "roi"), 1);
  EXPECT_EQ(cv::norm(ours, preprocessRgb8(roi.clone(), o), cv::NORM_INF), 0.0);
}

// --- Without Pillow. ------------------------------------------------------------------------------------------------

TEST(PolicyPreprocess, CenterCropRectFollowsTheReference) {
  auto eq = [](const CropRect& r, int x, int y, int w, int h) {
    return r.x == x && r.y == y && r.width == w && r.height == h;
  };
  EXPECT_TRUE(eq(centerCrop43Rect(1280, 720), 160, 0, 960, 720));
  EXPECT_TRUE(eq(centerCrop43Rect(640, 480), 0, 0, 640, 480));
  EXPECT_TRUE(eq(centerCrop43Rect(160, 120), 0, 0, 160, 120));
  // Portrait: the height is cropped to int(w / (4/3)); (200 - 75) / 2 = 62.5 rounds half to even -> 62.
  EXPECT_TRUE(eq(centerCrop43Rect(100, 200), 0, 62, 100, 75));
  // Square images take the portrait branch.
  EXPECT_TRUE(eq(centerCrop43Rect(96, 96), 0, 12, 96, 72));
  // Odd leftovers: 0.5 -> 0, 1.5 -> 2.
  EXPECT_TRUE(eq(centerCrop43Rect(401, 300), 0, 0, 400, 300));
  EXPECT_TRUE(eq(centerCrop43Rect(403, 300), 2, 0, 400, 300));
  // Landscape but narrower than 4:3: torchvision zero-pads (crop width int(900 * 4/3) = 1200 > 1000).
  EXPECT_TRUE(eq(centerCrop43Rect(1000, 900), -100, 0, 1200, 900));
  EXPECT_TRUE(eq(centerCrop43Rect(1001, 900), -99, 0, 1200, 900));
  // int(121 * 4/3) = int(161.333) = 161.
  EXPECT_TRUE(eq(centerCrop43Rect(200, 121), 20, 0, 161, 121));
  EXPECT_THROW(centerCrop43Rect(0, 10), std::invalid_argument);
  EXPECT_THROW(centerCrop43Rect(1, 1), std::invalid_argument);  // int(1 / (4/3)) = 0 rows
}

TEST(PolicyPreprocess, ZeroPaddedCrop) {
  cv::Mat img(2, 3, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat out = cropWithZeroPadding(img, CropRect{-1, 0, 5, 2});
  ASSERT_EQ(out.cols, 5);
  ASSERT_EQ(out.rows, 2);
  EXPECT_EQ(out.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(out.at<cv::Vec3b>(1, 1), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.at<cv::Vec3b>(1, 3), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.at<cv::Vec3b>(1, 4), cv::Vec3b(0, 0, 0));
}

TEST(PolicyPreprocess, ConstantImageStaysConstant) {
  // Normalised coefficients: a flat image resamples to the same value at any scale.
  for (int v : {0, 1, 128, 254, 255}) {
    cv::Mat img(123, 457, CV_8UC3, cv::Scalar(v, v, v));
    for (auto size : {std::pair<int, int>{85, 64}, {96, 96}, {900, 300}}) {
      const cv::Mat out = pillowResizeBicubic(img, size.first, size.second);
      double lo = 0.0, hi = 0.0;
      cv::minMaxLoc(out.reshape(1), &lo, &hi);
      EXPECT_EQ(lo, v);
      EXPECT_EQ(hi, v);
    }
  }
}

TEST(PolicyPreprocess, NormalisedPlanarLayout) {
  const cv::Mat img = makeImage(Pattern::kBlobs, 320, 240, 9);
  PreprocessOptions o;
  o.width = 85;
  o.height = 64;
  cv::Mat resized;
  const std::vector<float> chw = preprocessImage(img, o, &resized);
  ASSERT_EQ(chw.size(), 3u * 85u * 64u);
  ASSERT_EQ(resized.type(), CV_8UC3);
  ASSERT_EQ(resized.cols, 85);
  ASSERT_EQ(resized.rows, 64);
  for (int y = 0; y < 64; y += 7) {
    for (int x = 0; x < 85; x += 5) {
      for (int c = 0; c < 3; ++c) {
        const float expected =
            (static_cast<float>(resized.at<cv::Vec3b>(y, x)[c]) / 255.0f - kImageNetMean[c]) / kImageNetStd[c];
        EXPECT_EQ(chw[static_cast<size_t>(c) * 85 * 64 + static_cast<size_t>(y) * 85 + x], expected);
      }
    }
  }
  // The extremes of the normalised range.
  cv::Mat white(64, 85, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::vector<float> w = preprocessImage(white, o);
  EXPECT_NEAR(w[0], (1.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(w[85 * 64], (1.0 - 0.456) / 0.224, 1e-5);
  EXPECT_NEAR(w[2 * 85 * 64], (1.0 - 0.406) / 0.225, 1e-5);
}

TEST(PolicyPreprocess, BgrInputEqualsRgbInput) {
  const cv::Mat rgb = makeImage(Pattern::kEdges, 640, 480, 3);
  cv::Mat bgr = rgb.clone();
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) std::swap(bgr.ptr<uint8_t>(y)[3 * x], bgr.ptr<uint8_t>(y)[3 * x + 2]);
  }
  PreprocessOptions o;
  o.width = 96;
  o.height = 96;
  o.center_crop_4_3 = true;
  cv::Mat a, b;
  const std::vector<float> fa = preprocessImage(rgb, o, &a, ChannelOrder::kRgb);
  const std::vector<float> fb = preprocessImage(bgr, o, &b, ChannelOrder::kBgr);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_EQ(fa, fb);
}

TEST(PolicyPreprocess, RejectsInvalidOptionsAndInput) {
  const cv::Mat img(48, 64, CV_8UC3, cv::Scalar(1, 2, 3));
  PreprocessOptions o;
  EXPECT_EQ(o.validate().size(), 2u);  // width and height unset
  EXPECT_THROW(preprocessRgb8(img, o), std::invalid_argument);
  o.width = 85;
  o.height = 64;
  EXPECT_TRUE(o.validate().empty());
  try {
    preprocessRgb8(cv::Mat(48, 64, CV_8UC1), o);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("CV_8UC3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(preprocessRgb8(cv::Mat(), o), std::invalid_argument);
  EXPECT_THROW(preprocessRgb8(cv::Mat(48, 64, CV_32FC3), o), std::invalid_argument);
  EXPECT_THROW(preprocessImage(img, o, static_cast<float*>(nullptr)), std::invalid_argument);
  EXPECT_THROW(pillowResizeBicubic(img, 0, 10), std::invalid_argument);
  EXPECT_THROW(pillowResizeBicubic(img, 10, 10, ResampleBox{-1.0f, 0.0f, 10.0f, 10.0f}), std::invalid_argument);
  EXPECT_THROW(pillowResizeBicubic(img, 10, 10, ResampleBox{0.0f, 0.0f, 65.0f, 10.0f}), std::invalid_argument);
  EXPECT_THROW(pillowResizeBicubic(img, 10, 10, ResampleBox{20.0f, 0.0f, 10.0f, 10.0f}), std::invalid_argument);
  o.width = 100000;
  EXPECT_THROW(preprocessRgb8(img, o), std::invalid_argument);
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
