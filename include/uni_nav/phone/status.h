// Errors as values for the phone RGB receiver: every problem names the reason, the byte offset in the stream and
// the message type concerned. Same shape as uni_nav::mcap::Status, with the protocol's own reasons (the server
// counts protocol errors by StatusCode).
#pragma once

#include <cstdint>
#include <string>
#include <utility>

namespace uni_nav {
namespace phone {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  ///< a bad option or argument (short key, bad bind address, ...)
  kIoError,          ///< a socket call failed
  kTimeout,          ///< connect / handshake / stall / I/O timeout
  kClosed,           ///< the peer closed the connection (or said BYE)
  kBadMagic,         ///< a message does not start with "UNIP"
  kBadVersion,       ///< unsupported protocol version
  kBadType,          ///< unknown message type
  kBadLength,        ///< the declared payload length is impossible for the message type
  kTooLarge,         ///< the declared payload length is over the limit (rejected before reading the body)
  kMalformed,        ///< the payload does not parse (reserved bits set, inconsistent lengths, NaN intrinsics, ...)
  kTruncated,        ///< the stream ended inside a message
  kBadTag,           ///< a message's HMAC tag does not verify (wrong key, tampering, recorded in another session)
  kReplay,           ///< a sequence number not greater than the last accepted one (replayed or reordered)
  kUnexpected,       ///< a valid message not allowed in this state or direction
  kAuthFailed,       ///< the AUTH proof is wrong (wrong key), or the server refused the client's proof
  kBusy,             ///< another source is active
  kDecodeError,      ///< a JPEG does not decode
};

constexpr int kNumStatusCodes = static_cast<int>(StatusCode::kDecodeError) + 1;

const char* toString(StatusCode code);

/// Name of a protocol message type ("FRAME"), or "type 0x42" for an unknown one.
std::string messageTypeName(int type);

struct [[nodiscard]] Status {
  static constexpr uint64_t kNoOffset = ~uint64_t{0};

  StatusCode code = StatusCode::kOk;
  std::string message;
  uint64_t offset = kNoOffset;  ///< byte offset in the stream of the field concerned (kNoOffset if none)
  int msg_type = -1;            ///< protocol message type concerned, -1 if none

  Status() = default;
  Status(StatusCode c, std::string msg, uint64_t off = kNoOffset, int type = -1)
      : code(c), message(std::move(msg)), offset(off), msg_type(type) {}
  static Status ok() { return Status(); }
  bool isOk() const { return code == StatusCode::kOk; }
  bool hasOffset() const { return offset != kNoOffset; }
  explicit operator bool() const { return isOk(); }

  /// "offset 1234 (FRAME): bad tag: tag mismatch" (offset and type only when set).
  std::string describe() const;
};

}  // namespace phone
}  // namespace uni_nav
