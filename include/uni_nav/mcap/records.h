// MCAP records (https://mcap.dev/spec), as plain structs. ROS-free.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace uni_nav {
namespace mcap {

constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum class Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

/// "Header", "Chunk", ... or "opcode 0x42" for unknown / private ones.
std::string opcodeName(uint8_t opcode);

using Timestamp = uint64_t;  ///< nanoseconds, the recording's clock
using KeyValueMap = std::map<std::string, std::string>;
using ByteArray = std::vector<uint8_t>;

struct Header {
  std::string profile;
  std::string library;
};

struct Footer {
  uint64_t summary_start = 0;         ///< 0: no summary section
  uint64_t summary_offset_start = 0;  ///< 0: no summary offset section
  uint32_t summary_crc = 0;           ///< 0: not computed
};

struct Schema {
  uint16_t id = 0;  ///< 0 is invalid
  std::string name;
  std::string encoding;  ///< "protobuf", "jsonschema", "ros1msg", ... ("" = none)
  ByteArray data;
};

struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;  ///< 0: no schema
  std::string topic;
  std::string message_encoding;  ///< "protobuf", "json", "ros1", ...
  KeyValueMap metadata;
};

/// A message. `data` points into a buffer owned by whoever produced the Message (a chunk being read, or the caller
/// when writing); copy it to keep it beyond the callback.
struct Message {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  Timestamp log_time = 0;
  Timestamp publish_time = 0;
  const uint8_t* data = nullptr;
  uint64_t data_size = 0;
};

struct Chunk {
  Timestamp message_start_time = 0;
  Timestamp message_end_time = 0;
  uint64_t uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;  ///< 0: not computed
  std::string compression;        ///< "", "zstd", "lz4"
  const uint8_t* records = nullptr;  ///< compressed records (points into the source buffer)
  uint64_t records_size = 0;
};

struct MessageIndexEntry {
  Timestamp log_time = 0;
  uint64_t offset = 0;  ///< into the uncompressed chunk records
};

struct MessageIndex {
  uint16_t channel_id = 0;
  std::vector<MessageIndexEntry> records;
};

struct ChunkIndex {
  Timestamp message_start_time = 0;
  Timestamp message_end_time = 0;
  uint64_t chunk_start_offset = 0;
  uint64_t chunk_length = 0;
  std::map<uint16_t, uint64_t> message_index_offsets;
  uint64_t message_index_length = 0;
  std::string compression;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};

struct Attachment {
  Timestamp log_time = 0;
  Timestamp create_time = 0;
  std::string name;
  std::string media_type;
  ByteArray data;
  uint32_t crc = 0;  ///< 0: not computed
};

struct AttachmentIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  Timestamp log_time = 0;
  Timestamp create_time = 0;
  uint64_t data_size = 0;
  std::string name;
  std::string media_type;
};

struct Statistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  Timestamp message_start_time = 0;
  Timestamp message_end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

struct Metadata {
  std::string name;
  KeyValueMap metadata;
};

struct MetadataIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  std::string name;
};

struct SummaryOffset {
  uint8_t group_opcode = 0;
  uint64_t group_start = 0;
  uint64_t group_length = 0;
};

struct DataEnd {
  uint32_t data_section_crc = 0;  ///< 0: not computed
};

}  // namespace mcap
}  // namespace uni_nav
