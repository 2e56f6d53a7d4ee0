#include "uni_nav/mcap/compression.h"

#include <lz4frame.h>
#include <zlib.h>
#include <zstd.h>

#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace uni_nav {
namespace mcap {

namespace {

uint32_t zlibCrc32(uint32_t crc, const uint8_t* data, size_t size) {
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

#if defined(__x86_64__)
// CRC-32 (reflected 0xEDB88320) by carry-less multiplication: folds 64 bytes per step (Intel, "Fast CRC Computation
// for Generic Polynomials Using PCLMULQDQ"). `state` is the raw register (no pre/post inversion); `size` >= 64 and
// a multiple of 16. Checked against zlib in compression tests.
#define UNI_NAV_CLMUL __attribute__((target("pclmul,sse4.1")))
UNI_NAV_CLMUL inline __m128i load16(const uint8_t* q) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q)); }
UNI_NAV_CLMUL inline __m128i fold16(__m128i x, __m128i k, __m128i next) {
  return _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x, k, 0x00), _mm_clmulepi64_si128(x, k, 0x11)), next);
}

UNI_NAV_CLMUL uint32_t crc32Fold(uint32_t state, const uint8_t* p, size_t size) {
  const __m128i k1k2 = _mm_set_epi64x(0x1c6e41596LL, 0x154442bd4LL);
  const __m128i k3k4 = _mm_set_epi64x(0x0ccaa009eLL, 0x1751997d0LL);
  const __m128i k5 = _mm_set_epi64x(0, 0x163cd6124LL);
  const __m128i poly = _mm_set_epi64x(0x1f7011641LL, 0x1db710641LL);
  const __m128i mask32 = _mm_set_epi32(0, 0, 0, -1);
  __m128i x1 = _mm_xor_si128(load16(p), _mm_cvtsi32_si128(static_cast<int>(state)));
  __m128i x2 = load16(p + 16), x3 = load16(p + 32), x4 = load16(p + 48);
  p += 64;
  size -= 64;
  while (size >= 64) {
    x1 = fold16(x1, k1k2, load16(p));
    x2 = fold16(x2, k1k2, load16(p + 16));
    x3 = fold16(x3, k1k2, load16(p + 32));
    x4 = fold16(x4, k1k2, load16(p + 48));
    p += 64;
    size -= 64;
  }
  x1 = fold16(x1, k3k4, x2);
  x1 = fold16(x1, k3k4, x3);
  x1 = fold16(x1, k3k4, x4);
  while (size >= 16) {
    x1 = fold16(x1, k3k4, load16(p));
    p += 16;
    size -= 16;
  }
  // 128 -> 64 bits (appends 32 zero bits), then 64 -> 32 with a Barrett reduction.
  __m128i t = _mm_clmulepi64_si128(k3k4, x1, 0x01);
  x1 = _mm_xor_si128(_mm_srli_si128(x1, 8), t);
  __m128i x2b = x1;
  x1 = _mm_clmulepi64_si128(_mm_and_si128(x1, mask32), k5, 0x00);
  x1 = _mm_xor_si128(x1, _mm_srli_si128(x2b, 4));
  x2b = x1;
  x1 = _mm_clmulepi64_si128(_mm_and_si128(x1, mask32), poly, 0x10);
  x1 = _mm_clmulepi64_si128(_mm_and_si128(x1, mask32), poly, 0x00);
  x1 = _mm_xor_si128(x1, x2b);
  return static_cast<uint32_t>(_mm_extract_epi32(x1, 1));
}

bool haveClmul() {
  static const bool have = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return have;
}
#endif

}  // namespace

uint32_t crc32(uint32_t crc, const uint8_t* data, size_t size) {
#if defined(__x86_64__)
  if (size >= 256 && haveClmul()) {
    const size_t bulk = size & ~size_t{15};
    const uint32_t state = crc32Fold(~crc, data, bulk);
    return zlibCrc32(~state, data + bulk, size - bulk);
  }
#endif
  return zlibCrc32(crc, data, size);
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
