#include "uni_nav/mcap/tools.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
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

// The spec's rules that validate() checks beyond the indexes, by the id it names them with.
struct SpecRule {
  const char* id;
  const char* text;
};
constexpr SpecRule kSpecRules[] = {
    {"statistics-needs-summary-channels",
     "a Statistics record with channel_message_counts: the summary MUST hold a copy of every Channel record, before "
     "the Statistics"},
    {"chunk-index-needs-summary-schemas-channels",
     "a Schema and Channel record MUST be in the summary for every message in a chunk indexed by a ChunkIndex"},
    {"summary-grouped-by-opcode", "all records in the summary section MUST be grouped by opcode"},
    {"channel-before-message", "a Channel record must occur in the file before any message on its channel"},
    {"message-channel-missing", "a message's channel must have a Channel record in the file"},
    {"schema-before-channel", "a Schema record must occur in the file before any Channel referring to it"},
    {"channel-schema-missing", "a channel's non-zero schema_id must have a Schema record in the file"},
    {"same-id-same-record", "any two Schema (Channel) records sharing an id must be identical"},
};

Status violation(const std::string& rule, const std::string& what, uint64_t offset, Opcode op) {
  std::string text;
  for (const SpecRule& r : kSpecRules)
    if (rule == r.id) text = r.text;
  return Status(StatusCode::kSpecViolation, "breaks rule '" + rule + "' (" + text + "): " + what, offset,
                static_cast<int>(op));
}

std::string idList(const std::set<uint16_t>& ids) {
  std::string out;
  for (uint16_t id : ids) out += (out.empty() ? "" : ", ") + u64s(id);
  return out;
}

bool sameSchema(const Schema& a, const Schema& b) {
  return a.name == b.name && a.encoding == b.encoding && a.data == b.data;
}
bool sameChannel(const Channel& a, const Channel& b) {
  return a.schema_id == b.schema_id && a.topic == b.topic && a.message_encoding == b.message_encoding &&
         a.metadata == b.metadata;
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
    const auto first = schema_records_.emplace(s.id, s);
    if (!first.second && !sameSchema(first.first->second, s) && differing_schemas_.insert(s.id).second)
      problem(violation("same-id-same-record", "Schema " + u64s(s.id) + " differs from the first record with its id",
                        ri.offset, Opcode::kSchema));
    if (ri.in_summary) {
      summary_schemas_.insert(s.id);
      return;
    }
    schemas_.insert(s.id);
  }
  void onChannel(const Channel& c, const RecordInfo& ri) override {
    const auto first = channel_records_.emplace(c.id, c);
    if (!first.second && !sameChannel(first.first->second, c) && differing_channels_.insert(c.id).second)
      problem(violation("same-id-same-record", "Channel " + u64s(c.id) + " ('" + c.topic +
                                                   "') differs from the first record with its id",
                        ri.offset, Opcode::kChannel));
    if (ri.in_summary) {
      summary_channels_[c.id] = ri.offset;
      return;
    }
    if (channels_.insert(c.id).second && c.schema_id != 0 && !schemas_.count(c.schema_id))
      early_channels_.emplace(c.id, ri.offset);
  }
  void onMessage(const Message& m, const RecordInfo& ri) override {
    if (!channels_.count(m.channel_id)) {
      auto& e = early_messages_[m.channel_id];
      if (e.first++ == 0) e.second = ri.offset;
    }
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
    checkReferences();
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

  // Every message's channel and every channel's schema are in the file, before their first use.
  void checkReferences() {
    for (const auto& kv : early_messages_) {
      const std::string what = u64s(kv.second.first) + " message(s) on channel " + u64s(kv.first);
      if (channels_.count(kv.first))
        problem(violation("channel-before-message", what + " come before its Channel record", kv.second.second,
                          Opcode::kMessage));
      else
        problem(violation("message-channel-missing", what + ", which has no Channel record in the file",
                          kv.second.second, Opcode::kMessage));
    }
    for (const auto& kv : early_channels_) {
      const Channel& c = channel_records_.at(kv.first);
      const std::string what = "channel " + u64s(c.id) + " ('" + c.topic + "') refers to schema " + u64s(c.schema_id);
      if (schemas_.count(c.schema_id))
        problem(violation("schema-before-channel", what + ", whose Schema record comes later", kv.second,
                          Opcode::kChannel));
      else
        problem(violation("channel-schema-missing", what + ", which is not in the file", kv.second,
                          Opcode::kChannel));
    }
  }

  // The summary's own rules: grouping, and the Schema/Channel copies that Statistics and ChunkIndex records need.
  void checkSummaryRules(bool has_stats, const Statistics& stats, uint64_t stats_offset,
                         const std::set<uint64_t>& indexed_chunks) {
    uint8_t previous = 0;
    std::set<uint8_t> seen;
    for (const RecordInfo& ri : summary_records_) {
      if (ri.opcode == static_cast<uint8_t>(Opcode::kFooter) || ri.opcode == static_cast<uint8_t>(Opcode::kDataEnd) ||
          ri.opcode == static_cast<uint8_t>(Opcode::kSummaryOffset) || ri.opcode > static_cast<uint8_t>(Opcode::kDataEnd))
        continue;  // unknown and private records may sit between the groups
      if (ri.opcode != previous && !seen.insert(ri.opcode).second) {
        problem(violation("summary-grouped-by-opcode",
                          opcodeName(ri.opcode) + " record after records of another opcode, apart from its group",
                          ri.offset, static_cast<Opcode>(ri.opcode)));
        break;
      }
      previous = ri.opcode;
    }
    if (has_stats && !stats.channel_message_counts.empty()) {
      std::set<uint16_t> missing, late;
      auto need = [&](uint16_t id) {
        const auto it = summary_channels_.find(id);
        if (it == summary_channels_.end()) missing.insert(id);
        else if (it->second > stats_offset) late.insert(id);
      };
      for (uint16_t id : channels_) need(id);
      for (const auto& kv : stats.channel_message_counts) need(kv.first);
      if (!missing.empty())
        problem(violation("statistics-needs-summary-channels",
                          "channel(s) " + idList(missing) + " are not in the summary", stats_offset,
                          Opcode::kStatistics));
      if (!late.empty())
        problem(violation("statistics-needs-summary-channels",
                          "channel(s) " + idList(late) + " come after the Statistics record", stats_offset,
                          Opcode::kStatistics));
    }
    std::set<uint16_t> no_channel, no_schema;
    uint64_t first_chunk = 0;
    for (const ChunkFacts& c : chunks_) {
      if (!indexed_chunks.count(c.offset)) continue;
      for (const auto& kv : c.messages) {
        const size_t before = no_channel.size() + no_schema.size();
        if (!summary_channels_.count(kv.first)) {
          no_channel.insert(kv.first);
        } else {
          const auto ch = channel_records_.find(kv.first);
          if (ch != channel_records_.end() && ch->second.schema_id != 0 &&
              !summary_schemas_.count(ch->second.schema_id))
            no_schema.insert(ch->second.schema_id);
        }
        if (before == 0 && no_channel.size() + no_schema.size() > 0) first_chunk = c.offset;
      }
    }
    if (!no_channel.empty() || !no_schema.empty())
      problem(violation("chunk-index-needs-summary-schemas-channels",
                        (no_channel.empty() ? std::string() : "channel(s) " + idList(no_channel)) +
                            (!no_channel.empty() && !no_schema.empty() ? " and " : "") +
                            (no_schema.empty() ? std::string() : "schema(s) " + idList(no_schema)) +
                            " of messages in indexed chunks are not in the summary (first chunk at this offset)",
                        first_chunk, Opcode::kChunk));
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
    uint64_t stats_offset = 0;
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
        stats_offset = ri.offset;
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
    checkSummaryRules(has_stats, stats, stats_offset, indexed_chunks);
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
  std::set<uint16_t> schemas_, channels_;  // ids with a record in the data section
  std::set<uint16_t> summary_schemas_;
  std::map<uint16_t, uint64_t> summary_channels_;  // id -> offset of its summary copy
  std::map<uint16_t, Schema> schema_records_;      // the first record of each id (data or summary)
  std::map<uint16_t, Channel> channel_records_;
  std::set<uint16_t> differing_schemas_, differing_channels_;
  std::map<uint16_t, std::pair<uint64_t, uint64_t>> early_messages_;  // channel -> messages before it, first offset
  std::map<uint16_t, uint64_t> early_channels_;  // channel -> its offset, when its schema was not seen before it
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
    // Messages that came before their channel's record go out now.
    for (auto it = waiting_.begin(); it != waiting_.end();) {
      if (it->message.channel_id != c.id) {
        ++it;
        continue;
      }
      it->message.data = it->data.data();
      write(it->message, it->offset);
      waiting_bytes_ -= it->data.size();
      it = waiting_.erase(it);
    }
  }
  void onMessage(const Message& m, const RecordInfo& ri) override {
    if (!channel_ids_.count(m.channel_id)) {
      // Its Channel record may come later (the spec wants it before; some files break that): keep it until then.
      if (waiting_bytes_ + m.data_size <= kMaxWaitingBytes) {
        waiting_.push_back(Waiting{m, ByteArray(m.data, m.data + m.data_size), ri.offset});
        waiting_bytes_ += m.data_size;
        return;
      }
      problem(Status(StatusCode::kInvalidRecord,
                     "message on unknown channel " + u64s(m.channel_id) + " dropped (too many waiting for channels)",
                     ri.offset, static_cast<int>(Opcode::kMessage)));
      r_->messages_lost++;
      return;
    }
    write(m, ri.offset);
  }
  /// After the last record: messages whose channel never came are lost.
  void finish() {
    std::map<uint16_t, std::pair<uint64_t, uint64_t>> lost;  // channel -> messages, first offset
    for (const Waiting& w : waiting_) {
      auto& l = lost[w.message.channel_id];
      if (l.first++ == 0) l.second = w.offset;
    }
    for (const auto& kv : lost) {
      problem(Status(StatusCode::kMissingRecord,
                     u64s(kv.second.first) + " message(s) on channel " + u64s(kv.first) +
                         ", which has no Channel record in the file, dropped (the first at this offset)",
                     kv.second.second, static_cast<int>(Opcode::kMessage)));
      r_->messages_lost += kv.second.first;
    }
    waiting_.clear();
  }
  void write(const Message& m, uint64_t offset) {
    Status st = w_->write(m);
    if (!st) return fail(st);
    r_->messages_kept++;
    if (progress_ && (r_->messages_kept & 0x3FFF) == 0) progress_(offset, src_.size());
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
  struct Waiting {
    Message message;
    ByteArray data;
    uint64_t offset;
  };
  static constexpr uint64_t kMaxWaitingBytes = 64ull << 20;
  std::list<Waiting> waiting_;  // messages before their channel's record
  uint64_t waiting_bytes_ = 0;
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
  v.finish();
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

Status writeWithPartialSummary(const Source& source, const std::set<uint8_t>& drop, Sink* out) {
  const uint8_t* d = source.data();
  const uint64_t n = source.size();
  constexpr uint64_t kFooterSize = kRecordPrefix + 20;
  Footer footer;
  if (n < 16 + kFooterSize || d[n - 8 - kFooterSize] != static_cast<uint8_t>(Opcode::kFooter) ||
      !parseFooter(d + n - 8 - kFooterSize + kRecordPrefix, 20, &footer) || footer.summary_start == 0 ||
      footer.summary_start > n - 8 - kFooterSize)
    return Status(StatusCode::kInvalidRecord, "no intact footer and summary to rewrite");
  const uint64_t summary_end =
      footer.summary_offset_start != 0 && footer.summary_offset_start >= footer.summary_start &&
              footer.summary_offset_start <= n - 8 - kFooterSize
          ? footer.summary_offset_start
          : n - 8 - kFooterSize;
  // The data section goes out as it is; `buf` holds the new summary, positions relative to summary_start.
  const uint64_t base = footer.summary_start;
  Status s = out->write(d, base);
  if (!s) return s;
  std::vector<uint8_t> buf;
  std::vector<SummaryOffset> groups;
  for (uint64_t pos = footer.summary_start; pos + kRecordPrefix <= summary_end;) {
    const uint8_t op = d[pos];
    uint64_t len;
    std::memcpy(&len, d + pos + 1, 8);
    if (len > summary_end - pos - kRecordPrefix) return Status(StatusCode::kInvalidRecord, "summary record cut", pos, op);
    if (!drop.count(op) && op != static_cast<uint8_t>(Opcode::kSummaryOffset)) {
      if (groups.empty() || groups.back().group_opcode != op) groups.push_back(SummaryOffset{op, base + buf.size(), 0});
      buf.insert(buf.end(), d + pos, d + pos + kRecordPrefix + len);
      groups.back().group_length = base + buf.size() - groups.back().group_start;
    }
    pos += kRecordPrefix + len;
  }
  Footer f;
  f.summary_start = groups.empty() ? 0 : base;
  RecordBuilder b(&buf);
  if (!groups.empty() && !drop.count(static_cast<uint8_t>(Opcode::kSummaryOffset))) {
    f.summary_offset_start = base + buf.size();
    for (const SummaryOffset& g : groups) b.summaryOffset(g);
  }
  // The summary CRC covers the summary up to the footer's summary_offset_start field.
  if (f.summary_start != 0) {
    std::vector<uint8_t> prefix;
    RecordBuilder p(&prefix);
    p.u8(static_cast<uint8_t>(Opcode::kFooter));
    p.u64(20);
    p.u64(f.summary_start);
    p.u64(f.summary_offset_start);
    f.summary_crc = crc32(crc32(0, buf.data(), buf.size()), prefix.data(), prefix.size());
  }
  b.footer(f);
  buf.insert(buf.end(), kMagic, kMagic + sizeof(kMagic));
  s = out->write(buf.data(), buf.size());
  return s ? out->finish() : s;
}

bool parseTimeArgument(const std::string& s, Timestamp* t) {
  char* end = nullptr;
  if (s.size() > 2 && s.compare(s.size() - 2, 2, "ns") == 0) {
    *t = std::strtoull(s.c_str(), &end, 10);
    return end == s.c_str() + s.size() - 2;
  }
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !(v >= 0) || !std::isfinite(v)) return false;
  *t = static_cast<Timestamp>(std::llround(v * 1e9));
  return true;
}

std::set<std::string> parseTopicList(const std::string& text) {
  std::set<std::string> out;
  size_t a = 0;
  while (a <= text.size()) {
    const size_t b = std::min(text.find(',', a), text.size());
    if (b > a) out.insert(text.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

}  // namespace mcap
}  // namespace uni_nav
