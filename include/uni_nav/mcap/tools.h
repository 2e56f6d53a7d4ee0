// File-level operations behind the `uni_mcap` command: validation and rewriting (recovery, recompression), and the
// command-line values of the MCAP tools (uni_mcap, mcap_to_bag).
#pragma once

#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/writer.h"

namespace uni_nav {
namespace mcap {

struct ValidationReport {
  enum class Verdict { kOk, kDamaged, kUnreadable };
  Verdict verdict = Verdict::kOk;
  std::vector<Status> problems;  ///< every problem found, in file order
  StreamResult stream;
  uint64_t messages = 0;
  uint64_t chunks = 0;
  uint64_t crcs_checked = 0;
};

/// Checks every CRC (chunks, attachments, data section, summary), every index against the content (MessageIndex vs
/// the chunk's messages, ChunkIndex / AttachmentIndex / MetadataIndex vs the records they point at, SummaryOffset
/// groups) and the statistics against the counts. Unreadable: not MCAP, or no Header.
ValidationReport validate(const Source& source);

struct RewriteReport {
  uint64_t messages_kept = 0;
  uint64_t messages_lost = 0;    ///< known to be lost (counted from the damaged file's own indexes)
  bool lost_count_exact = true;  ///< false: data after `stopped_at` could not be counted
  uint64_t schemas = 0, channels = 0, attachments = 0, metadata = 0;
  uint64_t bytes_not_read = 0;   ///< from `stopped_at` to the end of the file
  Status stop;                   ///< why reading stopped (ok: complete file)
  uint64_t stopped_at = 0;
  std::vector<Status> problems;
};

/// Reads `source` forward, keeping every complete record, and writes a new, fully indexed file to `out_path`
/// (through `<out_path>.partial`). Used by `recover` (damaged input) and `compress` (other chunk compression/size).
Status rewrite(const Source& source, const std::string& out_path, const WriterOptions& options,
               RewriteReport* report, const std::function<void(uint64_t done, uint64_t total)>& progress = {});

/// Writes a copy of `source` whose summary lacks the record groups with the given opcodes (ChunkIndex, Channel,
/// Statistics, ...): what a writer that closes a file with a partial summary leaves. The data section is copied byte
/// for byte, the other summary records in their order; Summary Offset records are written for the groups kept (none
/// when `drop` holds kSummaryOffset); without any summary record left, summary_start is 0. For tests and benchmarks.
/// Fails (kInvalidRecord) when `source` has no intact footer and summary.
Status writeWithPartialSummary(const Source& source, const std::set<uint8_t>& drop, Sink* out);

/// A time on the recording's clock as the tools take it: "12.5" (seconds) or "12500000000ns" -> nanoseconds; false
/// for anything else (negative, not finite, junk).
bool parseTimeArgument(const std::string& text, Timestamp* ns);
/// "A,B,,C" -> {A, B, C} (empty items skipped): the tools' --topics / --exclude.
std::set<std::string> parseTopicList(const std::string& text);

}  // namespace mcap
}  // namespace uni_nav
