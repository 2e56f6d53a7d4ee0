// Errors as values for the MCAP library: every problem names the file, the byte offset, the record and the reason.
#pragma once

#include <cstdint>
#include <string>

namespace uni_nav {
namespace mcap {

enum class StatusCode {
  kOk = 0,
  kIoError,           ///< cannot open / read / write
  kNotMcap,           ///< bad magic
  kTruncated,         ///< the file ends inside a record (or before the footer)
  kInvalidRecord,     ///< a record's content does not parse (length fields that lie, bad ids)
  kCrcMismatch,       ///< a CRC does not match the content
  kDecompressFailed,  ///< a chunk does not decompress to its declared size
  kUnsupported,       ///< e.g. an unknown chunk compression
  kIndexMismatch,     ///< an index or statistics record disagrees with the content
  kInvalidArgument,
  kMissingRecord,     ///< a record the content refers to is nowhere in the file (a message's Channel, a Schema)
  kSpecViolation,     ///< the file breaks a rule of the MCAP specification (the message names the rule)
};

const char* toString(StatusCode code);

struct [[nodiscard]] Status {
  StatusCode code = StatusCode::kOk;
  std::string message;
  uint64_t offset = 0;     ///< byte offset in the file of the record concerned (0 if none)
  int opcode = -1;         ///< opcode of that record, -1 if none

  Status() = default;
  Status(StatusCode c, std::string msg, uint64_t off = 0, int op = -1)
      : code(c), message(std::move(msg)), offset(off), opcode(op) {}
  static Status ok() { return Status(); }
  bool isOk() const { return code == StatusCode::kOk; }
  explicit operator bool() const { return isOk(); }

  /// "file.mcap: offset 1234 (Chunk): truncated: ..." (file optional).
  std::string describe(const std::string& file = {}) const;
};

}  // namespace mcap
}  // namespace uni_nav
