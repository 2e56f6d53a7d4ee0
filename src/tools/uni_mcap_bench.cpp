// uni_mcap_bench: read throughput of uni_nav::mcap on a large phone-like recording, against raw zstd decompression
// of the same chunks (the limit) and, given its timings, against @mcap/core. `uni_mcap_bench --help`.
#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <zstd.h>

#include "uni_nav/cli.h"
#include "uni_nav/mcap/compression.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/tools.h"
#include "uni_nav/mcap/wire.h"
#include "uni_nav/mcap/writer.h"

using namespace uni_nav::mcap;
namespace cli = uni_nav::cli;

namespace {

const char* kGenerateHelp = R"(  uni_mcap_bench generate FILE [--mb N] [--compression zstd|lz4|none] [--chunk-size BYTES]
      writes a phone-like recording of about N MB (default 600): JPEG-like RGB 1280x720 at 30 Hz (incompressible
      bytes of 90-160 KB), depth 256x192 32FC1 at 30 Hz (smooth surfaces + noise), confidence mono8 at 30 Hz,
      poses 30 Hz, IMU 100 Hz, GPS 1 Hz; zstd chunks of 4 MiB by default
)";
const char* kReadHelp = R"(  uni_mcap_bench read FILE [--repeat N] [--also FILE2]
      reads every message N times (default 5) with: the indexed reader (CRC on and off), the streaming reader, and
      raw zstd decompression of every chunk (the limit); prints per-run times, medians, MB/s of uncompressed chunk
      bytes, messages/s, and ratios against the raw-zstd baseline measured in the same run (every other run takes
      the variants in reverse order).
      --also FILE2: also open + read FILE and FILE2 with a fresh indexed reader each run (FILE2: the same data with a
      partial summary, see `partial`), and print FILE2's extra cost
)";
const char* kPartialHelp = R"(  uni_mcap_bench partial IN OUT [--drop GROUPS]
      copies IN with a partial summary: without the groups in GROUPS (comma-separated opcode names, default
      ChunkIndex; e.g. ChunkIndex,Channel,Schema,Statistics)
)";
const char* kExitHelp = "\nExit status: 0 ok, 1 failure, 64 usage.\n";

std::string usageText() {
  return std::string("uni_mcap_bench: MCAP read throughput\n\nusage:\n") + kGenerateHelp + kReadHelp + kPartialHelp +
         kExitHelp;
}

cli::Args commandArgs(const std::string& cmd, const char* help) {
  return cli::Args("uni_mcap_bench " + cmd, std::string("usage:\n") + help + kExitHelp);
}

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

int generate(const std::string& path, double mb, const std::string& compression, uint64_t chunk_size) {
  WriterOptions o;
  o.compression = compression;
  o.chunk_size = chunk_size;
  o.library = "uni_mcap_bench";
  Writer w;
  Status s = w.open(path, o);
  if (!s) {
    std::fprintf(stderr, "%s\n", s.describe().c_str());
    return 1;
  }
  auto channel = [&](const char* topic, const char* schema_name) {
    Schema sc{0, schema_name, "jsonschema", {'{', '}'}};
    (void)w.addSchema(&sc);
    Channel c{w.unusedChannelId(), sc.id, topic, "json", {}};
    (void)w.addChannel(&c);
    return c.id;
  };
  const uint16_t rgb = channel("/camera/rgb/compressed", "foxglove.CompressedImage");
  const uint16_t depth = channel("/camera/depth", "foxglove.RawImage");
  const uint16_t conf = channel("/camera/confidence", "foxglove.RawImage");
  const uint16_t pose = channel("/arkit/pose", "foxglove.PoseInFrame");
  const uint16_t imu = channel("/imu", "uni.Imu");
  const uint16_t gps = channel("/gps", "foxglove.LocationFix");
  std::mt19937_64 rng(42);
  std::vector<uint8_t> jpeg(200000), depth_buf(256 * 192 * 4), conf_buf(256 * 192), small(160);
  for (auto& b : jpeg) b = static_cast<uint8_t>(rng());
  const uint64_t target = static_cast<uint64_t>(mb * 1e6);
  uint64_t written = 0, messages = 0;
  uint32_t seq = 0;
  const uint64_t t0 = 1700000000ull * 1000000000ull;
  for (uint64_t tick = 0; written < target; ++tick) {  // 300 Hz ticks
    const uint64_t t = t0 + tick * 1000000000ull / 300;
    auto put = [&](uint16_t ch, const uint8_t* d, size_t n) {
      (void)w.write(Message{ch, seq++, t, t, d, n});
      written += n + 31;
      ++messages;
    };
    if (tick % 10 == 0) {
      // Every JPEG differs (entropy-coded data does not compress): fresh pseudo-random bytes per frame.
      const size_t n = 90000 + rng() % 70000;
      for (size_t i = 0; i + 8 <= n; i += 8) {
        const uint64_t x = rng();
        std::memcpy(jpeg.data() + i, &x, 8);
      }
      put(rgb, jpeg.data(), n);
      float* dd = reinterpret_cast<float*>(depth_buf.data());
      const double phase = tick * 0.001;
      for (int y = 0; y < 192; ++y)
        for (int x = 0; x < 256; ++x) {
          const double z = 1.5 + 0.8 * y / 192.0 + 0.1 * std::sin(x * 0.05 + phase);
          dd[y * 256 + x] = static_cast<float>(std::round((z + (rng() % 100) * 1e-4) * 1000.0) / 1000.0);
          conf_buf[static_cast<size_t>(y * 256 + x)] = static_cast<uint8_t>(z < 3.0 ? 2 : 1);
        }
      put(depth, depth_buf.data(), depth_buf.size());
      put(conf, conf_buf.data(), conf_buf.size());
      for (auto& b : small) b = static_cast<uint8_t>(rng());
      put(pose, small.data(), 120);
    }
    if (tick % 3 == 0) put(imu, small.data(), 96);
    if (tick % 300 == 0) put(gps, small.data(), 80);
  }
  s = w.close();
  if (!s) {
    std::fprintf(stderr, "%s\n", s.describe().c_str());
    return 1;
  }
  std::printf("wrote %s: %" PRIu64 " messages, %.1f MB of message data\n", path.c_str(), messages, written / 1e6);
  return 0;
}

int partial(const cli::Args& args, const std::string& in, const std::string& out, const std::string& groups) {
  std::unique_ptr<FileSource> src;
  Status s = FileSource::open(in, &src);
  std::set<uint8_t> drop;
  std::stringstream ss(groups);
  for (std::string g; std::getline(ss, g, ',');) {
    bool found = false;
    for (int op = 1; op <= 0x0F; ++op)
      if (opcodeName(static_cast<uint8_t>(op)) == g) {
        drop.insert(static_cast<uint8_t>(op));
        found = true;
      }
    if (!found)
      return args.usage("unknown group '" + g + "' (opcode names: ChunkIndex, Channel, Schema, Statistics, ...)");
  }
  std::unique_ptr<FileSink> sink;
  if (s) s = FileSink::open(out, &sink);
  if (s) s = writeWithPartialSummary(*src, drop, sink.get());
  if (!s) {
    std::fprintf(stderr, "%s\n", s.describe().c_str());
    return 1;
  }
  std::printf("wrote %s without %s in its summary\n", out.c_str(), groups.c_str());
  return 0;
}

int readBench(const std::string& path, int repeat, const std::string& also) {
  std::unique_ptr<FileSource> src;
  Status s = FileSource::open(path, &src);
  if (!s) {
    std::fprintf(stderr, "%s\n", s.describe().c_str());
    return 1;
  }
  IndexedReader r;
  s = r.open(*src);
  if (!s || !r.summary().has_summary_section) {
    std::fprintf(stderr, "%s: needs an indexed file\n", path.c_str());
    return 1;
  }
  uint64_t uncompressed = 0, compressed = 0;
  for (const auto& ci : r.summary().chunk_indexes) {
    uncompressed += ci.uncompressed_size;
    compressed += ci.compressed_size;
  }
  const uint64_t messages = r.summary().statistics.message_count;
  std::printf("file %s: %.1f MB, %zu chunks, %.1f MB uncompressed chunk records, %" PRIu64 " messages\n",
              path.c_str(), src->size() / 1e6, r.summary().chunk_indexes.size(), uncompressed / 1e6, messages);

  // Touch every file page once so that all variants read from the page cache.
  volatile uint64_t sink = 0;
  for (uint64_t i = 0; i < src->size(); i += 4096) sink += src->data()[i];

  struct Variant {
    const char* name;
    std::function<uint64_t()> run;  // returns messages (or chunks) seen
    std::vector<double> times;
  };
  std::vector<uint8_t> raw_buf;
  ZSTD_DCtx* dctx = ZSTD_createDCtx();
  Decompressor dec;
  std::vector<Variant> variants;
  variants.push_back({"raw zstd decompression of every chunk (limit)", [&] {
                        uint64_t n = 0;
                        const uint8_t* d = src->data();
                        for (const auto& ci : r.summary().chunk_indexes) {
                          uint64_t len;
                          std::memcpy(&len, d + ci.chunk_start_offset + 1, 8);
                          Chunk ch;
                          (void)parseChunk(d + ci.chunk_start_offset + 9, len, &ch);
                          if (raw_buf.size() < ch.uncompressed_size) raw_buf.resize(ch.uncompressed_size);
                          if (ch.compression == "zstd")
                            ZSTD_decompressDCtx(dctx, raw_buf.data(), ch.uncompressed_size, ch.records,
                                                ch.records_size);
                          else
                            (void)dec.decompress(ch.compression, ch.records, ch.records_size, raw_buf.data(),
                                                 ch.uncompressed_size);
                          sink += raw_buf[0];
                          ++n;
                        }
                        return n;
                      },
                      {}});
  auto indexed = [&](bool crc, bool read_ahead = true) {
    return [&, crc, read_ahead] {
      uint64_t n = 0, bytes = 0;
      ReadMessageOptions ro;
      ro.verify_crcs = crc;
      ro.read_ahead = read_ahead;
      (void)r.readMessages(ro, [&](const Message& m, const Channel&, const Schema*) {
        bytes += m.data_size;
        ++n;
        return true;
      });
      sink += bytes;
      return n;
    };
  };
  variants.push_back({"uni_nav IndexedReader, log-time order, CRC verified", indexed(true), {}});
  variants.push_back({"uni_nav IndexedReader, log-time order, no CRC", indexed(false), {}});
  variants.push_back({"uni_nav IndexedReader, one thread, CRC verified", indexed(true, false), {}});
  variants.push_back({"uni_nav stream reader, file order, CRC verified", [&] {
                        struct V : StreamVisitor {
                          uint64_t n = 0, bytes = 0;
                          void onMessage(const Message& m, const RecordInfo&) override {
                            ++n;
                            bytes += m.data_size;
                          }
                        } v;
                        (void)readStream(*src, v);
                        sink += v.bytes;
                        return v.n;
                      },
                      {}});
  // Open + read with a fresh reader: what a tool pays per file (the summary's walk, rebuilding what it lacks).
  std::unique_ptr<FileSource> also_src, this_src;
  auto open_and_read = [&](const Source* file) {
    return [&, file] {
      IndexedReader fresh;
      uint64_t n = 0;
      if (!fresh.open(*file)) return n;
      (void)fresh.readMessages(ReadMessageOptions{}, [&](const Message&, const Channel&, const Schema*) {
        ++n;
        return true;
      });
      return n;
    };
  };
  size_t also_at = 0;
  if (!also.empty()) {
    s = FileSource::open(also, &also_src);
    if (!s) {
      std::fprintf(stderr, "%s\n", s.describe().c_str());
      return 1;
    }
    // FILE through a mapping of its own, as FILE2: only these two variants touch them (the other variants keep
    // FILE's first mapping warm; measured with it, whichever file came second was 20-30% slower).
    s = FileSource::open(path, &this_src);
    if (!s) {
      std::fprintf(stderr, "%s\n", s.describe().c_str());
      return 1;
    }
    for (uint64_t i = 0; i < also_src->size(); i += 4096) sink += also_src->data()[i];
    for (uint64_t i = 0; i < this_src->size(); i += 4096) sink += this_src->data()[i];
    variants.push_back({"uni_nav open + read, this file", open_and_read(this_src.get()), {}});
    also_at = variants.size();
    variants.push_back({"uni_nav open + read, --also file", open_and_read(also_src.get()), {}});
  }
  // Every other run in reverse order: a variant's place in the sequence (caches, the pages the previous one
  // released) weighs on every variant alike.
  for (int i = 0; i < repeat; ++i) {
    for (size_t k = 0; k < variants.size(); ++k) {
      Variant& v = variants[i % 2 ? variants.size() - 1 - k : k];
      const auto a = std::chrono::steady_clock::now();
      const uint64_t n = v.run();
      const auto b = std::chrono::steady_clock::now();
      v.times.push_back(seconds(a, b));
      if (i == 0 && v.name[0] == 'u' && n != messages)
        std::fprintf(stderr, "%s: read %" PRIu64 " of %" PRIu64 " messages\n", v.name, n, messages);
    }
  }
  ZSTD_freeDCtx(dctx);
  const double base = median(variants[0].times);
  std::printf("%-55s %9s %10s %12s %8s\n", "variant (median of runs)", "s", "MB/s", "msgs/s", "vs zstd");
  for (const auto& v : variants) {
    const double t = median(v.times);
    std::printf("%-55s %9.4f %10.0f %12.0f %7.1f%%\n", v.name, t, uncompressed / t / 1e6, messages / t,
                100.0 * base / t);
  }
  std::printf("runs:");
  for (const auto& v : variants) {
    std::printf("\n  %s:", v.name);
    for (double t : v.times) std::printf(" %.4f", t);
  }
  std::printf("\nuncompressed_bytes=%" PRIu64 " messages=%" PRIu64 "\n", uncompressed, messages);
  if (also_at) {
    const double a = median(variants[also_at - 1].times), b = median(variants[also_at].times);
    std::printf("--also %s: open + read %.4f s vs %.4f s: %+.1f%% (%+.4f s)\n", also.c_str(), b, a,
                100.0 * (b - a) / a, b - a);
    // The part that differs: open() + summary() (the walk, and any rebuild), many times.
    auto open_summary = [&](const Source& file) {
      std::vector<double> t;
      for (int i = 0; i < 50; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        IndexedReader fresh;
        (void)fresh.open(file);
        sink += fresh.summary().chunk_indexes.size();
        t.push_back(seconds(t0, std::chrono::steady_clock::now()));
      }
      return median(t);
    };
    const double sa = open_summary(*this_src), sb = open_summary(*also_src);
    std::printf("--also %s: open + summary() %.3f ms vs %.3f ms (median of 50)\n", also.c_str(), sb * 1e3, sa * 1e3);
  }
  (void)sink;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string cmd;
  if (auto rc = cli::command("uni_mcap_bench", usageText(), {"generate", "read", "partial"}, argc, argv, &cmd))
    return *rc;
  std::string path, out, compression = "zstd", also, drop = "ChunkIndex";
  double mb = 600;
  int64_t chunk_size = 4 << 20;
  int repeat = 5;
  cli::Args args = commandArgs(cmd, cmd == "generate" ? kGenerateHelp : cmd == "read" ? kReadHelp : kPartialHelp);
  if (cmd == "generate") {
    args.positional("FILE", &path).option("--mb", &mb).option("--compression", &compression);
    args.option("--chunk-size", &chunk_size);
  } else if (cmd == "read") {
    args.positional("FILE", &path).option("--repeat", &repeat).option("--also", &also);
  } else {
    args.positional("IN", &path).positional("OUT", &out).option("--drop", &drop);
  }
  if (auto rc = args.parse(argc - 1, argv + 1)) return *rc;
  if (cmd == "generate") {
    if (!(mb > 0)) return args.usage("--mb needs a size > 0");
    if (chunk_size <= 0) return args.usage("--chunk-size must be a positive number of bytes");
    if (compression == "none") compression = "";
    if (!isSupportedCompression(compression)) return args.usage("--compression must be zstd, lz4 or none");
    return generate(path, mb, compression, static_cast<uint64_t>(chunk_size));
  }
  if (cmd == "read") return readBench(path, std::max(1, repeat), also);
  return partial(args, path, out, drop);
}
