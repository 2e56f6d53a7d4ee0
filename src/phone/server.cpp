#include "uni_nav/phone/server.h"

#include "uni_nav/phone/tls.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <mutex>

namespace uni_nav {
namespace phone {

namespace {

constexpr size_t kReadChunk = 64 * 1024;
constexpr size_t kReadBudget = 4u << 20;  // per connection per poll(), so that one peer cannot starve the others
constexpr size_t kMaxPingsInFlight = 16;
constexpr int64_t kFpsWindowNs = 2'000'000'000;
constexpr uint32_t kMaxMaxPayload = 256u << 20;
constexpr int kAcceptsPerPoll = 64;  // so that a flood of connections cannot starve reading the others
constexpr int kListenBacklog = 64;

int64_t monotonicNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errnoText(int e) { return std::strerror(e); }

// Printable ASCII only, bounded: peer-supplied strings go into logs.
std::string sanitize(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (out.size() >= kMaxIdSize) break;
    out += (c >= 0x20 && c < 0x7F) ? c : '?';
  }
  return out;
}

std::string peerName(const sockaddr_storage& addr) {
  char host[INET6_ADDRSTRLEN] = "?";
  uint16_t port = 0;
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    inet_ntop(AF_INET, &a->sin_addr, host, sizeof(host));
    port = ntohs(a->sin_port);
    return std::string(host) + ":" + std::to_string(port);
  }
  if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    inet_ntop(AF_INET6, &a->sin6_addr, host, sizeof(host));
    port = ntohs(a->sin6_port);
    return "[" + std::string(host) + "]:" + std::to_string(port);
  }
  return "?";
}

// Whom an unauthenticated slot is charged to: the IPv4 address, or the IPv6 /64 prefix (one host can hold a whole
// /64 of addresses); an IPv4-mapped IPv6 address counts as its IPv4 address.
std::string addressKey(const sockaddr_storage& addr) {
  char host[INET6_ADDRSTRLEN] = "?";
  if (addr.ss_family == AF_INET) {
    inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(&addr)->sin_addr, host, sizeof(host));
    return host;
  }
  if (addr.ss_family == AF_INET6) {
    in6_addr a = reinterpret_cast<const sockaddr_in6*>(&addr)->sin6_addr;
    if (IN6_IS_ADDR_V4MAPPED(&a)) {
      inet_ntop(AF_INET, &a.s6_addr[12], host, sizeof(host));
      return host;
    }
    std::memset(&a.s6_addr[8], 0, 8);
    inet_ntop(AF_INET6, &a, host, sizeof(host));
    return std::string(host) + "/64";
  }
  return "?";
}

ByeCode byeCodeFor(StatusCode c) {
  switch (c) {
    case StatusCode::kAuthFailed: return ByeCode::kAuthFailed;
    case StatusCode::kTimeout: return ByeCode::kTimeout;
    case StatusCode::kTooLarge: return ByeCode::kTooLarge;
    case StatusCode::kBusy: return ByeCode::kBusy;
    default: return ByeCode::kProtocolError;
  }
}

void setSocketOptions(int fd) {
  int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  // Kernel-level half-open detection as a backstop to the PING/idle timeout.
  setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof(one));
  int idle = 5, interval = 1, count = 3;
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof(idle));
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &interval, sizeof(interval));
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &count, sizeof(count));
}

// One TCP peer: its session, parser and output.
struct Connection {
  enum class State { kHandshake, kSource, kClosing, kDead };

  Connection(uint64_t id_, int fd_, std::string peer_, std::string address_, const ServerOptions& o,
             std::unique_ptr<StreamFilter> filter_)
      : id(id_),
        fd(fd_),
        peer(std::move(peer_)),
        address(std::move(address_)),
        session(o.key, o.server_id, o.max_payload, static_cast<uint32_t>(o.ping_interval_ns / 1'000'000)),
        parser(kHandshakeMaxPayload),
        filter(std::move(filter_)) {}

  uint64_t id;
  int fd;
  std::string peer;
  std::string address;  // addressKey(): what its unauthenticated slot is charged to
  State state = State::kHandshake;
  ServerSession session;
  Parser parser;
  std::unique_ptr<StreamFilter> filter;  // web listener: TLS + HTTP + WebSocket between the socket and the parser
  std::vector<uint8_t> out;
  size_t out_pos = 0;
  bool write_shut = false;
  int64_t accepted_ns = 0;
  int64_t last_message_ns = 0;
  int64_t last_frame_ns = 0;  // the source: its last frame (or when it authenticated)
  int64_t next_ping_ns = 0;
  int64_t closing_deadline_ns = 0;
  std::deque<uint64_t> pings_in_flight;  // t1 of PINGs not answered yet
  uint64_t session_number = 0;

  size_t pendingOut() const { return out.size() - out_pos; }
  bool alive() const { return state == State::kHandshake || state == State::kSource; }
  std::string name() const {
    std::string n = filter ? "web " + peer : peer;
    if (!session.clientId().empty()) n += " (" + sanitize(session.clientId()) + ")";
    return n;
  }
};

}  // namespace

struct Server::Impl {
  explicit Impl(ServerOptions opts) : o(std::move(opts)), clock_sync(o.clock_sync), read_buf(kReadChunk) {}

  ServerOptions o;
  int listen_fd = -1;
  uint16_t port = 0;
  int web_fd = -1;
  uint16_t web_port = 0;
  std::vector<std::unique_ptr<Connection>> conns;
  Connection* source = nullptr;
  uint64_t next_id = 1;
  uint64_t session_counter = 0;
  ClockSync clock_sync;
  std::vector<uint8_t> read_buf;

  mutable std::mutex stats_mutex;
  ServerStats st;  // guarded by stats_mutex
  std::deque<int64_t> frame_times;  // guarded by stats_mutex
  int64_t last_now = 0;             // guarded by stats_mutex

  int64_t now() const { return o.clock ? o.clock() : monotonicNs(); }

  template <typename F>
  void updateStats(F&& f) {
    std::lock_guard<std::mutex> lock(stats_mutex);
    f(st);
  }

  void log(LogLevel level, const std::string& text) const {
    if (o.on_log) o.on_log(level, "phone server: " + text);
  }

  // ---- output ----

  void flush(Connection* c) {
    while (c->pendingOut() > 0) {
      const ssize_t n = ::send(c->fd, c->out.data() + c->out_pos, c->pendingOut(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        c->out_pos += static_cast<size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
      const int e = errno;
      if (c->state == Connection::State::kClosing) {
        closeNow(c);
      } else {
        hardClose(c, "send failed: " + errnoText(e), LogLevel::kInfo);
      }
      return;
    }
    c->out.clear();
    c->out_pos = 0;
    if (c->state == Connection::State::kClosing && !c->write_shut) {
      ::shutdown(c->fd, SHUT_WR);
      c->write_shut = true;
    }
  }

  // Queues bytes and tries to send them. A peer that lets our output pile up is not reading: closed.
  void queue(Connection* c, const std::vector<uint8_t>& message) {
    std::vector<uint8_t> wrapped;
    if (c->filter) c->filter->send(message.data(), message.size(), &wrapped);
    const std::vector<uint8_t>& bytes = c->filter ? wrapped : message;
    if (c->pendingOut() + bytes.size() > o.max_send_buffer) {
      updateStats([](ServerStats& s) { ++s.timeouts; });
      hardClose(c, "the peer does not read (" + std::to_string(c->pendingOut()) + " bytes unsent)", LogLevel::kWarn);
      return;
    }
    if (c->out_pos > 0 && c->out_pos == c->out.size()) {
      c->out.clear();
      c->out_pos = 0;
    }
    c->out.insert(c->out.end(), bytes.begin(), bytes.end());
    flush(c);
  }

  // ---- closing ----

  // Returns whether c was the source (and then logs its end on one line).
  bool sourceGone(Connection* c, const std::string& reason, LogLevel level) {
    if (source != c) return false;
    source = nullptr;
    clock_sync.reset();
    updateStats([&](ServerStats& s) {
      ++s.disconnects;
      s.source_active = false;
      s.source_peer.clear();
      s.source_id.clear();
      s.clock_valid = false;
      s.clock_offset_ns = 0;
      s.clock_uncertainty_ns = 0;
      s.clock_samples = 0;
    });
    log(level, c->name() + ": source disconnected: " + reason);
    return true;
  }

  void closeNow(Connection* c) {
    if (c->fd >= 0) ::close(c->fd);
    c->fd = -1;
    c->state = Connection::State::kDead;
  }

  void hardClose(Connection* c, const std::string& reason, LogLevel level) {
    if (c->state == Connection::State::kDead) return;
    if (c->state != Connection::State::kClosing && !sourceGone(c, reason, level)) {
      log(level, c->name() + ": closed: " + reason);
    }
    closeNow(c);
  }

  // Sends BYE, shuts down our side and waits (linger_ns at most) for the peer to close, discarding its input: the
  // peer gets to read the BYE instead of a reset.
  void closeWithBye(Connection* c, ByeCode code, const std::string& reason, LogLevel level) {
    if (!c->alive()) return;
    if (!sourceGone(c, reason, level)) log(level, c->name() + ": closing: " + reason);
    Bye bye;
    bye.code = static_cast<uint16_t>(code);
    bye.reason = reason;
    const std::vector<uint8_t> msg = closingBytes(c, encodeBye(bye), reason);
    c->state = Connection::State::kClosing;
    c->closing_deadline_ns = now() + o.linger_ns;
    if (c->pendingOut() + msg.size() <= o.max_send_buffer + 512) {
      c->out.insert(c->out.end(), msg.begin(), msg.end());
    }
    flush(c);
  }

  // A BYE as it goes on the wire: bare on TCP; on the web listener in a WebSocket message, then the close frame
  // and TLS close_notify.
  static std::vector<uint8_t> closingBytes(Connection* c, std::vector<uint8_t> bye, const std::string& reason) {
    if (!c->filter) return bye;
    std::vector<uint8_t> wire;
    c->filter->send(bye.data(), bye.size(), &wire);
    c->filter->finish(reason, &wire);
    return wire;
  }

  // The web peer ended cleanly (a close frame, close_notify) or a page request was answered: what the filter
  // answered goes out, then the connection closes without a BYE.
  void closeQuietly(Connection* c, const std::string& reason, std::vector<uint8_t>* wire) {
    if (!sourceGone(c, reason, LogLevel::kInfo)) log(LogLevel::kDebug, c->name() + ": closing: " + reason);
    c->filter->finish(reason, wire);
    c->out.insert(c->out.end(), wire->begin(), wire->end());
    c->state = Connection::State::kClosing;
    c->closing_deadline_ns = now() + o.linger_ns;
    flush(c);
  }

  // Bytes from the web listener: through the filter into the parser. Returns false when the connection closed.
  bool feedWeb(Connection* c, const uint8_t* data, size_t size, int64_t t) {
    std::vector<uint8_t> app, wire;
    const Status fs = c->filter->receive(data, size, &app, &wire);
    if (!app.empty() && c->alive()) {
      Status s = c->parser.feed(app.data(), app.size(),
                                [this, c, t](Message&& m) { return onMessage(c, std::move(m), t); });
      if (!s && c->alive()) {
        closeWithError(c, s);
        return false;
      }
    }
    if (!c->alive()) return false;
    if (fs.code == StatusCode::kClosed) {
      if (fs.message == "page served" || fs.message.rfind("not found", 0) == 0) {
        updateStats([](ServerStats& st_) { ++st_.pages_served; });
      }
      const Status fin = c->parser.finish();
      if (!fin) updateStats([&](ServerStats& st_) { ++st_.protocol_errors[fin.code]; });
      closeQuietly(c, fin ? fs.message : fs.message + "; " + fin.describe(), &wire);
      return false;
    }
    if (!fs) {
      const bool oversized = c->filter->oversized();
      updateStats([&](ServerStats& st_) {
        ++st_.web_errors;
        if (oversized) ++st_.websocket_oversized;
      });
      c->out.insert(c->out.end(), wire.begin(), wire.end());  // e.g. an HTTP error answer
      closeWithBye(c, byeCodeFor(fs.code), fs.describe(), LogLevel::kWarn);
      return false;
    }
    if (!wire.empty()) {
      // Handshake records, the 101 answer with the held HELLO, pongs: small, but a peer that pings without
      // reading must not grow them without bound.
      if (c->pendingOut() + wire.size() > o.max_send_buffer + o.web.page.size() + 4096) {
        updateStats([](ServerStats& st_) { ++st_.timeouts; });
        hardClose(c, "the peer does not read (" + std::to_string(c->pendingOut()) + " bytes unsent)",
                  LogLevel::kWarn);
        return false;
      }
      if (c->out_pos > 0 && c->out_pos == c->out.size()) {
        c->out.clear();
        c->out_pos = 0;
      }
      c->out.insert(c->out.end(), wire.begin(), wire.end());
      flush(c);
    }
    return c->alive();
  }

  void closeWithError(Connection* c, const Status& s) {
    updateStats([&](ServerStats& st_) {
      if (s.code == StatusCode::kAuthFailed) {
        ++st_.auth_failures;
      } else if (s.code == StatusCode::kTimeout) {
        ++st_.timeouts;
      } else {
        ++st_.protocol_errors[s.code];
      }
    });
    closeWithBye(c, byeCodeFor(s.code), s.describe(), LogLevel::kWarn);
  }

  // ---- input ----

  Status onMessage(Connection* c, Message&& m, int64_t t) {
    ServerEvent ev;
    Status s = c->session.handle(std::move(m), &ev);
    if (!s) return s;
    c->last_message_ns = t;
    switch (ev.kind) {
      case ServerEvent::Kind::kAuthenticated: return onAuthenticated(c, &ev, t);
      case ServerEvent::Kind::kFrame:
        c->last_frame_ns = t;
        deliver(c, std::move(ev.frame), t);
        break;
      case ServerEvent::Kind::kPong: onPong(c, ev.pong, t); break;
      case ServerEvent::Kind::kBye:
        hardClose(c,
                  "the phone said BYE (" + std::to_string(ev.bye.code) + " " +
                      toString(static_cast<ByeCode>(ev.bye.code)) + "): " + sanitize(ev.bye.reason),
                  LogLevel::kInfo);
        return Status(StatusCode::kClosed, "bye");
      case ServerEvent::Kind::kNone: break;
    }
    return Status::ok();
  }

  Status onAuthenticated(Connection* c, ServerEvent* ev, int64_t t) {
    if (source != nullptr && source != c) {
      // Silent = no frame: a phone that answers PINGs but sends no frames holds the stream as little as a dead one.
      const int64_t silent = t - source->last_frame_ns;
      if (silent < o.takeover_silence_ns) {
        updateStats([](ServerStats& s) { ++s.busy_rejections; });
        closeWithBye(c, ByeCode::kBusy,
                     "another source is active (" + source->name() + "); one source at a time", LogLevel::kWarn);
        return Status(StatusCode::kBusy, "busy");
      }
      updateStats([](ServerStats& s) { ++s.takeovers; });
      closeWithBye(source, ByeCode::kReplaced,
                   "no frame for " + std::to_string(silent / 1'000'000) + " ms, replaced by " + c->name(),
                   LogLevel::kWarn);
    }
    c->state = Connection::State::kSource;
    c->session_number = ++session_counter;
    c->parser.setMaxPayload(c->session.receiveLimit());
    c->next_ping_ns = t;  // sync the clock right away
    c->last_frame_ns = t;  // its first frame is due within takeover_silence_ns
    source = c;
    clock_sync.reset();
    updateStats([&](ServerStats& s) {
      ++s.sessions;
      s.source_active = true;
      s.source_peer = c->peer;
      s.source_id = sanitize(c->session.clientId());
    });
    log(LogLevel::kInfo, c->name() + ": authenticated, now the source (session " +
                             std::to_string(c->session_number) + ")");
    queue(c, ev->reply);
    return c->alive() ? Status::ok() : Status(StatusCode::kClosed, "closed");
  }

  void onPong(Connection* c, const Pong& p, int64_t t4) {
    auto it = std::find(c->pings_in_flight.begin(), c->pings_in_flight.end(), p.t1_ns);
    if (it == c->pings_in_flight.end()) {
      updateStats([](ServerStats& s) { ++s.clock_samples_rejected; });
      log(LogLevel::kDebug, c->name() + ": PONG for a PING never sent (or answered twice): ignored");
      return;
    }
    c->pings_in_flight.erase(c->pings_in_flight.begin(), it + 1);
    Status s = clock_sync.addSample(static_cast<int64_t>(p.t1_ns), static_cast<int64_t>(p.t2_ns),
                                    static_cast<int64_t>(p.t3_ns), t4);
    updateStats([&](ServerStats& st_) {
      if (s) {
        ++st_.pongs;
      } else {
        ++st_.clock_samples_rejected;
      }
      st_.clock_valid = clock_sync.valid();
      st_.clock_offset_ns = clock_sync.offsetNs();
      st_.clock_uncertainty_ns = clock_sync.uncertaintyNs();
      st_.clock_samples = clock_sync.sampleCount();
    });
    if (!s) log(LogLevel::kDebug, c->name() + ": clock sample refused: " + s.message);
  }

  void deliver(Connection* c, Frame&& frame, int64_t t) {
    ReceivedFrame rf;
    rf.frame = std::move(frame);
    rf.receive_time_ns = t;
    rf.clock_synced = clock_sync.valid();
    rf.capture_time_laptop_ns =
        rf.clock_synced ? clock_sync.toLaptopNs(static_cast<int64_t>(rf.frame.info.capture_time_ns)) : t;
    rf.clock_uncertainty_ns = clock_sync.uncertaintyNs();
    rf.peer = c->peer;
    rf.client_id = c->session.clientId();
    rf.session = c->session_number;
    const size_t bytes = rf.frame.jpeg.size();
    {
      std::lock_guard<std::mutex> lock(stats_mutex);
      ++st.frames;
      st.frame_bytes += bytes;
      frame_times.push_back(t);
      while (!frame_times.empty() && frame_times.front() < t - kFpsWindowNs) frame_times.pop_front();
    }
    if (o.on_frame) o.on_frame(std::move(rf));
  }

  void readFrom(Connection* c) {
    size_t budget = kReadBudget;
    while (budget > 0 && (c->alive() || c->state == Connection::State::kClosing)) {
      const ssize_t n = ::recv(c->fd, read_buf.data(), read_buf.size(), MSG_DONTWAIT);
      if (n > 0) {
        const int64_t t = now();
        updateStats([n](ServerStats& s) { s.bytes_received += static_cast<uint64_t>(n); });
        budget -= std::min(budget, static_cast<size_t>(n));
        if (c->state == Connection::State::kClosing) continue;  // discarded until the peer closes
        if (c->filter) {
          feedWeb(c, read_buf.data(), static_cast<size_t>(n), t);
          continue;
        }
        Status s = c->parser.feed(read_buf.data(), static_cast<size_t>(n),
                                  [this, c, t](Message&& m) { return onMessage(c, std::move(m), t); });
        if (!s && c->alive()) closeWithError(c, s);
        continue;
      }
      if (n == 0) {
        if (c->state == Connection::State::kClosing) {
          closeNow(c);
          return;
        }
        Status fin = c->parser.finish();
        if (!fin) {
          updateStats([&](ServerStats& s) { ++s.protocol_errors[fin.code]; });
          hardClose(c, fin.describe(), LogLevel::kWarn);
        } else {
          hardClose(c, "the peer closed the connection", LogLevel::kInfo);
        }
        return;
      }
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      const int e = errno;
      if (c->state == Connection::State::kClosing) {
        closeNow(c);
      } else {
        hardClose(c, "receive failed: " + errnoText(e) + " (" + c->parser.describeProgress() + ")",
                  LogLevel::kInfo);
      }
      return;
    }
  }

  // The unauthenticated connection to close for a newcomer from `address` when every slot is taken: the oldest of
  // the address holding the most slots, or, when the newcomer's own address holds as many as any, the oldest of its
  // own. So a peer that fills the slots (however fast it reconnects) only ever displaces its own connections or
  // those of an address holding more, and a phone from another address always gets in: it displaces the flooder's
  // oldest and is itself displaced only by an address holding fewer slots than its one, i.e. only when the slots
  // are spread over max_pending addresses or more.
  Connection* evictionVictim(const std::string& address) const {
    std::map<std::string, size_t> count;
    for (const auto& c : conns)
      if (c->state == Connection::State::kHandshake) ++count[c->address];
    size_t most = 0;
    for (const auto& [a, n] : count) most = std::max(most, n);
    const size_t own = count.count(address) ? count.at(address) : 0;
    Connection* victim = nullptr;
    for (const auto& c : conns) {
      if (c->state != Connection::State::kHandshake) continue;
      const bool candidate = own >= most ? c->address == address : count.at(c->address) == most;
      if (candidate && (!victim || c->accepted_ns < victim->accepted_ns)) victim = c.get();
    }
    return victim;
  }

  void acceptAll(int lfd, bool web) {
    for (int accepted = 0; accepted < kAcceptsPerPoll; ++accepted) {
      sockaddr_storage addr;
      socklen_t len = sizeof(addr);
      const int fd = ::accept4(lfd, reinterpret_cast<sockaddr*>(&addr), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) log(LogLevel::kWarn, "accept failed: " + errnoText(errno));
        return;
      }
      const std::string peer = peerName(addr), address = addressKey(addr);
      updateStats([web](ServerStats& s) {
        ++s.connections;
        if (web) ++s.web_connections;
      });
      size_t pending = 0;
      for (const auto& c : conns) pending += c->state == Connection::State::kHandshake ? 1 : 0;
      if (pending >= o.max_pending) {
        Connection* victim = evictionVictim(address);
        updateStats([](ServerStats& s) { ++s.evicted_pending; });
        log(LogLevel::kWarn, victim->name() + ": evicted: " + std::to_string(pending) +
                                 " unauthenticated connections, " + peer + " is new");
        // BYE without lingering: an evicted peer must not hold a descriptor for linger_ns (a flood would pile them
        // up). The kernel still sends the BYE before the FIN.
        Bye bye;
        bye.code = static_cast<uint16_t>(ByeCode::kTimeout);
        bye.reason = "evicted: " + std::to_string(pending) + " unauthenticated connections, yours was the oldest";
        const std::vector<uint8_t> msg = closingBytes(victim, encodeBye(bye), bye.reason);
        if (victim->pendingOut() == 0) (void)::send(victim->fd, msg.data(), msg.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        closeNow(victim);
      }
      setSocketOptions(fd);
      std::unique_ptr<StreamFilter> filter;
      if (web) filter = makeWebSocketFilter(o.web, o.web_tls ? o.web_tls->newSession() : nullptr);
      auto c = std::make_unique<Connection>(next_id++, fd, peer, address, o, std::move(filter));
      c->accepted_ns = now();
      c->last_message_ns = c->accepted_ns;
      log(LogLevel::kDebug, peer + (web ? ": connected (web)" : ": connected"));
      std::vector<uint8_t> hello;
      Status s = c->session.start(&hello);
      Connection* raw = c.get();
      conns.push_back(std::move(c));
      if (!s) {
        hardClose(raw, s.describe(), LogLevel::kError);
        continue;
      }
      queue(raw, hello);
    }
  }

  // ---- timers ----

  void runTimers(int64_t t) {
    for (const auto& cp : conns) {
      Connection* c = cp.get();
      switch (c->state) {
        case Connection::State::kHandshake:
          if (t - c->accepted_ns >= o.handshake_timeout_ns && c->filter && c->filter->untouched()) {
            // Browsers open spare connections (TLS done, no request) that they may never use: closed without a
            // warning or a count.
            hardClose(c, "unused connection (a browser's spare one?)", LogLevel::kDebug);
          } else if (t - c->accepted_ns >= o.handshake_timeout_ns) {
            closeWithError(c, Status(StatusCode::kTimeout, "no valid AUTH within " +
                                                               std::to_string(o.handshake_timeout_ns / 1'000'000) +
                                                               " ms (" + c->parser.describeProgress() + ")"));
          }
          break;
        case Connection::State::kSource:
          if (t - c->last_message_ns >= o.idle_timeout_ns) {
            closeWithError(c, Status(StatusCode::kTimeout,
                                     "no complete message for " + std::to_string(o.idle_timeout_ns / 1'000'000) +
                                         " ms: stalled or half-open (" + c->parser.describeProgress() + ")"));
          } else if (t >= c->next_ping_ns) {
            std::vector<uint8_t> ping;
            if (c->session.makePing(static_cast<uint64_t>(t), &ping)) {
              c->pings_in_flight.push_back(static_cast<uint64_t>(t));
              while (c->pings_in_flight.size() > kMaxPingsInFlight) c->pings_in_flight.pop_front();
              updateStats([](ServerStats& s) { ++s.pings_sent; });
              queue(c, ping);
            }
            c->next_ping_ns = t + o.ping_interval_ns;
          }
          break;
        case Connection::State::kClosing:
          if (t >= c->closing_deadline_ns) closeNow(c);
          break;
        case Connection::State::kDead:
          break;
      }
    }
  }

  int64_t nextDeadline() const {
    int64_t d = INT64_MAX;
    for (const auto& c : conns) {
      switch (c->state) {
        case Connection::State::kHandshake: d = std::min(d, c->accepted_ns + o.handshake_timeout_ns); break;
        case Connection::State::kSource:
          d = std::min(d, std::min(c->last_message_ns + o.idle_timeout_ns, c->next_ping_ns));
          break;
        case Connection::State::kClosing: d = std::min(d, c->closing_deadline_ns); break;
        case Connection::State::kDead: break;
      }
    }
    return d;
  }

  void reap() {
    conns.erase(std::remove_if(conns.begin(), conns.end(),
                               [](const std::unique_ptr<Connection>& c) {
                                 return c->state == Connection::State::kDead;
                               }),
                conns.end());
  }

  Status validateOptions() const {
    if (o.key.size() < kMinKeySize) {
      return Status(StatusCode::kInvalidArgument, "pre-shared key of " + std::to_string(o.key.size()) +
                                                      " bytes, at least " + std::to_string(kMinKeySize) + " needed");
    }
    if (o.server_id.size() > kMaxIdSize) return Status(StatusCode::kInvalidArgument, "server_id too long");
    if (o.max_payload < kFrameFixedSize + 1 || o.max_payload > kMaxMaxPayload) {
      return Status(StatusCode::kInvalidArgument, "max_payload out of range");
    }
    if (o.handshake_timeout_ns <= 0 || o.idle_timeout_ns <= 0 || o.ping_interval_ns <= 0 || o.linger_ns < 0) {
      return Status(StatusCode::kInvalidArgument, "timeouts and the ping interval must be > 0");
    }
    if (o.ping_interval_ns >= o.idle_timeout_ns) {
      return Status(StatusCode::kInvalidArgument,
                    "ping_interval must be shorter than idle_timeout (a live phone would time out)");
    }
    if (o.max_pending < 1) return Status(StatusCode::kInvalidArgument, "max_pending must be >= 1");
    if (o.max_send_buffer < 1024) return Status(StatusCode::kInvalidArgument, "max_send_buffer too small");
    return Status::ok();
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

Server::~Server() { stop(); }

uint16_t Server::port() const { return impl_->port; }

uint16_t Server::webPort() const { return impl_->web_port; }

namespace {

// A non-blocking listening socket on a numeric address; *bound_port receives the port (the chosen one for 0).
Status listenOn(const std::string& address, uint16_t port, int* fd_out, uint16_t* bound_port) {
  addrinfo hints;
  std::memset(&hints, 0, sizeof(hints));
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICHOST | AI_NUMERICSERV;
  addrinfo* res = nullptr;
  const std::string port_text = std::to_string(port);
  const int gai = getaddrinfo(address.c_str(), port_text.c_str(), &hints, &res);
  if (gai != 0 || res == nullptr) {
    return Status(StatusCode::kInvalidArgument,
                  "bind address '" + address + "' is not a numeric IP address: " + gai_strerror(gai));
  }
  const int fd = ::socket(res->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    freeaddrinfo(res);
    return Status(StatusCode::kIoError, "socket: " + errnoText(errno));
  }
  int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  if (res->ai_family == AF_INET6) {
    int zero = 0;  // "::" also accepts IPv4
    setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &zero, sizeof(zero));
  }
  if (::bind(fd, res->ai_addr, res->ai_addrlen) != 0 || ::listen(fd, kListenBacklog) != 0) {
    const int e = errno;
    freeaddrinfo(res);
    ::close(fd);
    return Status(StatusCode::kIoError, "cannot listen on " + address + ":" + port_text + ": " + errnoText(e));
  }
  freeaddrinfo(res);
  sockaddr_storage bound;
  socklen_t len = sizeof(bound);
  *bound_port = 0;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len) == 0) {
    if (bound.ss_family == AF_INET) *bound_port = ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
    if (bound.ss_family == AF_INET6) *bound_port = ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port);
  }
  *fd_out = fd;
  return Status::ok();
}

}  // namespace

Status Server::start() {
  Impl& m = *impl_;
  if (m.listen_fd >= 0) return Status(StatusCode::kInvalidArgument, "already started");
  Status s = m.validateOptions();
  if (!s) return s;
  s = listenOn(m.o.bind_address, m.o.port, &m.listen_fd, &m.port);
  if (!s) return s;
  m.log(LogLevel::kInfo, "listening on " + m.o.bind_address + ":" + std::to_string(m.port));
  if (m.o.web_port >= 0) {
    if (m.o.web.max_frame == 0) m.o.web.max_frame = uint64_t{m.o.max_payload} + kHeaderSize + kTagSize;
    const std::string address = m.o.web_bind_address.empty() ? m.o.bind_address : m.o.web_bind_address;
    s = listenOn(address, static_cast<uint16_t>(m.o.web_port), &m.web_fd, &m.web_port);
    if (!s) {
      ::close(m.listen_fd);
      m.listen_fd = -1;
      m.port = 0;
      return s;
    }
    m.log(LogLevel::kInfo, std::string("web page and WebSocket on ") + (m.o.web_tls ? "https://" : "http://") +
                               address + ":" + std::to_string(m.web_port) + "/ (WebSocket " +
                               m.o.web.websocket_path + ")");
  }
  return Status::ok();
}

Status Server::poll(int timeout_ms) {
  Impl& m = *impl_;
  if (m.listen_fd < 0) return Status(StatusCode::kInvalidArgument, "server not started");
  int64_t t = m.now();
  m.runTimers(t);
  m.reap();

  std::vector<pollfd> fds;
  std::vector<Connection*> polled;
  fds.reserve(m.conns.size() + 1);
  fds.push_back(pollfd{m.listen_fd, POLLIN, 0});
  fds.push_back(pollfd{m.web_fd, POLLIN, 0});  // a negative fd is ignored by poll(2)
  for (const auto& c : m.conns) {
    short events = POLLIN;
    if (c->pendingOut() > 0) events |= POLLOUT;
    fds.push_back(pollfd{c->fd, events, 0});
    polled.push_back(c.get());
  }
  int wait = std::max(timeout_ms, 0);
  const int64_t deadline = m.nextDeadline();
  if (deadline != INT64_MAX) {
    const int64_t until = std::max<int64_t>(deadline - t, 0);
    wait = static_cast<int>(std::min<int64_t>(wait, (until + 999'999) / 1'000'000));
  }
  const int r = ::poll(fds.data(), fds.size(), wait);
  if (r < 0) {
    if (errno == EINTR) return Status::ok();
    return Status(StatusCode::kIoError, "poll: " + errnoText(errno));
  }
  for (size_t i = 0; i < polled.size(); ++i) {
    Connection* c = polled[i];
    const short re = fds[i + 2].revents;
    if (re == 0 || c->state == Connection::State::kDead) continue;
    if (re & (POLLIN | POLLHUP | POLLERR)) m.readFrom(c);
    if ((re & POLLOUT) && c->state != Connection::State::kDead) m.flush(c);
    if ((re & POLLNVAL) && c->state != Connection::State::kDead) m.closeNow(c);
  }
  const short lre = fds[0].revents;
  if (lre & (POLLERR | POLLNVAL)) return Status(StatusCode::kIoError, "the listening socket failed");
  if (lre & POLLIN) m.acceptAll(m.listen_fd, false);
  const short wre = fds[1].revents;
  if (wre & (POLLERR | POLLNVAL)) return Status(StatusCode::kIoError, "the web listening socket failed");
  if (wre & POLLIN) m.acceptAll(m.web_fd, true);
  t = m.now();
  m.runTimers(t);
  m.reap();
  {
    std::lock_guard<std::mutex> lock(m.stats_mutex);
    m.last_now = t;
  }
  return Status::ok();
}

void Server::stop() {
  Impl& m = *impl_;
  for (const auto& c : m.conns) {
    if (c->alive()) {
      m.closeWithBye(c.get(), ByeCode::kShutdown, "server shutting down", LogLevel::kInfo);
    }
    m.closeNow(c.get());
  }
  m.conns.clear();
  m.source = nullptr;
  if (m.listen_fd >= 0) {
    ::close(m.listen_fd);
    m.listen_fd = -1;
  }
  if (m.web_fd >= 0) {
    ::close(m.web_fd);
    m.web_fd = -1;
  }
}

ServerStats Server::stats() const {
  const Impl& m = *impl_;
  std::lock_guard<std::mutex> lock(m.stats_mutex);
  ServerStats s = m.st;
  size_t recent = 0;
  for (int64_t t : m.frame_times) recent += t >= m.last_now - kFpsWindowNs ? 1 : 0;
  s.fps = static_cast<double>(recent) * 1e9 / static_cast<double>(kFpsWindowNs);
  return s;
}

}  // namespace phone
}  // namespace uni_nav
