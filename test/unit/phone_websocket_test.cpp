// The phone protocol over WebSocket (+ TLS): RFC 6455 framing in memory (accept key, masking, fragmentation,
// control frames, every refusal), the HTTP side (page, upgrade, errors), and the real server over localhost sockets
// with a WebSocket peer built here on OpenSSL's client: the same sessions as TCP, and the TCP path's adversarial
// cases (wrong key, tampered tag, replay, reorder, oversized lengths) over WebSocket, with and without TLS.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/protocol.h"
#include "uni_nav/phone/server.h"
#include "uni_nav/phone/tls.h"
#include "uni_nav/phone/websocket.h"
#include "phone_test_util.h"

namespace uni_nav {
namespace phone {
namespace {

using Bytes = std::vector<uint8_t>;
using test::keyA;
using test::keyB;
using test::rawConnect;
using test::smallJpeg;
using Clock = std::chrono::steady_clock;
constexpr int64_t kMs = 1'000'000;
const uint8_t kMask[4] = {0x37, 0xfa, 0x21, 0x3d};

Bytes bytes(const std::string& s) { return Bytes(s.begin(), s.end()); }
std::string text(const Bytes& b) { return std::string(b.begin(), b.end()); }

Bytes clientFrame(WsOpcode op, const Bytes& payload, bool fin = true) {
  return encodeWsFrame(op, payload.data(), payload.size(), fin, kMask);
}

// ---- framing, in memory ----

TEST(PhoneWebSocket, AcceptKeyOfRfc6455) {
  EXPECT_EQ(webSocketAccept("dGhlIHNhbXBsZSBub25jZQ=="), "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=");  // RFC 6455 1.3
  Bytes out;
  EXPECT_TRUE(base64Decode("dGhlIHNhbXBsZSBub25jZQ==", &out));
  EXPECT_EQ(text(out), "the sample nonce");
  EXPECT_FALSE(base64Decode("dGhlIHNhbXBsZSBub25jZQ=", &out));
  EXPECT_FALSE(base64Decode("dGhl IHNh", &out));
  EXPECT_FALSE(base64Decode("=GhlIHNh", &out));
}

TEST(PhoneWebSocket, MaskedFramesAnyLengthAnySplit) {
  for (size_t n : {size_t{0}, size_t{1}, size_t{125}, size_t{126}, size_t{65535}, size_t{65536}, size_t{200000}}) {
    Bytes payload(n);
    for (size_t i = 0; i < n; ++i) payload[i] = static_cast<uint8_t>(i * 7 + 3);
    const Bytes wire = clientFrame(WsOpcode::kBinary, payload);
    EXPECT_EQ(wire.size(), n + 6 + (n >= 126 ? 2 : 0) + (n > 65535 ? 6 : 0));
    for (size_t chunk : {size_t{1}, size_t{5}, wire.size()}) {
      WsFrameReader r(1 << 20);
      Bytes app;
      std::vector<WsFrameReader::Control> controls;
      for (size_t i = 0; i < wire.size(); i += chunk) {
        ASSERT_TRUE(r.feed(wire.data() + i, std::min(chunk, wire.size() - i), &app, &controls));
      }
      EXPECT_EQ(app, payload) << n << " bytes in chunks of " << chunk;
      EXPECT_TRUE(controls.empty());
      EXPECT_EQ(r.frames(), 1u);
    }
  }
}

TEST(PhoneWebSocket, FragmentsWithAPingBetweenThem) {
  Bytes wire = clientFrame(WsOpcode::kBinary, bytes("UNI"), false);
  const Bytes ping = clientFrame(WsOpcode::kPing, bytes("hi"));
  const Bytes cont1 = clientFrame(WsOpcode::kContinuation, bytes("P"), false);
  const Bytes cont2 = clientFrame(WsOpcode::kContinuation, bytes("!!"), true);
  for (const Bytes* b : {&ping, &cont1, &cont2}) wire.insert(wire.end(), b->begin(), b->end());
  WsFrameReader r(100);
  Bytes app;
  std::vector<WsFrameReader::Control> controls;
  ASSERT_TRUE(r.feed(wire.data(), wire.size(), &app, &controls));
  EXPECT_EQ(text(app), "UNIP!!");
  ASSERT_EQ(controls.size(), 1u);
  EXPECT_EQ(controls[0].opcode, WsOpcode::kPing);
  EXPECT_EQ(text(controls[0].payload), "hi");
}

// Each hostile frame: refused with the close code the RFC asks for, and (for lengths) before any payload.
TEST(PhoneWebSocket, HostileFramesRefused) {
  struct Case {
    const char* what;
    Bytes wire;
    WsClose code;
    const char* reason;
  };
  Bytes unmasked = encodeWsFrame(WsOpcode::kBinary, reinterpret_cast<const uint8_t*>("abc"), 3);
  Bytes rsv = clientFrame(WsOpcode::kBinary, bytes("abc"));
  rsv[0] |= 0x40;
  Bytes nonminimal = {0x82, 0x80 | 126, 0x00, 0x05, 1, 2, 3, 4};
  Bytes top_bit = {0x82, 0x80 | 127, 0x80, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4};
  Bytes huge = {0x82, 0x80 | 127, 0, 0, 0, 0, 0x40, 0, 0, 0, 1, 2, 3, 4};  // 1 GiB declared, nothing sent
  Bytes long_ping = clientFrame(WsOpcode::kPing, Bytes(126, 'x'));
  Bytes frag_ping = clientFrame(WsOpcode::kPing, bytes("x"), false);
  Bytes two_starts = clientFrame(WsOpcode::kBinary, bytes("a"), false);
  const Bytes again = clientFrame(WsOpcode::kBinary, bytes("b"));
  two_starts.insert(two_starts.end(), again.begin(), again.end());
  Bytes op3 = clientFrame(WsOpcode::kBinary, bytes("a"));
  op3[0] = (op3[0] & 0xF0) | 3;
  const std::vector<Case> cases = {
      {"unmasked", unmasked, WsClose::kProtocolError, "unmasked"},
      {"reserved bit", rsv, WsClose::kProtocolError, "reserved bits"},
      {"text", clientFrame(WsOpcode::kText, bytes("hello")), WsClose::kUnsupportedData, "text frame"},
      {"non-minimal length", nonminimal, WsClose::kProtocolError, "non-minimal"},
      {"64-bit top bit", top_bit, WsClose::kProtocolError, "top bit"},
      {"oversized", huge, WsClose::kTooBig, "over the limit of 1000"},
      {"oversized by one", clientFrame(WsOpcode::kBinary, Bytes(1001, 1)), WsClose::kTooBig, "frame of 1001"},
      {"long ping", long_ping, WsClose::kProtocolError, "at most 125"},
      {"fragmented ping", frag_ping, WsClose::kProtocolError, "fragmented control"},
      {"lone continuation", clientFrame(WsOpcode::kContinuation, bytes("a")), WsClose::kProtocolError,
       "continuation frame without"},
      {"new message inside", two_starts, WsClose::kProtocolError, "inside a fragmented"},
      {"opcode 3", op3, WsClose::kProtocolError, "unknown opcode 3"},
  };
  for (const Case& c : cases) {
    WsFrameReader r(1000);
    Bytes app;
    std::vector<WsFrameReader::Control> controls;
    const Status s = r.feed(c.wire.data(), c.wire.size(), &app, &controls);
    EXPECT_FALSE(s) << c.what;
    EXPECT_EQ(r.closeCode(), c.code) << c.what;
    EXPECT_NE(s.message.find(c.reason), std::string::npos) << c.what << ": " << s.message;
    EXPECT_LE(app.size(), 1u) << c.what;  // nothing of the refused frame's payload
    // Sticky.
    const Bytes good = clientFrame(WsOpcode::kBinary, bytes("ok"));
    EXPECT_FALSE(r.feed(good.data(), good.size(), &app, &controls)) << c.what;
  }
  // The exact limit passes.
  WsFrameReader r(1000);
  Bytes app;
  std::vector<WsFrameReader::Control> controls;
  const Bytes at_limit = clientFrame(WsOpcode::kBinary, Bytes(1000, 9));
  EXPECT_TRUE(r.feed(at_limit.data(), at_limit.size(), &app, &controls));
  EXPECT_EQ(app.size(), 1000u);
}

// ---- the HTTP side, in memory (no TLS) ----

WebOptions webOptions() {
  WebOptions o;
  o.page = "<!doctype html><title>phone</title>";
  o.max_frame = 4096;
  return o;
}

std::string upgradeRequest(const std::string& extra = "", const std::string& path = "/ws") {
  return "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1:8443\r\nUpgrade: websocket\r\nConnection: keep-alive, Upgrade\r\n"
         "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" + extra + "\r\n";
}

struct Exchange {
  Status status;
  std::string wire;
  Bytes app;
};

Exchange exchange(StreamFilter* f, const std::string& in) {
  Exchange e;
  Bytes wire;
  e.status = f->receive(reinterpret_cast<const uint8_t*>(in.data()), in.size(), &e.app, &wire);
  e.wire = text(wire);
  return e;
}

TEST(PhoneWebSocket, PageServedThenClosed) {
  auto f = makeWebSocketFilter(webOptions(), nullptr);
  const Exchange e = exchange(f.get(), "GET / HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(e.status.code, StatusCode::kClosed);
  EXPECT_EQ(e.status.message, "page served");
  EXPECT_EQ(e.wire.rfind("HTTP/1.1 200 OK\r\n", 0), 0u) << e.wire;
  EXPECT_NE(e.wire.find("Content-Type: text/html"), std::string::npos);
  EXPECT_NE(e.wire.find("\r\n\r\n<!doctype html><title>phone</title>"), std::string::npos);
  EXPECT_FALSE(f->isOpen());
  auto g = makeWebSocketFilter(webOptions(), nullptr);
  EXPECT_EQ(exchange(g.get(), "GET /favicon.ico HTTP/1.1\r\n\r\n").wire.rfind("HTTP/1.1 404", 0), 0u);
}

TEST(PhoneWebSocket, UpgradeReleasesHeldMessagesAndAnswersPingAndClose) {
  auto f = makeWebSocketFilter(webOptions(), nullptr);
  Bytes wire;
  const Bytes hello = bytes("HELLO-bytes");
  f->send(hello.data(), hello.size(), &wire);
  EXPECT_TRUE(wire.empty());  // held until the upgrade
  Exchange e = exchange(f.get(), upgradeRequest("Origin: https://127.0.0.1:8443\r\n"));
  ASSERT_TRUE(e.status) << e.status.describe();
  EXPECT_EQ(e.wire.rfind("HTTP/1.1 101 Switching Protocols\r\n", 0), 0u) << e.wire;
  EXPECT_NE(e.wire.find("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n"), std::string::npos);
  const std::string held = text(encodeWsFrame(WsOpcode::kBinary, hello.data(), hello.size()));
  EXPECT_EQ(e.wire.substr(e.wire.size() - held.size()), held);
  EXPECT_TRUE(f->isOpen());
  // Data arrives; a ping is answered with a pong of the same payload.
  std::string in = text(clientFrame(WsOpcode::kBinary, bytes("AUTH"))) + text(clientFrame(WsOpcode::kPing, bytes("p")));
  e = exchange(f.get(), in);
  ASSERT_TRUE(e.status);
  EXPECT_EQ(text(e.app), "AUTH");
  EXPECT_EQ(e.wire, text(encodeWsFrame(WsOpcode::kPong, reinterpret_cast<const uint8_t*>("p"), 1)));
  // A close is echoed and ends the exchange.
  const Bytes close_payload = {0x03, 0xE8, 'b', 'y', 'e'};
  e = exchange(f.get(), text(clientFrame(WsOpcode::kClose, close_payload)));
  EXPECT_EQ(e.status.code, StatusCode::kClosed);
  EXPECT_NE(e.status.message.find("1000 bye"), std::string::npos) << e.status.message;
  EXPECT_EQ(e.wire, std::string("\x88\x02\x03\xE8", 4));
}

TEST(PhoneWebSocket, BadUpgradesRefusedWithAnHttpAnswer) {
  struct Case {
    std::string request;
    const char* answer;
  };
  const std::vector<Case> cases = {
      {upgradeRequest("Origin: https://evil.example\r\n"), "HTTP/1.1 403"},
      {"GET /ws HTTP/1.1\r\nHost: x\r\n\r\n", "HTTP/1.1 400"},
      {"POST / HTTP/1.1\r\nHost: x\r\n\r\n", "HTTP/1.1 405"},
      {"GET / HTTP/1.0\r\n\r\n", "HTTP/1.1 505"},
      {"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 8\r\n"
       "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
       "HTTP/1.1 426"},
      {"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
       "Sec-WebSocket-Key: c2hvcnQ=\r\n\r\n",
       "HTTP/1.1 400"},
      {"GET / HTTP/1.1\r\nX: " + std::string(9000, 'a'), "HTTP/1.1 431"},
  };
  for (const Case& c : cases) {
    auto f = makeWebSocketFilter(webOptions(), nullptr);
    const Exchange e = exchange(f.get(), c.request);
    EXPECT_FALSE(e.status) << c.request.substr(0, 60);
    EXPECT_NE(e.status.code, StatusCode::kClosed) << c.request.substr(0, 60);
    EXPECT_EQ(e.wire.rfind(c.answer, 0), 0u) << c.request.substr(0, 60) << " -> " << e.wire.substr(0, 40);
    EXPECT_FALSE(f->isOpen());
  }
}

// ---- the real server over sockets: a WebSocket phone built on ClientSession ----



// A self-signed certificate made once for the whole test program, in a fresh directory.
std::shared_ptr<TlsServerContext> testTls(std::string* fingerprint = nullptr) {
  static std::shared_ptr<TlsServerContext> tls;
  if (!tls) {
    char dir[] = "/tmp/phone_ws_test_XXXXXX";
    EXPECT_NE(::mkdtemp(dir), nullptr);
    SelfSignedOptions so;
    so.dir = std::string(dir) + "/certs";
    CertificatePaths paths;
    const Status s = ensureSelfSignedCertificate(so, &paths);
    EXPECT_TRUE(s) << s.describe();
    EXPECT_TRUE(paths.generated);
    struct stat st;
    EXPECT_EQ(::stat(paths.key_file.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 077, 0u) << "the key must not be readable by others";
    const Status c = TlsServerContext::create(paths.cert_file, paths.key_file, &tls);
    EXPECT_TRUE(c) << c.describe();
    CertificatePaths again;
    EXPECT_TRUE(ensureSelfSignedCertificate(so, &again));
    EXPECT_FALSE(again.generated);  // kept, not remade
  }
  if (fingerprint) *fingerprint = tls->fingerprint();
  return tls;
}

class Harness {
 public:
  explicit Harness(bool tls) {
    ServerOptions o;
    o.bind_address = "127.0.0.1";
    o.key = keyA();
    o.handshake_timeout_ns = 1500 * kMs;
    o.idle_timeout_ns = 800 * kMs;
    o.ping_interval_ns = 100 * kMs;
    o.takeover_silence_ns = 400 * kMs;
    o.linger_ns = 100 * kMs;
    o.max_payload = 64 * 1024;
    o.web_port = 0;
    o.web.page = "<!doctype html>page";
    if (tls) o.web_tls = testTls();
    o.on_frame = [this](ReceivedFrame&& f) {
      std::lock_guard<std::mutex> lock(mutex_);
      frames_.push_back(std::move(f));
    };
    o.on_log = [this](LogLevel, const std::string& line) {
      std::lock_guard<std::mutex> lock(mutex_);
      logs_ += line + "\n";
    };
    server_ = std::make_unique<Server>(std::move(o));
    const Status s = server_->start();
    EXPECT_TRUE(s) << s.describe();
    thread_ = std::thread([this] {
      while (!stop_) EXPECT_TRUE(server_->poll(5));
    });
  }
  ~Harness() {
    stop_ = true;
    thread_.join();
    server_->stop();
    if (std::getenv("PHONE_TEST_LOGS") != nullptr) std::fprintf(stderr, "%s", logs_.c_str());
  }
  size_t frameCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_.size();
  }
  std::vector<ReceivedFrame> frames() {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_;
  }
  ServerStats stats() const { return server_->stats(); }
  uint16_t webPort() const { return server_->webPort(); }
  uint16_t tcpPort() const { return server_->port(); }
  template <typename P>
  bool waitFor(P pred, int timeout_ms = 3000) {
    const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < end && !pred()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return pred();
  }

 private:
  std::unique_ptr<Server> server_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<ReceivedFrame> frames_;
  std::string logs_;
};


// A browser-like WebSocket peer (blocking, OpenSSL client when tls): upgrade, then the protocol through
// ClientSession, with hooks to send whatever bytes a test wants.
class WsPhone {
 public:
  WsPhone(uint16_t port, bool tls, Bytes key = keyA()) : session_(std::move(key), "ws-phone") {
    fd_ = rawConnect(port);
    if (tls) {
      ctx_ = SSL_CTX_new(TLS_client_method());
      ssl_ = SSL_new(ctx_);
      SSL_set_fd(ssl_, fd_);
      EXPECT_EQ(SSL_connect(ssl_), 1) << "TLS handshake";  // the self-signed certificate is not verified here
    }
  }
  ~WsPhone() {
    if (ssl_) SSL_free(ssl_);
    if (ctx_) SSL_CTX_free(ctx_);
    ::close(fd_);
  }

  void write(const Bytes& b) {
    if (ssl_) {
      EXPECT_EQ(SSL_write(ssl_, b.data(), static_cast<int>(b.size())), static_cast<int>(b.size()));
    } else {
      EXPECT_EQ(::send(fd_, b.data(), b.size(), MSG_NOSIGNAL), static_cast<ssize_t>(b.size()));
    }
  }
  // Raw bytes read within timeout_ms (empty: none); *eof when the server closed.
  Bytes readSome(int timeout_ms, bool* eof) {
    *eof = false;
    if (!ssl_ || SSL_pending(ssl_) == 0) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) return {};
    }
    uint8_t buf[16384];
    const int n = ssl_ ? SSL_read(ssl_, buf, sizeof(buf)) : static_cast<int>(::recv(fd_, buf, sizeof(buf), 0));
    if (n <= 0) {
      *eof = true;
      return {};
    }
    return Bytes(buf, buf + n);
  }

  std::string httpGet(const std::string& request) {
    write(bytes(request));
    std::string all;
    bool eof = false;
    const auto end = Clock::now() + std::chrono::seconds(2);
    while (!eof && Clock::now() < end) {
      const Bytes b = readSome(50, &eof);
      all += text(b);
    }
    return all;
  }

  // Upgrade, then HELLO -> AUTH -> AUTH_OK. Returns whether the session is established.
  bool handshake() {
    write(bytes(upgradeRequest()));
    std::string head;
    bool eof = false;
    const auto end = Clock::now() + std::chrono::seconds(2);
    while (head.find("\r\n\r\n") == std::string::npos && !eof && Clock::now() < end) head += text(readSome(50, &eof));
    const size_t e = head.find("\r\n\r\n");
    if (e == std::string::npos || head.rfind("HTTP/1.1 101", 0) != 0) return false;
    const Bytes rest(head.begin() + static_cast<std::ptrdiff_t>(e + 4), head.end());
    absorb(rest);
    while (session_.state() != ClientSession::State::kEstablished && !closed_ && Clock::now() < end) {
      if (!pump(50)) break;
    }
    return session_.state() == ClientSession::State::kEstablished;
  }

  void sendMessage(const Bytes& m) { write(clientFrame(WsOpcode::kBinary, m)); }
  bool makeFrame(uint64_t capture_ns, const Bytes& jpeg, Bytes* out) {
    FrameInfo fi;
    fi.capture_time_ns = capture_ns;
    fi.width = 16;
    fi.height = 16;
    return static_cast<bool>(session_.makeFrame(fi, jpeg.data(), jpeg.size(), out));
  }
  // Reads until the server closes or timeout_ms: PINGs answered; returns the BYE reason ("" when none).
  std::string runUntilClosed(int timeout_ms) {
    const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (!closed_ && Clock::now() < end) pump(20);
    return bye_;
  }
  void pumpFor(int ms) {
    const auto end = Clock::now() + std::chrono::milliseconds(ms);
    while (!closed_ && Clock::now() < end) pump(10);
  }
  bool closed() const { return closed_; }
  uint16_t closeCode() const { return close_code_; }
  const std::string& bye() const { return bye_; }

 private:
  bool pump(int timeout_ms) {
    bool eof = false;
    const Bytes b = readSome(timeout_ms, &eof);
    if (eof) {
      closed_ = true;
      return false;
    }
    absorb(b);
    return true;
  }

  // Server frames (unmasked) -> binary payloads -> protocol messages.
  void absorb(const Bytes& b) {
    wire_.insert(wire_.end(), b.begin(), b.end());
    while (wire_.size() >= 2) {
      size_t len = wire_[1] & 0x7F, p = 2;
      if (len == 126) {
        if (wire_.size() < 4) return;
        len = (size_t{wire_[2]} << 8) | wire_[3];
        p = 4;
      } else if (len == 127) {
        if (wire_.size() < 10) return;
        len = 0;
        for (int i = 0; i < 8; ++i) len = (len << 8) | wire_[2 + i];
        p = 10;
      }
      EXPECT_EQ(wire_[1] & 0x80, 0) << "server frames are unmasked";
      if (wire_.size() < p + len) return;
      const uint8_t op = wire_[0] & 0x0F;
      const Bytes payload(wire_.begin() + static_cast<std::ptrdiff_t>(p),
                          wire_.begin() + static_cast<std::ptrdiff_t>(p + len));
      wire_.erase(wire_.begin(), wire_.begin() + static_cast<std::ptrdiff_t>(p + len));
      if (op == 8) {
        close_code_ = payload.size() >= 2 ? static_cast<uint16_t>((payload[0] << 8) | payload[1]) : 1005;
        continue;
      }
      if (op == 10) {  // the answer to our ping
        ++pongs_;
        continue;
      }
      ASSERT_EQ(op, 2) << "binary frames only";
      EXPECT_TRUE(parser_.feed(payload.data(), payload.size(), [this](Message&& m) { return onMessage(std::move(m)); }));
    }
  }

  Status onMessage(Message&& m) {
    if (m.type == MessageType::kBye) {
      Bye b;
      if (decodeBye(m.payload.data(), m.payload.size(), &b)) bye_ = b.reason;
      return Status::ok();
    }
    ClientEvent ev;
    Status s = session_.handle(std::move(m), &ev);
    if (!s) return s;
    if (ev.kind == ClientEvent::Kind::kHello) sendMessage(ev.reply);
    if (ev.kind == ClientEvent::Kind::kPing) {
      Bytes pong;
      const uint64_t t = static_cast<uint64_t>(Clock::now().time_since_epoch().count());
      if (session_.makePong(ev.ping, t, t, &pong)) sendMessage(pong);
    }
    return Status::ok();
  }

  int fd_ = -1;
  SSL_CTX* ctx_ = nullptr;
  SSL* ssl_ = nullptr;
  ClientSession session_;
  Parser parser_{kHandshakeMaxPayload};
  Bytes wire_;
  bool closed_ = false;
  uint16_t close_code_ = 0;
  std::string bye_;

 public:
  int pongs_ = 0;
};

class PhoneWebSocketServer : public ::testing::TestWithParam<bool> {};

TEST_P(PhoneWebSocketServer, FramesDeliveredInOrderWithFragmentsAndPings) {
  Harness h(GetParam());
  WsPhone p(h.webPort(), GetParam());
  ASSERT_TRUE(p.handshake());
  const Bytes jpeg = smallJpeg(9);
  for (uint64_t i = 1; i <= 5; ++i) {
    Bytes m;
    ASSERT_TRUE(p.makeFrame(1000 * i, jpeg, &m));
    if (i == 3) {  // split over three frames with a ping between them: still one protocol message
      const size_t a = m.size() / 3, b = 2 * m.size() / 3;
      p.write(clientFrame(WsOpcode::kBinary, Bytes(m.begin(), m.begin() + a), false));
      p.write(clientFrame(WsOpcode::kPing, bytes("x")));
      p.write(clientFrame(WsOpcode::kContinuation, Bytes(m.begin() + a, m.begin() + b), false));
      p.write(clientFrame(WsOpcode::kContinuation, Bytes(m.begin() + b, m.end())));
    } else {
      p.sendMessage(m);
    }
    p.pumpFor(20);
  }
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == 5; })) << h.frameCount();
  const auto frames = h.frames();
  for (size_t i = 0; i < frames.size(); ++i) {
    if (i > 0) {
      EXPECT_GT(frames[i].frame.info.seq, frames[i - 1].frame.info.seq);  // PONGs share the counter
    }
    EXPECT_EQ(frames[i].frame.info.capture_time_ns, 1000 * (i + 1));
    EXPECT_EQ(frames[i].frame.jpeg, jpeg);
    EXPECT_EQ(frames[i].peer.rfind("127.0.0.1:", 0), 0u);
  }
  EXPECT_EQ(p.pongs_, 1);  // our WebSocket ping between the fragments was answered
  p.pumpFor(300);  // PINGs answered over the WebSocket: the clock syncs
  EXPECT_GT(h.stats().pongs, 0u);
  EXPECT_EQ(h.stats().web_connections, 1u);
  EXPECT_EQ(h.stats().sessions, 1u);
}

TEST_P(PhoneWebSocketServer, WrongKeyRefusedWithTheReason) {
  Harness h(GetParam());
  WsPhone p(h.webPort(), GetParam(), keyB());
  EXPECT_FALSE(p.handshake());
  const std::string bye = p.runUntilClosed(2000);
  EXPECT_NE(bye.find("auth"), std::string::npos) << bye;
  EXPECT_TRUE(p.closed());
  EXPECT_EQ(p.closeCode(), 1000);  // the WebSocket closes cleanly after the BYE
  EXPECT_TRUE(h.waitFor([&] { return h.stats().auth_failures == 1; }));
  EXPECT_EQ(h.frameCount(), 0u);
}

TEST_P(PhoneWebSocketServer, TamperedReplayedAndReorderedFramesRefused) {
  Harness h(GetParam());
  const Bytes jpeg = smallJpeg(5);
  {  // tampered: one JPEG byte flipped after sealing
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    Bytes m;
    ASSERT_TRUE(p.makeFrame(1, jpeg, &m));
    m[kHeaderSize + kFrameFixedSize + 3] ^= 1;
    p.sendMessage(m);
    EXPECT_NE(p.runUntilClosed(2000).find("bad tag"), std::string::npos) << p.bye();
  }
  {  // replayed: the same sealed frame twice
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    Bytes m;
    ASSERT_TRUE(p.makeFrame(2, jpeg, &m));
    p.sendMessage(m);
    p.sendMessage(m);
    EXPECT_NE(p.runUntilClosed(2000).find("replay"), std::string::npos) << p.bye();
  }
  {  // reordered: seq 2 before seq 1
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    Bytes m1, m2;
    ASSERT_TRUE(p.makeFrame(3, jpeg, &m1));
    ASSERT_TRUE(p.makeFrame(4, jpeg, &m2));
    p.sendMessage(m2);
    p.sendMessage(m1);
    EXPECT_NE(p.runUntilClosed(2000).find("replay"), std::string::npos) << p.bye();
  }
  ASSERT_TRUE(h.waitFor([&] {
    auto s = h.stats();
    return s.protocol_errors[StatusCode::kBadTag] == 1 && s.protocol_errors[StatusCode::kReplay] == 2;
  }));
  EXPECT_EQ(h.frameCount(), 2u);  // the first of the replayed pair, and seq 2 of the reordered pair
}

TEST_P(PhoneWebSocketServer, OversizedLengthsRefusedBeforeTheBody) {
  Harness h(GetParam());
  {  // a protocol message declaring more than max_payload: refused by the same parser check as on TCP
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    const auto header = encodeHeader(MessageType::kFrame, 100u << 20);
    p.sendMessage(Bytes(header.begin(), header.end()));
    EXPECT_NE(p.runUntilClosed(2000).find("104857600"), std::string::npos) << p.bye();
  }
  {  // a WebSocket frame declaring 1 GiB: closed 1009 from its header, counted
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    p.write({0x82, 0x80 | 127, 0, 0, 0, 0, 0x40, 0, 0, 0, 1, 2, 3, 4});
    EXPECT_NE(p.runUntilClosed(2000).find("over the limit"), std::string::npos) << p.bye();
    EXPECT_EQ(p.closeCode(), 1009);
  }
  {  // unmasked: 1002
    WsPhone p(h.webPort(), GetParam());
    ASSERT_TRUE(p.handshake());
    p.write(encodeWsFrame(WsOpcode::kBinary, reinterpret_cast<const uint8_t*>("xyz"), 3));
    EXPECT_NE(p.runUntilClosed(2000).find("unmasked"), std::string::npos) << p.bye();
    EXPECT_EQ(p.closeCode(), 1002);
  }
  ASSERT_TRUE(h.waitFor([&] {
    auto s = h.stats();
    return s.protocol_errors[StatusCode::kTooLarge] == 1 && s.websocket_oversized == 1 && s.web_errors == 2;
  }));
  EXPECT_EQ(h.frameCount(), 0u);
}

TEST_P(PhoneWebSocketServer, PageServedAndOneSourceAcrossBothListeners) {
  Harness h(GetParam());
  {
    WsPhone page(h.webPort(), GetParam());
    const std::string r = page.httpGet("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    EXPECT_EQ(r.rfind("HTTP/1.1 200 OK", 0), 0u) << r.substr(0, 80);
    EXPECT_NE(r.find("<!doctype html>page"), std::string::npos);
  }
  EXPECT_TRUE(h.waitFor([&] { return h.stats().pages_served == 1; }));
  // A web source streaming: a TCP phone that authenticates is busy, as a second TCP phone would be.
  WsPhone p(h.webPort(), GetParam());
  ASSERT_TRUE(p.handshake());
  const Bytes jpeg = smallJpeg(1);
  Bytes m;
  ASSERT_TRUE(p.makeFrame(1, jpeg, &m));
  p.sendMessage(m);
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == 1; }));
  const int fd = rawConnect(h.tcpPort());
  ClientSession tcp(keyA(), "tcp-phone");
  Parser parser(kHandshakeMaxPayload);
  std::string bye;
  const auto end = Clock::now() + std::chrono::seconds(2);
  while (bye.empty() && Clock::now() < end) {
    p.pumpFor(10);  // the web phone answers its PINGs meanwhile
    pollfd pf{fd, POLLIN, 0};
    if (::poll(&pf, 1, 10) <= 0) continue;
    uint8_t buf[1024];
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) break;
    ASSERT_TRUE(parser.feed(buf, static_cast<size_t>(n), [&](Message&& msg) {
      if (msg.type == MessageType::kBye) {
        Bye b;
        if (decodeBye(msg.payload.data(), msg.payload.size(), &b)) bye = b.reason;
        return Status::ok();
      }
      ClientEvent ev;
      Status s = tcp.handle(std::move(msg), &ev);
      if (s && ev.kind == ClientEvent::Kind::kHello) {
        EXPECT_EQ(::send(fd, ev.reply.data(), ev.reply.size(), MSG_NOSIGNAL), static_cast<ssize_t>(ev.reply.size()));
      }
      return s;
    }));
  }
  ::close(fd);
  EXPECT_NE(bye.find("another source is active (web 127.0.0.1"), std::string::npos) << bye;
  EXPECT_EQ(h.stats().busy_rejections, 1u);
}

INSTANTIATE_TEST_SUITE_P(PlainAndTls, PhoneWebSocketServer, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "Tls" : "Plain"; });

TEST(PhoneWebSocket, PlainClientOnTheTlsPortRefused) {
  Harness h(true);
  WsPhone p(h.webPort(), false);
  p.write(bytes(upgradeRequest()));
  bool eof = false;
  const auto end = Clock::now() + std::chrono::seconds(2);
  while (!eof && Clock::now() < end) (void)p.readSome(50, &eof);
  EXPECT_TRUE(eof);
  EXPECT_TRUE(h.waitFor([&] { return h.stats().web_errors == 1; }));
}

// A browser's spare connection (TLS done, no request) is closed at the handshake timeout without counting a
// timeout; one that sent half a request counts.
TEST(PhoneWebSocket, UnusedBrowserConnectionsClosedQuietly) {
  Harness h(true);
  WsPhone idle(h.webPort(), true), half(h.webPort(), true);
  half.write(bytes("GET /ws HTTP/1.1\r\n"));
  bool eof_idle = false, eof_half = false;
  const auto end = Clock::now() + std::chrono::seconds(3);
  while ((!eof_idle || !eof_half) && Clock::now() < end) {
    if (!eof_idle) (void)idle.readSome(20, &eof_idle);
    if (!eof_half) (void)half.readSome(20, &eof_half);
  }
  EXPECT_TRUE(eof_idle && eof_half);
  EXPECT_TRUE(h.waitFor([&] { return h.stats().timeouts == 1; }));
  EXPECT_EQ(h.stats().timeouts, 1u);
}

TEST(PhoneWebSocket, PageUrlCarriesTheKeyInTheFragment) {
  const Bytes key = {0x00, 0x01, 0xab, 0xff};
  EXPECT_EQ(phonePageUrl("192.168.1.5", 8443, key), "https://192.168.1.5:8443/#key=0001abff");
  EXPECT_EQ(phonePageUrl("fe80::1", 8443, key, false), "http://[fe80::1]:8443/#key=0001abff");
  for (const std::string& ip : localIpv4Addresses()) EXPECT_NE(ip.rfind("127.", 0), 0u) << ip;
}

TEST(PhoneWebSocket, CertificateFilesRefusedClearly) {
  std::shared_ptr<TlsServerContext> t;
  const Status s = TlsServerContext::create("/nonexistent/cert.pem", "/nonexistent/key.pem", &t);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("/nonexistent/cert.pem"), std::string::npos) << s.message;
  std::string fp;
  testTls(&fp);
  EXPECT_EQ(fp.size(), 32u * 3 - 1) << fp;  // AB:CD:... of a SHA-256
}

}  // namespace
}  // namespace phone
}  // namespace uni_nav
