#include "uni_nav/mcap/wire.h"

#include <cstring>

namespace uni_nav {
namespace mcap {

// ---------------------------------------------------------------------------------------------------------------
// Cursor

bool Cursor::u8(uint8_t* v) {
  if (remaining() < 1) return false;
  *v = p_[pos_++];
  return true;
}

// The wire format is little-endian, as are the hosts this builds for (x86_64, aarch64).
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "uni_nav::mcap assumes a little-endian host");

bool Cursor::u16(uint16_t* v) {
  if (remaining() < 2) return false;
  std::memcpy(v, p_ + pos_, 2);
  pos_ += 2;
  return true;
}
bool Cursor::u32(uint32_t* v) {
  if (remaining() < 4) return false;
  std::memcpy(v, p_ + pos_, 4);
  pos_ += 4;
  return true;
}
bool Cursor::u64(uint64_t* v) {
  if (remaining() < 8) return false;
  std::memcpy(v, p_ + pos_, 8);
  pos_ += 8;
  return true;
}

bool Cursor::string(std::string* s) {
  uint32_t n;
  if (!u32(&n) || remaining() < n) return false;
  s->assign(reinterpret_cast<const char*>(p_ + pos_), n);
  pos_ += n;
  return true;
}

bool Cursor::bytes32(ByteArray* b) {
  uint32_t n;
  if (!u32(&n) || remaining() < n) return false;
  b->assign(p_ + pos_, p_ + pos_ + n);
  pos_ += n;
  return true;
}

bool Cursor::bytes64(const uint8_t** p, uint64_t* n) {
  if (!u64(n) || remaining() < *n) return false;
  *p = p_ + pos_;
  pos_ += *n;
  return true;
}

bool Cursor::stringMap(KeyValueMap* m) {
  uint32_t len;
  if (!u32(&len) || remaining() < len) return false;
  Cursor inner(p_ + pos_, len);
  while (inner.remaining() > 0) {
    std::string k, v;
    if (!inner.string(&k) || !inner.string(&v)) return false;
    (*m)[k] = v;
  }
  pos_ += len;
  return true;
}

bool Cursor::u16u64Map(std::map<uint16_t, uint64_t>* m) {
  uint32_t len;
  if (!u32(&len) || remaining() < len || len % 10 != 0) return false;
  Cursor inner(p_ + pos_, len);
  while (inner.remaining() > 0) {
    uint16_t k;
    uint64_t v;
    if (!inner.u16(&k) || !inner.u64(&v)) return false;
    (*m)[k] = v;
  }
  pos_ += len;
  return true;
}

bool Cursor::skip(uint64_t n) {
  if (remaining() < n) return false;
  pos_ += n;
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// Parsers

namespace {
Status bad(const char* record, const char* field) {
  return Status(StatusCode::kInvalidRecord, std::string(record) + ": field '" + field + "' runs past the record");
}
}  // namespace

#define NEED(expr, rec, field) \
  if (!(expr)) return bad(rec, field)

Status parseHeader(const uint8_t* c, uint64_t n, Header* o) {
  Cursor r(c, n);
  NEED(r.string(&o->profile), "Header", "profile");
  NEED(r.string(&o->library), "Header", "library");
  return Status::ok();
}

Status parseFooter(const uint8_t* c, uint64_t n, Footer* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->summary_start), "Footer", "summary_start");
  NEED(r.u64(&o->summary_offset_start), "Footer", "summary_offset_start");
  NEED(r.u32(&o->summary_crc), "Footer", "summary_crc");
  return Status::ok();
}

Status parseSchema(const uint8_t* c, uint64_t n, Schema* o) {
  Cursor r(c, n);
  NEED(r.u16(&o->id), "Schema", "id");
  NEED(r.string(&o->name), "Schema", "name");
  NEED(r.string(&o->encoding), "Schema", "encoding");
  NEED(r.bytes32(&o->data), "Schema", "data");
  if (o->id == 0) return Status(StatusCode::kInvalidRecord, "Schema: id 0 is invalid");
  return Status::ok();
}

Status parseChannel(const uint8_t* c, uint64_t n, Channel* o) {
  Cursor r(c, n);
  NEED(r.u16(&o->id), "Channel", "id");
  NEED(r.u16(&o->schema_id), "Channel", "schema_id");
  NEED(r.string(&o->topic), "Channel", "topic");
  NEED(r.string(&o->message_encoding), "Channel", "message_encoding");
  NEED(r.stringMap(&o->metadata), "Channel", "metadata");
  return Status::ok();
}

Status parseMessage(const uint8_t* c, uint64_t n, Message* o) {
  Cursor r(c, n);
  NEED(r.u16(&o->channel_id), "Message", "channel_id");
  NEED(r.u32(&o->sequence), "Message", "sequence");
  NEED(r.u64(&o->log_time), "Message", "log_time");
  NEED(r.u64(&o->publish_time), "Message", "publish_time");
  o->data = r.here();
  o->data_size = r.remaining();
  return Status::ok();
}

Status parseChunk(const uint8_t* c, uint64_t n, Chunk* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->message_start_time), "Chunk", "message_start_time");
  NEED(r.u64(&o->message_end_time), "Chunk", "message_end_time");
  NEED(r.u64(&o->uncompressed_size), "Chunk", "uncompressed_size");
  NEED(r.u32(&o->uncompressed_crc), "Chunk", "uncompressed_crc");
  NEED(r.string(&o->compression), "Chunk", "compression");
  NEED(r.bytes64(&o->records, &o->records_size), "Chunk", "records");
  return Status::ok();
}

Status parseMessageIndex(const uint8_t* c, uint64_t n, MessageIndex* o) {
  Cursor r(c, n);
  NEED(r.u16(&o->channel_id), "MessageIndex", "channel_id");
  uint32_t len;
  NEED(r.u32(&len) && r.remaining() >= len && len % 16 == 0, "MessageIndex", "records");
  o->records.resize(len / 16);
  for (auto& e : o->records) {
    r.u64(&e.log_time);
    r.u64(&e.offset);
  }
  return Status::ok();
}

Status parseChunkIndex(const uint8_t* c, uint64_t n, ChunkIndex* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->message_start_time), "ChunkIndex", "message_start_time");
  NEED(r.u64(&o->message_end_time), "ChunkIndex", "message_end_time");
  NEED(r.u64(&o->chunk_start_offset), "ChunkIndex", "chunk_start_offset");
  NEED(r.u64(&o->chunk_length), "ChunkIndex", "chunk_length");
  NEED(r.u16u64Map(&o->message_index_offsets), "ChunkIndex", "message_index_offsets");
  NEED(r.u64(&o->message_index_length), "ChunkIndex", "message_index_length");
  NEED(r.string(&o->compression), "ChunkIndex", "compression");
  NEED(r.u64(&o->compressed_size), "ChunkIndex", "compressed_size");
  NEED(r.u64(&o->uncompressed_size), "ChunkIndex", "uncompressed_size");
  return Status::ok();
}

Status parseAttachment(const uint8_t* c, uint64_t n, Attachment* o, uint64_t* crc_offset) {
  Cursor r(c, n);
  NEED(r.u64(&o->log_time), "Attachment", "log_time");
  NEED(r.u64(&o->create_time), "Attachment", "create_time");
  NEED(r.string(&o->name), "Attachment", "name");
  NEED(r.string(&o->media_type), "Attachment", "media_type");
  const uint8_t* p;
  uint64_t len;
  NEED(r.bytes64(&p, &len), "Attachment", "data");
  o->data.assign(p, p + len);
  if (crc_offset) *crc_offset = r.position();
  NEED(r.u32(&o->crc), "Attachment", "crc");
  return Status::ok();
}

Status parseAttachmentIndex(const uint8_t* c, uint64_t n, AttachmentIndex* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->offset), "AttachmentIndex", "offset");
  NEED(r.u64(&o->length), "AttachmentIndex", "length");
  NEED(r.u64(&o->log_time), "AttachmentIndex", "log_time");
  NEED(r.u64(&o->create_time), "AttachmentIndex", "create_time");
  NEED(r.u64(&o->data_size), "AttachmentIndex", "data_size");
  NEED(r.string(&o->name), "AttachmentIndex", "name");
  NEED(r.string(&o->media_type), "AttachmentIndex", "media_type");
  return Status::ok();
}

Status parseStatistics(const uint8_t* c, uint64_t n, Statistics* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->message_count), "Statistics", "message_count");
  NEED(r.u16(&o->schema_count), "Statistics", "schema_count");
  NEED(r.u32(&o->channel_count), "Statistics", "channel_count");
  NEED(r.u32(&o->attachment_count), "Statistics", "attachment_count");
  NEED(r.u32(&o->metadata_count), "Statistics", "metadata_count");
  NEED(r.u32(&o->chunk_count), "Statistics", "chunk_count");
  NEED(r.u64(&o->message_start_time), "Statistics", "message_start_time");
  NEED(r.u64(&o->message_end_time), "Statistics", "message_end_time");
  NEED(r.u16u64Map(&o->channel_message_counts), "Statistics", "channel_message_counts");
  return Status::ok();
}

Status parseMetadata(const uint8_t* c, uint64_t n, Metadata* o) {
  Cursor r(c, n);
  NEED(r.string(&o->name), "Metadata", "name");
  NEED(r.stringMap(&o->metadata), "Metadata", "metadata");
  return Status::ok();
}

Status parseMetadataIndex(const uint8_t* c, uint64_t n, MetadataIndex* o) {
  Cursor r(c, n);
  NEED(r.u64(&o->offset), "MetadataIndex", "offset");
  NEED(r.u64(&o->length), "MetadataIndex", "length");
  NEED(r.string(&o->name), "MetadataIndex", "name");
  return Status::ok();
}

Status parseSummaryOffset(const uint8_t* c, uint64_t n, SummaryOffset* o) {
  Cursor r(c, n);
  NEED(r.u8(&o->group_opcode), "SummaryOffset", "group_opcode");
  NEED(r.u64(&o->group_start), "SummaryOffset", "group_start");
  NEED(r.u64(&o->group_length), "SummaryOffset", "group_length");
  return Status::ok();
}

Status parseDataEnd(const uint8_t* c, uint64_t n, DataEnd* o) {
  Cursor r(c, n);
  NEED(r.u32(&o->data_section_crc), "DataEnd", "data_section_crc");
  return Status::ok();
}

#undef NEED

// ---------------------------------------------------------------------------------------------------------------
// RecordBuilder

void RecordBuilder::u8(uint8_t v) { out_->push_back(v); }
void RecordBuilder::u16(uint16_t v) {
  const size_t at = out_->size();
  out_->resize(at + 2);
  std::memcpy(out_->data() + at, &v, 2);
}
void RecordBuilder::u32(uint32_t v) {
  const size_t at = out_->size();
  out_->resize(at + 4);
  std::memcpy(out_->data() + at, &v, 4);
}
void RecordBuilder::u64(uint64_t v) {
  const size_t at = out_->size();
  out_->resize(at + 8);
  std::memcpy(out_->data() + at, &v, 8);
}
void RecordBuilder::string(const std::string& s) {
  u32(static_cast<uint32_t>(s.size()));
  out_->insert(out_->end(), s.begin(), s.end());
}
void RecordBuilder::bytes(const uint8_t* p, size_t n) {
  if (n) out_->insert(out_->end(), p, p + n);
}
void RecordBuilder::stringMap(const KeyValueMap& m) {
  size_t len = 0;
  for (const auto& kv : m) len += 8 + kv.first.size() + kv.second.size();
  u32(static_cast<uint32_t>(len));
  for (const auto& kv : m) {
    string(kv.first);
    string(kv.second);
  }
}

size_t RecordBuilder::begin(uint8_t opcode) {
  out_->push_back(opcode);
  const size_t at = out_->size();
  u64(0);
  return at;
}

void RecordBuilder::end(size_t at) {
  const uint64_t len = out_->size() - at - 8;
  std::memcpy(out_->data() + at, &len, 8);
}

void RecordBuilder::header(const Header& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kHeader));
  string(r.profile);
  string(r.library);
  end(at);
}

void RecordBuilder::footer(const Footer& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kFooter));
  u64(r.summary_start);
  u64(r.summary_offset_start);
  u32(r.summary_crc);
  end(at);
}

void RecordBuilder::schema(const Schema& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kSchema));
  u16(r.id);
  string(r.name);
  string(r.encoding);
  u32(static_cast<uint32_t>(r.data.size()));
  bytes(r.data.data(), r.data.size());
  end(at);
}

void RecordBuilder::channel(const Channel& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kChannel));
  u16(r.id);
  u16(r.schema_id);
  string(r.topic);
  string(r.message_encoding);
  stringMap(r.metadata);
  end(at);
}

void RecordBuilder::message(const Message& r) {
  out_->push_back(static_cast<uint8_t>(Opcode::kMessage));
  u64(2 + 4 + 8 + 8 + r.data_size);
  u16(r.channel_id);
  u32(r.sequence);
  u64(r.log_time);
  u64(r.publish_time);
  bytes(r.data, r.data_size);
}

void RecordBuilder::chunk(const Chunk& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kChunk));
  u64(r.message_start_time);
  u64(r.message_end_time);
  u64(r.uncompressed_size);
  u32(r.uncompressed_crc);
  string(r.compression);
  u64(r.records_size);
  bytes(r.records, r.records_size);
  end(at);
}

void RecordBuilder::messageIndex(const MessageIndex& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kMessageIndex));
  u16(r.channel_id);
  u32(static_cast<uint32_t>(r.records.size() * 16));
  for (const auto& e : r.records) {
    u64(e.log_time);
    u64(e.offset);
  }
  end(at);
}

void RecordBuilder::chunkIndex(const ChunkIndex& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kChunkIndex));
  u64(r.message_start_time);
  u64(r.message_end_time);
  u64(r.chunk_start_offset);
  u64(r.chunk_length);
  u32(static_cast<uint32_t>(r.message_index_offsets.size() * 10));
  for (const auto& kv : r.message_index_offsets) {
    u16(kv.first);
    u64(kv.second);
  }
  u64(r.message_index_length);
  string(r.compression);
  u64(r.compressed_size);
  u64(r.uncompressed_size);
  end(at);
}

void RecordBuilder::attachment(const Attachment& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kAttachment));
  u64(r.log_time);
  u64(r.create_time);
  string(r.name);
  string(r.media_type);
  u64(r.data.size());
  bytes(r.data.data(), r.data.size());
  u32(r.crc);
  end(at);
}

void RecordBuilder::attachmentIndex(const AttachmentIndex& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kAttachmentIndex));
  u64(r.offset);
  u64(r.length);
  u64(r.log_time);
  u64(r.create_time);
  u64(r.data_size);
  string(r.name);
  string(r.media_type);
  end(at);
}

void RecordBuilder::statistics(const Statistics& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kStatistics));
  u64(r.message_count);
  u16(r.schema_count);
  u32(r.channel_count);
  u32(r.attachment_count);
  u32(r.metadata_count);
  u32(r.chunk_count);
  u64(r.message_start_time);
  u64(r.message_end_time);
  u32(static_cast<uint32_t>(r.channel_message_counts.size() * 10));
  for (const auto& kv : r.channel_message_counts) {
    u16(kv.first);
    u64(kv.second);
  }
  end(at);
}

void RecordBuilder::metadata(const Metadata& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kMetadata));
  string(r.name);
  stringMap(r.metadata);
  end(at);
}

void RecordBuilder::metadataIndex(const MetadataIndex& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kMetadataIndex));
  u64(r.offset);
  u64(r.length);
  string(r.name);
  end(at);
}

void RecordBuilder::summaryOffset(const SummaryOffset& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kSummaryOffset));
  u8(r.group_opcode);
  u64(r.group_start);
  u64(r.group_length);
  end(at);
}

void RecordBuilder::dataEnd(const DataEnd& r) {
  const size_t at = begin(static_cast<uint8_t>(Opcode::kDataEnd));
  u32(r.data_section_crc);
  end(at);
}

/// Strict UTF-8: no overlong forms, surrogates or code points above U+10FFFF.
bool validUtf8(const uint8_t* s, size_t n) {
  size_t i = 0;
  while (i < n) {
    const uint8_t c = s[i];
    size_t len = 0;
    uint32_t cp = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      len = 2;
      cp = c & 0x1F;
    } else if ((c & 0xF0) == 0xE0) {
      len = 3;
      cp = c & 0x0F;
    } else if ((c & 0xF8) == 0xF0) {
      len = 4;
      cp = c & 0x07;
    } else {
      return false;
    }
    if (i + len > n) return false;
    for (size_t k = 1; k < len; ++k) {
      if ((s[i + k] & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (s[i + k] & 0x3F);
    }
    if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    i += len;
  }
  return true;
}

}  // namespace mcap
}  // namespace uni_nav
