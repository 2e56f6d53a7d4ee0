#include "uni_nav/mcap/compression.h"

#include <lz4frame.h>
#include <zlib.h>
#include <zstd.h>

#include <cstring>

namespace uni_nav {
namespace mcap {

uint32_t crc32(uint32_t crc, const uint8_t* data, size_t size) {
  // zlib's crc32 takes uInt lengths: feed large buffers in pieces.
  uLong c = crc;
  while (size > 0) {
    const uInt n = size > (1u << 30) ? (1u << 30) : static_cast<uInt>(size);
    c = ::crc32(c, data, n);
    data += n;
    size -= n;
  }
  return static_cast<uint32_t>(c);
}

bool isSupportedCompression(const std::string& c) { return c.empty() || c == "zstd" || c == "lz4"; }

struct Decompressor::Impl {
  ZSTD_DCtx* zstd = nullptr;
  LZ4F_dctx* lz4 = nullptr;
  ~Impl() {
    if (zstd) ZSTD_freeDCtx(zstd);
    if (lz4) LZ4F_freeDecompressionContext(lz4);
  }
};

Decompressor::Decompressor() : impl_(new Impl) {}
Decompressor::~Decompressor() = default;

Status Decompressor::decompress(const std::string& compression, const uint8_t* src, size_t src_size, uint8_t* dst,
                                size_t dst_size) {
  if (compression.empty()) {
    if (src_size != dst_size)
      return Status(StatusCode::kDecompressFailed, "uncompressed chunk of " + std::to_string(src_size) +
                                                       " bytes declares " + std::to_string(dst_size));
    if (src_size) std::memcpy(dst, src, src_size);
    return Status::ok();
  }
  if (compression == "zstd") {
    if (!impl_->zstd) impl_->zstd = ZSTD_createDCtx();
    const size_t n = ZSTD_decompressDCtx(impl_->zstd, dst, dst_size, src, src_size);
    if (ZSTD_isError(n)) return Status(StatusCode::kDecompressFailed, std::string("zstd: ") + ZSTD_getErrorName(n));
    if (n != dst_size)
      return Status(StatusCode::kDecompressFailed, "zstd: " + std::to_string(n) + " bytes, chunk declares " +
                                                       std::to_string(dst_size));
    return Status::ok();
  }
  if (compression == "lz4") {
    if (!impl_->lz4) {
      if (LZ4F_isError(LZ4F_createDecompressionContext(&impl_->lz4, LZ4F_VERSION)))
        return Status(StatusCode::kDecompressFailed, "lz4: cannot create a context");
    }
    LZ4F_resetDecompressionContext(impl_->lz4);
    size_t in_done = 0, out_done = 0;
    while (in_done < src_size) {
      size_t out_n = dst_size - out_done, in_n = src_size - in_done;
      const size_t r = LZ4F_decompress(impl_->lz4, dst + out_done, &out_n, src + in_done, &in_n, nullptr);
      if (LZ4F_isError(r)) return Status(StatusCode::kDecompressFailed, std::string("lz4: ") + LZ4F_getErrorName(r));
      in_done += in_n;
      out_done += out_n;
      if (r == 0) break;  // frame complete
      if (in_n == 0 && out_n == 0)
        return Status(StatusCode::kDecompressFailed, "lz4: no progress (output larger than declared?)");
    }
    if (out_done != dst_size)
      return Status(StatusCode::kDecompressFailed, "lz4: " + std::to_string(out_done) + " bytes, chunk declares " +
                                                       std::to_string(dst_size));
    return Status::ok();
  }
  return Status(StatusCode::kUnsupported, "unknown chunk compression '" + compression + "'");
}

struct Compressor::Impl {
  ZSTD_CCtx* zstd = nullptr;
  ~Impl() {
    if (zstd) ZSTD_freeCCtx(zstd);
  }
};

Compressor::Compressor() : impl_(new Impl) {}
Compressor::~Compressor() = default;

Status Compressor::compress(const std::string& compression, int level, const uint8_t* src, size_t size,
                            std::vector<uint8_t>* out) {
  if (compression.empty()) {
    out->assign(src, src + size);
    return Status::ok();
  }
  if (compression == "zstd") {
    if (!impl_->zstd) impl_->zstd = ZSTD_createCCtx();
    out->resize(ZSTD_compressBound(size));
    const size_t n = ZSTD_compressCCtx(impl_->zstd, out->data(), out->size(), src, size, level > 0 ? level : 3);
    if (ZSTD_isError(n)) return Status(StatusCode::kInvalidArgument, std::string("zstd: ") + ZSTD_getErrorName(n));
    out->resize(n);
    return Status::ok();
  }
  if (compression == "lz4") {
    LZ4F_preferences_t prefs;
    std::memset(&prefs, 0, sizeof(prefs));
    prefs.compressionLevel = level;
    prefs.frameInfo.contentSize = size;
    out->resize(LZ4F_compressFrameBound(size, &prefs));
    const size_t n = LZ4F_compressFrame(out->data(), out->size(), src, size, &prefs);
    if (LZ4F_isError(n)) return Status(StatusCode::kInvalidArgument, std::string("lz4: ") + LZ4F_getErrorName(n));
    out->resize(n);
    return Status::ok();
  }
  return Status(StatusCode::kUnsupported, "unknown chunk compression '" + compression + "'");
}

}  // namespace mcap
}  // namespace uni_nav
