// Image preprocessing of the GNM / ViNT / NoMaD policies: the reference's PIL + torchvision pipeline in plain C++.
// LibTorch-free and ROS-free; OpenCV is used for the image containers only.
//
// The reference (visualnav-transformer, deployment utils.transform_images and train data_utils) does, per frame:
//   [optional] torchvision center_crop to 4:3 -> PIL Image.resize((W, H)) (default filter BICUBIC) -> ToTensor ->
//   Normalize(ImageNet mean, std).
// This header reproduces each step:
// - centerCrop43Rect(): the crop rectangle exactly as the reference computes it (see its comment: a landscape image
//   that is narrower than 4:3 is zero-padded at the sides, not cropped);
// - pillowResizeBicubic(): Pillow 9.4's ImagingResample for 8-bit images (antialiased separable convolution, bicubic
//   a = -0.5, support scaled by the downscale factor, coefficients normalised and converted to 22-bit fixed point,
//   horizontal pass then vertical pass, each rounded and clipped to uint8, only the rows the vertical pass needs
//   resampled horizontally). Its output is bit-identical to Pillow's (test/unit/policy_preprocess_test.cpp compares
//   against Debian's python3-pil);
// - normalizeImageNet(): ToTensor + Normalize in float32, the same operations in the same order as torchvision.
#pragma once

#include <array>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

/// ImageNet statistics used by every model (RGB order).
inline constexpr std::array<float, 3> kImageNetMean = {0.485f, 0.456f, 0.406f};
inline constexpr std::array<float, 3> kImageNetStd = {0.229f, 0.224f, 0.225f};

/// Channel order of an input image. The models always see RGB.
enum class ChannelOrder { kRgb, kBgr };

struct PreprocessOptions {
  int width = 0;                 ///< model input width (W), in [1, 16384]
  int height = 0;                ///< model input height (H), in [1, 16384]
  bool center_crop_4_3 = false;  ///< the reference's 4:3 centre crop before resizing (always on in training)

  /// Problems with the options, one message each; empty when valid.
  std::vector<std::string> validate() const;
};

/// A rectangle in source pixel coordinates. It may extend past the image: those pixels are black (zero padding).
struct CropRect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

/// The reference's 4:3 centre crop of a width x height image (torchvision 0.14 center_crop semantics):
///   width > height:  crop to (height, int(height * 4/3))   -- also when the image is narrower than 4:3, in which
///                                                              case torchvision pads the sides with zeros;
///   otherwise:       crop to (int(width / (4/3)), width);
/// offsets int(round((size - crop) / 2.0)) with Python's round-half-to-even, after the zero padding
/// (left = (crop - size) // 2, right = (crop - size + 1) // 2) when the crop is larger than the image.
/// Throws std::invalid_argument for a size < 1.
CropRect centerCrop43Rect(int width, int height);

/// Copy of `rect` of `src` (any type); pixels outside `src` are zero. Throws std::invalid_argument for an empty
/// source or a rectangle with a size < 1.
cv::Mat cropWithZeroPadding(const cv::Mat& src, const CropRect& rect);

/// The region of the source a Pillow resize reads (Image.resize's `box`), in source pixel coordinates (floats, as
/// Pillow stores them). The default resize uses the whole image.
struct ResampleBox {
  float x0 = 0.0f;
  float y0 = 0.0f;
  float x1 = 0.0f;
  float y1 = 0.0f;
};

/// Pillow-compatible `Image.resize((width, height), Image.BICUBIC)` of an 8-bit image with 1 to 4 channels
/// (CV_8UC1..CV_8UC4, any channel order: channels are independent). Returns a new continuous image. Throws
/// std::invalid_argument for another type, an empty image or a size < 1.
cv::Mat pillowResizeBicubic(const cv::Mat& src, int width, int height);
/// The same with Pillow's `box` argument; the box is validated like Pillow does (offsets >= 0, inside the image,
/// not inverted; std::invalid_argument otherwise).
cv::Mat pillowResizeBicubic(const cv::Mat& src, int width, int height, const ResampleBox& box);

/// The uint8 image the model sees before normalisation: RGB, options.width x options.height, CV_8UC3. `image` is
/// CV_8UC3 in `order` (any size, any step, ROIs fine). Throws std::invalid_argument for invalid options or input.
cv::Mat preprocessRgb8(const cv::Mat& image, const PreprocessOptions& options, ChannelOrder order = ChannelOrder::kRgb);

/// ToTensor + Normalize of an RGB CV_8UC3 image into planar CHW floats: out[c*H*W + y*W + x] =
/// (float(v) / 255 - mean[c]) / std[c], in float32 like torchvision. `chw` holds 3 * rows * cols floats.
void normalizeImageNet(const cv::Mat& rgb8, float* chw);

/// The whole pipeline: writes 3 * options.height * options.width floats to `chw` (RGB planes). `resized_rgb`, when
/// not null, receives the uint8 RGB image before normalisation (for overlays and tests).
void preprocessImage(const cv::Mat& image, const PreprocessOptions& options, float* chw, cv::Mat* resized_rgb = nullptr,
                     ChannelOrder order = ChannelOrder::kRgb);
/// As above, returning the planar buffer.
std::vector<float> preprocessImage(const cv::Mat& image, const PreprocessOptions& options,
                                   cv::Mat* resized_rgb = nullptr, ChannelOrder order = ChannelOrder::kRgb);

}  // namespace policy
}  // namespace uni_nav
