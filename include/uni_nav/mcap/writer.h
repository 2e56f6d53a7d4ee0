// Writing MCAP files: chunked (zstd / lz4 / none) or not, message indexes, chunk indexes, statistics, summary
// offsets, attachments, metadata, CRCs. A file is written under `<path>.partial` and renamed on a clean close().
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/compression.h"
#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

struct WriterOptions {
  std::string profile;                 ///< Header profile ("", "ros1", ...)
  std::string library = "uni_nav mcap";
  bool chunked = true;
  std::string compression = "zstd";    ///< "", "zstd", "lz4"
  int compression_level = 0;           ///< 0: the codec's default (zstd 3, lz4 fast)
  uint64_t chunk_size = 4u << 20;      ///< uncompressed bytes after which a chunk is closed
  bool message_indexes = true;
  bool chunk_indexes = true;
  bool statistics = true;
  bool summary_offsets = true;
  bool repeat_schemas_and_channels = true;  ///< in the summary section
  bool attachment_indexes = true;
  bool metadata_indexes = true;
  bool crcs = true;  ///< chunk, attachment, data section and summary CRCs (false writes 0 = not computed)

  Status validate() const;
};

class Writer {
 public:
  Writer();
  ~Writer();  ///< an unclosed writer leaves `<path>.partial` (readable with recovery), never `path`

  Status open(const std::string& path, const WriterOptions& options);
  /// Writes into any sink (tests). The sink must outlive the writer.
  Status open(Sink* sink, const WriterOptions& options);

  /// Registers a schema; assigns schema.id when it is 0. The record is written before the messages that use it.
  Status addSchema(Schema* schema);
  /// Registers a channel under channel.id (0 is a valid channel id); see unusedChannelId().
  Status addChannel(Channel* channel);
  /// The smallest channel id not registered yet (for callers that do not choose ids).
  uint16_t unusedChannelId() const;
  Status write(const Message& message);
  Status writeAttachment(const Attachment& attachment);  ///< computes the CRC when crcs is on
  Status writeMetadata(const Metadata& metadata);
  /// Closes the last chunk, writes the summary and footer, and renames the file to its final name.
  Status close();

  const Statistics& statistics() const { return stats_; }

 private:
  Status writeTopLevel(const std::vector<uint8_t>& bytes);
  Status flushChunk();

  WriterOptions options_;
  std::unique_ptr<Sink> owned_sink_;
  Sink* sink_ = nullptr;
  bool open_ = false;
  uint32_t data_crc_ = 0;
  Compressor compressor_;
  std::map<uint16_t, Schema> schemas_;
  std::map<uint16_t, Channel> channels_;
  Statistics stats_;
  bool any_message_ = false;
  std::vector<ChunkIndex> chunk_indexes_;
  std::vector<AttachmentIndex> attachment_indexes_;
  std::vector<MetadataIndex> metadata_indexes_;
  // The open chunk.
  std::vector<uint8_t> chunk_records_;
  std::map<uint16_t, MessageIndex> chunk_message_indexes_;
  Timestamp chunk_start_ = 0, chunk_end_ = 0;
  bool chunk_has_message_ = false;
  std::vector<uint8_t> scratch_, compressed_;
};

}  // namespace mcap
}  // namespace uni_nav
