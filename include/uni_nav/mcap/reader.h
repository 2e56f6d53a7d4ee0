// Reading MCAP files: a streaming reader (every record in file order, chunks decompressed, CRCs verified, damaged
// and truncated files read up to the last complete record) and an indexed reader (summary, statistics, indexes;
// messages of chosen topics in a time range in log-time order across overlapping chunks, decompressing only the
// chunks needed). ROS-free.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

/// Where a record lies. For records inside a chunk, `offset` is the chunk's file offset and `offset_in_chunk` the
/// record's position in the uncompressed chunk records.
struct RecordInfo {
  uint8_t opcode = 0;
  uint64_t offset = 0;
  const uint8_t* content = nullptr;
  uint64_t length = 0;
  bool in_chunk = false;
  uint64_t offset_in_chunk = 0;
  bool in_summary = false;  ///< after DataEnd (or after the first summary-only record)
};

struct StreamOptions {
  bool verify_crcs = true;               ///< chunk and attachment CRCs (a mismatch is reported as a problem)
  bool verify_data_section_crc = false;  ///< DataEnd's CRC over the whole data section (one more pass over it)
  bool keep_bad_chunks = false;          ///< after a chunk CRC mismatch: false skips its records, true keeps them
  bool decompress_chunks = true;         ///< false: chunks are reported, their records are not read
  /// Chunks declaring more uncompressed bytes than this are not decompressed (a problem is reported): a length field
  /// that lies never makes the reader allocate without bound.
  uint64_t max_chunk_uncompressed_size = uint64_t{1} << 31;
};

/// Receives what readStream() finds. Override what you need; everything defaults to nothing.
class StreamVisitor {
 public:
  virtual ~StreamVisitor() = default;
  virtual void onRecord(const RecordInfo&) {}  ///< every record, top-level and inside chunks, known or not
  virtual void onHeader(const Header&) {}
  virtual void onSchema(const Schema&, const RecordInfo&) {}
  virtual void onChannel(const Channel&, const RecordInfo&) {}
  virtual void onMessage(const Message&, const RecordInfo&) {}
  virtual void onChunk(const Chunk&, const RecordInfo&) {}  ///< before its records
  /// After the chunk's records; `records_read` is false when they were skipped (decompression/CRC failure).
  virtual void onChunkEnd(const Chunk&, const RecordInfo&, bool /*records_read*/) {}
  virtual void onMessageIndex(const MessageIndex&, const RecordInfo&) {}
  virtual void onAttachment(const Attachment&, const RecordInfo&) {}
  virtual void onMetadata(const Metadata&, const RecordInfo&) {}
  virtual void onDataEnd(const DataEnd&, const RecordInfo&) {}
  virtual void onFooter(const Footer&, const RecordInfo&) {}
  /// A recoverable problem (bad CRC, undecodable chunk, unparsable record): reading goes on.
  virtual void onProblem(const Status&) {}
};

struct StreamResult {
  /// Ok when the file is complete (Footer and closing magic). Otherwise why reading stopped, with the offset.
  Status status;
  uint64_t end_offset = 0;  ///< first byte not read (the start of the record that could not be read)
  bool has_footer = false;
  uint64_t records = 0;
  uint64_t messages = 0;
  uint64_t chunks = 0;
  uint64_t problems = 0;
};

/// Reads every record in file order. Never throws; never reads outside the source.
StreamResult readStream(const Source& source, StreamVisitor& visitor, const StreamOptions& options = {});

/// Position of a message stored outside chunks.
struct MessageLocation {
  Timestamp log_time = 0;
  uint64_t offset = 0;  ///< file offset of the Message record
  uint16_t channel_id = 0;
};

/// What the reader knows about the file. With a summary section, every group of it (schemas, channels, statistics,
/// chunk / attachment / metadata indexes) is an index, not the truth: a group the summary lacks, or holds only in
/// part, is rebuilt from the data section (see IndexedReader::summary()).
struct Summary {
  Header header;
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  bool has_statistics = false;
  Statistics statistics;
  std::vector<ChunkIndex> chunk_indexes;
  std::vector<AttachmentIndex> attachment_indexes;
  std::vector<MetadataIndex> metadata_indexes;
  std::vector<MessageLocation> unchunked_messages;  ///< messages outside chunks (found by a scan)
  bool has_summary_section = false;  ///< false: everything above was rebuilt by scanning the file
  Status scan_status;                ///< when scanned: why the scan stopped (ok = complete file)
  /// Problems met while opening and completing the summary (a summary group that disagrees with the data section,
  /// a damaged chunk met while rebuilding).
  std::vector<Status> problems;
  /// Opcodes of the records in the file's summary section (Schema, Channel, Statistics, ChunkIndex, ...).
  std::set<uint8_t> summary_opcodes;
  /// The groups that were rebuilt from the data section because the summary lacks them or holds them only in part:
  /// "schemas", "channels", "statistics", "chunk indexes", "attachment indexes", "metadata indexes".
  std::vector<std::string> rebuilt;
};

struct ReadMessageOptions {
  std::set<std::string> topics;  ///< empty: all
  Timestamp start = 0;           ///< inclusive
  Timestamp end = std::numeric_limits<Timestamp>::max();  ///< exclusive (max: no end)
  bool verify_crcs = true;
  /// Decompress and CRC-check the next chunks on worker threads (one per core, at most 4) while this thread parses
  /// and delivers the current one (machines with more than one core). Costs one chunk of memory per worker.
  bool read_ahead = true;
};

class IndexedReader {
 public:
  IndexedReader();
  ~IndexedReader();
  /// Reads the header, footer and summary. Files without a summary, with a damaged one, or truncated are scanned
  /// forward instead (every complete record counts). Fails only when the file is not MCAP at all.
  Status open(const Source& source, const StreamOptions& scan_options = {});
  /// The summary, complete. On the first call, the top-level records outside the indexed chunks are walked (cheap:
  /// headers only, the indexed chunks are jumped over): chunks missing from the chunk index, messages outside
  /// chunks, attachments and metadata missing from their indexes (or indexes that point elsewhere) are found.
  /// When schemas, channels or statistics are absent from the summary (or disagree with its statistics), one pass
  /// over the data section, chunks included, rebuilds them. Each happens once per open(). A file with a complete
  /// summary costs only the walk. Messages counted on a channel without a Channel record anywhere are reported in
  /// `problems` (kMissingRecord). Not thread-safe (neither is the rest of the reader).
  const Summary& summary() const;

  /// Return false from the callback to stop early.
  using MessageCallback = std::function<bool(const Message&, const Channel&, const Schema*)>;
  /// Messages in log-time order (ties: file order). Decompresses only chunks that overlap the range and hold a
  /// wanted channel; memory is bounded by the chunks overlapping one another in time (one chunk for files whose
  /// chunks do not overlap), plus one chunk read ahead per worker (see read_ahead). Damaged chunks are skipped and
  /// reported through `on_problem`. The callback runs on the calling thread.
  /// Chunks and messages the summary does not index are read too (the walk of summary()). A message whose channel
  /// is not in the summary gets its Channel (and Schema) record from the data section: from the chunks being read,
  /// else from one pass over the data section. A message whose channel has no Channel record anywhere in the file
  /// cannot be delivered: it is reported through `on_problem` (one problem per channel, with the count) and the
  /// call returns kMissingRecord after delivering every other message. A channel whose schema is not in the file
  /// is reported once; its messages are delivered with a null schema.
  Status readMessages(const ReadMessageOptions& options, const MessageCallback& callback,
                      const std::function<void(const Status&)>& on_problem = {});

  Status readAttachment(const AttachmentIndex& index, Attachment* out) const;
  Status readMetadata(const MetadataIndex& index, Metadata* out) const;

  /// Largest total of decompressed chunk bytes held at once by the last readMessages() call.
  uint64_t peakChunkBytes() const { return peak_chunk_bytes_; }

 private:
  enum Group { kSchemas, kChannels, kStatistics, kChunkIndexes, kAttachmentIndexes, kMetadataIndexes, kGroups };
  Status readSummarySection(uint64_t summary_start, uint64_t summary_end);
  void judgeSummary();      // which groups the summary holds completely
  void scan(const StreamOptions& options);
  void walk() const;        // top-level records outside the indexed chunks (once)
  bool walkOnce(bool jump) const;
  void rebuildFromData() const;  // schemas, channels, statistics from the whole data section (once)

  const Source* source_ = nullptr;
  mutable Summary summary_;
  mutable bool known_[kGroups] = {};  ///< the group is complete (read from the summary, or rebuilt)
  mutable bool walked_ = false, rebuilt_ = false, completed_ = false;
  uint64_t data_end_ = 0;  ///< where the data section ends (the summary's start)
  StreamOptions scan_options_;
  uint64_t peak_chunk_bytes_ = 0;
  uint64_t max_chunk_size_ = uint64_t{1} << 31;
};

/// Verifies the content of one chunk (decompression + CRC) and calls `record` for each record inside it.
/// `buffer` is reused between calls. Returns the first problem; records before a truncation are still delivered.
Status forEachChunkRecord(const Chunk& chunk, uint64_t chunk_offset, bool verify_crc, uint64_t max_size,
                          std::vector<uint8_t>* buffer, const std::function<void(const RecordInfo&)>& record);

}  // namespace mcap
}  // namespace uni_nav
