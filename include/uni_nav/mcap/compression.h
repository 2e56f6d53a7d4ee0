// Chunk compression ("" none, "zstd" frames, "lz4" = LZ4 frame format) and the MCAP CRC-32 (zlib's).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

/// CRC-32 as zlib computes it (reflected polynomial 0xEDB88320); `crc` is the running value (0 to start).
uint32_t crc32(uint32_t crc, const uint8_t* data, size_t size);

bool isSupportedCompression(const std::string& compression);

/// Reusable decompression state (one per reading thread).
class Decompressor {
 public:
  Decompressor();
  ~Decompressor();
  Decompressor(const Decompressor&) = delete;
  Decompressor& operator=(const Decompressor&) = delete;
  /// Decompresses `src` into exactly `dst_size` bytes at `dst`.
  Status decompress(const std::string& compression, const uint8_t* src, size_t src_size, uint8_t* dst,
                    size_t dst_size);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class Compressor {
 public:
  Compressor();
  ~Compressor();
  Compressor(const Compressor&) = delete;
  Compressor& operator=(const Compressor&) = delete;
  /// Replaces `out` with the compressed bytes. level: zstd 1..19 (default 3), lz4 0..12 (0 = fast).
  Status compress(const std::string& compression, int level, const uint8_t* src, size_t size,
                  std::vector<uint8_t>* out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mcap
}  // namespace uni_nav
