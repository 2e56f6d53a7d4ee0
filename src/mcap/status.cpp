#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"

#include <cstdio>

namespace uni_nav {
namespace mcap {

const char* toString(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return "ok";
    case StatusCode::kIoError: return "I/O error";
    case StatusCode::kNotMcap: return "not an MCAP file";
    case StatusCode::kTruncated: return "truncated";
    case StatusCode::kInvalidRecord: return "invalid record";
    case StatusCode::kCrcMismatch: return "CRC mismatch";
    case StatusCode::kDecompressFailed: return "decompression failed";
    case StatusCode::kUnsupported: return "unsupported";
    case StatusCode::kIndexMismatch: return "index mismatch";
    case StatusCode::kInvalidArgument: return "invalid argument";
    case StatusCode::kMissingRecord: return "missing record";
    case StatusCode::kSpecViolation: return "spec violation";
  }
  return "unknown";
}

std::string opcodeName(uint8_t opcode) {
  static const char* const kNames[] = {nullptr,        "Header",          "Footer",     "Schema",
                                       "Channel",      "Message",         "Chunk",      "MessageIndex",
                                       "ChunkIndex",   "Attachment",      "AttachmentIndex", "Statistics",
                                       "Metadata",     "MetadataIndex",   "SummaryOffset",   "DataEnd"};
  if (opcode >= 1 && opcode <= 0x0F) return kNames[opcode];
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%s opcode 0x%02X", opcode >= 0x80 ? "private" : "unknown", opcode);
  return buf;
}

std::string Status::describe(const std::string& file) const {
  std::string out;
  if (!file.empty()) out += file + ": ";
  if (offset != 0 || opcode >= 0) {
    out += "offset " + std::to_string(offset);
    if (opcode >= 0) out += " (" + opcodeName(static_cast<uint8_t>(opcode)) + ")";
    out += ": ";
  }
  out += toString(code);
  if (!message.empty()) out += ": " + message;
  return out;
}

}  // namespace mcap
}  // namespace uni_nav
