#include "uni_nav/policy/preprocess.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <stdexcept>

namespace uni_nav {
namespace policy {

namespace {

constexpr int kMaxSize = 16384;

// Pillow's fixed-point precision for 8-bit images: 8 bits for the result, 2 for overflow of filters with negative
// lobes (Resample.c PRECISION_BITS).
constexpr int kPrecisionBits = 32 - 8 - 2;
constexpr double kBicubicSupport = 2.0;

std::string describeType(const cv::Mat& m) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "depth %d (CV_8U is %d) with %d channels", m.depth(), CV_8U, m.channels());
  return buf;
}

// Pillow's bicubic_filter (a = -0.5), with the same expression order.
double bicubicFilter(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

// Resampling coefficients of one axis: for output index i, the taps start at source index bounds[2i] and number
// bounds[2i+1]; their fixed-point weights are fixed[i * ksize ...].
struct Coefficients {
  int ksize = 0;
  std::vector<int> bounds;
  std::vector<int32_t> fixed;
};

// Pillow's precompute_coeffs followed by normalize_coeffs_8bpc.
Coefficients precomputeCoefficients(int in_size, float in0, float in1, int out_size) {
  const double scale = static_cast<double>(in1 - in0) / out_size;
  const double filterscale = scale < 1.0 ? 1.0 : scale;
  const double support = kBicubicSupport * filterscale;
  Coefficients c;
  c.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  c.bounds.assign(static_cast<size_t>(out_size) * 2, 0);
  std::vector<double> kk(static_cast<size_t>(out_size) * static_cast<size_t>(c.ksize), 0.0);
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = static_cast<double>(in0) + (xx + 0.5) * scale;
    double ww = 0.0;
    const double ss = 1.0 / filterscale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double* k = &kk[static_cast<size_t>(xx) * static_cast<size_t>(c.ksize)];
    for (int x = 0; x < xmax; ++x) {
      const double w = bicubicFilter((x + xmin - center + 0.5) * ss);
      k[x] = w;
      ww += w;
    }
    for (int x = 0; x < xmax; ++x) {
      if (ww != 0.0) k[x] /= ww;
    }
    c.bounds[static_cast<size_t>(xx) * 2] = xmin;
    c.bounds[static_cast<size_t>(xx) * 2 + 1] = xmax;
  }
  c.fixed.resize(kk.size());
  constexpr double kOne = static_cast<double>(1 << kPrecisionBits);
  for (size_t i = 0; i < kk.size(); ++i) {
    c.fixed[i] = kk[i] < 0 ? static_cast<int32_t>(-0.5 + kk[i] * kOne) : static_cast<int32_t>(0.5 + kk[i] * kOne);
  }
  return c;
}

// Pillow's clip8: the accumulator (with its rounding half already added) shifted down, clipped to [0, 255].
inline uint8_t clip8(int32_t acc) {
  const int32_t v = acc >> kPrecisionBits;  // arithmetic shift, as in Pillow
  return static_cast<uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
}

// ImagingResampleHorizontal_8bpc: rows [offset, offset + rows) of `in` -> `out` (rows x out_width).
cv::Mat resampleHorizontal(const cv::Mat& in, int offset, int rows, const Coefficients& c, int out_width) {
  const int channels = in.channels();
  cv::Mat out(rows, out_width, CV_8UC(channels));
  for (int yy = 0; yy < rows; ++yy) {
    const uint8_t* line = in.ptr<uint8_t>(yy + offset);
    uint8_t* dst = out.ptr<uint8_t>(yy);
    for (int xx = 0; xx < out_width; ++xx) {
      const int xmin = c.bounds[static_cast<size_t>(xx) * 2];
      const int xcount = c.bounds[static_cast<size_t>(xx) * 2 + 1];
      const int32_t* k = &c.fixed[static_cast<size_t>(xx) * static_cast<size_t>(c.ksize)];
      if (channels == 3) {  // the common case, all channels in one pass over the taps
        int32_t s0 = 1 << (kPrecisionBits - 1);
        int32_t s1 = s0;
        int32_t s2 = s0;
        const uint8_t* src = line + static_cast<size_t>(xmin) * 3;
        for (int x = 0; x < xcount; ++x, src += 3) {
          s0 += static_cast<int32_t>(src[0]) * k[x];
          s1 += static_cast<int32_t>(src[1]) * k[x];
          s2 += static_cast<int32_t>(src[2]) * k[x];
        }
        dst[static_cast<size_t>(xx) * 3] = clip8(s0);
        dst[static_cast<size_t>(xx) * 3 + 1] = clip8(s1);
        dst[static_cast<size_t>(xx) * 3 + 2] = clip8(s2);
        continue;
      }
      for (int ch = 0; ch < channels; ++ch) {
        int32_t ss = 1 << (kPrecisionBits - 1);
        const uint8_t* src = line + static_cast<size_t>(xmin) * channels + ch;
        for (int x = 0; x < xcount; ++x) ss += static_cast<int32_t>(src[static_cast<size_t>(x) * channels]) * k[x];
        dst[static_cast<size_t>(xx) * channels + ch] = clip8(ss);
      }
    }
  }
  return out;
}

// ImagingResampleVertical_8bpc: `in` -> out_height rows (integer sums, so accumulating row by row is exact).
cv::Mat resampleVertical(const cv::Mat& in, const Coefficients& c, int out_height) {
  const int channels = in.channels();
  const int n = in.cols * channels;
  cv::Mat out(out_height, in.cols, CV_8UC(channels));
  std::vector<int32_t> acc(static_cast<size_t>(n));
  for (int yy = 0; yy < out_height; ++yy) {
    const int ymin = c.bounds[static_cast<size_t>(yy) * 2];
    const int ycount = c.bounds[static_cast<size_t>(yy) * 2 + 1];
    const int32_t* k = &c.fixed[static_cast<size_t>(yy) * static_cast<size_t>(c.ksize)];
    std::fill(acc.begin(), acc.end(), 1 << (kPrecisionBits - 1));
    for (int y = 0; y < ycount; ++y) {
      const uint8_t* row = in.ptr<uint8_t>(ymin + y);
      const int32_t w = k[y];
      for (int i = 0; i < n; ++i) acc[static_cast<size_t>(i)] += static_cast<int32_t>(row[i]) * w;
    }
    uint8_t* dst = out.ptr<uint8_t>(yy);
    for (int i = 0; i < n; ++i) dst[i] = clip8(acc[static_cast<size_t>(i)]);
  }
  return out;
}

// ImagingResampleInner.
cv::Mat resampleInner(const cv::Mat& src, int width, int height, const ResampleBox& box) {
  const bool need_horizontal = width != src.cols || box.x0 != 0.0f || box.x1 != static_cast<float>(width);
  const bool need_vertical = height != src.rows || box.y0 != 0.0f || box.y1 != static_cast<float>(height);

  Coefficients vert = precomputeCoefficients(src.rows, box.y0, box.y1, height);
  const int ybox_first = vert.bounds[0];
  const int ybox_last =
      vert.bounds[static_cast<size_t>(height) * 2 - 2] + vert.bounds[static_cast<size_t>(height) * 2 - 1];

  cv::Mat current = src;
  bool owned = false;
  if (need_horizontal) {
    const Coefficients horiz = precomputeCoefficients(src.cols, box.x0, box.x1, width);
    for (int i = 0; i < height; ++i) vert.bounds[static_cast<size_t>(i) * 2] -= ybox_first;
    current = resampleHorizontal(src, ybox_first, ybox_last - ybox_first, horiz, width);
    owned = true;
  }
  if (need_vertical) return resampleVertical(current, vert, height);
  return owned ? current : current.clone();
}

void checkResizeArguments(const cv::Mat& src, int width, int height) {
  if (src.empty()) throw std::invalid_argument("pillowResizeBicubic: the source image is empty");
  if (src.depth() != CV_8U || src.channels() < 1 || src.channels() > 4 || src.dims != 2)
    throw std::invalid_argument("pillowResizeBicubic: the source image must be 8-bit with 1 to 4 channels, got " +
                                describeType(src));
  if (width < 1 || height < 1 || width > kMaxSize || height > kMaxSize)
    throw std::invalid_argument("pillowResizeBicubic: the output size must be in [1, " + std::to_string(kMaxSize) +
                                "], got " + std::to_string(width) + " x " + std::to_string(height));
}

void checkRgb8(const cv::Mat& image, const char* what) {
  if (image.empty()) throw std::invalid_argument(std::string(what) + ": the image is empty");
  if (image.type() != CV_8UC3 || image.dims != 2)
    throw std::invalid_argument(std::string(what) + ": the image must be CV_8UC3 (8-bit, 3 channels), got " +
                                describeType(image));
}

void throwIfInvalid(const PreprocessOptions& options) {
  const std::vector<std::string> problems = options.validate();
  if (problems.empty()) return;
  std::string message = "invalid PreprocessOptions:";
  for (const std::string& p : problems) message += " " + p + ";";
  message.pop_back();
  throw std::invalid_argument(message);
}

// int(round(v / 2.0)) for an integer v >= 0 with Python's round half to even.
int halfRoundedEven(int v) {
  const int q = v / 2;
  if (v % 2 == 0) return q;
  return q % 2 == 0 ? q : q + 1;  // v / 2.0 = q + 0.5: to the even neighbour
}

}  // namespace

std::vector<std::string> PreprocessOptions::validate() const {
  std::vector<std::string> problems;
  if (width < 1 || width > kMaxSize)
    problems.push_back("width must be in [1, " + std::to_string(kMaxSize) + "] (got " + std::to_string(width) + ")");
  if (height < 1 || height > kMaxSize)
    problems.push_back("height must be in [1, " + std::to_string(kMaxSize) + "] (got " + std::to_string(height) + ")");
  return problems;
}

CropRect centerCrop43Rect(int width, int height) {
  if (width < 1 || height < 1)
    throw std::invalid_argument("centerCrop43Rect: the image size must be >= 1 x 1, got " + std::to_string(width) +
                                " x " + std::to_string(height));
  // IMAGE_ASPECT_RATIO = 4 / 3 in Python: the same double, the same products and int() truncation.
  constexpr double kAspect = 4.0 / 3.0;
  int crop_h = 0;
  int crop_w = 0;
  if (width > height) {
    crop_h = height;
    crop_w = static_cast<int>(height * kAspect);
  } else {
    crop_h = static_cast<int>(width / kAspect);
    crop_w = width;
  }
  if (crop_w < 1 || crop_h < 1)
    throw std::invalid_argument("centerCrop43Rect: a " + std::to_string(width) + " x " + std::to_string(height) +
                                " image is too small for the 4:3 crop (crop " + std::to_string(crop_w) + " x " +
                                std::to_string(crop_h) + ")");
  // torchvision center_crop: zero padding first when the crop is larger than the image.
  int image_w = width;
  int image_h = height;
  int pad_left = 0;
  int pad_top = 0;
  if (crop_w > width || crop_h > height) {
    pad_left = crop_w > width ? (crop_w - width) / 2 : 0;
    pad_top = crop_h > height ? (crop_h - height) / 2 : 0;
    const int pad_right = crop_w > width ? (crop_w - width + 1) / 2 : 0;
    const int pad_bottom = crop_h > height ? (crop_h - height + 1) / 2 : 0;
    image_w = width + pad_left + pad_right;
    image_h = height + pad_top + pad_bottom;
    if (crop_w == image_w && crop_h == image_h) return CropRect{-pad_left, -pad_top, crop_w, crop_h};
  }
  const int top = halfRoundedEven(image_h - crop_h);
  const int left = halfRoundedEven(image_w - crop_w);
  return CropRect{left - pad_left, top - pad_top, crop_w, crop_h};
}

cv::Mat cropWithZeroPadding(const cv::Mat& src, const CropRect& rect) {
  if (src.empty()) throw std::invalid_argument("cropWithZeroPadding: the source image is empty");
  if (rect.width < 1 || rect.height < 1)
    throw std::invalid_argument("cropWithZeroPadding: the crop size must be >= 1 x 1, got " +
                                std::to_string(rect.width) + " x " + std::to_string(rect.height));
  cv::Mat out = cv::Mat::zeros(rect.height, rect.width, src.type());
  const int x0 = std::max(rect.x, 0);
  const int y0 = std::max(rect.y, 0);
  const int x1 = std::min(rect.x + rect.width, src.cols);
  const int y1 = std::min(rect.y + rect.height, src.rows);
  if (x1 > x0 && y1 > y0) {
    src(cv::Range(y0, y1), cv::Range(x0, x1))
        .copyTo(out(cv::Range(y0 - rect.y, y1 - rect.y), cv::Range(x0 - rect.x, x1 - rect.x)));
  }
  return out;
}

cv::Mat pillowResizeBicubic(const cv::Mat& src, int width, int height) {
  checkResizeArguments(src, width, height);
  // Image.resize: the same size and the whole image -> a copy.
  if (src.cols == width && src.rows == height) return src.clone();
  ResampleBox box;
  box.x1 = static_cast<float>(src.cols);
  box.y1 = static_cast<float>(src.rows);
  return resampleInner(src, width, height, box);
}

cv::Mat pillowResizeBicubic(const cv::Mat& src, int width, int height, const ResampleBox& box) {
  checkResizeArguments(src, width, height);
  // _imaging.c _resize's checks, with its messages.
  if (!(box.x0 >= 0.0f) || !(box.y0 >= 0.0f))
    throw std::invalid_argument("pillowResizeBicubic: box offset can't be negative");
  if (!(box.x1 <= static_cast<float>(src.cols)) || !(box.y1 <= static_cast<float>(src.rows)))
    throw std::invalid_argument("pillowResizeBicubic: box can't exceed original image size");
  if (box.x1 - box.x0 < 0.0f || box.y1 - box.y0 < 0.0f)
    throw std::invalid_argument("pillowResizeBicubic: box can't be empty");
  // Integer box of exactly the output size: Pillow crops.
  if (box.x0 - static_cast<float>(static_cast<int>(box.x0)) == 0.0f && box.x1 - box.x0 == static_cast<float>(width) &&
      box.y0 - static_cast<float>(static_cast<int>(box.y0)) == 0.0f && box.y1 - box.y0 == static_cast<float>(height)) {
    const int x = static_cast<int>(box.x0);
    const int y = static_cast<int>(box.y0);
    return src(cv::Range(y, y + height), cv::Range(x, x + width)).clone();
  }
  return resampleInner(src, width, height, box);
}

cv::Mat preprocessRgb8(const cv::Mat& image, const PreprocessOptions& options, ChannelOrder order) {
  throwIfInvalid(options);
  checkRgb8(image, "preprocessRgb8");
  cv::Mat source = image;
  if (options.center_crop_4_3) {
    const CropRect r = centerCrop43Rect(image.cols, image.rows);
    if (r.x >= 0 && r.y >= 0 && r.x + r.width <= image.cols && r.y + r.height <= image.rows)
      source = image(cv::Rect(r.x, r.y, r.width, r.height));  // a view, no copy
    else
      source = cropWithZeroPadding(image, r);
  }
  cv::Mat out = pillowResizeBicubic(source, options.width, options.height);
  if (order == ChannelOrder::kBgr) {
    // Channels are resampled independently: swapping after the resize equals swapping before.
    for (int y = 0; y < out.rows; ++y) {
      uint8_t* p = out.ptr<uint8_t>(y);
      for (int x = 0; x < out.cols; ++x) std::swap(p[3 * x], p[3 * x + 2]);
    }
  }
  return out;
}

void normalizeImageNet(const cv::Mat& rgb8, float* chw) {
  checkRgb8(rgb8, "normalizeImageNet");
  if (chw == nullptr) throw std::invalid_argument("normalizeImageNet: the output buffer is null");
  const size_t plane = static_cast<size_t>(rgb8.rows) * static_cast<size_t>(rgb8.cols);
  for (int y = 0; y < rgb8.rows; ++y) {
    const uint8_t* p = rgb8.ptr<uint8_t>(y);
    const size_t row = static_cast<size_t>(y) * static_cast<size_t>(rgb8.cols);
    for (int x = 0; x < rgb8.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        // ToTensor: float(v) / 255; Normalize: (x - mean) / std; all in float32.
        const float v = static_cast<float>(p[3 * x + c]) / 255.0f;
        chw[static_cast<size_t>(c) * plane + row + static_cast<size_t>(x)] =
            (v - kImageNetMean[static_cast<size_t>(c)]) / kImageNetStd[static_cast<size_t>(c)];
      }
    }
  }
}

void preprocessImage(const cv::Mat& image, const PreprocessOptions& options, float* chw, cv::Mat* resized_rgb,
                     ChannelOrder order) {
  if (chw == nullptr) throw std::invalid_argument("preprocessImage: the output buffer is null");
  cv::Mat rgb = preprocessRgb8(image, options, order);
  normalizeImageNet(rgb, chw);
  if (resized_rgb != nullptr) *resized_rgb = rgb;
}

std::vector<float> preprocessImage(const cv::Mat& image, const PreprocessOptions& options, cv::Mat* resized_rgb,
                                   ChannelOrder order) {
  throwIfInvalid(options);
  std::vector<float> out(3 * static_cast<size_t>(options.width) * static_cast<size_t>(options.height));
  preprocessImage(image, options, out.data(), resized_rgb, order);
  return out;
}

}  // namespace policy
}  // namespace uni_nav
