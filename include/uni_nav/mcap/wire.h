// Parsing and serialising MCAP record contents (little-endian). Parsers never read past `size`: every length field is
// checked against the bytes that remain, and trailing bytes after the known fields are ignored (records may grow).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

/// Bounds-checked reader over one record's content.
class Cursor {
 public:
  Cursor(const uint8_t* data, uint64_t size) : p_(data), n_(size) {}
  bool u8(uint8_t* v);
  bool u16(uint16_t* v);
  bool u32(uint32_t* v);
  bool u64(uint64_t* v);
  bool string(std::string* s);                     ///< u32 length + bytes
  bool bytes32(ByteArray* b);                      ///< u32 length + bytes
  bool bytes64(const uint8_t** p, uint64_t* n);    ///< u64 length + bytes (no copy)
  bool stringMap(KeyValueMap* m);                  ///< u32 byte length + (string, string)*
  bool u16u64Map(std::map<uint16_t, uint64_t>* m); ///< u32 byte length + (u16, u64)*
  bool skip(uint64_t n);
  uint64_t remaining() const { return n_ - pos_; }
  uint64_t position() const { return pos_; }
  const uint8_t* here() const { return p_ + pos_; }

 private:
  const uint8_t* p_;
  uint64_t n_;
  uint64_t pos_ = 0;
};

// Parsers: `content` is the record's content (after opcode and length). The Status of a failure names the field; the
// caller adds the offset.
Status parseHeader(const uint8_t* content, uint64_t size, Header* out);
Status parseFooter(const uint8_t* content, uint64_t size, Footer* out);
Status parseSchema(const uint8_t* content, uint64_t size, Schema* out);
Status parseChannel(const uint8_t* content, uint64_t size, Channel* out);
Status parseMessage(const uint8_t* content, uint64_t size, Message* out);
Status parseChunk(const uint8_t* content, uint64_t size, Chunk* out);
Status parseMessageIndex(const uint8_t* content, uint64_t size, MessageIndex* out);
Status parseChunkIndex(const uint8_t* content, uint64_t size, ChunkIndex* out);
/// The attachment's data is copied; `crc_offset` (optional) receives the position of the crc field in the content.
Status parseAttachment(const uint8_t* content, uint64_t size, Attachment* out, uint64_t* crc_offset = nullptr);
Status parseAttachmentIndex(const uint8_t* content, uint64_t size, AttachmentIndex* out);
Status parseStatistics(const uint8_t* content, uint64_t size, Statistics* out);
Status parseMetadata(const uint8_t* content, uint64_t size, Metadata* out);
Status parseMetadataIndex(const uint8_t* content, uint64_t size, MetadataIndex* out);
Status parseSummaryOffset(const uint8_t* content, uint64_t size, SummaryOffset* out);
Status parseDataEnd(const uint8_t* content, uint64_t size, DataEnd* out);

/// Whether the bytes are strict UTF-8 (protobuf string fields, JSON / protobuf encoding of strings).
bool validUtf8(const uint8_t* data, size_t size);

/// Appends whole records (opcode, length, content) to a byte buffer.
class RecordBuilder {
 public:
  explicit RecordBuilder(std::vector<uint8_t>* out) : out_(out) {}
  void header(const Header& r);
  void footer(const Footer& r);  ///< summary_crc as given
  void schema(const Schema& r);
  void channel(const Channel& r);
  void message(const Message& r);
  /// A chunk record around already compressed records.
  void chunk(const Chunk& r);
  void messageIndex(const MessageIndex& r);
  void chunkIndex(const ChunkIndex& r);
  void attachment(const Attachment& r);  ///< writes r.crc as given
  void attachmentIndex(const AttachmentIndex& r);
  void statistics(const Statistics& r);
  void metadata(const Metadata& r);
  void metadataIndex(const MetadataIndex& r);
  void summaryOffset(const SummaryOffset& r);
  void dataEnd(const DataEnd& r);

  // Primitive appenders (for hand-built records in tests).
  void u8(uint8_t v);
  void u16(uint16_t v);
  void u32(uint32_t v);
  void u64(uint64_t v);
  void string(const std::string& s);
  void bytes(const uint8_t* p, size_t n);
  void stringMap(const KeyValueMap& m);
  /// Starts a record; returns the position of its length field, to pass to end().
  size_t begin(uint8_t opcode);
  void end(size_t length_position);

 private:
  std::vector<uint8_t>* out_;
};

}  // namespace mcap
}  // namespace uni_nav
