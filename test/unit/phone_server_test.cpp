// Phone RGB server over real localhost sockets: good frames delivered in order, nothing from a sender without the
// key, garbage, oversized and replayed messages, slow and stalled clients, two clients at once, disconnect and
// reconnect, half-open sources, handshake timeouts and the pending-connection limit, clock sync.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <arpa/inet.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "uni_nav/phone/client.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/latest_frame.h"
#include "uni_nav/phone/server.h"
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


int64_t monoNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
}


// A server polled on its own thread; frames and log lines collected.
class Harness {
 public:
  explicit Harness(ServerOptions o = defaults()) {
    o.on_frame = [this](ReceivedFrame&& f) {
      std::lock_guard<std::mutex> lock(mutex_);
      frames_.push_back(std::move(f));
    };
    o.on_log = [this](LogLevel, const std::string& line) {
      std::lock_guard<std::mutex> lock(mutex_);
      logs_.push_back(line);
    };
    server_ = std::make_unique<Server>(std::move(o));
    const Status s = server_->start();
    EXPECT_TRUE(s) << s.describe();
    thread_ = std::thread([this] {
      while (!stop_) {
        const Status ps = server_->poll(5);
        if (!ps) ADD_FAILURE() << ps.describe();
        polls_++;
      }
    });
  }
  ~Harness() {
    stop_ = true;
    thread_.join();
    server_->stop();
    if (std::getenv("PHONE_TEST_LOGS") != nullptr) std::fprintf(stderr, "%s", logs().c_str());
  }

  static ServerOptions defaults() {
    ServerOptions o;
    o.bind_address = "127.0.0.1";
    o.port = 0;
    o.key = keyA();
    o.handshake_timeout_ns = 1000 * kMs;
    o.idle_timeout_ns = 600 * kMs;
    o.ping_interval_ns = 100 * kMs;
    o.takeover_silence_ns = 400 * kMs;
    o.linger_ns = 100 * kMs;
    return o;
  }

  ClientOptions client(const Bytes& key = keyA()) const {
    ClientOptions c;
    c.host = "127.0.0.1";
    c.port = server_->port();
    c.key = key;
    c.client_id = "test-phone";
    c.connect_timeout_ms = 2000;
    c.io_timeout_ms = 2000;
    return c;
  }

  std::vector<ReceivedFrame> frames() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_;
  }
  size_t frameCount() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_.size();
  }
  std::string logs() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string all;
    for (const auto& l : logs_) all += l + "\n";
    return all;
  }
  ServerStats stats() const { return server_->stats(); }
  uint16_t port() const { return server_->port(); }
  uint64_t polls() const { return polls_; }

  // Waits until pred() or timeout; returns pred().
  template <typename P>
  bool waitFor(P pred, int timeout_ms = 3000) const {
    const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < end) {
      if (pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return pred();
  }

 private:
  std::unique_ptr<Server> server_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> polls_{0};
  mutable std::mutex mutex_;
  std::vector<ReceivedFrame> frames_;
  std::vector<std::string> logs_;
};


void rawSend(int fd, const void* data, size_t n) {
  EXPECT_EQ(::send(fd, data, n, MSG_NOSIGNAL), static_cast<ssize_t>(n));
}

// Reads messages until the server closes (or timeout_ms); *closed says whether it did.
std::vector<Message> readUntilClosed(int fd, int timeout_ms, bool* closed) {
  Parser parser(kHandshakeMaxPayload);
  std::vector<Message> out;
  *closed = false;
  const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
  uint8_t buf[4096];
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) {
      *closed = true;
      break;
    }
    EXPECT_TRUE(parser.feed(buf, static_cast<size_t>(n), &out));
  }
  return out;
}

std::string byeReason(const std::vector<Message>& msgs) {
  for (const Message& m : msgs) {
    if (m.type != MessageType::kBye) continue;
    Bye b;
    if (decodeBye(m.payload.data(), m.payload.size(), &b)) return b.reason;
  }
  return "<no BYE>";
}

FrameInfo info(uint64_t capture_ns) {
  FrameInfo f;
  f.capture_time_ns = capture_ns;
  f.width = 16;
  f.height = 16;
  return f;
}

// Sends frames until stop, answering PINGs (a live phone).
void streamUntil(Client* c, const std::atomic<bool>* stop, std::atomic<int>* sent) {
  const Bytes jpeg = smallJpeg(10);
  while (!*stop) {
    if (!c->sendFrame(info(static_cast<uint64_t>(monoNs())), jpeg.data(), jpeg.size())) return;
    ++*sent;
    (void)c->service(20);
  }
}

// ---------------------------------------------------------------------------------------------------------------

TEST(PhoneServer, GoodFramesDeliveredInOrder) {
  Harness h;
  Client c(h.client());
  ASSERT_TRUE(c.connect());
  EXPECT_EQ(c.hello().server_id, "uni_nav");
  EXPECT_EQ(c.hello().max_payload, kDefaultMaxPayload);
  std::vector<uint64_t> seqs;
  std::vector<Bytes> jpegs;
  for (int i = 0; i < 30; ++i) {
    jpegs.push_back(smallJpeg(static_cast<uint8_t>(i * 8)));
    FrameInfo f = info(1'000'000'000ull + static_cast<uint64_t>(i) * 33 * kMs);
    f.has_intrinsics = i % 2 == 0;
    f.intrinsics = Intrinsics{20, 21, 8, 8};
    uint64_t seq = 0;
    ASSERT_TRUE(c.sendFrame(f, jpegs.back().data(), jpegs.back().size(), &seq));
    seqs.push_back(seq);
  }
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == 30; })) << h.frameCount() << "\n" << h.logs();
  const auto frames = h.frames();
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].frame.info.seq, seqs[i]);
    EXPECT_EQ(frames[i].frame.jpeg, jpegs[i]);
    EXPECT_EQ(frames[i].frame.info.capture_time_ns, 1'000'000'000ull + i * 33 * kMs);
    EXPECT_EQ(frames[i].frame.info.has_intrinsics, i % 2 == 0);
    EXPECT_EQ(frames[i].client_id, "test-phone");
    EXPECT_EQ(frames[i].session, 1u);
    if (i > 0) {
      EXPECT_GE(frames[i].receive_time_ns, frames[i - 1].receive_time_ns);
    }
    Image im;
    ASSERT_TRUE(decodeJpeg(frames[i].frame.jpeg.data(), frames[i].frame.jpeg.size(), JpegDecodeOptions(), &im));
    EXPECT_EQ(im.width, 16);
  }
  const ServerStats st = h.stats();
  EXPECT_EQ(st.frames, 30u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.auth_failures, 0u);
  EXPECT_TRUE(st.source_active);
  EXPECT_EQ(st.source_id, "test-phone");
  EXPECT_TRUE(st.protocol_errors.empty());
  EXPECT_GT(st.fps, 0.0);
  c.close();
  ASSERT_TRUE(h.waitFor([&] { return !h.stats().source_active; }));
  EXPECT_EQ(h.stats().disconnects, 1u);
}

TEST(PhoneServer, ClockOffsetRecoveredOverSockets) {
  Harness h;
  ClientOptions co = h.client();
  const int64_t offset = 1'234'000'000;
  std::mt19937 rng(5);
  std::mutex rng_mutex;
  int64_t last = 0;
  co.clock = [&] {  // the phone's monotonic clock: offset + reading jitter, still monotonic
    std::lock_guard<std::mutex> lock(rng_mutex);
    const int64_t t = monoNs() + offset + static_cast<int64_t>(rng() % 300'000);
    last = std::max(last, t);
    return last;
  };
  Client c(co);
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(1);
  const auto end = Clock::now() + std::chrono::milliseconds(700);
  while (Clock::now() < end) {
    ASSERT_TRUE(c.sendFrame(info(static_cast<uint64_t>(co.clock())), jpeg.data(), jpeg.size()));
    ASSERT_TRUE(c.service(30));
  }
  ASSERT_TRUE(h.waitFor([&] { return h.stats().clock_samples >= 4; })) << h.logs();
  const ServerStats st = h.stats();
  EXPECT_TRUE(st.clock_valid);
  EXPECT_GE(c.pingsAnswered(), 4u);
  EXPECT_LT(std::llabs(st.clock_offset_ns - offset), 2 * kMs) << st.clock_offset_ns;
  EXPECT_LT(st.clock_uncertainty_ns, 2 * kMs);
  // Later frames carry capture times on the laptop clock: a little before they were received.
  const auto frames = h.frames();
  ASSERT_FALSE(frames.empty());
  const ReceivedFrame& f = frames.back();
  EXPECT_TRUE(f.clock_synced);
  EXPECT_LE(f.capture_time_laptop_ns, f.receive_time_ns + 2 * kMs);
  EXPECT_GT(f.capture_time_laptop_ns, f.receive_time_ns - 100 * kMs);
}

TEST(PhoneServer, WrongKeyNeverDelivered) {
  Harness h;
  Client bad(h.client(keyB()));
  const Status s = bad.connect();
  EXPECT_EQ(s.code, StatusCode::kAuthFailed) << s.describe();
  EXPECT_NE(s.message.find("authentication failed"), std::string::npos) << s.message;
  EXPECT_FALSE(bad.connected());
  EXPECT_EQ(bad.sendFrame(info(1), smallJpeg(1).data(), 10).code, StatusCode::kAuthFailed);

  // A peer that skips the handshake and sends frames with made-up tags.
  const int fd = rawConnect(h.port());
  const Bytes jpeg = smallJpeg(2);
  FrameInfo f = info(1);
  f.seq = 1;
  const Bytes frame = encodeFrame(f, jpeg.data(), jpeg.size(), Digest{});
  rawSend(fd, frame.data(), frame.size());
  bool closed = false;
  const auto msgs = readUntilClosed(fd, 2000, &closed);
  ::close(fd);
  EXPECT_TRUE(closed);
  EXPECT_NE(byeReason(msgs).find("too large"), std::string::npos) << byeReason(msgs);  // over the pre-auth limit

  ASSERT_TRUE(h.waitFor([&] { return h.stats().auth_failures == 1; })) << h.logs();
  EXPECT_EQ(h.frameCount(), 0u);
  EXPECT_EQ(h.stats().sessions, 0u);
  EXPECT_NE(h.logs().find("authentication failed"), std::string::npos) << h.logs();
}

TEST(PhoneServer, GarbageClosedWithAClearError) {
  Harness h;
  const int fd = rawConnect(h.port());
  const char http[] = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
  rawSend(fd, http, sizeof(http) - 1);
  bool closed = false;
  const auto msgs = readUntilClosed(fd, 2000, &closed);
  ::close(fd);
  EXPECT_TRUE(closed);
  ASSERT_GE(msgs.size(), 2u);
  EXPECT_EQ(msgs[0].type, MessageType::kHello);
  EXPECT_NE(byeReason(msgs).find("offset 0: bad magic"), std::string::npos) << byeReason(msgs);
  ASSERT_TRUE(h.waitFor([&] { return h.stats().protocol_errors[StatusCode::kBadMagic] == 1; })) << h.logs();
  EXPECT_NE(h.logs().find("127.0.0.1:"), std::string::npos);
  // The server is fine afterwards.
  Client c(h.client());
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(3);
  ASSERT_TRUE(c.sendFrame(info(5), jpeg.data(), jpeg.size()));
  EXPECT_TRUE(h.waitFor([&] { return h.frameCount() == 1; }));
}

TEST(PhoneServer, OversizedLengthRejectedBeforeTheBody) {
  Harness h;
  Client c(h.client());
  ASSERT_TRUE(c.connect());
  const auto header = encodeHeader(MessageType::kFrame, 100u << 20);
  ASSERT_TRUE(c.sendRaw(header.data(), header.size()));
  Status s;
  const auto end = Clock::now() + std::chrono::seconds(2);
  while (s.isOk() && Clock::now() < end) s = c.service(20);
  EXPECT_EQ(s.code, StatusCode::kTooLarge) << s.describe();
  EXPECT_NE(s.message.find("104857600"), std::string::npos) << s.message;
  ASSERT_TRUE(h.waitFor([&] { return h.stats().protocol_errors[StatusCode::kTooLarge] == 1; }));
  EXPECT_EQ(h.frameCount(), 0u);
}

TEST(PhoneServer, ReplayedFrameRejectedOverTheWire) {
  Harness h;
  Client c(h.client());
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(4);
  Bytes msg;
  ASSERT_TRUE(c.makeFrame(info(7), jpeg.data(), jpeg.size(), &msg));
  ASSERT_TRUE(c.sendRaw(msg.data(), msg.size()));
  ASSERT_TRUE(c.sendRaw(msg.data(), msg.size()));
  Status s;
  const auto end = Clock::now() + std::chrono::seconds(2);
  while (s.isOk() && Clock::now() < end) s = c.service(20);
  EXPECT_EQ(s.code, StatusCode::kClosed);
  EXPECT_NE(s.message.find("replay"), std::string::npos) << s.message;
  ASSERT_TRUE(h.waitFor([&] { return h.stats().protocol_errors[StatusCode::kReplay] == 1; }));
  EXPECT_EQ(h.frameCount(), 1u);

  // Recorded in that session, replayed in a new one: the tag does not verify.
  Client c2(h.client());
  ASSERT_TRUE(c2.connect());
  ASSERT_TRUE(c2.sendRaw(msg.data(), msg.size()));
  s = Status();
  while (s.isOk() && Clock::now() < end + std::chrono::seconds(2)) s = c2.service(20);
  EXPECT_NE(s.message.find("bad tag"), std::string::npos) << s.message;
  EXPECT_EQ(h.frameCount(), 1u);
}

TEST(PhoneServer, SlowClientStillWorks) {
  ServerOptions o = Harness::defaults();
  o.idle_timeout_ns = 5000 * kMs;  // a whole message must arrive within it
  Harness h(o);
  ClientOptions co = h.client();
  co.write_chunk = 1;
  co.write_chunk_delay_ns = 1 * kMs;  // a byte per millisecond
  Client c(co);
  ASSERT_TRUE(c.connect());
  const Bytes jpeg(200, 0x42);  // the server passes JPEG bytes on without decoding them
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(c.sendFrame(info(static_cast<uint64_t>(i)), jpeg.data(), jpeg.size()));
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == 2; })) << h.logs();
  EXPECT_EQ(h.frames()[1].frame.jpeg, jpeg);
  EXPECT_TRUE(h.stats().protocol_errors.empty());
}

TEST(PhoneServer, ClientStoppingMidFrameTimesOutWithoutBlocking) {
  Harness h;
  ClientOptions co = h.client();
  co.answer_pings = false;  // a PONG now would land in the middle of the half-sent FRAME
  Client c(co);
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(6);
  Bytes msg;
  ASSERT_TRUE(c.makeFrame(info(1), jpeg.data(), jpeg.size(), &msg));
  ASSERT_TRUE(c.sendRaw(msg.data(), msg.size() / 2));
  const auto t0 = Clock::now();
  // Meanwhile the server keeps serving: another peer gets its HELLO at once.
  const int fd = rawConnect(h.port());
  pollfd p{fd, POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 200), 1);
  ::close(fd);
  // The stalled source is dropped after the idle timeout, with the reason.
  Status s;
  while (s.isOk() && Clock::now() < t0 + std::chrono::seconds(3)) s = c.service(20);
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_EQ(s.code, StatusCode::kTimeout) << s.describe();
  EXPECT_NE(s.message.find("stalled"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("bytes of the FRAME"), std::string::npos) << s.message;
  EXPECT_GT(waited, 0.3);
  EXPECT_LT(waited, 2.0);
  EXPECT_EQ(h.frameCount(), 0u);
  EXPECT_EQ(h.stats().timeouts, 1u);
  // Gone as a source: a new client takes its place.
  Client c2(h.client());
  ASSERT_TRUE(c2.connect());
  ASSERT_TRUE(c2.sendFrame(info(2), jpeg.data(), jpeg.size()));
  EXPECT_TRUE(h.waitFor([&] { return h.frameCount() == 1; }));
}

TEST(PhoneServer, TruncatedFrameThenDisconnect) {
  Harness h;
  Client c(h.client());
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(7);
  Bytes msg;
  ASSERT_TRUE(c.makeFrame(info(1), jpeg.data(), jpeg.size(), &msg));
  ASSERT_TRUE(c.sendRaw(msg.data(), msg.size() - 5));
  c.abort();
  ASSERT_TRUE(h.waitFor([&] { return h.stats().protocol_errors[StatusCode::kTruncated] == 1; })) << h.logs();
  EXPECT_EQ(h.frameCount(), 0u);
  EXPECT_FALSE(h.stats().source_active);
  EXPECT_NE(h.logs().find("truncated"), std::string::npos) << h.logs();
}

TEST(PhoneServer, TwoClientsAtOnceOneSource) {
  Harness h;
  Client a(h.client());
  ASSERT_TRUE(a.connect());
  std::atomic<bool> stop{false};
  std::atomic<int> sent{0};
  std::thread streamer(streamUntil, &a, &stop, &sent);
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() >= 3; }));
  ClientOptions bo = h.client();
  bo.client_id = "second-phone";
  Client b(bo);
  const Status s = b.connect();
  EXPECT_EQ(s.code, StatusCode::kBusy) << s.describe();
  EXPECT_NE(s.message.find("another source is active"), std::string::npos) << s.message;
  const size_t before = h.frameCount();
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() >= before + 3; }));  // A is unaffected
  stop = true;
  streamer.join();
  const ServerStats st = h.stats();
  EXPECT_EQ(st.busy_rejections, 1u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.source_id, "test-phone");
  for (const auto& f : h.frames()) EXPECT_EQ(f.client_id, "test-phone");
  EXPECT_TRUE(a.connected());
}

TEST(PhoneServer, DisconnectAndReconnect) {
  Harness h;
  const Bytes jpeg = smallJpeg(8);
  for (int round = 0; round < 3; ++round) {
    Client c(h.client());
    ASSERT_TRUE(c.connect()) << round << "\n" << h.logs();
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(c.sendFrame(info(static_cast<uint64_t>(i)), jpeg.data(), jpeg.size()));
    ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == static_cast<size_t>(5 * (round + 1)); }));
    if (round == 1) {
      c.abort();  // no BYE: the server sees the connection end
    } else {
      c.close();
    }
    ASSERT_TRUE(h.waitFor([&] { return !h.stats().source_active; }));
  }
  const auto frames = h.frames();
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(frames[i].session, i / 5 + 1);
  EXPECT_EQ(h.stats().sessions, 3u);
  EXPECT_EQ(h.stats().disconnects, 3u);
}

TEST(PhoneServer, HalfOpenSourceTimesOut) {
  Harness h;
  ClientOptions co = h.client();
  co.answer_pings = false;  // the phone vanished but its socket did not say so
  Client c(co);
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(9);
  ASSERT_TRUE(c.sendFrame(info(1), jpeg.data(), jpeg.size()));
  const auto t0 = Clock::now();
  ASSERT_TRUE(h.waitFor([&] { return h.stats().timeouts == 1; }, 3000)) << h.logs();
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_GT(waited, 0.3);
  EXPECT_LT(waited, 2.0);
  EXPECT_FALSE(h.stats().source_active);
  EXPECT_GT(h.stats().pings_sent, 2u);
  EXPECT_NE(h.logs().find("half-open"), std::string::npos) << h.logs();
}

TEST(PhoneServer, SilentSourceReplacedByANewClient) {
  ServerOptions o = Harness::defaults();
  o.idle_timeout_ns = 5000 * kMs;
  o.takeover_silence_ns = 300 * kMs;
  Harness h(o);
  ClientOptions co = h.client();
  co.answer_pings = false;
  Client a(co);
  ASSERT_TRUE(a.connect());
  const Bytes jpeg = smallJpeg(10);
  ASSERT_TRUE(a.sendFrame(info(1), jpeg.data(), jpeg.size()));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ClientOptions bo = h.client();
  bo.client_id = "new-phone";
  Client b(bo);
  ASSERT_TRUE(b.connect()) << h.logs();
  ASSERT_TRUE(b.sendFrame(info(2), jpeg.data(), jpeg.size()));
  ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == 2; }));
  EXPECT_EQ(h.frames()[1].client_id, "new-phone");
  EXPECT_EQ(h.stats().takeovers, 1u);
  Status s;
  const auto end = Clock::now() + std::chrono::seconds(2);
  while (s.isOk() && Clock::now() < end) s = a.service(20);
  EXPECT_NE(s.message.find("replaced"), std::string::npos) << s.describe();
}

TEST(PhoneServer, HandshakeTimeoutAndPendingLimit) {
  ServerOptions o = Harness::defaults();
  o.max_pending = 2;
  o.handshake_timeout_ns = 300 * kMs;
  Harness h(o);
  const int a = rawConnect(h.port());
  ASSERT_TRUE(h.waitFor([&] { return h.stats().connections == 1; }));
  const int b = rawConnect(h.port());
  ASSERT_TRUE(h.waitFor([&] { return h.stats().connections == 2; }));
  const int c = rawConnect(h.port());  // over the limit, same address: the oldest (a) makes room
  bool closed = false;
  auto msgs = readUntilClosed(a, 1000, &closed);
  EXPECT_TRUE(closed);
  EXPECT_NE(byeReason(msgs).find("evicted"), std::string::npos) << byeReason(msgs);
  EXPECT_EQ(h.stats().evicted_pending, 1u);
  // The silent ones left time out; c got its HELLO.
  msgs = readUntilClosed(b, 2000, &closed);
  EXPECT_TRUE(closed);
  EXPECT_NE(byeReason(msgs).find("no valid AUTH within 300 ms"), std::string::npos) << byeReason(msgs);
  msgs = readUntilClosed(c, 2000, &closed);
  EXPECT_TRUE(closed);
  ASSERT_FALSE(msgs.empty());
  EXPECT_EQ(msgs.front().type, MessageType::kHello);
  ::close(a);
  ::close(b);
  ::close(c);
  EXPECT_TRUE(h.waitFor([&] { return h.stats().timeouts == 2; }));
}

// Time from the phone's first connect() to its AUTH_OK (seconds), retrying like a phone app (0.1 s apart here)
// until `limit_s`; negative when it never got in.
double timeToAdmit(Client* phone, double limit_s, std::string* last_error) {
  const auto t0 = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - t0).count() < limit_s) {
    const Status s = phone->connect();
    if (s) return std::chrono::duration<double>(Clock::now() - t0).count();
    *last_error = s.describe();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return -1.0;
}

TEST(PhoneServer, SilentUnauthenticatedSlotsDoNotKeepThePhoneOut) {
  ServerOptions o = Harness::defaults();
  o.handshake_timeout_ns = 3000 * kMs;  // the default: the old limit kept the phone out this long
  Harness h(o);
  std::vector<int> silent;
  for (size_t i = 0; i < o.max_pending; ++i) silent.push_back(rawConnect(h.port()));
  ASSERT_TRUE(h.waitFor([&] { return h.stats().connections == o.max_pending; }));
  ClientOptions co = h.client();
  co.local_address = "127.0.0.2";  // the phone: another host than the four silent peers
  Client phone(co);
  std::string error;
  const double admit = timeToAdmit(&phone, 2.5, &error);
  std::printf("time to admit with %zu silent connections: %.1f ms\n", o.max_pending, admit * 1e3);
  ASSERT_GE(admit, 0.0) << error << "\n" << h.logs();
  EXPECT_LT(admit, 1.0);
  const Bytes jpeg = smallJpeg(12);
  ASSERT_TRUE(phone.sendFrame(info(1), jpeg.data(), jpeg.size()));
  EXPECT_TRUE(h.waitFor([&] { return h.frameCount() == 1; }));
  EXPECT_EQ(h.stats().evicted_pending, 1u);
  for (int fd : silent) ::close(fd);
}

// A flooder that reconnects as fast as it can from 127.0.0.1, keeping up to 200 connections open at once.
class Flooder {
 public:
  explicit Flooder(uint16_t port) : thread_([this, port] { run(port); }) {}
  ~Flooder() {
    stop_ = true;
    thread_.join();
  }
  uint64_t connections() const { return connections_; }

 private:
  void run(uint16_t port) {
    std::vector<int> open;
    sockaddr_in a;
    std::memset(&a, 0, sizeof(a));
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    while (!stop_) {
      const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
      if (fd >= 0) {
        (void)::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
        open.push_back(fd);
        ++connections_;
      }
      // Drop the ones the server closed (and the oldest beyond 200), then go again at once.
      std::vector<pollfd> p;
      for (int f : open) p.push_back(pollfd{f, POLLIN, 0});
      (void)::poll(p.data(), p.size(), 0);
      std::vector<int> keep;
      uint8_t buf[512];
      for (size_t i = 0; i < p.size(); ++i) {
        bool gone = false;
        if (p[i].revents & (POLLIN | POLLHUP | POLLERR)) gone = ::recv(p[i].fd, buf, sizeof(buf), MSG_DONTWAIT) <= 0;
        if (gone) {
          ::close(p[i].fd);
        } else {
          keep.push_back(p[i].fd);
        }
      }
      const size_t excess = keep.size() > 200 ? keep.size() - 200 : 0;
      for (size_t i = 0; i < excess; ++i) ::close(keep[i]);
      open.assign(keep.begin() + static_cast<std::ptrdiff_t>(excess), keep.end());
    }
    for (int f : open) ::close(f);
  }

  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> connections_{0};
  std::thread thread_;
};

TEST(PhoneServer, AReconnectingFlooderDoesNotKeepThePhoneOut) {
  Harness h;  // 4 unauthenticated slots
  Flooder flood(h.port());
  ASSERT_TRUE(h.waitFor([&] { return h.stats().evicted_pending > 100; }, 5000)) << h.logs();
  ClientOptions co = h.client();
  co.local_address = "127.0.0.2";
  const Bytes jpeg = smallJpeg(13);
  double worst = 0.0;
  for (int round = 0; round < 5; ++round) {
    Client phone(co);
    std::string error;
    const double admit = timeToAdmit(&phone, 3.0, &error);
    ASSERT_GE(admit, 0.0) << "round " << round << ": " << error;
    worst = std::max(worst, admit);
    ASSERT_TRUE(phone.sendFrame(info(static_cast<uint64_t>(round)), jpeg.data(), jpeg.size()));
    ASSERT_TRUE(h.waitFor([&] { return h.frameCount() == static_cast<size_t>(round) + 1; }));
    phone.close();
    ASSERT_TRUE(h.waitFor([&] { return !h.stats().source_active; }));
  }
  const ServerStats st = h.stats();
  std::printf("flooder: %llu connections, %llu evicted; phone admitted 5 times, worst %.1f ms\n",
              static_cast<unsigned long long>(flood.connections()), static_cast<unsigned long long>(st.evicted_pending),
              worst * 1e3);
  // Admitted every time (without eviction the flooder keeps it out for good: timeToAdmit fails above), each time
  // sooner than the 3 s handshake timeout a single silent connection could impose. How much sooner depends on the
  // CPU the flooder leaves the server (0.2-1.0 s on an idle 2-core machine, 2.1 s seen under load): not asserted.
  EXPECT_LT(worst, 3.0);
  EXPECT_EQ(st.sessions, 5u);
}

TEST(PhoneServer, ASourceThatOnlyAnswersPingsCountsAsSilent) {
  ServerOptions o = Harness::defaults();
  o.idle_timeout_ns = 5000 * kMs;
  o.takeover_silence_ns = 300 * kMs;
  Harness h(o);
  ClientOptions ao = h.client();
  ao.client_id = "frameless-phone";
  Client a(ao);
  ASSERT_TRUE(a.connect());
  const Bytes jpeg = smallJpeg(14);
  ASSERT_TRUE(a.sendFrame(info(1), jpeg.data(), jpeg.size()));
  // Answers every PING, sends no frame: alive to the idle timeout, silent to the takeover rule.
  std::atomic<bool> stop{false};
  std::atomic<bool> replaced{false};
  std::thread pinger([&] {
    while (!stop) {
      const Status s = a.service(20);
      if (!s) {
        replaced = s.message.find("replaced") != std::string::npos;
        return;
      }
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_GT(a.pingsAnswered(), 2u);
  ClientOptions bo = h.client();
  bo.client_id = "new-phone";
  Client b(bo);
  const Status s = b.connect();
  EXPECT_TRUE(s) << s.describe() << "\n" << h.logs();
  ASSERT_TRUE(h.waitFor([&] { return replaced.load(); }));
  stop = true;
  pinger.join();
  EXPECT_EQ(h.stats().takeovers, 1u);
  EXPECT_NE(h.logs().find("no frame for"), std::string::npos) << h.logs();
}

TEST(PhoneServer, BadOptionsRefused) {
  ServerOptions o = Harness::defaults();
  o.key = Bytes(4, 1);
  EXPECT_EQ(Server(o).start().code, StatusCode::kInvalidArgument);
  o = Harness::defaults();
  o.bind_address = "not-an-address";
  EXPECT_EQ(Server(o).start().code, StatusCode::kInvalidArgument);
  o = Harness::defaults();
  o.ping_interval_ns = o.idle_timeout_ns;
  EXPECT_EQ(Server(o).start().code, StatusCode::kInvalidArgument);
  // A port in use.
  Harness h;
  o = Harness::defaults();
  o.port = h.port();
  o.bind_address = "127.0.0.1";
  const Status s = Server(o).start();
  EXPECT_EQ(s.code, StatusCode::kIoError) << s.describe();
}

TEST(PhoneServer, FramesIntoALatestFrameSlot) {
  LatestFrame<ReceivedFrame> slot;
  ServerOptions o = Harness::defaults();
  o.on_frame = [&](ReceivedFrame&& f) { slot.put(std::move(f)); };
  Server server(o);
  ASSERT_TRUE(server.start());
  std::atomic<bool> stop{false};
  std::thread poller([&] {
    while (!stop) (void)server.poll(5);
  });
  ClientOptions co;
  co.port = server.port();
  co.key = keyA();
  Client c(co);
  ASSERT_TRUE(c.connect());
  const Bytes jpeg = smallJpeg(11);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(c.sendFrame(info(static_cast<uint64_t>(i)), jpeg.data(), jpeg.size()));
  const auto end = Clock::now() + std::chrono::seconds(3);
  while (slot.putCount() < 20 && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ReceivedFrame f;
  ASSERT_TRUE(slot.take(&f));
  EXPECT_EQ(f.frame.info.capture_time_ns, 19u);  // the newest one only
  EXPECT_EQ(slot.dropped(), 19u);
  stop = true;
  poller.join();
}

}  // namespace
}  // namespace phone
}  // namespace uni_nav
