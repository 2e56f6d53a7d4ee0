// The phone protocol over a browser's WebSocket (docs/phone-protocol.md, "WebSocket transport"): the WebSocket only
// replaces TCP framing. The server (server.h) runs the same sessions, limits and policies on both; between its socket
// and its parser sits a StreamFilter: HTTP (the page, the upgrade) + RFC 6455 framing (this file), over TLS (tls.h).
// No sockets and no ROS here: filters turn bytes into bytes, so they are unit-tested and fuzzed in memory.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

/// A transformer between a socket and the protocol parser. The server feeds it what it reads and writes what it
/// produces; it never touches a socket.
class StreamFilter {
 public:
  virtual ~StreamFilter() = default;
  /// Wire bytes read from the peer: appends the protocol bytes they carry to *app and the bytes to send back (TLS
  /// handshake records, HTTP responses, pongs, close frames) to *wire. kClosed: the peer ended cleanly (a close
  /// frame, TLS close_notify) or a plain HTTP request was answered: send *wire, then close. Other errors: the
  /// connection is bad (the reason says where); *wire may hold the answer to send before closing.
  virtual Status receive(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<uint8_t>* wire) = 0;
  /// One protocol message to send: appends its wire bytes to *wire (held back inside until the channel is open).
  virtual void send(const uint8_t* data, size_t size, std::vector<uint8_t>* wire) = 0;
  /// Before the server closes: the closing bytes (a WebSocket close frame carrying `reason`, TLS close_notify).
  virtual void finish(const std::string& reason, std::vector<uint8_t>* wire) = 0;
  /// Whether protocol messages flow (TLS handshake / WebSocket upgrade done).
  virtual bool isOpen() const = 0;
  /// Whether the last error was a frame over the size limit.
  virtual bool oversized() const { return false; }
  /// Whether nothing has come through yet (no byte of a request; a TLS handshake alone counts as nothing).
  virtual bool untouched() const { return false; }
};

// ---- RFC 6455 pieces ----

enum class WsOpcode : uint8_t { kContinuation = 0, kText = 1, kBinary = 2, kClose = 8, kPing = 9, kPong = 10 };

/// Close codes used (RFC 6455 7.4.1).
enum class WsClose : uint16_t {
  kNormal = 1000,
  kGoingAway = 1001,
  kProtocolError = 1002,
  kUnsupportedData = 1003,
  kPolicyViolation = 1008,
  kTooBig = 1009,
};

/// Sec-WebSocket-Accept for a Sec-WebSocket-Key: base64(SHA-1(key || "258EAFA5-E914-47DA-95CA-C5AB0DC85B11")).
std::string webSocketAccept(const std::string& key);
std::string base64Encode(const uint8_t* data, size_t size);
/// Strict base64 (padding required, no whitespace); false on anything else.
bool base64Decode(const std::string& text, std::vector<uint8_t>* out);

/// One frame, FIN set unless `fin` is false; masked with `mask` when given (a client's frames), else unmasked (a
/// server's). Uses the shortest length encoding.
std::vector<uint8_t> encodeWsFrame(WsOpcode opcode, const uint8_t* payload, size_t size, bool fin = true,
                                   const uint8_t* mask = nullptr);

/// Incremental reader of a client's frames. Data frames (binary, and their continuations) are unmasked and
/// appended as they arrive (a frame is not buffered whole); control frames (<= 125 bytes) are returned complete.
/// Refused, before any of the payload is read: a frame longer than max_frame (close 1009), an unmasked frame,
/// reserved bits, unknown opcodes, text frames (1003), fragmented or oversized control frames, a continuation
/// without a message, a new message inside a fragmented one, non-minimal or 64-bit-top-bit lengths (1002).
/// Errors are sticky.
class WsFrameReader {
 public:
  struct Control {
    WsOpcode opcode;
    std::vector<uint8_t> payload;
  };

  explicit WsFrameReader(uint64_t max_frame) : max_frame_(max_frame) {}
  Status feed(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<Control>* controls);
  /// The close code that the error calls for (1002, 1003, 1009).
  WsClose closeCode() const { return close_code_; }
  uint64_t offset() const { return offset_; }  ///< frame bytes consumed
  uint64_t frames() const { return frames_; }

 private:
  Status fail(WsClose code, StatusCode sc, const std::string& why);
  Status checkHeader();

  uint64_t max_frame_;
  uint8_t hdr_[14] = {};
  size_t hdr_fill_ = 0;
  size_t hdr_need_ = 2;
  bool in_payload_ = false;
  WsOpcode opcode_ = WsOpcode::kBinary;
  bool fin_ = true;
  uint64_t remaining_ = 0;
  uint8_t mask_[4] = {};
  uint64_t mask_pos_ = 0;
  bool in_message_ = false;  ///< a fragmented data message is open
  std::vector<uint8_t> control_;
  uint64_t offset_ = 0;
  uint64_t frame_offset_ = 0;
  uint64_t frames_ = 0;
  WsClose close_code_ = WsClose::kProtocolError;
  Status error_;
};

/// What the web listener serves.
struct WebOptions {
  std::string page;                    ///< served at "/" and "/index.html" (text/html)
  std::string websocket_path = "/ws";  ///< the WebSocket endpoint
  uint64_t max_frame = 0;              ///< largest WebSocket frame accepted (the server sets max_payload + 28)
  size_t max_request = 8192;           ///< HTTP request head limit (431 over it)
  bool check_origin = true;            ///< an Origin header must name the Host it was sent to (403 otherwise)
};

/// HTTP/1.1 (one request per connection) + RFC 6455 server framing, over `lower` (TLS) when given. "GET /" gets
/// the page and the connection closes (kClosed, "page served"); "GET <websocket_path>" with a valid upgrade gets
/// 101 and then carries protocol messages: one binary message per message sent; what arrives is the concatenation
/// of the client's data frames (the protocol parser delimits messages, as on TCP).
std::unique_ptr<StreamFilter> makeWebSocketFilter(const WebOptions& options, std::unique_ptr<StreamFilter> lower);

/// The phone page compiled into the library (web/phone_camera.html).
const std::string& phoneCameraPage();

/// https://host:port/#key=<hex>: the page's address with the key in the fragment (browsers never send a fragment
/// to the server; the page reads it and keeps it in memory only). IPv6 hosts are bracketed.
std::string phonePageUrl(const std::string& host, uint16_t port, const std::vector<uint8_t>& key, bool tls = true);
/// This machine's IPv4 addresses that are up and not loopback (getifaddrs), in interface order.
std::vector<std::string> localIpv4Addresses();
/// Writes `text` as a QR code (UTF-8 blocks) to the file descriptor out_fd with Debian's qrencode, the text given on
/// its standard input (never on its command line, where other users could read it). kIoError when qrencode is not
/// installed or fails.
Status printQrCode(const std::string& text, int out_fd);

}  // namespace phone
}  // namespace uni_nav
