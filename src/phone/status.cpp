#include "uni_nav/phone/status.h"

#include <cstdio>

namespace uni_nav {
namespace phone {

const char* toString(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return "ok";
    case StatusCode::kInvalidArgument: return "invalid argument";
    case StatusCode::kIoError: return "I/O error";
    case StatusCode::kTimeout: return "timeout";
    case StatusCode::kClosed: return "closed";
    case StatusCode::kBadMagic: return "bad magic";
    case StatusCode::kBadVersion: return "bad version";
    case StatusCode::kBadType: return "bad message type";
    case StatusCode::kBadLength: return "bad length";
    case StatusCode::kTooLarge: return "too large";
    case StatusCode::kMalformed: return "malformed";
    case StatusCode::kTruncated: return "truncated";
    case StatusCode::kBadTag: return "bad tag";
    case StatusCode::kReplay: return "replay";
    case StatusCode::kUnexpected: return "unexpected message";
    case StatusCode::kAuthFailed: return "authentication failed";
    case StatusCode::kBusy: return "busy";
    case StatusCode::kDecodeError: return "decode error";
  }
  return "unknown";
}

std::string messageTypeName(int type) {
  switch (type) {
    case 0x01: return "HELLO";
    case 0x02: return "AUTH";
    case 0x03: return "AUTH_OK";
    case 0x04: return "BYE";
    case 0x10: return "FRAME";
    case 0x11: return "PING";
    case 0x12: return "PONG";
    default: break;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "type 0x%02X", static_cast<unsigned>(type & 0xFF));
  return buf;
}

std::string Status::describe() const {
  std::string out;
  if (hasOffset()) {
    out += "offset " + std::to_string(offset);
    if (msg_type >= 0) out += " (" + messageTypeName(msg_type) + ")";
    out += ": ";
  } else if (msg_type >= 0) {
    out += messageTypeName(msg_type) + ": ";
  }
  out += toString(code);
  if (!message.empty()) out += ": " + message;
  return out;
}

}  // namespace phone
}  // namespace uni_nav
