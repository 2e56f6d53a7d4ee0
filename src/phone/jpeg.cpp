#include "uni_nav/phone/jpeg.h"

// jpeglib.h needs FILE and size_t declared first.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <csetjmp>
#include <new>
#include <string>

#include <jpeglib.h>

#include "../common/libjpeg_error.h"

namespace uni_nav {
namespace phone {

namespace {

using detail::initLibjpegErrors;
using ErrorState = detail::LibjpegErrors;

enum class Outcome { kOk, kLibjpegError, kTooLarge, kUnsupported };

Outcome decodeInner(jpeg_decompress_struct* cinfo, ErrorState* err, jpeg_progress_mgr* progress, const uint8_t* data,
                    size_t size, const JpegDecodeOptions* options, Image* out) {
  if (setjmp(err->jump) != 0) return Outcome::kLibjpegError;
  jpeg_create_decompress(cinfo);
  cinfo->progress = progress;
  jpeg_mem_src(cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(cinfo, TRUE);
  const uint64_t pixels = static_cast<uint64_t>(cinfo->image_width) * cinfo->image_height;
  if (pixels > options->max_pixels) {
    std::snprintf(err->message, sizeof(err->message), "%ux%u is over the limit of %llu pixels", cinfo->image_width,
                  cinfo->image_height, static_cast<unsigned long long>(options->max_pixels));
    return Outcome::kTooLarge;
  }
  if (cinfo->jpeg_color_space != JCS_GRAYSCALE && cinfo->jpeg_color_space != JCS_YCbCr &&
      cinfo->jpeg_color_space != JCS_RGB) {
    std::snprintf(err->message, sizeof(err->message), "colour space %d not supported (CMYK?)",
                  static_cast<int>(cinfo->jpeg_color_space));
    return Outcome::kUnsupported;
  }
  cinfo->out_color_space = JCS_EXT_BGR;
  cinfo->scale_num = 1;
  cinfo->scale_denom = static_cast<unsigned int>(options->scale_denom);
  jpeg_calc_output_dimensions(cinfo);
  out->width = static_cast<int>(cinfo->output_width);
  out->height = static_cast<int>(cinfo->output_height);
  out->step = static_cast<size_t>(cinfo->output_width) * 3;
  out->data.resize(out->step * cinfo->output_height);  // bad_alloc is caught by the caller
  jpeg_start_decompress(cinfo);
  if (cinfo->output_components != 3 || static_cast<int>(cinfo->output_width) != out->width ||
      static_cast<int>(cinfo->output_height) != out->height) {
    std::snprintf(err->message, sizeof(err->message), "unexpected output layout");
    return Outcome::kUnsupported;
  }
  while (cinfo->output_scanline < cinfo->output_height) {
    JSAMPROW row = out->data.data() + static_cast<size_t>(cinfo->output_scanline) * out->step;
    if (jpeg_read_scanlines(cinfo, &row, 1) != 1) {
      std::snprintf(err->message, sizeof(err->message), "no progress reading scanlines");
      return Outcome::kLibjpegError;
    }
  }
  jpeg_finish_decompress(cinfo);
  return Outcome::kOk;
}

Outcome headerInner(jpeg_decompress_struct* cinfo, ErrorState* err, const uint8_t* data, size_t size) {
  if (setjmp(err->jump) != 0) return Outcome::kLibjpegError;
  jpeg_create_decompress(cinfo);
  jpeg_mem_src(cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(cinfo, TRUE);
  return Outcome::kOk;
}

Outcome encodeInner(jpeg_compress_struct* cinfo, ErrorState* err, unsigned char** buf, unsigned long* buf_size,
                    const uint8_t* bgr, int width, int height, size_t step, int quality) {
  if (setjmp(err->jump) != 0) return Outcome::kLibjpegError;
  jpeg_create_compress(cinfo);
  jpeg_mem_dest(cinfo, buf, buf_size);
  cinfo->image_width = static_cast<JDIMENSION>(width);
  cinfo->image_height = static_cast<JDIMENSION>(height);
  cinfo->input_components = 3;
  cinfo->in_color_space = JCS_EXT_BGR;
  jpeg_set_defaults(cinfo);
  jpeg_set_quality(cinfo, quality, TRUE);
  jpeg_start_compress(cinfo, TRUE);
  while (cinfo->next_scanline < cinfo->image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(bgr + static_cast<size_t>(cinfo->next_scanline) * step);
    jpeg_write_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_compress(cinfo);
  return Outcome::kOk;
}

Status outcomeStatus(Outcome o, const ErrorState& err) {
  switch (o) {
    case Outcome::kOk: return Status::ok();
    case Outcome::kTooLarge: return Status(StatusCode::kTooLarge, std::string("JPEG ") + err.message);
    case Outcome::kUnsupported: return Status(StatusCode::kDecodeError, std::string("JPEG ") + err.message);
    case Outcome::kLibjpegError: break;
  }
  return Status(StatusCode::kDecodeError, std::string("libjpeg: ") + err.message);
}

}  // namespace

Status decodeJpeg(const uint8_t* data, size_t size, const JpegDecodeOptions& options, Image* out) {
  const int d = options.scale_denom;
  if (d != 1 && d != 2 && d != 4 && d != 8) {
    return Status(StatusCode::kInvalidArgument, "scale_denom " + std::to_string(d) + ", must be 1, 2, 4 or 8");
  }
  if (data == nullptr || size == 0) return Status(StatusCode::kDecodeError, "empty JPEG");
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof(cinfo));
  ErrorState err;
  initLibjpegErrors(&err, options.strict, options.max_scans);
  jpeg_progress_mgr progress;
  std::memset(&progress, 0, sizeof(progress));
  progress.progress_monitor = detail::libjpegScanLimit;
  cinfo.err = &err.mgr;
  Outcome o;
  try {
    o = decodeInner(&cinfo, &err, &progress, data, size, &options, out);
  } catch (const std::bad_alloc&) {
    std::snprintf(err.message, sizeof(err.message), "out of memory");
    o = Outcome::kLibjpegError;
  }
  jpeg_destroy_decompress(&cinfo);
  if (o != Outcome::kOk) *out = Image();
  return outcomeStatus(o, err);
}

Status readJpegSize(const uint8_t* data, size_t size, int* width, int* height) {
  if (data == nullptr || size == 0) return Status(StatusCode::kDecodeError, "empty JPEG");
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof(cinfo));
  ErrorState err;
  initLibjpegErrors(&err);
  cinfo.err = &err.mgr;
  const Outcome o = headerInner(&cinfo, &err, data, size);
  if (o == Outcome::kOk) {
    *width = static_cast<int>(cinfo.image_width);
    *height = static_cast<int>(cinfo.image_height);
  }
  jpeg_destroy_decompress(&cinfo);
  return outcomeStatus(o, err);
}

Status encodeJpeg(const uint8_t* bgr, int width, int height, size_t step, int quality, std::vector<uint8_t>* out) {
  if (bgr == nullptr || width <= 0 || height <= 0 || width > 65500 || height > 65500 ||
      step < static_cast<size_t>(width) * 3 || quality < 1 || quality > 100) {
    return Status(StatusCode::kInvalidArgument, "bad image or quality for JPEG encoding");
  }
  jpeg_compress_struct cinfo;
  std::memset(&cinfo, 0, sizeof(cinfo));
  ErrorState err;
  initLibjpegErrors(&err);
  cinfo.err = &err.mgr;
  unsigned char* buf = nullptr;
  unsigned long buf_size = 0;
  const Outcome o = encodeInner(&cinfo, &err, &buf, &buf_size, bgr, width, height, step, quality);
  jpeg_destroy_compress(&cinfo);
  Status s = outcomeStatus(o, err);
  if (s) {
    try {
      out->assign(buf, buf + buf_size);
    } catch (const std::bad_alloc&) {
      s = Status(StatusCode::kIoError, "out of memory");
    }
  }
  std::free(buf);
  return s;
}

}  // namespace phone
}  // namespace uni_nav
