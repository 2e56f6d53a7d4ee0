// The laptop side of the phone RGB stream: a single-threaded, poll(2)-based TCP server with non-blocking sockets.
//
// Threading: nothing runs in the background. The owner calls poll(timeout_ms) in a loop on one thread (the node's
// receiver thread); callbacks (on_frame, on_log) run inside poll() on that thread and must not throw. stats() may be
// called from any thread. Put frames into a LatestFrame slot in on_frame to hand them to another thread.
//
// Policies (docs/phone-protocol.md):
// - At most one active source: the one authenticated connection whose frames are delivered. A client that
//   authenticates while a source is active gets BYE(busy) and is closed, unless the active source has sent no FRAME
//   for takeover_silence_ns (answering PINGs does not count): then it is presumed dead (half-open) or stuck and the
//   newcomer replaces it (BYE(replaced)).
// - At most max_pending unauthenticated connections at once. A newcomer when all are taken evicts one: the oldest
//   of the remote address (IPv6: /64) holding the most, or the oldest of its own address when that holds as many
//   as any (BYE(timeout) "evicted"). A phone on an address of its own therefore always gets in at once, however
//   the slots are used and however fast a flooder on fewer than max_pending addresses reconnects. Before
//   authentication the parser limit is kHandshakeMaxPayload, so an unauthenticated peer makes the server buffer
//   at most ~300 bytes.
// - Timeouts: handshake_timeout_ns from accept to a verified AUTH; idle_timeout_ns without a complete message from
//   the source (PINGs every ping_interval_ns make a live phone answer with PONGs, so a silent or half-open phone,
//   or one stuck mid-frame, times out). A peer that does not read (our output over max_send_buffer) is closed.
// - Errors close the connection with a BYE naming the reason; frames are delivered only after their tag and
//   sequence number verify.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/phone/clock_sync.h"
#include "uni_nav/phone/protocol.h"
#include "uni_nav/phone/status.h"
#include "uni_nav/phone/websocket.h"

namespace uni_nav {
namespace phone {

class TlsServerContext;  // tls.h

enum class LogLevel { kDebug, kInfo, kWarn, kError };

/// An authenticated frame, as delivered.
struct ReceivedFrame {
  Frame frame;
  int64_t receive_time_ns = 0;  ///< laptop monotonic clock, when its last byte was read
  bool clock_synced = false;    ///< whether the fields below come from a clock offset estimate
  int64_t capture_time_laptop_ns = 0;  ///< capture time on the laptop clock (receive_time_ns when not synced)
  int64_t clock_uncertainty_ns = 0;
  std::string peer;       ///< "192.168.1.5:53211"
  std::string client_id;  ///< from AUTH
  uint64_t session = 0;   ///< increments with every authenticated session
};

struct ServerOptions {
  std::string bind_address = "0.0.0.0";  ///< numeric IPv4 or IPv6 address
  uint16_t port = 0;                      ///< 0: an ephemeral port (see Server::port())
  std::vector<uint8_t> key;               ///< pre-shared key, >= kMinKeySize bytes
  std::string server_id = "uni_nav";
  uint32_t max_payload = kDefaultMaxPayload;  ///< largest FRAME payload accepted
  int64_t handshake_timeout_ns = 3'000'000'000;
  int64_t idle_timeout_ns = 3'000'000'000;
  int64_t ping_interval_ns = 250'000'000;
  int64_t takeover_silence_ns = 1'000'000'000;
  size_t max_pending = 4;
  size_t max_send_buffer = 64 * 1024;
  int64_t linger_ns = 200'000'000;  ///< after a BYE, how long to wait for the peer to close
  ClockSync::Options clock_sync;
  /// A second listener for phone browsers (docs/phone-protocol.md, "WebSocket transport"): the page at "/", the
  /// protocol over a WebSocket at web.websocket_path, TLS when web_tls is set. Same sessions, limits and policies as
  /// the TCP listener (one source over both; the unauthenticated slots are shared). Off when web_port < 0.
  int web_port = -1;                            ///< 0: an ephemeral port (see Server::webPort())
  std::string web_bind_address;                 ///< empty: bind_address
  std::shared_ptr<const TlsServerContext> web_tls;  ///< null: plain HTTP (tests; phones need HTTPS)
  WebOptions web;                               ///< web.max_frame 0: max_payload + header + tag
  /// Laptop monotonic clock (ns); default CLOCK_MONOTONIC. Tests may inject another.
  std::function<int64_t()> clock;
  std::function<void(ReceivedFrame&&)> on_frame;
  std::function<void(LogLevel, const std::string&)> on_log;
};

struct ServerStats {
  uint64_t connections = 0;          ///< accepted TCP connections (both listeners)
  uint64_t web_connections = 0;      ///< of which on the web listener
  uint64_t pages_served = 0;         ///< HTTP requests answered without a WebSocket (the page, 404s)
  uint64_t web_errors = 0;           ///< connections closed for a TLS, HTTP or WebSocket framing error
  uint64_t websocket_oversized = 0;  ///< of which a WebSocket frame over web.max_frame (closed 1009)
  uint64_t evicted_pending = 0;      ///< unauthenticated connections closed to make room for a newcomer
  uint64_t sessions = 0;             ///< authenticated sessions that became the source
  uint64_t busy_rejections = 0;      ///< authenticated while another source was active
  uint64_t takeovers = 0;            ///< a silent source replaced by a new one
  uint64_t disconnects = 0;          ///< sources that went away (any reason)
  uint64_t auth_failures = 0;        ///< wrong AUTH proofs
  uint64_t timeouts = 0;             ///< handshake, idle and send-stall timeouts
  uint64_t frames = 0;               ///< frames delivered
  uint64_t frame_bytes = 0;          ///< JPEG bytes delivered
  uint64_t bytes_received = 0;       ///< all bytes read from all sockets
  uint64_t pings_sent = 0;
  uint64_t pongs = 0;                ///< valid PONGs used for clock sync
  uint64_t clock_samples_rejected = 0;
  std::map<StatusCode, uint64_t> protocol_errors;  ///< connections closed for a protocol error, by reason
  double fps = 0;                    ///< frames delivered per second over the last 2 s
  bool source_active = false;
  std::string source_peer;
  std::string source_id;
  bool clock_valid = false;
  int64_t clock_offset_ns = 0;       ///< phone - laptop
  int64_t clock_uncertainty_ns = 0;
  size_t clock_samples = 0;
};

class Server {
 public:
  explicit Server(ServerOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds and listens (kInvalidArgument for a bad address or key, kIoError when bind fails).
  Status start();
  /// The bound port (the chosen one when options.port was 0); 0 before start().
  uint16_t port() const;
  /// The web listener's bound port; 0 when off or before start().
  uint16_t webPort() const;
  /// Waits up to timeout_ms (less when a timer is due) for socket activity, then handles it: accepts, reads,
  /// delivers frames, sends PINGs, enforces timeouts. Never blocks on a peer. Returns an error only when the
  /// listening socket fails; per-connection problems are logged, counted and close that connection.
  Status poll(int timeout_ms);
  /// Closes every connection (BYE(shutdown)) and the listening socket.
  void stop();
  /// A snapshot (thread-safe).
  ServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace phone
}  // namespace uni_nav
