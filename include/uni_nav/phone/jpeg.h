// JPEG <-> BGR8 with libjpeg(-turbo), optionally downscaled while decoding (DCT scaling 1/2, 1/4, 1/8: much
// cheaper than decoding at full size and resizing). libjpeg's errors come back as a Status: the longjmp of its
// error handler never crosses a C++ frame that owns anything.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

/// An 8-bit BGR image (OpenCV's / ROS's "bgr8"): row r starts at data[r * step].
struct Image {
  int width = 0;
  int height = 0;
  size_t step = 0;
  std::vector<uint8_t> data;
};

struct JpegDecodeOptions {
  int scale_denom = 1;                 ///< 1, 2, 4 or 8: output is ceil(width / denom) x ceil(height / denom)
  uint64_t max_pixels = 64ull << 20;   ///< refuse images whose header declares more source pixels
  int max_scans = 64;                  ///< refuse progressive JPEGs with more scans (decompression bombs)
  bool strict = true;                  ///< libjpeg warnings (corrupt data it would paper over) are errors
};

/// Decodes `data` to BGR8 into *out (kDecodeError with libjpeg's reason on bad data, kInvalidArgument on a bad
/// scale). Grayscale JPEGs are expanded to BGR; CMYK ones are refused.
Status decodeJpeg(const uint8_t* data, size_t size, const JpegDecodeOptions& options, Image* out);

/// Reads only the header: the full-size image width and height.
Status readJpegSize(const uint8_t* data, size_t size, int* width, int* height);

/// Encodes BGR8 (rows `step` bytes apart) as a baseline JPEG of the given quality (1..100); the simulator uses it.
Status encodeJpeg(const uint8_t* bgr, int width, int height, size_t step, int quality, std::vector<uint8_t>* out);

}  // namespace phone
}  // namespace uni_nav
