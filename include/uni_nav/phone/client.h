// The phone side of the RGB stream, for the simulator tool and the tests (and as a reference for the phone app):
// blocking calls with timeouts, one thread. The phone's monotonic clock is a function, so that a test can inject
// an offset and jitter; a slow link can be simulated by writing in small chunks with delays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/phone/protocol.h"
#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

/// This machine's CLOCK_MONOTONIC, ns (the laptop's clock of the protocol; a simulated phone's clock is built on it).
int64_t monotonicNs();

struct ClientOptions {
  std::string host = "127.0.0.1";  ///< name or address
  uint16_t port = 0;
  std::string local_address;       ///< numeric address to connect from ("" = the system's choice)
  std::vector<uint8_t> key;
  std::string client_id = "uni_nav_phone";
  int connect_timeout_ms = 3000;  ///< TCP connect + handshake
  int io_timeout_ms = 3000;       ///< each blocking send
  /// The phone's monotonic clock (ns), used for PONG t2/t3; default CLOCK_MONOTONIC.
  std::function<int64_t()> clock;
  bool answer_pings = true;          ///< false: a phone that stops answering (half-open tests)
  size_t write_chunk = 0;            ///< > 0: write at most this many bytes at a time ...
  int64_t write_chunk_delay_ns = 0;  ///< ... sleeping this long between chunks (slow link)
};

class Client {
 public:
  explicit Client(ClientOptions options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// TCP connect, HELLO, AUTH, AUTH_OK. kAuthFailed / kBusy / kClosed carry the server's BYE reason.
  Status connect();
  /// Answers pending PINGs, then seals and sends one FRAME (info.seq is assigned; *seq receives it).
  Status sendFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, uint64_t* seq = nullptr);
  /// A sealed FRAME, not sent (tests replay or corrupt it; send it with sendRaw).
  Status makeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, std::vector<uint8_t>* out,
                   uint64_t* seq = nullptr);
  /// Sends bytes as they are (adversarial tests, the simulator's fault modes).
  Status sendRaw(const uint8_t* data, size_t size);
  /// Waits up to timeout_ms for server messages and handles them (PING -> PONG). kClosed & co when the server
  /// said BYE or closed the connection.
  Status service(int timeout_ms);
  /// Sends BYE(normal) and closes.
  void close();
  /// Closes the socket without a BYE (a phone that vanishes cleanly at the TCP level).
  void abort();

  bool connected() const { return fd_ >= 0 && established_; }
  const Hello& hello() const { return session_->hello(); }
  uint64_t pingsAnswered() const { return pings_answered_; }
  /// The server's last BYE (code, reason), if it sent one.
  const Bye& lastBye() const { return last_bye_; }
  bool gotBye() const { return got_bye_; }

 private:
  int64_t now() const;
  Status sendAll(const uint8_t* data, size_t size);
  Status readOnce(int timeout_ms);
  Status onMessage(Message&& m, int64_t t);
  Status failed(Status s);
  Status byeStatus() const;

  ClientOptions o_;
  int fd_ = -1;
  bool established_ = false;
  std::unique_ptr<ClientSession> session_;
  Parser parser_;
  std::vector<uint8_t> buf_;
  uint64_t pings_answered_ = 0;
  Bye last_bye_;
  bool got_bye_ = false;
};

}  // namespace phone
}  // namespace uni_nav
