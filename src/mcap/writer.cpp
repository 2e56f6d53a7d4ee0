#include "uni_nav/mcap/writer.h"

#include <algorithm>
#include <cstring>
#include <functional>

#include "uni_nav/mcap/wire.h"

namespace uni_nav {
namespace mcap {

namespace {
constexpr uint64_t kRecordPrefix = 9;
}

Status WriterOptions::validate() const {
  if (!isSupportedCompression(compression))
    return Status(StatusCode::kInvalidArgument, "unknown compression '" + compression + "' (\"\", zstd, lz4)");
  if (chunked && chunk_size == 0) return Status(StatusCode::kInvalidArgument, "chunk_size must be > 0");
  if (compression_level < 0 || compression_level > 22)
    return Status(StatusCode::kInvalidArgument, "compression_level must be in [0, 22]");
  return Status::ok();
}

Writer::Writer() = default;

Writer::~Writer() = default;  // the sink's destructor flushes; a FileSink leaves the .partial file

Status Writer::open(const std::string& path, const WriterOptions& options) {
  Status s = options.validate();
  if (!s) return s;
  std::unique_ptr<FileSink> sink;
  s = FileSink::open(path, &sink);
  if (!s) return s;
  owned_sink_ = std::move(sink);
  return open(owned_sink_.get(), options);
}

Status Writer::open(Sink* sink, const WriterOptions& options) {
  Status s = options.validate();
  if (!s) return s;
  if (open_) return Status(StatusCode::kInvalidArgument, "writer already open");
  options_ = options;
  sink_ = sink;
  open_ = true;
  data_crc_ = 0;
  std::vector<uint8_t> bytes(kMagic, kMagic + sizeof(kMagic));
  RecordBuilder(&bytes).header(Header{options_.profile, options_.library});
  return writeTopLevel(bytes);
}

Status Writer::writeTopLevel(const std::vector<uint8_t>& bytes) {
  if (options_.crcs) data_crc_ = crc32(data_crc_, bytes.data(), bytes.size());
  return sink_->write(bytes.data(), bytes.size());
}

Status Writer::addSchema(Schema* schema) {
  if (!open_) return Status(StatusCode::kInvalidArgument, "addSchema on a closed writer");
  if (schema->id == 0) {
    uint16_t id = 1;
    while (schemas_.count(id)) ++id;
    schema->id = id;
  }
  auto it = schemas_.find(schema->id);
  if (it != schemas_.end()) {
    if (it->second.name == schema->name && it->second.encoding == schema->encoding && it->second.data == schema->data)
      return Status::ok();
    return Status(StatusCode::kInvalidArgument, "schema id " + std::to_string(schema->id) + " already used");
  }
  schemas_.emplace(schema->id, *schema);
  scratch_.clear();
  RecordBuilder(&scratch_).schema(*schema);
  return writeTopLevel(scratch_);
}

Status Writer::addChannel(Channel* channel) {
  if (!open_) return Status(StatusCode::kInvalidArgument, "addChannel on a closed writer");
  if (channel->schema_id != 0 && schemas_.count(channel->schema_id) == 0)
    return Status(StatusCode::kInvalidArgument, "channel '" + channel->topic + "' refers to unknown schema " +
                                                    std::to_string(channel->schema_id));
  if (channels_.count(channel->id))
    return Status(StatusCode::kInvalidArgument, "channel id " + std::to_string(channel->id) + " already used");
  channels_.emplace(channel->id, *channel);
  scratch_.clear();
  RecordBuilder(&scratch_).channel(*channel);
  return writeTopLevel(scratch_);
}

uint16_t Writer::unusedChannelId() const {
  uint16_t id = 0;
  while (channels_.count(id) && id < 0xFFFF) ++id;
  return id;
}

Status Writer::write(const Message& m) {
  if (!open_) return Status(StatusCode::kInvalidArgument, "write on a closed writer");
  if (channels_.count(m.channel_id) == 0)
    return Status(StatusCode::kInvalidArgument, "message on unknown channel " + std::to_string(m.channel_id));
  if (!any_message_ || m.log_time < stats_.message_start_time) stats_.message_start_time = m.log_time;
  if (!any_message_ || m.log_time > stats_.message_end_time) stats_.message_end_time = m.log_time;
  any_message_ = true;
  stats_.message_count++;
  stats_.channel_message_counts[m.channel_id]++;
  if (!options_.chunked) {
    scratch_.clear();
    RecordBuilder(&scratch_).message(m);
    return writeTopLevel(scratch_);
  }
  if (!chunk_has_message_ || m.log_time < chunk_start_) chunk_start_ = m.log_time;
  if (!chunk_has_message_ || m.log_time > chunk_end_) chunk_end_ = m.log_time;
  chunk_has_message_ = true;
  if (options_.message_indexes) {
    MessageIndex& mi = chunk_message_indexes_[m.channel_id];
    mi.channel_id = m.channel_id;
    mi.records.push_back(MessageIndexEntry{m.log_time, chunk_records_.size()});
  }
  RecordBuilder(&chunk_records_).message(m);
  if (chunk_records_.size() >= options_.chunk_size) return flushChunk();
  return Status::ok();
}

Status Writer::flushChunk() {
  if (chunk_records_.empty()) return Status::ok();
  Chunk ch;
  ch.message_start_time = chunk_start_;
  ch.message_end_time = chunk_end_;
  ch.uncompressed_size = chunk_records_.size();
  ch.uncompressed_crc = options_.crcs ? crc32(0, chunk_records_.data(), chunk_records_.size()) : 0;
  ch.compression = options_.compression;
  const uint8_t* records = chunk_records_.data();
  uint64_t records_size = chunk_records_.size();
  if (!options_.compression.empty()) {
    Status s = compressor_.compress(options_.compression, options_.compression_level, chunk_records_.data(),
                                    chunk_records_.size(), &compressed_);
    if (!s) return s;
    records = compressed_.data();
    records_size = compressed_.size();
  }
  ch.records = records;
  ch.records_size = records_size;

  ChunkIndex ci;
  ci.message_start_time = ch.message_start_time;
  ci.message_end_time = ch.message_end_time;
  ci.chunk_start_offset = sink_->position();
  ci.compression = ch.compression;
  ci.compressed_size = records_size;
  ci.uncompressed_size = ch.uncompressed_size;

  scratch_.clear();
  RecordBuilder(&scratch_).chunk(ch);
  ci.chunk_length = scratch_.size();
  Status s = writeTopLevel(scratch_);
  if (!s) return s;
  if (options_.message_indexes) {
    scratch_.clear();
    RecordBuilder b(&scratch_);
    uint64_t at = sink_->position();
    for (const auto& kv : chunk_message_indexes_) {
      const size_t before = scratch_.size();
      b.messageIndex(kv.second);
      ci.message_index_offsets[kv.first] = at;
      at += scratch_.size() - before;
    }
    ci.message_index_length = scratch_.size();
    s = writeTopLevel(scratch_);
    if (!s) return s;
  }
  chunk_indexes_.push_back(ci);
  stats_.chunk_count++;
  chunk_records_.clear();
  chunk_message_indexes_.clear();
  chunk_has_message_ = false;
  return Status::ok();
}

Status Writer::writeAttachment(const Attachment& a) {
  if (!open_) return Status(StatusCode::kInvalidArgument, "writeAttachment on a closed writer");
  Attachment copy = a;
  scratch_.clear();
  RecordBuilder(&scratch_).attachment(copy);
  if (options_.crcs) {
    // CRC over the content up to (not including) the crc field.
    const uint32_t crc = crc32(0, scratch_.data() + kRecordPrefix, scratch_.size() - kRecordPrefix - 4);
    std::memcpy(scratch_.data() + scratch_.size() - 4, &crc, 4);
  }
  AttachmentIndex ai;
  ai.offset = sink_->position();
  ai.length = scratch_.size();
  ai.log_time = a.log_time;
  ai.create_time = a.create_time;
  ai.data_size = a.data.size();
  ai.name = a.name;
  ai.media_type = a.media_type;
  attachment_indexes_.push_back(ai);
  stats_.attachment_count++;
  return writeTopLevel(scratch_);
}

Status Writer::writeMetadata(const Metadata& m) {
  if (!open_) return Status(StatusCode::kInvalidArgument, "writeMetadata on a closed writer");
  scratch_.clear();
  RecordBuilder(&scratch_).metadata(m);
  metadata_indexes_.push_back(MetadataIndex{sink_->position(), scratch_.size(), m.name});
  stats_.metadata_count++;
  return writeTopLevel(scratch_);
}

Status Writer::close() {
  if (!open_) return Status(StatusCode::kInvalidArgument, "close on a closed writer");
  Status s = flushChunk();
  if (!s) return s;
  std::vector<uint8_t> bytes;
  RecordBuilder(&bytes).dataEnd(DataEnd{options_.crcs ? data_crc_ : 0});
  s = sink_->write(bytes.data(), bytes.size());
  if (!s) return s;

  // Summary section: groups of one opcode each, so that SummaryOffset records can point at them.
  const uint64_t summary_start = sink_->position();
  std::vector<uint8_t> summary;
  RecordBuilder b(&summary);
  std::vector<SummaryOffset> offsets;
  auto group = [&](Opcode op, const std::function<void()>& emit) {
    const size_t before = summary.size();
    emit();
    if (summary.size() > before)
      offsets.push_back(SummaryOffset{static_cast<uint8_t>(op), summary_start + before, summary.size() - before});
  };
  if (options_.repeat_schemas_and_channels) {
    group(Opcode::kSchema, [&] {
      for (const auto& kv : schemas_) b.schema(kv.second);
    });
    group(Opcode::kChannel, [&] {
      for (const auto& kv : channels_) b.channel(kv.second);
    });
  }
  if (options_.statistics) {
    stats_.schema_count = static_cast<uint16_t>(schemas_.size());
    stats_.channel_count = static_cast<uint32_t>(channels_.size());
    group(Opcode::kStatistics, [&] { b.statistics(stats_); });
  }
  if (options_.chunk_indexes && options_.chunked) {
    group(Opcode::kChunkIndex, [&] {
      for (const auto& ci : chunk_indexes_) b.chunkIndex(ci);
    });
  }
  if (options_.attachment_indexes) {
    group(Opcode::kAttachmentIndex, [&] {
      for (const auto& ai : attachment_indexes_) b.attachmentIndex(ai);
    });
  }
  if (options_.metadata_indexes) {
    group(Opcode::kMetadataIndex, [&] {
      for (const auto& mi : metadata_indexes_) b.metadataIndex(mi);
    });
  }
  const uint64_t summary_offset_start = summary_start + summary.size();
  if (options_.summary_offsets)
    for (const auto& so : offsets) b.summaryOffset(so);
  const bool has_summary = !summary.empty();
  Footer footer;
  footer.summary_start = has_summary ? summary_start : 0;
  footer.summary_offset_start = (options_.summary_offsets && !offsets.empty()) ? summary_offset_start : 0;
  // Footer CRC covers the summary section, the summary offsets and the footer's own fields up to summary_crc.
  std::vector<uint8_t> footer_bytes;
  RecordBuilder(&footer_bytes).footer(footer);
  if (options_.crcs && has_summary) {
    uint32_t crc = crc32(0, summary.data(), summary.size());
    crc = crc32(crc, footer_bytes.data(), footer_bytes.size() - 4);
    std::memcpy(footer_bytes.data() + footer_bytes.size() - 4, &crc, 4);
  }
  summary.insert(summary.end(), footer_bytes.begin(), footer_bytes.end());
  summary.insert(summary.end(), kMagic, kMagic + sizeof(kMagic));
  s = sink_->write(summary.data(), summary.size());
  if (!s) return s;
  open_ = false;
  return sink_->finish();
}

}  // namespace mcap
}  // namespace uni_nav
