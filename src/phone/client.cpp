#include "uni_nav/phone/client.h"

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
#include <chrono>
#include <cstring>
#include <thread>

namespace uni_nav {
namespace phone {

int64_t monotonicNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

namespace {

int remainingMs(int64_t deadline_ns) {
  const int64_t left = deadline_ns - monotonicNs();
  if (left <= 0) return 0;
  return static_cast<int>(std::min<int64_t>((left + 999'999) / 1'000'000, 1 << 30));
}

// Connects a non-blocking socket within the deadline; -1 and *error on failure.
int connectTo(const std::string& host, uint16_t port, const std::string& local_address, int64_t deadline_ns,
              std::string* error) {
  addrinfo hints;
  std::memset(&hints, 0, sizeof(hints));
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* res = nullptr;
  const std::string port_text = std::to_string(port);
  const int gai = getaddrinfo(host.c_str(), port_text.c_str(), &hints, &res);
  if (gai != 0) {
    *error = "cannot resolve " + host + ": " + gai_strerror(gai);
    return -1;
  }
  int fd = -1;
  *error = "no address for " + host;
  for (addrinfo* a = res; a != nullptr && fd < 0; a = a->ai_next) {
    const int s = ::socket(a->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (s < 0) {
      *error = std::string("socket: ") + std::strerror(errno);
      continue;
    }
    if (!local_address.empty()) {
      addrinfo lh;
      std::memset(&lh, 0, sizeof(lh));
      lh.ai_family = a->ai_family;
      lh.ai_socktype = SOCK_STREAM;
      lh.ai_flags = AI_NUMERICHOST | AI_PASSIVE;
      addrinfo* local = nullptr;
      if (getaddrinfo(local_address.c_str(), nullptr, &lh, &local) != 0 || local == nullptr ||
          ::bind(s, local->ai_addr, local->ai_addrlen) != 0) {
        *error = "cannot bind to the local address " + local_address;
        if (local) freeaddrinfo(local);
        ::close(s);
        continue;
      }
      freeaddrinfo(local);
    }
    int rc = ::connect(s, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{s, POLLOUT, 0};
      const int pr = ::poll(&p, 1, remainingMs(deadline_ns));
      if (pr == 1) {
        int err = 0;
        socklen_t len = sizeof(err);
        getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len);
        rc = err == 0 ? 0 : -1;
        errno = err;
      } else {
        if (pr == 0) errno = ETIMEDOUT;
        rc = -1;
      }
    }
    if (rc == 0) {
      fd = s;
    } else {
      *error = "cannot connect to " + host + ":" + port_text + ": " + std::strerror(errno);
      ::close(s);
    }
  }
  freeaddrinfo(res);
  if (fd >= 0) {
    int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  }
  return fd;
}

}  // namespace

Client::Client(ClientOptions options) : o_(std::move(options)), parser_(kHandshakeMaxPayload), buf_(64 * 1024) {
  session_ = std::make_unique<ClientSession>(o_.key, o_.client_id);
}

Client::~Client() { close(); }

int64_t Client::now() const { return o_.clock ? o_.clock() : monotonicNs(); }

Status Client::failed(Status s) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  established_ = false;
  return s;
}

Status Client::byeStatus() const {
  StatusCode code = StatusCode::kClosed;
  switch (static_cast<ByeCode>(last_bye_.code)) {
    case ByeCode::kAuthFailed: code = StatusCode::kAuthFailed; break;
    case ByeCode::kBusy: code = StatusCode::kBusy; break;
    case ByeCode::kTimeout: code = StatusCode::kTimeout; break;
    case ByeCode::kTooLarge: code = StatusCode::kTooLarge; break;
    default: break;
  }
  return Status(code, std::string("the server said BYE (") + toString(static_cast<ByeCode>(last_bye_.code)) +
                          "): " + last_bye_.reason);
}

Status Client::connect() {
  close();
  session_ = std::make_unique<ClientSession>(o_.key, o_.client_id);
  parser_ = Parser(session_->receiveLimit());
  got_bye_ = false;
  last_bye_ = Bye();
  pings_answered_ = 0;
  const int64_t deadline = monotonicNs() + static_cast<int64_t>(o_.connect_timeout_ms) * 1'000'000;
  std::string error;
  fd_ = connectTo(o_.host, o_.port, o_.local_address, deadline, &error);
  if (fd_ < 0) return Status(StatusCode::kIoError, error);
  while (!established_) {
    const int left = remainingMs(deadline);
    if (left <= 0) return failed(Status(StatusCode::kTimeout, "no AUTH_OK from the server in time"));
    Status s = readOnce(left);
    if (!s) return s;
  }
  return Status::ok();
}

Status Client::sendAll(const uint8_t* data, size_t size) {
  if (fd_ < 0) return Status(StatusCode::kClosed, "not connected");
  const int64_t deadline = monotonicNs() + static_cast<int64_t>(o_.io_timeout_ms) * 1'000'000;
  size_t pos = 0;
  while (pos < size) {
    size_t chunk = size - pos;
    if (o_.write_chunk > 0) chunk = std::min(chunk, o_.write_chunk);
    pollfd p{fd_, POLLOUT, 0};
    const int r = ::poll(&p, 1, remainingMs(deadline));
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) return failed(Status(StatusCode::kTimeout, "send timed out (the server does not read)"));
    const ssize_t n = ::send(fd_, data + pos, chunk, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
      return failed(Status(StatusCode::kClosed, std::string("the server closed the connection (send: ") +
                                                    std::strerror(errno) + ")"));
    }
    pos += static_cast<size_t>(n);
    if (o_.write_chunk > 0 && o_.write_chunk_delay_ns > 0 && pos < size) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(o_.write_chunk_delay_ns));
    }
  }
  return Status::ok();
}

Status Client::readOnce(int timeout_ms) {
  if (fd_ < 0) return got_bye_ ? byeStatus() : Status(StatusCode::kClosed, "not connected");
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, std::max(timeout_ms, 0));
  if (r < 0) return errno == EINTR ? Status::ok() : failed(Status(StatusCode::kIoError, "poll failed"));
  if (r == 0) return Status::ok();
  for (;;) {
    const ssize_t n = ::recv(fd_, buf_.data(), buf_.size(), MSG_DONTWAIT);
    if (n > 0) {
      const int64_t t = now();
      Status s = parser_.feed(buf_.data(), static_cast<size_t>(n),
                              [this, t](Message&& m) { return onMessage(std::move(m), t); });
      if (!s) return failed(std::move(s));
      continue;
    }
    if (n == 0) {
      return failed(got_bye_ ? byeStatus() : Status(StatusCode::kClosed, "the server closed the connection"));
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return Status::ok();
    return failed(Status(StatusCode::kClosed, std::string("connection lost: ") + std::strerror(errno)));
  }
}

Status Client::onMessage(Message&& m, int64_t t) {
  ClientEvent ev;
  Status s = session_->handle(std::move(m), &ev);
  if (!s) return s;
  switch (ev.kind) {
    case ClientEvent::Kind::kHello: return sendAll(ev.reply.data(), ev.reply.size());
    case ClientEvent::Kind::kAuthenticated: established_ = true; break;
    case ClientEvent::Kind::kPing: {
      if (!o_.answer_pings) break;
      std::vector<uint8_t> pong;
      const int64_t t3 = now();
      if (t < 0 || t3 < 0) return Status(StatusCode::kInvalidArgument, "negative phone clock");
      s = session_->makePong(ev.ping, static_cast<uint64_t>(t), static_cast<uint64_t>(t3), &pong);
      if (!s) return s;
      s = sendAll(pong.data(), pong.size());
      if (!s) return s;
      ++pings_answered_;
      break;
    }
    case ClientEvent::Kind::kBye:
      got_bye_ = true;
      last_bye_ = ev.bye;
      return byeStatus();
    case ClientEvent::Kind::kNone: break;
  }
  return Status::ok();
}

Status Client::makeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, std::vector<uint8_t>* out,
                         uint64_t* seq) {
  if (!connected()) return got_bye_ ? byeStatus() : Status(StatusCode::kClosed, "not connected");
  return session_->makeFrame(info, jpeg, jpeg_size, out, seq);
}

Status Client::sendFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, uint64_t* seq) {
  Status s = service(0);
  if (!s) return s;
  std::vector<uint8_t> msg;
  s = makeFrame(info, jpeg, jpeg_size, &msg, seq);
  if (!s) return s;
  s = sendAll(msg.data(), msg.size());
  if (!s) {
    // The server may have said why before closing.
    if (got_bye_) return byeStatus();
  }
  return s;
}

Status Client::sendRaw(const uint8_t* data, size_t size) { return sendAll(data, size); }

Status Client::service(int timeout_ms) {
  if (fd_ < 0) return got_bye_ ? byeStatus() : Status(StatusCode::kClosed, "not connected");
  return readOnce(timeout_ms);
}

void Client::close() {
  if (fd_ < 0) return;
  if (established_) {
    Bye bye;
    bye.code = static_cast<uint16_t>(ByeCode::kNormal);
    bye.reason = "client closing";
    const std::vector<uint8_t> msg = encodeBye(bye);
    (void)::send(fd_, msg.data(), msg.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  }
  (void)failed(Status::ok());
}

void Client::abort() { (void)failed(Status::ok()); }

}  // namespace phone
}  // namespace uni_nav
