#include "uni_nav/mcap/reader.h"

#define ZSTD_STATIC_LINKING_ONLY  // ZSTD_decompressBound
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <queue>
#include <thread>

#include "uni_nav/mcap/compression.h"
#include "uni_nav/mcap/wire.h"

namespace uni_nav {
namespace mcap {

namespace {

constexpr uint64_t kRecordPrefix = 9;  // opcode + u64 length
constexpr uint64_t kFooterRecordSize = kRecordPrefix + 20;
constexpr uint64_t kReleaseBlock = 64ull << 20;  // readers release the file behind them in blocks of this size

Decompressor& threadDecompressor() {
  thread_local Decompressor d;
  return d;
}

bool isSummaryOnly(uint8_t op) {
  switch (static_cast<Opcode>(op)) {
    case Opcode::kChunkIndex:
    case Opcode::kAttachmentIndex:
    case Opcode::kMetadataIndex:
    case Opcode::kStatistics:
    case Opcode::kSummaryOffset:
      return true;
    default:
      return false;
  }
}

std::string u64s(uint64_t v) { return std::to_string(v); }

/// What the compressed frame itself says about its decompressed size: `exact` when its header declares it,
/// otherwise an upper bound when one can be derived. A cheap check against chunk headers that lie.
void frameSize(const std::string& compression, const uint8_t* src, uint64_t n, bool* has_exact, uint64_t* exact,
               uint64_t* upper) {
  *has_exact = false;
  *upper = std::numeric_limits<uint64_t>::max();
  if (compression == "zstd") {
    const unsigned long long s = ZSTD_getFrameContentSize(src, n);
    if (s != ZSTD_CONTENTSIZE_UNKNOWN && s != ZSTD_CONTENTSIZE_ERROR) {
      *has_exact = true;
      *exact = s;
    }
    const unsigned long long b = ZSTD_decompressBound(src, n);
    if (b != ZSTD_CONTENTSIZE_ERROR) *upper = b;
    return;
  }
  if (compression == "lz4") {
    LZ4F_dctx* ctx = nullptr;
    if (!LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) {
      LZ4F_frameInfo_t info;
      std::memset(&info, 0, sizeof(info));
      size_t consumed = n;
      const size_t r = LZ4F_getFrameInfo(ctx, &info, src, &consumed);
      LZ4F_freeDecompressionContext(ctx);
      if (!LZ4F_isError(r) && info.contentSize != 0) {
        *has_exact = true;
        *exact = info.contentSize;
      }
    }
    // An LZ4 sequence expands at most ~255 times.
    *upper = n * 256 + (uint64_t{1} << 20);
  }
}

/// Iterates the records of a byte range: calls `fn(opcode, offset, content, length)`; stops at the first record
/// that does not fit and returns why (kOk when the range ends exactly at a record boundary).
template <typename Fn>
Status forEachRecord(const uint8_t* data, uint64_t begin, uint64_t end, Fn&& fn, uint64_t* stop_offset) {
  uint64_t pos = begin;
  while (pos < end) {
    if (end - pos < kRecordPrefix) {
      *stop_offset = pos;
      return Status(StatusCode::kTruncated, "partial record header (" + u64s(end - pos) + " bytes)", pos);
    }
    const uint8_t op = data[pos];
    uint64_t len;
    std::memcpy(&len, data + pos + 1, 8);
    if (len > end - pos - kRecordPrefix) {
      *stop_offset = pos;
      return Status(StatusCode::kTruncated,
                    "record claims " + u64s(len) + " bytes, only " + u64s(end - pos - kRecordPrefix) + " remain",
                    pos, op);
    }
    if (!fn(op, pos, data + pos + kRecordPrefix, len)) {
      *stop_offset = pos;
      return Status::ok();
    }
    pos += kRecordPrefix + len;
  }
  *stop_offset = pos;
  return Status::ok();
}

/// The AttachmentIndex of an attachment record at `offset`, `length` bytes long (prefix included).
AttachmentIndex indexOf(const Attachment& a, uint64_t offset, uint64_t length) {
  AttachmentIndex ai;
  ai.offset = offset;
  ai.length = length;
  ai.log_time = a.log_time;
  ai.create_time = a.create_time;
  ai.data_size = a.data.size();
  ai.name = a.name;
  ai.media_type = a.media_type;
  return ai;
}

Status withOffset(Status s, uint64_t offset, uint8_t opcode) {
  s.offset = offset;
  s.opcode = opcode;
  return s;
}

}  // namespace

namespace {

/// Checks a chunk's sizes against its frame and decompresses it (into `buffer`, or in place for "" compression).
Status decompressChunk(const Chunk& chunk, uint64_t chunk_offset, uint64_t max_size, std::vector<uint8_t>* buffer,
                       const uint8_t** records_out) {
  const uint8_t kChunk = static_cast<uint8_t>(Opcode::kChunk);
  if (!isSupportedCompression(chunk.compression))
    return Status(StatusCode::kUnsupported, "unknown chunk compression '" + chunk.compression + "'", chunk_offset,
                  kChunk);
  if (chunk.compression.empty() && chunk.uncompressed_size != chunk.records_size)
    return Status(StatusCode::kInvalidRecord,
                  "uncompressed chunk holds " + u64s(chunk.records_size) + " bytes but declares " +
                      u64s(chunk.uncompressed_size),
                  chunk_offset, kChunk);
  if (chunk.uncompressed_size > max_size)
    return Status(StatusCode::kInvalidRecord,
                  "chunk declares " + u64s(chunk.uncompressed_size) + " uncompressed bytes (limit " + u64s(max_size) +
                      ")",
                  chunk_offset, kChunk);
  bool has_exact = false;
  uint64_t exact = 0, upper = 0;
  frameSize(chunk.compression, chunk.records, chunk.records_size, &has_exact, &exact, &upper);
  if (has_exact && exact != chunk.uncompressed_size)
    return Status(StatusCode::kInvalidRecord,
                  "chunk declares " + u64s(chunk.uncompressed_size) + " uncompressed bytes, its " + chunk.compression +
                      " frame " + u64s(exact),
                  chunk_offset, kChunk);
  if (chunk.uncompressed_size > upper)
    return Status(StatusCode::kInvalidRecord,
                  "chunk declares " + u64s(chunk.uncompressed_size) + " uncompressed bytes, more than its " +
                      u64s(chunk.records_size) + " " + chunk.compression + " bytes can hold (" + u64s(upper) + ")",
                  chunk_offset, kChunk);
  const uint8_t* records = chunk.records;
  if (!chunk.compression.empty()) {
    if (buffer->size() < chunk.uncompressed_size) buffer->resize(chunk.uncompressed_size);
    Status s = threadDecompressor().decompress(chunk.compression, chunk.records, chunk.records_size, buffer->data(),
                                               chunk.uncompressed_size);
    if (!s) return withOffset(s, chunk_offset, kChunk);
    records = buffer->data();
  }
  *records_out = records;
  return Status::ok();
}

/// Verifies the CRC of decompressed chunk records and calls `record` for each record in them.
Status iterateChunkRecords(const Chunk& chunk, uint64_t chunk_offset, const uint8_t* records, bool verify_crc,
                           const std::function<void(const RecordInfo&)>& record) {
  const uint8_t kChunk = static_cast<uint8_t>(Opcode::kChunk);
  if (verify_crc && chunk.uncompressed_crc != 0) {
    const uint32_t crc = crc32(0, records, chunk.uncompressed_size);
    if (crc != chunk.uncompressed_crc) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "chunk CRC 0x%08x, records give 0x%08x", chunk.uncompressed_crc, crc);
      return Status(StatusCode::kCrcMismatch, buf, chunk_offset, kChunk);
    }
  }
  uint64_t stop = 0;
  Status s = forEachRecord(
      records, 0, chunk.uncompressed_size,
      [&](uint8_t op, uint64_t pos, const uint8_t* content, uint64_t len) {
        RecordInfo info;
        info.opcode = op;
        info.offset = chunk_offset;
        info.offset_in_chunk = pos;
        info.content = content;
        info.length = len;
        info.in_chunk = true;
        record(info);
        return true;
      },
      &stop);
  if (!s) {
    s.message = "inside the chunk at offset " + u64s(stop) + " of its records: " + s.message;
    return withOffset(s, chunk_offset, kChunk);
  }
  return Status::ok();
}

}  // namespace

Status forEachChunkRecord(const Chunk& chunk, uint64_t chunk_offset, bool verify_crc, uint64_t max_size,
                          std::vector<uint8_t>* buffer, const std::function<void(const RecordInfo&)>& record) {
  const uint8_t* records = nullptr;
  Status s = decompressChunk(chunk, chunk_offset, max_size, buffer, &records);
  if (!s) return s;
  return iterateChunkRecords(chunk, chunk_offset, records, verify_crc, record);
}

// ---------------------------------------------------------------------------------------------------------------
// Streaming

namespace {

class StreamReader {
 public:
  StreamReader(const Source& src, StreamVisitor& v, const StreamOptions& o) : src_(src), v_(v), o_(o) {}

  StreamResult run() {
    const uint8_t* d = src_.data();
    const uint64_t n = src_.size();
    if (n < sizeof(kMagic)) {
      const bool prefix = std::memcmp(d, kMagic, static_cast<size_t>(n)) == 0;
      result_.status = Status(prefix ? StatusCode::kTruncated : StatusCode::kNotMcap,
                              "file of " + u64s(n) + " bytes is shorter than the MCAP magic");
      return result_;
    }
    if (std::memcmp(d, kMagic, sizeof(kMagic)) != 0) {
      result_.status = Status(StatusCode::kNotMcap, "bad magic at offset 0");
      return result_;
    }
    uint64_t stop = 0;
    Status s = forEachRecord(
        d, sizeof(kMagic), n, [&](uint8_t op, uint64_t pos, const uint8_t* c, uint64_t len) {
          const bool more = topLevel(op, pos, c, len);
          // Bounded memory on long files: what lies behind is not read again.
          const uint64_t done = pos + kRecordPrefix + len;
          if (done - released_ >= kReleaseBlock) {
            src_.release(released_, done - released_);
            released_ = done;
          }
          return more;
        },
        &stop);
    result_.end_offset = stop;
    if (!s) {
      result_.status = s;
    } else if (!result_.has_footer) {
      result_.status = stop_status_.isOk()
                           ? Status(StatusCode::kTruncated, "file ends after " + u64s(n) + " bytes without a Footer",
                                    stop)
                           : stop_status_;
    } else {
      result_.status = stop_status_;
    }
    return result_;
  }

 private:
  void problem(const Status& s) {
    ++result_.problems;
    v_.onProblem(s);
  }

  RecordInfo info(uint8_t op, uint64_t pos, const uint8_t* c, uint64_t len) const {
    RecordInfo i;
    i.opcode = op;
    i.offset = pos;
    i.content = c;
    i.length = len;
    i.in_summary = in_summary_;
    return i;
  }

  // Returns false to stop reading (Footer reached, or an invalid opcode).
  bool topLevel(uint8_t op, uint64_t pos, const uint8_t* c, uint64_t len) {
    if (op == 0) {
      stop_status_ = Status(StatusCode::kInvalidRecord, "opcode 0x00 is invalid", pos, op);
      result_.has_footer = false;
      return false;
    }
    if (isSummaryOnly(op)) in_summary_ = true;
    const RecordInfo ri = info(op, pos, c, len);
    ++result_.records;
    v_.onRecord(ri);
    switch (static_cast<Opcode>(op)) {
      case Opcode::kHeader: {
        Header h;
        Status s = parseHeader(c, len, &h);
        if (!s) problem(withOffset(s, pos, op));
        else v_.onHeader(h);
        if (pos != sizeof(kMagic)) problem(Status(StatusCode::kInvalidRecord, "Header not first", pos, op));
        break;
      }
      case Opcode::kSchema: {
        Schema r;
        Status s = parseSchema(c, len, &r);
        if (!s) problem(withOffset(s, pos, op));
        else v_.onSchema(r, ri);
        break;
      }
      case Opcode::kChannel: {
        Channel r;
        Status s = parseChannel(c, len, &r);
        if (!s) problem(withOffset(s, pos, op));
        else v_.onChannel(r, ri);
        break;
      }
      case Opcode::kMessage: {
        Message r;
        Status s = parseMessage(c, len, &r);
        if (!s) problem(withOffset(s, pos, op));
        else {
          ++result_.messages;
          v_.onMessage(r, ri);
        }
        break;
      }
      case Opcode::kChunk:
        chunk(ri);
        break;
      case Opcode::kMessageIndex: {
        MessageIndex r;
        Status s = parseMessageIndex(c, len, &r);
        if (!s) problem(withOffset(s, pos, op));
        else v_.onMessageIndex(r, ri);
        break;
      }
      case Opcode::kAttachment: {
        Attachment r;
        uint64_t crc_at = 0;
        Status s = parseAttachment(c, len, &r, &crc_at);
        if (!s) {
          problem(withOffset(s, pos, op));
          break;
        }
        if (o_.verify_crcs && r.crc != 0) {
          const uint32_t crc = crc32(0, c, crc_at);
          if (crc != r.crc) {
            char buf[128];
            std::snprintf(buf, sizeof(buf), "attachment '%s': CRC 0x%08x, content gives 0x%08x", r.name.c_str(),
                          r.crc, crc);
            problem(Status(StatusCode::kCrcMismatch, buf, pos, op));
          }
        }
        v_.onAttachment(r, ri);
        break;
      }
      case Opcode::kMetadata: {
        Metadata r;
        Status s = parseMetadata(c, len, &r);
        if (!s) problem(withOffset(s, pos, op));
        else v_.onMetadata(r, ri);
        break;
      }
      case Opcode::kDataEnd: {
        DataEnd r;
        Status s = parseDataEnd(c, len, &r);
        if (!s) {
          problem(withOffset(s, pos, op));
        } else {
          if (o_.verify_data_section_crc && r.data_section_crc != 0) {
            uint32_t crc = 0;
            for (uint64_t at = 0; at < pos; at += kReleaseBlock) {
              const uint64_t len = std::min<uint64_t>(kReleaseBlock, pos - at);
              crc = crc32(crc, src_.data() + at, len);
              src_.release(at, len);
            }
            if (crc != r.data_section_crc) {
              char buf[96];
              std::snprintf(buf, sizeof(buf), "data section CRC 0x%08x, content gives 0x%08x", r.data_section_crc,
                            crc);
              problem(Status(StatusCode::kCrcMismatch, buf, pos, op));
            }
          }
          v_.onDataEnd(r, ri);
        }
        in_summary_ = true;
        break;
      }
      case Opcode::kFooter: {
        Footer r;
        Status s = parseFooter(c, len, &r);
        if (!s) {
          stop_status_ = withOffset(s, pos, op);
          return false;
        }
        v_.onFooter(r, ri);
        const uint64_t after = pos + kRecordPrefix + len;
        const uint64_t n = src_.size();
        if (n - after < sizeof(kMagic)) {
          stop_status_ = Status(StatusCode::kTruncated, "closing magic missing after the Footer", after);
        } else if (std::memcmp(src_.data() + after, kMagic, sizeof(kMagic)) != 0) {
          stop_status_ = Status(StatusCode::kInvalidRecord, "bad closing magic after the Footer", after);
        } else {
          result_.has_footer = true;
          if (n - after > sizeof(kMagic))
            problem(Status(StatusCode::kInvalidRecord,
                           u64s(n - after - sizeof(kMagic)) + " bytes after the closing magic", after + 8));
        }
        return false;
      }
      default:
        break;  // summary records (reported via onRecord), unknown and private opcodes: skipped
    }
    return true;
  }

  void chunk(const RecordInfo& ri) {
    Chunk ch;
    Status s = parseChunk(ri.content, ri.length, &ch);
    if (!s) {
      problem(withOffset(s, ri.offset, ri.opcode));
      return;
    }
    ++result_.chunks;
    v_.onChunk(ch, ri);
    if (!o_.decompress_chunks) {
      v_.onChunkEnd(ch, ri, false);
      return;
    }
    // Records are delivered only after the whole chunk checked out (or with keep_bad_chunks), so that a skipped
    // chunk delivers nothing.
    pending_.clear();
    s = forEachChunkRecord(ch, ri.offset, o_.verify_crcs, o_.max_chunk_uncompressed_size, &buffer_,
                           [&](const RecordInfo& r) { pending_.push_back(r); });
    const bool crc_only = s.code == StatusCode::kCrcMismatch;
    if (!s) problem(s);
    if (crc_only && !o_.keep_bad_chunks) {
      v_.onChunkEnd(ch, ri, false);
      return;
    }
    if (crc_only) {
      // Re-read without the CRC check to deliver the records.
      pending_.clear();
      (void)forEachChunkRecord(ch, ri.offset, false, o_.max_chunk_uncompressed_size, &buffer_,
                               [&](const RecordInfo& r) { pending_.push_back(r); });
    }
    for (const RecordInfo& r : pending_) inner(r);
    v_.onChunkEnd(ch, ri, !pending_.empty() || s.isOk());
  }

  void inner(const RecordInfo& r) {
    ++result_.records;
    v_.onRecord(r);
    switch (static_cast<Opcode>(r.opcode)) {
      case Opcode::kSchema: {
        Schema x;
        Status s = parseSchema(r.content, r.length, &x);
        if (!s) problem(withOffset(s, r.offset, r.opcode));
        else v_.onSchema(x, r);
        break;
      }
      case Opcode::kChannel: {
        Channel x;
        Status s = parseChannel(r.content, r.length, &x);
        if (!s) problem(withOffset(s, r.offset, r.opcode));
        else v_.onChannel(x, r);
        break;
      }
      case Opcode::kMessage: {
        Message x;
        Status s = parseMessage(r.content, r.length, &x);
        if (!s) problem(withOffset(s, r.offset, r.opcode));
        else {
          ++result_.messages;
          v_.onMessage(x, r);
        }
        break;
      }
      default:
        break;  // other records do not belong in chunks; unknown/private ones are skipped
    }
  }

  const Source& src_;
  uint64_t released_ = 0;  ///< src_.release() was called for the bytes before this
  StreamVisitor& v_;
  StreamOptions o_;
  StreamResult result_;
  Status stop_status_;
  bool in_summary_ = false;
  std::vector<uint8_t> buffer_;
  std::vector<RecordInfo> pending_;
};

}  // namespace

StreamResult readStream(const Source& source, StreamVisitor& visitor, const StreamOptions& options) {
  return StreamReader(source, visitor, options).run();
}

// ---------------------------------------------------------------------------------------------------------------
// Indexed reading

IndexedReader::IndexedReader() = default;
IndexedReader::~IndexedReader() = default;

namespace {

// Builds a summary from a forward scan of the whole file.
class ScanVisitor : public StreamVisitor {
 public:
  explicit ScanVisitor(Summary* s) : s_(s) {}

  void onHeader(const Header& h) override { s_->header = h; }
  void onSchema(const Schema& r, const RecordInfo&) override { s_->schemas.emplace(r.id, r); }
  void onChannel(const Channel& r, const RecordInfo&) override { s_->channels.emplace(r.id, r); }
  void onRecord(const RecordInfo& r) override {
    if (!r.in_chunk && r.opcode != static_cast<uint8_t>(Opcode::kMessageIndex)) closeChunk();
  }
  void onMessage(const Message& m, const RecordInfo& r) override {
    Statistics& st = s_->statistics;
    if (st.message_count == 0 || m.log_time < st.message_start_time) st.message_start_time = m.log_time;
    if (st.message_count == 0 || m.log_time > st.message_end_time) st.message_end_time = m.log_time;
    st.message_count++;
    st.channel_message_counts[m.channel_id]++;
    if (!r.in_chunk) {
      s_->unchunked_messages.push_back(MessageLocation{m.log_time, r.offset, m.channel_id});
    } else if (open_) {
      if (!chunk_has_message_) {
        current_.message_start_time = current_.message_end_time = m.log_time;
      }
      chunk_has_message_ = true;
      current_.message_start_time = std::min(current_.message_start_time, m.log_time);
      current_.message_end_time = std::max(current_.message_end_time, m.log_time);
      seen_channels_.insert(m.channel_id);
    }
  }
  void onChunk(const Chunk& c, const RecordInfo& r) override {
    closeChunk();
    current_ = ChunkIndex{};
    current_.chunk_start_offset = r.offset;
    current_.chunk_length = kRecordPrefix + r.length;
    current_.compression = c.compression;
    current_.compressed_size = c.records_size;
    current_.uncompressed_size = c.uncompressed_size;
    current_.message_start_time = c.message_start_time;
    current_.message_end_time = c.message_end_time;
    chunk_has_message_ = false;
    seen_channels_.clear();
    open_ = false;
  }
  void onChunkEnd(const Chunk&, const RecordInfo&, bool records_read) override {
    // Only chunks whose records checked out go into the index: damaged ones are skipped when reading.
    open_ = records_read;
    if (open_) {
      // The chunk's channels: keys of message_index_offsets get filled from the MessageIndex records that follow;
      // remember what the records showed in case there are none.
      for (uint16_t ch : seen_channels_) current_.message_index_offsets.emplace(ch, 0);
    }
  }
  void onMessageIndex(const MessageIndex& mi, const RecordInfo& r) override {
    if (!open_ || r.in_chunk) return;
    current_.message_index_offsets[mi.channel_id] = r.offset;
    current_.message_index_length += kRecordPrefix + r.length;
  }
  void onAttachment(const Attachment& a, const RecordInfo& r) override {
    closeChunk();
    s_->attachment_indexes.push_back(indexOf(a, r.offset, kRecordPrefix + r.length));
  }
  void onMetadata(const Metadata& m, const RecordInfo& r) override {
    closeChunk();
    s_->metadata_indexes.push_back(MetadataIndex{r.offset, kRecordPrefix + r.length, m.name});
  }
  void onProblem(const Status& s) override { s_->problems.push_back(s); }
  void finish() {
    closeChunk();
    Statistics& st = s_->statistics;
    st.schema_count = static_cast<uint16_t>(s_->schemas.size());
    st.channel_count = static_cast<uint32_t>(s_->channels.size());
    st.attachment_count = static_cast<uint32_t>(s_->attachment_indexes.size());
    st.metadata_count = static_cast<uint32_t>(s_->metadata_indexes.size());
    st.chunk_count = static_cast<uint32_t>(s_->chunk_indexes.size());
    s_->has_statistics = true;
  }

 private:
  void closeChunk() {
    if (!open_) return;
    open_ = false;
    s_->chunk_indexes.push_back(current_);
  }

  Summary* s_;
  ChunkIndex current_;
  bool open_ = false;
  bool chunk_has_message_ = false;
  std::set<uint16_t> seen_channels_;
};

}  // namespace

Status IndexedReader::open(const Source& source, const StreamOptions& scan_options) {
  source_ = &source;
  scan_options_ = scan_options;
  max_chunk_size_ = scan_options.max_chunk_uncompressed_size;
  summary_ = Summary{};
  for (bool& k : known_) k = false;
  walked_ = rebuilt_ = completed_ = false;
  data_end_ = 0;
  const uint8_t* d = source.data();
  const uint64_t n = source.size();
  if (n < sizeof(kMagic) || std::memcmp(d, kMagic, sizeof(kMagic)) != 0) {
    const bool prefix = n < sizeof(kMagic) && std::memcmp(d, kMagic, static_cast<size_t>(n)) == 0;
    return Status(prefix ? StatusCode::kTruncated : StatusCode::kNotMcap,
                  n < sizeof(kMagic) ? "file of " + u64s(n) + " bytes is shorter than the MCAP magic"
                                     : std::string("bad magic at offset 0"));
  }
  // The footer sits right before the closing magic.
  bool footer_ok = false;
  Footer footer;
  if (n >= 2 * sizeof(kMagic) + kFooterRecordSize &&
      std::memcmp(d + n - sizeof(kMagic), kMagic, sizeof(kMagic)) == 0) {
    const uint64_t at = n - sizeof(kMagic) - kFooterRecordSize;
    uint64_t len;
    std::memcpy(&len, d + at + 1, 8);
    if (d[at] == static_cast<uint8_t>(Opcode::kFooter) && len == 20 &&
        parseFooter(d + at + kRecordPrefix, 20, &footer).isOk())
      footer_ok = true;
    // Header.
    if (n >= sizeof(kMagic) + kRecordPrefix && d[sizeof(kMagic)] == static_cast<uint8_t>(Opcode::kHeader)) {
      uint64_t hl;
      std::memcpy(&hl, d + sizeof(kMagic) + 1, 8);
      if (hl <= n - sizeof(kMagic) - kRecordPrefix)
        (void)parseHeader(d + sizeof(kMagic) + kRecordPrefix, hl, &summary_.header);
    }
    if (footer_ok && footer.summary_start != 0) {
      const uint64_t summary_end = at;
      if (footer.summary_start < sizeof(kMagic) || footer.summary_start > summary_end) {
        summary_.problems.push_back(Status(StatusCode::kInvalidRecord,
                                           "Footer summary_start " + u64s(footer.summary_start) +
                                               " is outside the file",
                                           at, static_cast<int>(Opcode::kFooter)));
      } else {
        Status s = readSummarySection(footer.summary_start, summary_end);
        if (s) {
          summary_.has_summary_section = true;
          data_end_ = footer.summary_start;
          judgeSummary();
          return Status::ok();
        }
        summary_.problems.push_back(s);
      }
    }
  }
  // No usable summary: rebuild everything from a forward scan.
  const std::vector<Status> problems = summary_.problems;
  summary_ = Summary{};
  summary_.problems = problems;
  scan(scan_options);
  for (bool& k : known_) k = true;
  walked_ = rebuilt_ = true;
  return Status::ok();
}

Status IndexedReader::readSummarySection(uint64_t start, uint64_t end) {
  const uint8_t* d = source_->data();
  uint64_t stop = 0;
  Status problem;
  Status s = forEachRecord(
      d, start, end,
      [&](uint8_t op, uint64_t pos, const uint8_t* c, uint64_t len) {
        Status r;
        summary_.summary_opcodes.insert(op);
        switch (static_cast<Opcode>(op)) {
          case Opcode::kSchema: {
            Schema x;
            r = parseSchema(c, len, &x);
            if (r && x.id != 0) summary_.schemas.emplace(x.id, std::move(x));
            break;
          }
          case Opcode::kChannel: {
            Channel x;
            r = parseChannel(c, len, &x);
            if (r) summary_.channels.emplace(x.id, std::move(x));
            break;
          }
          case Opcode::kStatistics:
            r = parseStatistics(c, len, &summary_.statistics);
            summary_.has_statistics = r.isOk();
            break;
          case Opcode::kChunkIndex: {
            ChunkIndex x;
            r = parseChunkIndex(c, len, &x);
            if (r) {
              if (x.chunk_start_offset >= source_->size() || x.chunk_length > source_->size() - x.chunk_start_offset)
                r = Status(StatusCode::kInvalidRecord, "ChunkIndex points outside the file");
              else
                summary_.chunk_indexes.push_back(x);
            }
            break;
          }
          case Opcode::kAttachmentIndex: {
            AttachmentIndex x;
            r = parseAttachmentIndex(c, len, &x);
            if (r) summary_.attachment_indexes.push_back(x);
            break;
          }
          case Opcode::kMetadataIndex: {
            MetadataIndex x;
            r = parseMetadataIndex(c, len, &x);
            if (r) summary_.metadata_indexes.push_back(x);
            break;
          }
          default:
            break;  // SummaryOffset, unknown and private records
        }
        if (!r) {
          problem = withOffset(r, pos, op);
          return false;
        }
        return true;
      },
      &stop);
  if (!s) return s;
  if (!problem.isOk()) return problem;
  return Status::ok();
}

void IndexedReader::judgeSummary() {
  Summary& sum = summary_;
  auto has = [&](Opcode op) { return sum.summary_opcodes.count(static_cast<uint8_t>(op)) > 0; };
  const bool st = sum.has_statistics;
  const Statistics& x = sum.statistics;
  auto disagree = [&](const std::string& what) {
    sum.problems.push_back(Status(StatusCode::kIndexMismatch, what, data_end_, static_cast<int>(Opcode::kStatistics)));
  };
  // Channels: the summary's group is complete when the statistics (if any) count no more channels and every channel
  // with a message count is in it; without a group, only when the statistics say there are none.
  bool channels = false;
  if (has(Opcode::kChannel)) {
    channels = true;
    if (st) {
      uint64_t uncounted = 0;
      for (const auto& kv : x.channel_message_counts) uncounted += sum.channels.count(kv.first) ? 0 : 1;
      channels = uncounted == 0 && x.channel_count <= sum.channels.size();
      if (!channels)
        disagree("the summary holds " + u64s(sum.channels.size()) + " Channel records, its Statistics count " +
                 u64s(x.channel_count) + " channels (" + u64s(uncounted) +
                 " with messages are missing); the channels are rebuilt from the data section");
    }
  } else {
    channels = st && x.channel_count == 0 && x.channel_message_counts.empty();
  }
  known_[kChannels] = channels;
  // Schemas: likewise, and every channel's schema must be there (no group is fine when no channel has a schema).
  bool schemas = has(Opcode::kSchema) ? (!st || x.schema_count <= sum.schemas.size())
                                      : (st ? x.schema_count == 0 : channels);
  for (const auto& kv : sum.channels)
    if (kv.second.schema_id != 0 && !sum.schemas.count(kv.second.schema_id)) schemas = false;
  known_[kSchemas] = schemas;
  known_[kStatistics] = st;
  // Chunk, attachment and metadata indexes are checked by walk().
}

void IndexedReader::scan(const StreamOptions& options) {
  ScanVisitor v(&summary_);
  const StreamResult r = readStream(*source_, v, options);
  v.finish();
  summary_.scan_status = r.status;
}

const Summary& IndexedReader::summary() const {
  if (source_ && !completed_) {
    completed_ = true;
    walk();
    if (!known_[kSchemas] || !known_[kChannels] || !known_[kStatistics]) rebuildFromData();
    // Messages counted on a channel that has no Channel record anywhere cannot be delivered: say so up front.
    for (const auto& kv : summary_.statistics.channel_message_counts)
      if (kv.second > 0 && !summary_.channels.count(kv.first))
        summary_.problems.push_back(Status(StatusCode::kMissingRecord,
                                           u64s(kv.second) + " message(s) on channel " + std::to_string(kv.first) +
                                               ", which has no Channel record in the file: they cannot be delivered"));
  }
  return summary_;
}

void IndexedReader::walk() const {
  if (walked_) return;
  walked_ = true;
  // Jump over the indexed chunks; if that goes wrong (an index whose lengths lie), walk every record instead.
  if (!walkOnce(true)) (void)walkOnce(false);
  known_[kChunkIndexes] = known_[kAttachmentIndexes] = known_[kMetadataIndexes] = true;
}

bool IndexedReader::walkOnce(bool jump) const {
  Summary& sum = summary_;
  const uint8_t* d = source_->data();
  const uint64_t end = data_end_;
  std::map<uint64_t, uint64_t> regions;  // indexed chunk offset -> end of the chunk and its message indexes
  for (const ChunkIndex& ci : sum.chunk_indexes) {
    const uint64_t chunk_end = ci.chunk_start_offset + ci.chunk_length;  // inside the file (readSummarySection)
    if (ci.chunk_start_offset < sizeof(kMagic) || ci.chunk_length < kRecordPrefix || chunk_end > end) continue;
    regions.emplace(ci.chunk_start_offset,
                    ci.message_index_length <= end - chunk_end ? chunk_end + ci.message_index_length : chunk_end);
  }
  std::map<uint64_t, const AttachmentIndex*> attachment_at;
  for (const AttachmentIndex& ai : sum.attachment_indexes) attachment_at[ai.offset] = &ai;
  std::map<uint64_t, const MetadataIndex*> metadata_at;
  for (const MetadataIndex& mi : sum.metadata_indexes) metadata_at[mi.offset] = &mi;

  std::map<uint64_t, size_t> index_at;  // chunk offset -> its ChunkIndex
  for (size_t i = 0; i < sum.chunk_indexes.size(); ++i) index_at.emplace(sum.chunk_indexes[i].chunk_start_offset, i);
  std::vector<ChunkIndex> chunks;  // not in the chunk index, or with an index whose lengths lie
  std::vector<std::pair<size_t, size_t>> replace;  // (ChunkIndex to replace, chunks[...] that replaces it)
  std::vector<MessageLocation> messages;
  std::vector<AttachmentIndex> attachments;
  std::vector<MetadataIndex> metadata;
  bool in_chunk_indexes = false;  // the MessageIndex records that follow belong to chunks.back()
  bool clean = false;
  uint64_t pos = sizeof(kMagic);
  while (true) {
    if (pos >= end) {
      clean = pos == end;
      break;
    }
    if (jump) {
      const auto r = regions.find(pos);
      if (r != regions.end()) {
        pos = r->second;
        in_chunk_indexes = false;
        continue;
      }
    }
    if (end - pos < kRecordPrefix) break;
    const uint8_t op = d[pos];
    uint64_t len;
    std::memcpy(&len, d + pos + 1, 8);
    if (len > end - pos - kRecordPrefix) break;
    const uint8_t* c = d + pos + kRecordPrefix;
    const Opcode o = static_cast<Opcode>(op);
    if (o == Opcode::kDataEnd || o == Opcode::kFooter || isSummaryOnly(op)) {
      clean = true;  // the data section ends here
      break;
    }
    if (o != Opcode::kMessageIndex) in_chunk_indexes = false;
    switch (o) {
      case Opcode::kChunk: {
        const auto indexed = index_at.find(pos);
        if (indexed != index_at.end() && sum.chunk_indexes[indexed->second].chunk_length == kRecordPrefix + len)
          break;  // indexed, and the index is right about it
        Chunk ch;
        if (!parseChunk(c, len, &ch)) break;
        if (indexed != index_at.end()) replace.emplace_back(indexed->second, chunks.size());
        ChunkIndex ci;
        ci.message_start_time = ch.message_start_time;
        ci.message_end_time = ch.message_end_time;
        ci.chunk_start_offset = pos;
        ci.chunk_length = kRecordPrefix + len;
        ci.compression = ch.compression;
        ci.compressed_size = ch.records_size;
        ci.uncompressed_size = ch.uncompressed_size;
        chunks.push_back(std::move(ci));
        in_chunk_indexes = true;
        break;
      }
      case Opcode::kMessageIndex:
        if (in_chunk_indexes && len >= 2) {
          uint16_t id;
          std::memcpy(&id, c, 2);
          chunks.back().message_index_offsets[id] = pos;
          chunks.back().message_index_length += kRecordPrefix + len;
        }
        break;
      case Opcode::kMessage: {
        Message m;
        if (parseMessage(c, len, &m)) messages.push_back(MessageLocation{m.log_time, pos, m.channel_id});
        break;
      }
      case Opcode::kSchema: {
        Schema x;
        if (parseSchema(c, len, &x) && x.id != 0) sum.schemas.emplace(x.id, std::move(x));
        break;
      }
      case Opcode::kChannel: {
        Channel x;
        if (parseChannel(c, len, &x)) sum.channels.emplace(x.id, std::move(x));
        break;
      }
      case Opcode::kAttachment: {
        const auto it = attachment_at.find(pos);
        if (it != attachment_at.end() && it->second->length == kRecordPrefix + len) {
          attachments.push_back(*it->second);
          break;
        }
        Attachment a;
        if (parseAttachment(c, len, &a)) attachments.push_back(indexOf(a, pos, kRecordPrefix + len));
        break;
      }
      case Opcode::kMetadata: {
        const auto it = metadata_at.find(pos);
        if (it != metadata_at.end() && it->second->length == kRecordPrefix + len) {
          metadata.push_back(*it->second);
          break;
        }
        Metadata m;
        if (parseMetadata(c, len, &m)) metadata.push_back(MetadataIndex{pos, kRecordPrefix + len, m.name});
        break;
      }
      default:
        break;  // Header, unknown and private records
    }
    pos += kRecordPrefix + len;
  }
  if (!clean && jump) return false;
  if (!clean)
    sum.problems.push_back(Status(StatusCode::kTruncated,
                                  "the data section cannot be walked past this offset; records after it are not read",
                                  pos));

  auto present = [&](Opcode op) { return sum.summary_opcodes.count(static_cast<uint8_t>(op)) > 0; };
  if (!replace.empty()) {
    sum.problems.push_back(Status(StatusCode::kIndexMismatch,
                                  u64s(replace.size()) + " ChunkIndex record(s) give a wrong length for their chunk "
                                  "(the first at this offset); rebuilt from the chunk",
                                  chunks[replace.front().second].chunk_start_offset,
                                  static_cast<int>(Opcode::kChunk)));
    std::set<size_t> used;
    for (const auto& r : replace) {
      sum.chunk_indexes[r.first] = chunks[r.second];
      used.insert(r.second);
    }
    std::vector<ChunkIndex> rest;
    for (size_t i = 0; i < chunks.size(); ++i)
      if (!used.count(i)) rest.push_back(std::move(chunks[i]));
    chunks.swap(rest);
  }
  if (!chunks.empty()) {
    if (present(Opcode::kChunkIndex))
      sum.problems.push_back(Status(StatusCode::kIndexMismatch,
                                    u64s(chunks.size()) + " chunk(s) from this offset on are not in the summary's "
                                    "chunk index; they are read anyway",
                                    chunks.front().chunk_start_offset, static_cast<int>(Opcode::kChunk)));
    sum.chunk_indexes.insert(sum.chunk_indexes.end(), chunks.begin(), chunks.end());
  }
  if (!chunks.empty() || !replace.empty()) sum.rebuilt.push_back("chunk indexes");
  sum.unchunked_messages = std::move(messages);
  auto same_offsets = [](const auto& a, const auto& b) {  // the same records, in any order
    std::set<uint64_t> x, y;
    for (const auto& i : a) x.insert(i.offset);
    for (const auto& i : b) y.insert(i.offset);
    return a.size() == b.size() && x == y;
  };
  if (!same_offsets(attachments, sum.attachment_indexes)) {
    if (present(Opcode::kAttachmentIndex))
      sum.problems.push_back(Status(StatusCode::kIndexMismatch,
                                    "the summary's attachment index lists " + u64s(sum.attachment_indexes.size()) +
                                        " attachment(s), the data section holds " + u64s(attachments.size()) +
                                        " (or an index points elsewhere); rebuilt from the data section",
                                    data_end_, static_cast<int>(Opcode::kAttachmentIndex)));
    sum.attachment_indexes = std::move(attachments);
    sum.rebuilt.push_back("attachment indexes");
  }
  if (!same_offsets(metadata, sum.metadata_indexes)) {
    if (present(Opcode::kMetadataIndex))
      sum.problems.push_back(Status(StatusCode::kIndexMismatch,
                                    "the summary's metadata index lists " + u64s(sum.metadata_indexes.size()) +
                                        " record(s), the data section holds " + u64s(metadata.size()) +
                                        " (or an index points elsewhere); rebuilt from the data section",
                                    data_end_, static_cast<int>(Opcode::kMetadataIndex)));
    sum.metadata_indexes = std::move(metadata);
    sum.rebuilt.push_back("metadata indexes");
  }
  return true;
}

namespace {

// Schemas, channels and counts of the data section (chunks included), for the groups a summary lacks.
class RebuildVisitor : public StreamVisitor {
 public:
  void onSchema(const Schema& s, const RecordInfo& r) override {
    if (r.in_summary || s.id == 0) return;
    schemas.emplace(s.id, s);
  }
  void onChannel(const Channel& c, const RecordInfo& r) override {
    if (!r.in_summary) channels.emplace(c.id, c);
  }
  void onMessage(const Message& m, const RecordInfo& r) override {
    if (r.in_summary) return;
    if (stats.message_count == 0 || m.log_time < stats.message_start_time) stats.message_start_time = m.log_time;
    if (stats.message_count == 0 || m.log_time > stats.message_end_time) stats.message_end_time = m.log_time;
    stats.message_count++;
    stats.channel_message_counts[m.channel_id]++;
  }
  void onProblem(const Status& s) override { problems.push_back(s); }

  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  Statistics stats;
  std::vector<Status> problems;
};

}  // namespace

void IndexedReader::rebuildFromData() const {
  if (rebuilt_) return;
  rebuilt_ = true;
  walk();
  RebuildVisitor v;
  (void)readStream(*source_, v, scan_options_);
  Summary& sum = summary_;
  for (auto& kv : v.schemas) sum.schemas.emplace(kv.first, std::move(kv.second));
  for (auto& kv : v.channels) sum.channels.emplace(kv.first, std::move(kv.second));
  if (!known_[kSchemas]) sum.rebuilt.push_back("schemas");
  if (!known_[kChannels]) sum.rebuilt.push_back("channels");
  if (!known_[kStatistics]) {
    Statistics& st = v.stats;
    st.schema_count = static_cast<uint16_t>(v.schemas.size());
    st.channel_count = static_cast<uint32_t>(v.channels.size());
    st.attachment_count = static_cast<uint32_t>(sum.attachment_indexes.size());
    st.metadata_count = static_cast<uint32_t>(sum.metadata_indexes.size());
    st.chunk_count = static_cast<uint32_t>(sum.chunk_indexes.size());
    sum.statistics = st;
    sum.has_statistics = true;
    sum.rebuilt.push_back("statistics");
  }
  sum.problems.insert(sum.problems.end(), v.problems.begin(), v.problems.end());
  known_[kSchemas] = known_[kChannels] = known_[kStatistics] = true;
}

namespace {

struct LoadedChunk {
  std::vector<uint8_t> buffer;
  uint64_t pending = 0;  // messages of this chunk not yet delivered
  uint64_t bytes = 0;    // decompressed bytes held for them
  uint64_t file_offset = 0, file_length = 0;  // the chunk record in the file (released when done)
};

struct PreparedChunk {
  Status status;
  Chunk chunk;
  const uint8_t* records = nullptr;  // decompressed records (in the slot's buffer, or in the file for "")
};

// Stage 1 of reading a chunk: find its record through the index, parse it, check sizes, decompress, verify the CRC.
PreparedChunk prepareChunk(const uint8_t* d, const ChunkIndex& ci, uint64_t max_size, bool verify_crc,
                           LoadedChunk* lc) {
  PreparedChunk out;
  const uint64_t at = ci.chunk_start_offset;
  uint64_t len = 0;
  if (ci.chunk_length < kRecordPrefix || d[at] != static_cast<uint8_t>(Opcode::kChunk) ||
      (std::memcpy(&len, d + at + 1, 8), len > ci.chunk_length - kRecordPrefix)) {
    out.status = Status(StatusCode::kIndexMismatch, "ChunkIndex does not point at a Chunk record", at,
                        static_cast<int>(Opcode::kChunk));
    return out;
  }
  out.status = withOffset(parseChunk(d + at + kRecordPrefix, len, &out.chunk), at, static_cast<uint8_t>(Opcode::kChunk));
  if (!out.status) return out;
  out.status = decompressChunk(out.chunk, at, max_size, &lc->buffer, &out.records);
  if (!out.status || !verify_crc || out.chunk.uncompressed_crc == 0) return out;
  const uint32_t crc = crc32(0, out.records, out.chunk.uncompressed_size);
  if (crc != out.chunk.uncompressed_crc) {
    char buf[96];
    std::snprintf(buf, sizeof(buf), "chunk CRC 0x%08x, records give 0x%08x", out.chunk.uncompressed_crc, crc);
    out.status = Status(StatusCode::kCrcMismatch, buf, at, static_cast<int>(Opcode::kChunk));
  }
  return out;
}

// Runs prepareChunk() for chunks ahead of the one being delivered, on a few worker threads; results are taken in
// submission order.
class ChunkPipeline {
 public:
  ChunkPipeline(const uint8_t* data, uint64_t max_size, bool verify_crc, unsigned threads)
      : data_(data), max_size_(max_size), verify_crc_(verify_crc) {
    for (unsigned i = 0; i < threads; ++i) threads_.emplace_back([this] { run(); });
  }
  ~ChunkPipeline() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }
  void submit(size_t seq, const ChunkIndex* ci, LoadedChunk* lc) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      jobs_.push_back(Job{seq, ci, lc});
    }
    cv_.notify_all();
  }
  PreparedChunk take(size_t seq) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return results_.count(seq) > 0; });
    PreparedChunk r = std::move(results_[seq]);
    results_.erase(seq);
    return r;
  }
  /// Waits for every submitted job (before the slots they write into go away).
  void drain() {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return jobs_.empty() && busy_ == 0; });
  }

 private:
  struct Job {
    size_t seq;
    const ChunkIndex* ci;
    LoadedChunk* lc;
  };
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      cv_.wait(lock, [this] { return !jobs_.empty() || stop_; });
      if (stop_) return;
      const Job job = jobs_.front();
      jobs_.pop_front();
      ++busy_;
      lock.unlock();
      PreparedChunk r = prepareChunk(data_, *job.ci, max_size_, verify_crc_, job.lc);
      lock.lock();
      results_[job.seq] = std::move(r);
      --busy_;
      cv_.notify_all();
    }
  }

  const uint8_t* data_;
  uint64_t max_size_;
  bool verify_crc_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  std::map<size_t, PreparedChunk> results_;
  unsigned busy_ = 0;
  bool stop_ = false;
  std::vector<std::thread> threads_;  // last: started after the members they use
};

struct Pending {
  Timestamp log_time;
  uint64_t file_offset;      // chunk offset (or message offset outside chunks)
  uint64_t offset_in_chunk;  // record position in the chunk
  int chunk_slot;            // -1: outside chunks
  const uint8_t* content;
  uint64_t length;
  bool operator>(const Pending& o) const {
    if (log_time != o.log_time) return log_time > o.log_time;
    if (file_offset != o.file_offset) return file_offset > o.file_offset;
    return offset_in_chunk > o.offset_in_chunk;
  }
};

}  // namespace

Status IndexedReader::readMessages(const ReadMessageOptions& o, const MessageCallback& callback,
                                   const std::function<void(const Status&)>& on_problem) {
  peak_chunk_bytes_ = 0;
  if (!source_) return Status(StatusCode::kInvalidArgument, "readMessages before open");
  walk();  // chunks and messages the summary does not index
  // Choosing channels by topic needs every channel.
  if (!o.topics.empty() && !known_[kChannels]) rebuildFromData();
  // Schema and Channel records met in the chunks read fill what the summary lacks.
  const bool harvest = !known_[kChannels] || !known_[kSchemas];
  std::set<uint16_t> wanted;
  for (const auto& kv : summary_.channels)
    if (o.topics.empty() || o.topics.count(kv.second.topic)) wanted.insert(kv.first);
  // A channel without a Channel record is read too: its messages are reported as not delivered.
  auto want_channel = [&](uint16_t id) {
    return o.topics.empty() || wanted.count(id) > 0 || summary_.channels.count(id) == 0;
  };
  auto in_range = [&](Timestamp t) { return t >= o.start && t < o.end; };

  // Chunks that can hold wanted messages, by start time.
  std::vector<const ChunkIndex*> chunks;
  for (const ChunkIndex& ci : summary_.chunk_indexes) {
    if (ci.message_end_time < o.start || ci.message_start_time >= o.end) continue;
    if (!o.topics.empty() && !ci.message_index_offsets.empty()) {
      bool any = false;
      for (const auto& kv : ci.message_index_offsets) any = any || want_channel(kv.first);
      if (!any) continue;
    }
    chunks.push_back(&ci);
  }
  std::stable_sort(chunks.begin(), chunks.end(), [](const ChunkIndex* a, const ChunkIndex* b) {
    return a->message_start_time < b->message_start_time;
  });

  std::map<uint16_t, std::pair<uint64_t, uint64_t>> lost;  // channel -> messages not delivered, first offset
  std::set<uint16_t> schemaless;                          // channels whose schema is missing (reported once)
  std::priority_queue<Pending, std::vector<Pending>, std::greater<Pending>> heap;
  for (const MessageLocation& m : summary_.unchunked_messages) {
    if (!in_range(m.log_time) || !want_channel(m.channel_id)) continue;
    uint64_t len;
    std::memcpy(&len, source_->data() + m.offset + 1, 8);
    heap.push(Pending{m.log_time, m.offset, 0, -1, source_->data() + m.offset + kRecordPrefix, len});
  }

  std::vector<std::unique_ptr<LoadedChunk>> slots;
  std::vector<int> free_slots;
  uint64_t held = 0;
  size_t next_chunk = 0;
  const uint8_t* d = source_->data();
  const uint64_t max_size = max_chunk_size_;
  auto take_slot = [&]() {
    if (!free_slots.empty()) {
      const int slot = free_slots.back();
      free_slots.pop_back();
      return slot;
    }
    slots.emplace_back(new LoadedChunk);
    return static_cast<int>(slots.size() - 1);
  };

  // Stage 1 (decompression, CRC) runs on worker threads for the next chunks while this thread parses and delivers
  // the current one (machines with more than one core). The window is one chunk per worker.
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const size_t window = o.read_ahead && chunks.size() > 1 && cores > 1 ? std::min<size_t>(cores, 4) : 0;
  std::unique_ptr<ChunkPipeline> pipeline;
  if (window) pipeline.reset(new ChunkPipeline(d, max_size, o.verify_crcs, static_cast<unsigned>(window)));
  std::map<size_t, int> ahead_slots;
  size_t submitted = 0;
  auto fill_window = [&](size_t upto) {
    while (pipeline && submitted < chunks.size() && submitted < upto) {
      const int slot = take_slot();
      ahead_slots[submitted] = slot;
      pipeline->submit(submitted, chunks[submitted], slots[static_cast<size_t>(slot)].get());
      ++submitted;
    }
  };
  fill_window(window);

  auto load = [&](size_t index) {
    const ChunkIndex& ci = *chunks[index];
    const uint64_t at = ci.chunk_start_offset;
    PreparedChunk prepared;
    int slot;
    if (pipeline) {
      prepared = pipeline->take(index);
      slot = ahead_slots.at(index);
      ahead_slots.erase(index);
      fill_window(index + 1 + window);
    } else {
      slot = take_slot();
      prepared = prepareChunk(d, ci, max_size, o.verify_crcs, slots[static_cast<size_t>(slot)].get());
    }
    if (!prepared.status) {
      if (on_problem) on_problem(prepared.status);
      free_slots.push_back(slot);
      return;
    }
    LoadedChunk& lc = *slots[static_cast<size_t>(slot)];
    // The chunk's bytes in the file are not needed again once decompressed (uncompressed chunks: once delivered).
    const bool in_file = prepared.chunk.compression.empty();
    lc.file_offset = at;
    lc.file_length = ci.chunk_length;
    if (!in_file) source_->release(at, ci.chunk_length);
    std::vector<Pending> found;
    Status s = iterateChunkRecords(prepared.chunk, at, prepared.records, /*verify_crc=*/false, [&](const RecordInfo& r) {
      if (r.opcode != static_cast<uint8_t>(Opcode::kMessage)) {
        if (harvest && r.opcode == static_cast<uint8_t>(Opcode::kChannel)) {
          Channel c;
          if (parseChannel(r.content, r.length, &c)) summary_.channels.emplace(c.id, std::move(c));
        } else if (harvest && r.opcode == static_cast<uint8_t>(Opcode::kSchema)) {
          Schema x;
          if (parseSchema(r.content, r.length, &x) && x.id != 0) summary_.schemas.emplace(x.id, std::move(x));
        }
        return;
      }
      Message m;
      if (!parseMessage(r.content, r.length, &m) || !in_range(m.log_time) || !want_channel(m.channel_id)) return;
      found.push_back(Pending{m.log_time, at, r.offset_in_chunk, slot, r.content, r.length});
    });
    // A chunk cut short still delivers the messages before the cut; a CRC mismatch delivers nothing.
    if (!s && on_problem) on_problem(s);
    if (found.empty()) {
      if (in_file) source_->release(at, ci.chunk_length);
      free_slots.push_back(slot);
      return;
    }
    lc.pending = found.size();
    lc.bytes = prepared.chunk.compression.empty() ? 0 : prepared.chunk.uncompressed_size;
    held += lc.bytes;
    uint64_t in_flight = 0;
    for (size_t k = index + 1; k < submitted; ++k) in_flight += chunks[k]->uncompressed_size;
    peak_chunk_bytes_ = std::max(peak_chunk_bytes_, held + in_flight);
    for (const Pending& p : found) heap.push(p);
  };

  while (true) {
    // Load every chunk that may hold a message earlier than the earliest one pending.
    while (next_chunk < chunks.size() &&
           (heap.empty() || chunks[next_chunk]->message_start_time <= heap.top().log_time)) {
      load(next_chunk++);
    }
    if (heap.empty()) break;
    const Pending p = heap.top();
    heap.pop();
    Message m;
    (void)parseMessage(p.content, p.length, &m);
    auto ch = summary_.channels.find(m.channel_id);
    bool deliver = true;
    if (ch == summary_.channels.end()) {
      // Not in the summary nor in the chunks read so far: look through the whole data section (once).
      rebuildFromData();
      ch = summary_.channels.find(m.channel_id);
      if (ch == summary_.channels.end()) {
        auto& l = lost[m.channel_id];
        if (l.first++ == 0) l.second = p.file_offset;
        deliver = false;
      } else {
        deliver = o.topics.empty() || o.topics.count(ch->second.topic) > 0;
      }
    }
    if (deliver) {
      auto sc = summary_.schemas.find(ch->second.schema_id);
      if (sc == summary_.schemas.end() && ch->second.schema_id != 0) {
        rebuildFromData();
        sc = summary_.schemas.find(ch->second.schema_id);
        if (sc == summary_.schemas.end() && schemaless.insert(ch->first).second && on_problem)
          on_problem(Status(StatusCode::kMissingRecord,
                            "channel " + std::to_string(ch->first) + " ('" + ch->second.topic + "') refers to schema " +
                                std::to_string(ch->second.schema_id) +
                                ", which is not in the file; its messages are delivered without a schema",
                            p.file_offset, static_cast<int>(Opcode::kChannel)));
      }
      const Schema* schema = sc == summary_.schemas.end() ? nullptr : &sc->second;
      if (!callback(m, ch->second, schema)) break;
    }
    if (p.chunk_slot >= 0) {
      LoadedChunk& lc = *slots[static_cast<size_t>(p.chunk_slot)];
      if (--lc.pending == 0) {
        held -= lc.bytes;
        if (lc.bytes == 0) source_->release(lc.file_offset, lc.file_length);
        free_slots.push_back(p.chunk_slot);
      }
    }
  }
  if (pipeline) pipeline->drain();  // stopped early: let the read-ahead finish before its buffers go
  if (lost.empty()) return Status::ok();
  uint64_t total = 0;
  std::string ids;
  for (const auto& kv : lost) {
    total += kv.second.first;
    ids += (ids.empty() ? "" : ", ") + std::to_string(kv.first);
    if (on_problem)
      on_problem(Status(StatusCode::kMissingRecord,
                        u64s(kv.second.first) + " message(s) on channel " + std::to_string(kv.first) +
                            ", which has no Channel record in the file, not delivered (the first at this offset)",
                        kv.second.second, static_cast<int>(Opcode::kMessage)));
  }
  return Status(StatusCode::kMissingRecord, u64s(total) + " message(s) not delivered: no Channel record in the file "
                                            "for channel(s) " + ids);
}

Status IndexedReader::readAttachment(const AttachmentIndex& index, Attachment* out) const {
  const uint8_t* d = source_->data();
  const uint64_t n = source_->size();
  if (index.offset >= n || n - index.offset < kRecordPrefix || d[index.offset] != static_cast<uint8_t>(Opcode::kAttachment))
    return Status(StatusCode::kIndexMismatch, "AttachmentIndex '" + index.name + "' does not point at an Attachment",
                  index.offset, static_cast<int>(Opcode::kAttachment));
  uint64_t len;
  std::memcpy(&len, d + index.offset + 1, 8);
  if (len > n - index.offset - kRecordPrefix)
    return Status(StatusCode::kTruncated, "attachment runs past the end of the file", index.offset,
                  static_cast<int>(Opcode::kAttachment));
  return withOffset(parseAttachment(d + index.offset + kRecordPrefix, len, out), index.offset,
                    static_cast<uint8_t>(Opcode::kAttachment));
}

Status IndexedReader::readMetadata(const MetadataIndex& index, Metadata* out) const {
  const uint8_t* d = source_->data();
  const uint64_t n = source_->size();
  if (index.offset >= n || n - index.offset < kRecordPrefix || d[index.offset] != static_cast<uint8_t>(Opcode::kMetadata))
    return Status(StatusCode::kIndexMismatch, "MetadataIndex '" + index.name + "' does not point at a Metadata record",
                  index.offset, static_cast<int>(Opcode::kMetadata));
  uint64_t len;
  std::memcpy(&len, d + index.offset + 1, 8);
  if (len > n - index.offset - kRecordPrefix)
    return Status(StatusCode::kTruncated, "metadata runs past the end of the file", index.offset,
                  static_cast<int>(Opcode::kMetadata));
  return withOffset(parseMetadata(d + index.offset + kRecordPrefix, len, out), index.offset,
                    static_cast<uint8_t>(Opcode::kMetadata));
}

}  // namespace mcap
}  // namespace uni_nav
