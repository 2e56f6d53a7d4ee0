// Re-encoding a JPEG "at its original size and quality": what the source's headers say (size, chroma sampling,
// quantisation tables, the IJG quality those tables correspond to, the APPn/COM markers), and an encoder that reuses
// the source's own quantisation tables and sampling factors, so that the re-encoded image has exactly the source's
// quantisation (nothing is guessed), or, on request, the standard IJG tables of a given quality. libjpeg(-turbo); its
// errors come back as a Status (the longjmp of its error handler never crosses a C++ frame that owns anything).
// ROS-free.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace privacy {

using mcap::Status;
using mcap::StatusCode;

/// One APPn or COM marker of the source (kept when re-encoding, see encodeLike()).
struct JpegMarker {
  int code = 0;  ///< 0xE0 + n (APPn) or 0xFE (COM)
  std::vector<uint8_t> data;
};

struct JpegFacts {
  int width = 0, height = 0;
  int components = 0;                 ///< 1 (grey) or 3 (YCbCr)
  std::array<int, 4> h_samp{}, v_samp{};  ///< per component (luma 2x2 + chroma 1x1 = 4:2:0)
  std::array<int, 4> quant_index{};   ///< which table each component uses
  /// Quantisation tables in natural (row-major) order; empty entries for unused slots.
  std::vector<std::array<uint16_t, 64>> quant_tables;
  bool progressive = false;
  /// The IJG quality (1..100) whose scaled Annex K tables are nearest to the source's (libjpeg's jpeg_set_quality),
  /// and the mean absolute difference per coefficient from them (0: the source was made with exactly that quality).
  int estimated_quality = 0;
  double quality_mismatch = 0.0;
  std::vector<JpegMarker> markers;  ///< APP1..APP15 and COM, in file order (APP0 JFIF is regenerated)
};

/// Reads the headers (no pixel decoding). kInvalidArgument for data that is not a readable JPEG.
Status readJpegFacts(const uint8_t* data, size_t size, JpegFacts* out);

/// The IJG quality (libjpeg's jpeg_quality_scaling of the Annex K tables, baseline-clamped) nearest to a luma and an
/// optional chroma table (natural order); *mismatch (optional) the mean absolute difference per coefficient.
int estimateIjgQuality(const std::array<uint16_t, 64>& luma, const std::array<uint16_t, 64>* chroma,
                       double* mismatch = nullptr);

struct EncodeLikeOptions {
  /// 0: the source's own quantisation tables (its quality, exactly); 1..100: the standard IJG tables of that quality.
  int quality = 0;
  /// Keep the source's APPn/COM markers, except EXIF (APP1 "Exif"), which can carry an unblurred thumbnail.
  bool keep_markers = true;
  bool optimize_huffman = true;  ///< optimal Huffman tables (smaller file, one more pass)
};

/// Encodes 8-bit BGR (rows `step` bytes apart, width x height = the source's) with the source's chroma sampling,
/// colour space (grey stays grey), progressive mode and quantisation (see EncodeLikeOptions). *dropped_exif (optional)
/// counts the EXIF markers left out.
Status encodeLike(const uint8_t* bgr, int width, int height, size_t step, const JpegFacts& like,
                  const EncodeLikeOptions& options, std::vector<uint8_t>* out, int* dropped_exif = nullptr);

}  // namespace privacy
}  // namespace uni_nav
