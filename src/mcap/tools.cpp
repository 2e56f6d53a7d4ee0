#include "uni_nav/mcap/tools.h"

#include <algorithm>
#include <cstring>
#include <list>
#include <map>
#include <set>

#include "uni_nav/mcap/compression.h"
#include "uni_nav/mcap/wire.h"

namespace uni_nav {
namespace mcap {

namespace {

constexpr uint64_t kRecordPrefix = 9;

std::string u64s(uint64_t v) { return std::to_string(v); }

Status mismatch(const std::string& what, uint64_t offset, Opcode op) {
  return Status(StatusCode::kIndexMismatch, what, offset, static_cast<int>(op));
}

// Collects what the file really holds, for comparison with its indexes.
class ValidateVisitor : public StreamVisitor {
 public:
  explicit ValidateVisitor(ValidationReport* r) : r_(r) {}

  struct ChunkFacts {
    uint64_t offset = 0, length = 0;
    Chunk chunk;
    bool read = false;
    std::map<uint16_t, std::vector<MessageIndexEntry>> messages;  // as found in the records
    std::map<uint16_t, std::pair<uint64_t, MessageIndex>> indexes;  // as stored after the chunk
    Timestamp start = 0, end = 0;
    bool any = false;
  };

  void onProblem(const Status& s) override { r_->problems.push_back(s); }
  void onHeader(const Header&) override { has_header_ = true; }
  void onRecord(const RecordInfo& ri) override {
    if (!ri.in_chunk && ri.opcode != static_cast<uint8_t>(Opcode::kMessageIndex) &&
        ri.opcode != static_cast<uint8_t>(Opcode::kChunk))
      current_ = nullptr;
    if (!ri.in_chunk) records_[ri.offset] = ri.opcode;
    if (ri.in_summary && !ri.in_chunk) summary_records_.push_back(ri);
  }
  void onSchema(const Schema& s, const RecordInfo& ri) override {
    if (!ri.in_summary) schemas_.insert(s.id);
  }
  void onChannel(const Channel& c, const RecordInfo& ri) override {
    if (!ri.in_summary) channels_.insert(c.id);
  }
  void onMessage(const Message& m, const RecordInfo& ri) override {
    ++messages_;
    channel_counts_[m.channel_id]++;
    if (!any_ || m.log_time < start_) start_ = m.log_time;
    if (!any_ || m.log_time > end_) end_ = m.log_time;
    any_ = true;
    if (ri.in_chunk && current_) {
      current_->messages[m.channel_id].push_back(MessageIndexEntry{m.log_time, ri.offset_in_chunk});
      if (!current_->any || m.log_time < current_->start) current_->start = m.log_time;
      if (!current_->any || m.log_time > current_->end) current_->end = m.log_time;
      current_->any = true;
    }
  }
  void onChunk(const Chunk& c, const RecordInfo& ri) override {
    chunks_.emplace_back();
    current_ = &chunks_.back();
    current_->offset = ri.offset;
    current_->length = kRecordPrefix + ri.length;
    current_->chunk = c;
    current_->chunk.records = nullptr;
    if (c.uncompressed_crc != 0) ++r_->crcs_checked;
  }
  void onChunkEnd(const Chunk&, const RecordInfo&, bool read) override {
    if (current_) current_->read = read;
  }
  void onMessageIndex(const MessageIndex& mi, const RecordInfo& ri) override {
    if (current_ && !ri.in_summary) current_->indexes[mi.channel_id] = {ri.offset, mi};
  }
  void onAttachment(const Attachment& a, const RecordInfo& ri) override {
    attachments_[ri.offset] = {kRecordPrefix + ri.length, a.name};
    if (a.crc != 0) ++r_->crcs_checked;
  }
  void onMetadata(const Metadata& m, const RecordInfo& ri) override {
    metadata_[ri.offset] = {kRecordPrefix + ri.length, m.name};
  }
  void onDataEnd(const DataEnd& d, const RecordInfo&) override {
    if (d.data_section_crc != 0) ++r_->crcs_checked;
  }
  void onFooter(const Footer& f, const RecordInfo& ri) override {
    footer_ = f;
    footer_offset_ = ri.offset;
    has_footer_ = true;
  }

  void compare(const Source& src) {
    for (ChunkFacts& c : chunks_) checkMessageIndexes(c);
    if (has_footer_ && footer_.summary_start != 0) checkSummary(src);
  }

  bool has_header_ = false;

 private:
  void problem(Status s) { r_->problems.push_back(std::move(s)); }

  void checkMessageIndexes(ChunkFacts& c) {
    if (!c.read) return;
    if (c.any && (c.start != c.chunk.message_start_time || c.end != c.chunk.message_end_time))
      problem(mismatch("chunk says messages span [" + u64s(c.chunk.message_start_time) + ", " +
                           u64s(c.chunk.message_end_time) + "], its messages span [" + u64s(c.start) + ", " +
                           u64s(c.end) + "]",
                       c.offset, Opcode::kChunk));
    if (c.indexes.empty()) return;  // message indexes are optional
    for (const auto& kv : c.messages) {
      const auto it = c.indexes.find(kv.first);
      if (it == c.indexes.end()) {
        problem(mismatch("no MessageIndex for channel " + u64s(kv.first) + " (" + u64s(kv.second.size()) +
                             " messages)",
                         c.offset, Opcode::kChunk));
        continue;
      }
      std::vector<MessageIndexEntry> stored = it->second.second.records, real = kv.second;
      auto key = [](const MessageIndexEntry& a, const MessageIndexEntry& b) {
        return a.offset != b.offset ? a.offset < b.offset : a.log_time < b.log_time;
      };
      std::sort(stored.begin(), stored.end(), key);
      std::sort(real.begin(), real.end(), key);
      bool same = stored.size() == real.size();
      for (size_t i = 0; same && i < real.size(); ++i)
        same = stored[i].offset == real[i].offset && stored[i].log_time == real[i].log_time;
      if (!same)
        problem(mismatch("MessageIndex of channel " + u64s(kv.first) + " lists " + u64s(stored.size()) +
                             " entries that do not match the chunk's " + u64s(real.size()) + " messages",
                         it->second.first, Opcode::kMessageIndex));
    }
    for (const auto& kv : c.indexes)
      if (!c.messages.count(kv.first) && !kv.second.second.records.empty())
        problem(mismatch("MessageIndex for channel " + u64s(kv.first) + " which has no message in the chunk",
                         kv.second.first, Opcode::kMessageIndex));
  }

  void checkSummary(const Source& src) {
    const uint8_t* d = src.data();
    // Summary CRC.
    if (footer_.summary_crc != 0) {
      ++r_->crcs_checked;
      const uint64_t end = footer_offset_ + kRecordPrefix + 16;
      if (footer_.summary_start <= footer_offset_) {
        const uint32_t crc = crc32(0, d + footer_.summary_start, end - footer_.summary_start);
        if (crc != footer_.summary_crc) {
          char buf[96];
          std::snprintf(buf, sizeof(buf), "summary CRC 0x%08x, content gives 0x%08x", footer_.summary_crc, crc);
          problem(Status(StatusCode::kCrcMismatch, buf, footer_offset_, static_cast<int>(Opcode::kFooter)));
        }
      }
    }
    Statistics stats;
    bool has_stats = false;
    std::map<uint64_t, const ChunkFacts*> chunk_at;
    for (const ChunkFacts& c : chunks_) chunk_at[c.offset] = &c;
    std::set<uint64_t> indexed_chunks, indexed_attachments, indexed_metadata;
    std::map<uint8_t, std::pair<uint64_t, uint64_t>> groups;  // opcode -> [first, end) of its records
    for (const RecordInfo& ri : summary_records_) {
      const Opcode op = static_cast<Opcode>(ri.opcode);
      if (op == Opcode::kFooter || op == Opcode::kDataEnd) continue;
      auto g = groups.find(ri.opcode);
      const uint64_t rec_end = ri.offset + kRecordPrefix + ri.length;
      if (g == groups.end()) groups[ri.opcode] = {ri.offset, rec_end};
      else g->second.second = rec_end;
      if (op == Opcode::kStatistics) {
        has_stats = parseStatistics(ri.content, ri.length, &stats).isOk();
      } else if (op == Opcode::kChunkIndex) {
        ChunkIndex ci;
        if (!parseChunkIndex(ri.content, ri.length, &ci)) continue;
        indexed_chunks.insert(ci.chunk_start_offset);
        const auto it = chunk_at.find(ci.chunk_start_offset);
        if (it == chunk_at.end()) {
          problem(mismatch("ChunkIndex points at offset " + u64s(ci.chunk_start_offset) + ", where no chunk starts",
                           ri.offset, op));
          continue;
        }
        const ChunkFacts& c = *it->second;
        std::string diff;
        if (ci.chunk_length != c.length) diff += " chunk_length " + u64s(ci.chunk_length) + " vs " + u64s(c.length);
        if (ci.compression != c.chunk.compression) diff += " compression";
        if (ci.compressed_size != c.chunk.records_size)
          diff += " compressed_size " + u64s(ci.compressed_size) + " vs " + u64s(c.chunk.records_size);
        if (ci.uncompressed_size != c.chunk.uncompressed_size) diff += " uncompressed_size";
        if (ci.message_start_time != c.chunk.message_start_time || ci.message_end_time != c.chunk.message_end_time)
          diff += " message times";
        for (const auto& kv : c.indexes) {
          const auto o = ci.message_index_offsets.find(kv.first);
          if (o == ci.message_index_offsets.end() || o->second != kv.second.first)
            diff += " message_index_offsets[" + u64s(kv.first) + "]";
        }
        if (!diff.empty())
          problem(mismatch("ChunkIndex disagrees with the chunk at " + u64s(ci.chunk_start_offset) + ":" + diff,
                           ri.offset, op));
      } else if (op == Opcode::kAttachmentIndex) {
        AttachmentIndex ai;
        if (!parseAttachmentIndex(ri.content, ri.length, &ai)) continue;
        indexed_attachments.insert(ai.offset);
        const auto it = attachments_.find(ai.offset);
        if (it == attachments_.end() || it->second.first != ai.length || it->second.second != ai.name)
          problem(mismatch("AttachmentIndex '" + ai.name + "' does not match an Attachment at " + u64s(ai.offset),
                           ri.offset, op));
      } else if (op == Opcode::kMetadataIndex) {
        MetadataIndex mi;
        if (!parseMetadataIndex(ri.content, ri.length, &mi)) continue;
        indexed_metadata.insert(mi.offset);
        const auto it = metadata_.find(mi.offset);
        if (it == metadata_.end() || it->second.first != mi.length || it->second.second != mi.name)
          problem(mismatch("MetadataIndex '" + mi.name + "' does not match a Metadata record at " + u64s(mi.offset),
                           ri.offset, op));
      } else if (op == Opcode::kSummaryOffset) {
        SummaryOffset so;
        if (!parseSummaryOffset(ri.content, ri.length, &so)) continue;
        offsets_.push_back({ri.offset, so});
      }
    }
    for (const auto& o : offsets_) {
      const auto g = groups.find(o.second.group_opcode);
      if (g == groups.end() || g->second.first != o.second.group_start ||
          g->second.second - g->second.first != o.second.group_length)
        problem(mismatch("SummaryOffset for " + opcodeName(o.second.group_opcode) + " does not match its group",
                         o.first, Opcode::kSummaryOffset));
    }
    if (!indexed_chunks.empty())
      for (const ChunkFacts& c : chunks_)
        if (!indexed_chunks.count(c.offset))
          problem(mismatch("chunk has no ChunkIndex", c.offset, Opcode::kChunk));
    if (has_stats) {
      std::string diff;
      if (stats.message_count != messages_)
        diff += " message_count " + u64s(stats.message_count) + " vs " + u64s(messages_);
      if (stats.chunk_count != chunks_.size()) diff += " chunk_count " + u64s(stats.chunk_count) + " vs " + u64s(chunks_.size());
      if (stats.attachment_count != attachments_.size()) diff += " attachment_count";
      if (stats.metadata_count != metadata_.size()) diff += " metadata_count";
      if (stats.channel_count != channels_.size()) diff += " channel_count";
      if (stats.schema_count != schemas_.size()) diff += " schema_count";
      if (any_ && (stats.message_start_time != start_ || stats.message_end_time != end_)) diff += " message times";
      for (const auto& kv : channel_counts_) {
        const auto it = stats.channel_message_counts.find(kv.first);
        if (it == stats.channel_message_counts.end() || it->second != kv.second)
          diff += " channel_message_counts[" + u64s(kv.first) + "]";
      }
      if (!diff.empty()) problem(Status(StatusCode::kIndexMismatch, "Statistics disagree with the content:" + diff,
                                        footer_.summary_start, static_cast<int>(Opcode::kStatistics)));
    }
  }

  ValidationReport* r_;
  std::list<ChunkFacts> chunks_;
  ChunkFacts* current_ = nullptr;
  std::map<uint64_t, uint8_t> records_;
  std::vector<RecordInfo> summary_records_;
  std::set<uint16_t> schemas_, channels_;
  std::map<uint16_t, uint64_t> channel_counts_;
  std::map<uint64_t, std::pair<uint64_t, std::string>> attachments_, metadata_;
  std::vector<std::pair<uint64_t, SummaryOffset>> offsets_;
  uint64_t messages_ = 0;
  Timestamp start_ = 0, end_ = 0;
  bool any_ = false;
  Footer footer_;
  uint64_t footer_offset_ = 0;
  bool has_footer_ = false;
};

}  // namespace

ValidationReport validate(const Source& source) {
  ValidationReport report;
  ValidateVisitor v(&report);
  StreamOptions o;
  o.verify_crcs = true;
  o.verify_data_section_crc = true;
  report.stream = readStream(source, v, o);
  report.messages = report.stream.messages;
  report.chunks = report.stream.chunks;
  const StatusCode code = report.stream.status.code;
  if (code == StatusCode::kNotMcap || !v.has_header_) {
    report.verdict = ValidationReport::Verdict::kUnreadable;
    if (code == StatusCode::kOk || code != StatusCode::kNotMcap)
      if (!v.has_header_ && code != StatusCode::kNotMcap)
        report.problems.push_back(Status(StatusCode::kInvalidRecord, "no Header record", 8));
    if (!report.stream.status.isOk()) report.problems.push_back(report.stream.status);
    return report;
  }
  v.compare(source);
  if (!report.stream.status.isOk()) report.problems.push_back(report.stream.status);
  report.verdict = report.problems.empty() ? ValidationReport::Verdict::kOk : ValidationReport::Verdict::kDamaged;
  return report;
}

// ---------------------------------------------------------------------------------------------------------------

namespace {

class RewriteVisitor : public StreamVisitor {
 public:
  RewriteVisitor(Writer* w, RewriteReport* r, const Source& src,
                 const std::function<void(uint64_t, uint64_t)>& progress)
      : w_(w), r_(r), src_(src), progress_(progress) {}

  void onSchema(const Schema& s, const RecordInfo&) override {
    if (schema_ids_.count(s.id)) return;
    Schema copy = s;
    Status st = w_->addSchema(&copy);
    if (!st) return fail(st);
    schema_ids_.insert(s.id);
    r_->schemas++;
  }
  void onChannel(const Channel& c, const RecordInfo& ri) override {
    if (channel_ids_.count(c.id)) return;
    Channel copy = c;
    if (copy.schema_id != 0 && !schema_ids_.count(copy.schema_id)) {
      problem(Status(StatusCode::kInvalidRecord,
                     "channel '" + c.topic + "' refers to schema " + u64s(c.schema_id) + " which is missing; kept "
                     "without schema",
                     ri.offset, static_cast<int>(Opcode::kChannel)));
      copy.schema_id = 0;
    }
    Status st = w_->addChannel(&copy);
    if (!st) return fail(st);
    channel_ids_.insert(c.id);
    r_->channels++;
  }
  void onMessage(const Message& m, const RecordInfo& ri) override {
    if (!channel_ids_.count(m.channel_id)) {
      problem(Status(StatusCode::kInvalidRecord, "message on unknown channel " + u64s(m.channel_id) + " dropped",
                     ri.offset, static_cast<int>(Opcode::kMessage)));
      r_->messages_lost++;
      return;
    }
    Status st = w_->write(m);
    if (!st) return fail(st);
    r_->messages_kept++;
    if (progress_ && (r_->messages_kept & 0x3FFF) == 0) progress_(ri.offset, src_.size());
  }
  void onChunk(const Chunk&, const RecordInfo& ri) override {
    last_chunk_ = ri.offset;
    last_chunk_lost_ = false;
  }
  void onChunkEnd(const Chunk&, const RecordInfo&, bool read) override { last_chunk_lost_ = !read; }
  void onMessageIndex(const MessageIndex& mi, const RecordInfo&) override {
    // The index after a chunk whose records were lost tells how many messages went with it.
    if (last_chunk_lost_) r_->messages_lost += mi.records.size();
  }
  void onAttachment(const Attachment& a, const RecordInfo&) override {
    Status st = w_->writeAttachment(a);
    if (!st) return fail(st);
    r_->attachments++;
  }
  void onMetadata(const Metadata& m, const RecordInfo&) override {
    Status st = w_->writeMetadata(m);
    if (!st) return fail(st);
    r_->metadata++;
  }
  void onProblem(const Status& s) override { problem(s); }

  Status error;

 private:
  void problem(const Status& s) { r_->problems.push_back(s); }
  void fail(const Status& s) {
    if (error.isOk()) error = s;
  }

  Writer* w_;
  RewriteReport* r_;
  const Source& src_;
  std::function<void(uint64_t, uint64_t)> progress_;
  std::set<uint16_t> schema_ids_, channel_ids_;
  uint64_t last_chunk_ = 0;
  bool last_chunk_lost_ = false;
};

}  // namespace

Status rewrite(const Source& source, const std::string& out_path, const WriterOptions& options,
               RewriteReport* report, const std::function<void(uint64_t, uint64_t)>& progress) {
  *report = RewriteReport{};
  // Header first (profile).
  Header header;
  {
    struct H : StreamVisitor {
      Header* h;
      bool seen = false;
      void onHeader(const Header& x) override {
        *h = x;
        seen = true;
      }
    } hv;
    hv.h = &header;
    StreamOptions so;
    so.decompress_chunks = false;
    (void)readStream(BufferSource(source.data(), std::min<uint64_t>(source.size(), 1 << 20)), hv, so);
  }
  WriterOptions o = options;
  o.profile = header.profile;
  Writer w;
  Status s = w.open(out_path, o);
  if (!s) return s;
  RewriteVisitor v(&w, report, source, progress);
  const StreamResult res = readStream(source, v, StreamOptions{});
  if (!v.error.isOk()) return v.error;
  report->stop = res.status;
  report->stopped_at = res.end_offset;
  if (!res.status.isOk()) {
    report->bytes_not_read = source.size() > res.end_offset ? source.size() - res.end_offset : 0;
    report->lost_count_exact = report->bytes_not_read == 0;
  }
  s = w.close();
  if (progress) progress(source.size(), source.size());
  return s;
}

}  // namespace mcap
}  // namespace uni_nav
