// Phone RGB protocol without sockets: byte layouts against an independently computed known-answer vector, round
// trips, every parser error, incremental feeding, the authenticated session (wrong key, replay, reorder, session
// binding, reflection), clock offset estimation, JPEG decoding at every DCT scale, and the latest-frame slot.
#include <gtest/gtest.h>

#include <cstdio>
#include <jpeglib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "uni_nav/phone/clock_sync.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/latest_frame.h"
#include "uni_nav/phone/protocol.h"

namespace uni_nav {
namespace phone {
namespace {

using Bytes = std::vector<uint8_t>;

std::string hex(const uint8_t* p, size_t n) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) {
    s += d[p[i] >> 4];
    s += d[p[i] & 15];
  }
  return s;
}
std::string hex(const Bytes& b) { return hex(b.data(), b.size()); }
template <size_t N>
std::string hex(const std::array<uint8_t, N>& a) {
  return hex(a.data(), N);
}

Bytes testKey(uint8_t base = 0) {
  Bytes k(32);
  for (size_t i = 0; i < k.size(); ++i) k[i] = static_cast<uint8_t>(base + i);
  return k;
}

Challenge kChallenge() {
  Challenge c;
  for (size_t i = 0; i < c.size(); ++i) c[i] = static_cast<uint8_t>(0xA0 + i);
  return c;
}
Nonce kNonce() {
  Nonce n;
  for (size_t i = 0; i < n.size(); ++i) n[i] = static_cast<uint8_t>(0x40 + i);
  return n;
}

// Parses a byte string that must hold exactly one message.
Message parseOne(const Bytes& bytes, uint32_t max_payload = kDefaultMaxPayload) {
  Parser p(max_payload);
  std::vector<Message> out;
  const Status s = p.feed(bytes.data(), bytes.size(), &out);
  EXPECT_TRUE(s.isOk()) << s.describe();
  EXPECT_EQ(out.size(), 1u);
  EXPECT_FALSE(p.inMessage());
  return out.empty() ? Message() : std::move(out[0]);
}

Status parseError(const Bytes& bytes, uint32_t max_payload = kDefaultMaxPayload) {
  Parser p(max_payload);
  std::vector<Message> out;
  Status s = p.feed(bytes.data(), bytes.size(), &out);
  if (s) s = p.finish();
  return s;
}

// A connected server/client session pair, handshake done in memory.
struct Pair {
  Pair(const Bytes& server_key, const Bytes& client_key, uint32_t max_payload = kDefaultMaxPayload)
      : server(server_key, "laptop", max_payload, 250), client(client_key, "phone-1") {}

  // Runs HELLO -> AUTH -> AUTH_OK; returns the first failing status.
  Status handshake() {
    Bytes hello;
    Status s = server.start(&hello);
    if (!s) return s;
    ClientEvent cev;
    s = client.handle(parseOne(hello, client.receiveLimit()), &cev);
    if (!s) return s;
    EXPECT_EQ(cev.kind, ClientEvent::Kind::kHello);
    ServerEvent sev;
    s = server.handle(parseOne(cev.reply, server.receiveLimit()), &sev);
    if (!s) return s;
    EXPECT_EQ(sev.kind, ServerEvent::Kind::kAuthenticated);
    EXPECT_EQ(sev.client_id, "phone-1");
    s = client.handle(parseOne(sev.reply, client.receiveLimit()), &cev);
    if (!s) return s;
    EXPECT_EQ(cev.kind, ClientEvent::Kind::kAuthenticated);
    return Status::ok();
  }

  Status toServer(const Bytes& msg, ServerEvent* ev) {
    return server.handle(parseOne(msg, server.receiveLimit()), ev);
  }

  ServerSession server;
  ClientSession client;
};

FrameInfo someInfo(uint64_t capture = 1000) {
  FrameInfo f;
  f.capture_time_ns = capture;
  f.width = 640;
  f.height = 480;
  return f;
}

const Bytes kJpegStub = {0xFF, 0xD8, 0xFF, 0xD9};

// ---------------------------------------------------------------------------------------------------------------
// Layouts and known answers

TEST(PhoneProtocol, HeaderLayout) {
  const auto h = encodeHeader(MessageType::kFrame, 0x01020304);
  EXPECT_EQ(hex(h), "554e495001100000" "04030201");
}

// The expected bytes were computed with Python's hmac/struct from docs/phone-protocol.md, not with this code.
TEST(PhoneProtocol, KnownAnswerVector) {
  const Bytes key = testKey();
  const Digest proof = authProof(key, kChallenge(), kNonce(), "phone-1");
  EXPECT_EQ(hex(proof), "324efe62c396fd59ca806f949375cd468fe9ceba3a8ac6f7de8fe55aa1aeceb0");
  const SessionKeys k = deriveSessionKeys(key, kChallenge(), kNonce());
  EXPECT_EQ(hex(k.c2s), "45d5ed9ae07b069cb04e0732ab59546a9bb1611c37921dd31dbbf37712ef4ee9");
  EXPECT_EQ(hex(k.s2c), "b03deec78274e0cde0f24531442e9faa1714a9e7427b87d57deccfed6be3417a");

  FrameInfo info = someInfo(123456789);
  info.seq = 1;
  EXPECT_EQ(hex(encodeFrame(info, kJpegStub.data(), kJpegStub.size(), k.c2s)),
            "554e49500110000024000000010000000000000015cd5b070000000080020000e00100000000000004000000ffd8ffd9"
            "c87d7a370f87804138c91fa45646b041");

  // The same through the sessions, with the given challenge and nonce.
  ServerSession server(key, "laptop", kDefaultMaxPayload, 250);
  ClientSession client(key, "phone-1");
  Bytes hello;
  ASSERT_TRUE(server.startWithChallenge(kChallenge(), &hello));
  EXPECT_EQ(hex(hello),
            "554e4950010100002e000000a0a1a2a3a4a5a6a7a8a9aaabacadaeafb0b1b2b3b4b5b6b7b8b9babbbcbdbebf"
            "00008000fa0000006c6170746f7000000000000000000000000000000000");
  ClientEvent cev;
  ASSERT_TRUE(client.handleHelloWithNonce(parseOne(hello), kNonce(), &cev));
  EXPECT_EQ(hex(cev.reply),
            "554e495001020000470000004041424344454647" "48494a4b4c4d4e4f505152535455565758595a5b5c5d5e5f"
            "324efe62c396fd59ca806f949375cd468fe9ceba3a8ac6f7de8fe55aa1aeceb070686f6e652d31"
            "00000000000000000000000000000000");
  ServerEvent sev;
  ASSERT_TRUE(server.handle(parseOne(cev.reply), &sev));
  EXPECT_EQ(hex(sev.reply), "554e495001030000080000000100000000000000fe31619e06cbdb7f4db6954850a6dbeb");
  ASSERT_TRUE(client.handle(parseOne(sev.reply), &cev));
  Bytes frame;
  uint64_t seq = 0;
  ASSERT_TRUE(client.makeFrame(someInfo(123456789), kJpegStub.data(), kJpegStub.size(), &frame, &seq));
  EXPECT_EQ(seq, 1u);
  EXPECT_EQ(hex(frame).substr(hex(frame).size() - 32), "c87d7a370f87804138c91fa45646b041");
}

TEST(PhoneProtocol, HelloAuthByeRoundTrip) {
  Hello h;
  h.challenge = kChallenge();
  h.max_payload = 12345;
  h.ping_interval_ms = 250;
  h.server_id = "laptop";
  Message m = parseOne(encodeHello(h));
  EXPECT_EQ(m.type, MessageType::kHello);
  Hello h2;
  ASSERT_TRUE(decodeHello(m.payload.data(), m.payload.size(), &h2));
  EXPECT_EQ(h2.challenge, h.challenge);
  EXPECT_EQ(h2.max_payload, 12345u);
  EXPECT_EQ(h2.ping_interval_ms, 250u);
  EXPECT_EQ(h2.server_id, "laptop");

  Auth a;
  a.nonce = kNonce();
  a.proof[0] = 7;
  a.client_id = std::string(kMaxIdSize, 'x');
  m = parseOne(encodeAuth(a));
  Auth a2;
  ASSERT_TRUE(decodeAuth(m.payload.data(), m.payload.size(), &a2));
  EXPECT_EQ(a2.nonce, a.nonce);
  EXPECT_EQ(a2.proof, a.proof);
  EXPECT_EQ(a2.client_id, a.client_id);

  Bye b;
  b.code = static_cast<uint16_t>(ByeCode::kBusy);
  b.reason = std::string(500, 'r');  // cut to the limit
  m = parseOne(encodeBye(b));
  Bye b2;
  ASSERT_TRUE(decodeBye(m.payload.data(), m.payload.size(), &b2));
  EXPECT_EQ(b2.code, b.code);
  EXPECT_EQ(b2.reason, std::string(kMaxReasonSize, 'r'));
}

TEST(PhoneProtocol, FrameRoundTripWithAndWithoutIntrinsics) {
  const Digest key = deriveSessionKeys(testKey(), kChallenge(), kNonce()).c2s;
  Bytes jpeg(1000);
  for (size_t i = 0; i < jpeg.size(); ++i) jpeg[i] = static_cast<uint8_t>(i * 7);
  for (bool intr : {false, true}) {
    FrameInfo info = someInfo(987654321012345ull);
    info.seq = 42;
    info.has_intrinsics = intr;
    info.intrinsics = Intrinsics{500.5, 501.25, 319.5, -239.75};
    const Bytes msg = encodeFrame(info, jpeg.data(), jpeg.size(), key);
    EXPECT_EQ(msg.size(), kHeaderSize + kFrameFixedSize + (intr ? kIntrinsicsSize : 0) + jpeg.size() + kTagSize);
    Message m = parseOne(msg);
    EXPECT_EQ(hex(messageTag(key, m.header.data(), m.payload.data(), m.payload.size())), hex(m.tag));
    Frame f;
    ASSERT_TRUE(decodeFrame(m.payload.data(), m.payload.size(), &f));
    EXPECT_EQ(f.info.seq, 42u);
    EXPECT_EQ(f.info.capture_time_ns, 987654321012345ull);
    EXPECT_EQ(f.info.width, 640u);
    EXPECT_EQ(f.info.height, 480u);
    EXPECT_EQ(f.info.has_intrinsics, intr);
    if (intr) {
      EXPECT_EQ(f.info.intrinsics.fx, 500.5);
      EXPECT_EQ(f.info.intrinsics.fy, 501.25);
      EXPECT_EQ(f.info.intrinsics.cx, 319.5);
      EXPECT_EQ(f.info.intrinsics.cy, -239.75);
    }
    EXPECT_EQ(f.jpeg, jpeg);
  }
}

TEST(PhoneProtocol, PingPongRoundTrip) {
  const Digest key = deriveSessionKeys(testKey(), kChallenge(), kNonce()).s2c;
  Ping p{9, 111};
  Message m = parseOne(encodePing(p, key));
  Ping p2;
  ASSERT_TRUE(decodePing(m.payload.data(), m.payload.size(), &p2));
  EXPECT_EQ(p2.seq, 9u);
  EXPECT_EQ(p2.t1_ns, 111u);
  Pong q{10, 111, 222, 333};
  m = parseOne(encodePong(q, key));
  Pong q2;
  ASSERT_TRUE(decodePong(m.payload.data(), m.payload.size(), &q2));
  EXPECT_EQ(q2.seq, 10u);
  EXPECT_EQ(q2.t1_ns, 111u);
  EXPECT_EQ(q2.t2_ns, 222u);
  EXPECT_EQ(q2.t3_ns, 333u);
}

TEST(PhoneProtocol, FramePayloadErrors) {
  const Digest key{};
  FrameInfo info = someInfo();
  info.seq = 1;
  const Bytes good = encodeFrame(info, kJpegStub.data(), kJpegStub.size(), key);
  auto payloadOf = [&](const Bytes& msg) { return Bytes(msg.begin() + kHeaderSize, msg.end() - kTagSize); };
  Frame f;
  Bytes p = payloadOf(good);
  ASSERT_TRUE(decodeFrame(p.data(), p.size(), &f));

  Bytes bad = p;
  bad[28] = 5;  // jpeg_len disagrees with the payload
  Status s = decodeFrame(bad.data(), bad.size(), &f);
  EXPECT_EQ(s.code, StatusCode::kMalformed);
  EXPECT_EQ(s.offset, 28u);

  bad = p;
  bad[24] = 2;  // unknown flag
  s = decodeFrame(bad.data(), bad.size(), &f);
  EXPECT_EQ(s.code, StatusCode::kMalformed);
  EXPECT_EQ(s.offset, 24u);

  bad = p;
  bad[24] = 1;  // intrinsics flagged, but the 4 bytes that follow are the JPEG
  EXPECT_EQ(decodeFrame(bad.data(), bad.size(), &f).code, StatusCode::kMalformed);

  bad = p;
  bad[20] = bad[21] = 0;  // height 0 with width 640
  EXPECT_EQ(decodeFrame(bad.data(), bad.size(), &f).code, StatusCode::kMalformed);

  bad = p;
  bad[15] = 0x40;  // capture time >= 2^62
  EXPECT_EQ(decodeFrame(bad.data(), bad.size(), &f).code, StatusCode::kMalformed);

  info.has_intrinsics = true;
  info.intrinsics.fx = std::nan("");
  bad = payloadOf(encodeFrame(info, kJpegStub.data(), kJpegStub.size(), key));
  s = decodeFrame(bad.data(), bad.size(), &f);
  EXPECT_EQ(s.code, StatusCode::kMalformed);
  EXPECT_EQ(s.offset, kFrameFixedSize);
}

// ---------------------------------------------------------------------------------------------------------------
// Parser errors

Bytes validPing() { return encodePing(Ping{1, 5}, Digest{}); }

TEST(PhoneParser, BadMagicAtTheFirstWrongByte) {
  Bytes b = validPing();
  b[2] = 'X';
  const Status s = parseError(b);
  EXPECT_EQ(s.code, StatusCode::kBadMagic);
  EXPECT_EQ(s.offset, 2u);
  // Detected before the rest of the header arrives.
  Parser p;
  std::vector<Message> out;
  const uint8_t http[] = {'G', 'E'};
  const Status s2 = p.feed(http, 1, &out);
  EXPECT_EQ(s2.code, StatusCode::kBadMagic);
  EXPECT_EQ(s2.offset, 0u);
}

TEST(PhoneParser, BadVersionTypeReserved) {
  Bytes b = validPing();
  b[4] = 2;
  Status s = parseError(b);
  EXPECT_EQ(s.code, StatusCode::kBadVersion);
  EXPECT_EQ(s.offset, 4u);
  b = validPing();
  b[5] = 0x7E;
  s = parseError(b);
  EXPECT_EQ(s.code, StatusCode::kBadType);
  EXPECT_EQ(s.offset, 5u);
  EXPECT_NE(s.describe().find("type 0x7E"), std::string::npos) << s.describe();
  b = validPing();
  b[7] = 1;
  s = parseError(b);
  EXPECT_EQ(s.code, StatusCode::kMalformed);
  EXPECT_EQ(s.offset, 6u);
}

TEST(PhoneParser, ErrorOffsetsAreStreamOffsets) {
  Bytes stream = validPing();
  Bytes second = validPing();
  second[4] = 9;
  stream.insert(stream.end(), second.begin(), second.end());
  Parser p;
  std::vector<Message> out;
  const Status s = p.feed(stream.data(), stream.size(), &out);
  EXPECT_EQ(out.size(), 1u);
  EXPECT_EQ(s.code, StatusCode::kBadVersion);
  EXPECT_EQ(s.offset, validPing().size() + 4);
}

TEST(PhoneParser, OversizedRejectedFromTheHeaderAlone) {
  const auto h = encodeHeader(MessageType::kFrame, 100u << 20);
  Parser p(8u << 20);
  std::vector<Message> out;
  const Status s = p.feed(h.data(), h.size(), &out);
  EXPECT_EQ(s.code, StatusCode::kTooLarge);
  EXPECT_EQ(s.offset, 8u);
  EXPECT_EQ(s.msg_type, 0x10);
  EXPECT_EQ(p.bufferCapacity(), 0u);
  // Sticky: more input does not revive it.
  const Bytes more = validPing();
  EXPECT_EQ(p.feed(more.data(), more.size(), &out).code, StatusCode::kTooLarge);
  EXPECT_TRUE(out.empty());
}

TEST(PhoneParser, ImpossibleLengthsPerType) {
  for (auto [type, size] : std::vector<std::pair<MessageType, uint32_t>>{{MessageType::kPing, 15},
                                                                       {MessageType::kPing, 17},
                                                                       {MessageType::kPong, 31},
                                                                       {MessageType::kAuthOk, 0},
                                                                       {MessageType::kHello, 39},
                                                                       {MessageType::kAuth, 129},
                                                                       {MessageType::kBye, 1},
                                                                       {MessageType::kFrame, 32}}) {
    const auto h = encodeHeader(type, size);
    const Status s = parseError(Bytes(h.begin(), h.end()));
    EXPECT_EQ(s.code, StatusCode::kBadLength) << messageTypeName(static_cast<int>(type)) << " " << size;
    EXPECT_EQ(s.offset, 8u);
  }
}

TEST(PhoneParser, HandshakeLimitRefusesFramesBeforeAuth) {
  FrameInfo info = someInfo();
  info.seq = 1;
  Bytes jpeg(300, 1);
  const Bytes msg = encodeFrame(info, jpeg.data(), jpeg.size(), Digest{});
  EXPECT_EQ(parseError(msg, kHandshakeMaxPayload).code, StatusCode::kTooLarge);
}

TEST(PhoneParser, TruncatedStream) {
  const Bytes b = validPing();
  for (size_t cut : {size_t{1}, size_t{11}, size_t{12}, b.size() - 1}) {
    const Status s = parseError(Bytes(b.begin(), b.begin() + static_cast<long>(cut)));
    EXPECT_EQ(s.code, StatusCode::kTruncated) << cut;
    EXPECT_EQ(s.offset, cut);
  }
  EXPECT_TRUE(parseError(b).isOk());
  const Status s = parseError(Bytes(b.begin(), b.begin() + 20));
  EXPECT_NE(s.describe().find("20 of 44 bytes of the PING at offset 0"), std::string::npos) << s.describe();
}

TEST(PhoneParser, ByteByByteAndRandomSplitsEqualOneFeed) {
  const Digest key = deriveSessionKeys(testKey(), kChallenge(), kNonce()).c2s;
  Bytes stream;
  std::vector<Bytes> messages;
  std::mt19937 rng(7);
  for (int i = 0; i < 20; ++i) {
    FrameInfo info = someInfo(static_cast<uint64_t>(i) * 33'000'000);
    info.seq = static_cast<uint64_t>(i + 1);
    Bytes jpeg(1 + rng() % 5000, static_cast<uint8_t>(i));
    messages.push_back(i % 3 == 0 ? encodePong(Pong{info.seq, 1, 2, 3}, key)
                                  : encodeFrame(info, jpeg.data(), jpeg.size(), key));
    stream.insert(stream.end(), messages.back().begin(), messages.back().end());
  }
  auto check = [&](const std::vector<Message>& out) {
    ASSERT_EQ(out.size(), messages.size());
    uint64_t offset = 0;
    for (size_t i = 0; i < out.size(); ++i) {
      EXPECT_EQ(out[i].offset, offset);
      Bytes re(out[i].header.begin(), out[i].header.end());
      re.insert(re.end(), out[i].payload.begin(), out[i].payload.end());
      re.insert(re.end(), out[i].tag.begin(), out[i].tag.end());
      EXPECT_EQ(re, messages[i]) << i;
      offset += messages[i].size();
    }
  };
  {
    Parser p;
    std::vector<Message> out;
    for (uint8_t byte : stream) ASSERT_TRUE(p.feed(&byte, 1, &out));
    EXPECT_FALSE(p.inMessage());
    EXPECT_EQ(p.offset(), stream.size());
    check(out);
  }
  for (int trial = 0; trial < 20; ++trial) {
    Parser p;
    std::vector<Message> out;
    size_t pos = 0;
    while (pos < stream.size()) {
      const size_t n = std::min(stream.size() - pos, static_cast<size_t>(rng() % 3000));
      ASSERT_TRUE(p.feed(stream.data() + pos, n, &out));
      pos += n;
    }
    ASSERT_TRUE(p.finish());
    check(out);
  }
}

TEST(PhoneParser, BufferGrowsOnlyWithWhatArrives) {
  const auto h = encodeHeader(MessageType::kFrame, 8u << 20);
  Parser p(8u << 20);
  std::vector<Message> out;
  ASSERT_TRUE(p.feed(h.data(), h.size(), &out));
  const Bytes some(1000, 0);
  ASSERT_TRUE(p.feed(some.data(), some.size(), &out));
  EXPECT_LE(p.bufferCapacity(), 64u * 1024);
  // Filling it all never takes more than the message needs.
  const Bytes rest((8u << 20) + kTagSize - 1000, 0);
  ASSERT_TRUE(p.feed(rest.data(), rest.size() - 1, &out));
  EXPECT_LE(p.bufferCapacity(), (8u << 20) + kTagSize);
  EXPECT_TRUE(out.empty());
}

TEST(PhoneParser, HandlerCanRaiseTheLimitBeforeTheNextMessage) {
  Auth a;
  a.client_id = "x";
  Bytes stream = encodeAuth(a);
  FrameInfo info = someInfo();
  Bytes jpeg(1000, 3);
  const Bytes frame = encodeFrame(info, jpeg.data(), jpeg.size(), Digest{});
  stream.insert(stream.end(), frame.begin(), frame.end());
  Parser p(kHandshakeMaxPayload);
  int n = 0;
  ASSERT_TRUE(p.feed(stream.data(), stream.size(), [&](Message&&) {
    ++n;
    p.setMaxPayload(kDefaultMaxPayload);
    return Status::ok();
  }));
  EXPECT_EQ(n, 2);
  Parser strict(kHandshakeMaxPayload);
  std::vector<Message> out;
  EXPECT_EQ(strict.feed(stream.data(), stream.size(), &out).code, StatusCode::kTooLarge);
  EXPECT_EQ(out.size(), 1u);
}

// ---------------------------------------------------------------------------------------------------------------
// Sessions

TEST(PhoneSession, HandshakeFramesAndPings) {
  Pair pair(testKey(), testKey());
  ASSERT_TRUE(pair.handshake());
  EXPECT_EQ(pair.server.state(), ServerSession::State::kEstablished);
  EXPECT_EQ(pair.client.state(), ClientSession::State::kEstablished);
  EXPECT_EQ(pair.server.receiveLimit(), kDefaultMaxPayload);
  uint64_t last = 0;
  for (int i = 0; i < 5; ++i) {
    Bytes msg;
    uint64_t seq = 0;
    Bytes jpeg(10 + static_cast<size_t>(i), static_cast<uint8_t>(i));
    ASSERT_TRUE(pair.client.makeFrame(someInfo(static_cast<uint64_t>(i)), jpeg.data(), jpeg.size(), &msg, &seq));
    EXPECT_GT(seq, last);
    last = seq;
    ServerEvent ev;
    ASSERT_TRUE(pair.toServer(msg, &ev));
    ASSERT_EQ(ev.kind, ServerEvent::Kind::kFrame);
    EXPECT_EQ(ev.frame.info.seq, seq);
    EXPECT_EQ(ev.frame.info.capture_time_ns, static_cast<uint64_t>(i));
    EXPECT_EQ(ev.frame.jpeg, jpeg);
  }
  Bytes ping;
  ASSERT_TRUE(pair.server.makePing(777, &ping));
  ClientEvent cev;
  ASSERT_TRUE(pair.client.handle(parseOne(ping), &cev));
  ASSERT_EQ(cev.kind, ClientEvent::Kind::kPing);
  EXPECT_EQ(cev.ping.t1_ns, 777u);
  Bytes pong;
  ASSERT_TRUE(pair.client.makePong(cev.ping, 800, 801, &pong));
  ServerEvent ev;
  ASSERT_TRUE(pair.toServer(pong, &ev));
  ASSERT_EQ(ev.kind, ServerEvent::Kind::kPong);
  EXPECT_EQ(ev.pong.t1_ns, 777u);
  EXPECT_EQ(ev.pong.t2_ns, 800u);
  EXPECT_EQ(ev.pong.t3_ns, 801u);
}

TEST(PhoneSession, WrongKeyRejected) {
  Pair pair(testKey(0), testKey(1));
  const Status s = pair.handshake();
  EXPECT_EQ(s.code, StatusCode::kAuthFailed) << s.describe();
  EXPECT_EQ(pair.server.state(), ServerSession::State::kFailed);
  // And it stays failed: nothing after it is accepted.
  ServerEvent ev;
  EXPECT_FALSE(pair.server.handle(parseOne(validPing()), &ev));
  EXPECT_EQ(ev.kind, ServerEvent::Kind::kNone);
}

TEST(PhoneSession, ShortKeyRefused) {
  Pair pair(Bytes(8, 1), Bytes(8, 1));
  EXPECT_EQ(pair.handshake().code, StatusCode::kInvalidArgument);
}

TEST(PhoneSession, ClientRejectsAServerWithoutTheKey) {
  // A fake server that sends HELLO and then an AUTH_OK it cannot tag properly.
  ClientSession client(testKey(), "phone-1");
  Hello h;
  h.challenge = kChallenge();
  ClientEvent cev;
  ASSERT_TRUE(client.handle(parseOne(encodeHello(h)), &cev));
  const Digest wrong = deriveSessionKeys(testKey(9), kChallenge(), kNonce()).s2c;
  const Status s = client.handle(parseOne(encodeAuthOk(AuthOk{1}, wrong)), &cev);
  EXPECT_EQ(s.code, StatusCode::kBadTag);
  EXPECT_EQ(client.state(), ClientSession::State::kFailed);
}

TEST(PhoneSession, NothingButAuthBeforeAuthentication) {
  ServerSession server(testKey(), "laptop", kDefaultMaxPayload, 250);
  Bytes hello;
  ASSERT_TRUE(server.start(&hello));
  // A FRAME with a "tag" made without the session key, sent straight away.
  FrameInfo info = someInfo();
  info.seq = 1;
  const Bytes frame = encodeFrame(info, kJpegStub.data(), kJpegStub.size(), Digest{});
  ServerEvent ev;
  const Status s = server.handle(parseOne(frame), &ev);
  EXPECT_EQ(s.code, StatusCode::kUnexpected);
  EXPECT_EQ(ev.kind, ServerEvent::Kind::kNone);
}

TEST(PhoneSession, TamperedFrameHasABadTag) {
  Pair pair(testKey(), testKey());
  ASSERT_TRUE(pair.handshake());
  Bytes msg;
  Bytes jpeg(100, 5);
  ASSERT_TRUE(pair.client.makeFrame(someInfo(), jpeg.data(), jpeg.size(), &msg));
  for (size_t pos : {size_t{5}, kHeaderSize + 9, kHeaderSize + kFrameFixedSize + 50, msg.size() - 1}) {
    Pair fresh(testKey(), testKey());
    ASSERT_TRUE(fresh.handshake());
    Bytes good;
    ASSERT_TRUE(fresh.client.makeFrame(someInfo(), jpeg.data(), jpeg.size(), &good));
    Bytes bad = good;
    bad[pos] ^= 0x01;
    if (pos == 5) bad[5] = static_cast<uint8_t>(MessageType::kPong);  // type changed: length now wrong
    Parser p;
    std::vector<Message> out;
    Status s = p.feed(bad.data(), bad.size(), &out);
    if (s && !out.empty()) {
      ServerEvent ev;
      s = fresh.server.handle(std::move(out[0]), &ev);
      EXPECT_EQ(ev.kind, ServerEvent::Kind::kNone);
    }
    EXPECT_FALSE(s.isOk()) << pos;
    if (pos != 5) {
      EXPECT_EQ(s.code, StatusCode::kBadTag) << pos;
      EXPECT_EQ(s.offset, good.size() - kTagSize) << pos;
    }
  }
}

TEST(PhoneSession, ReplayedAndReorderedFramesRejected) {
  Pair pair(testKey(), testKey());
  ASSERT_TRUE(pair.handshake());
  Bytes f1, f2, f3;
  ASSERT_TRUE(pair.client.makeFrame(someInfo(1), kJpegStub.data(), kJpegStub.size(), &f1));
  ASSERT_TRUE(pair.client.makeFrame(someInfo(2), kJpegStub.data(), kJpegStub.size(), &f2));
  ASSERT_TRUE(pair.client.makeFrame(someInfo(3), kJpegStub.data(), kJpegStub.size(), &f3));
  ServerEvent ev;
  ASSERT_TRUE(pair.toServer(f1, &ev));
  const Status replay = pair.toServer(f1, &ev);
  EXPECT_EQ(replay.code, StatusCode::kReplay) << replay.describe();
  EXPECT_EQ(ev.kind, ServerEvent::Kind::kNone);

  Pair pair2(testKey(), testKey());
  ASSERT_TRUE(pair2.handshake());
  ASSERT_TRUE(pair2.client.makeFrame(someInfo(1), kJpegStub.data(), kJpegStub.size(), &f1));
  ASSERT_TRUE(pair2.client.makeFrame(someInfo(2), kJpegStub.data(), kJpegStub.size(), &f2));
  ASSERT_TRUE(pair2.toServer(f2, &ev));  // gaps are fine
  EXPECT_EQ(pair2.toServer(f1, &ev).code, StatusCode::kReplay);  // going back is not
}

TEST(PhoneSession, FramesAreBoundToTheirSession) {
  Pair first(testKey(), testKey());
  ASSERT_TRUE(first.handshake());
  Bytes recorded;
  ASSERT_TRUE(first.client.makeFrame(someInfo(), kJpegStub.data(), kJpegStub.size(), &recorded));
  Pair second(testKey(), testKey());  // same key, new challenge and nonce
  ASSERT_TRUE(second.handshake());
  ServerEvent ev;
  EXPECT_EQ(second.toServer(recorded, &ev).code, StatusCode::kBadTag);
  ServerEvent ev1;
  EXPECT_TRUE(first.toServer(recorded, &ev1));  // still good where it was made
}

TEST(PhoneSession, ReflectedServerMessagesRejected) {
  Pair pair(testKey(), testKey());
  ASSERT_TRUE(pair.handshake());
  Bytes ping;
  ASSERT_TRUE(pair.server.makePing(5, &ping));
  ServerEvent ev;
  EXPECT_EQ(pair.toServer(ping, &ev).code, StatusCode::kUnexpected);
  // A PONG tagged with any key but the session's client->server key does not verify.
  Pair pair2(testKey(), testKey());
  ASSERT_TRUE(pair2.handshake());
  Pong fake{100, 5, 6, 7};
  const Bytes wrong_direction = encodePong(fake, Digest{});
  EXPECT_EQ(pair2.toServer(wrong_direction, &ev).code, StatusCode::kBadTag);
}

TEST(PhoneSession, UntaggedMessagesMustHaveAZeroTag) {
  ServerSession server(testKey(), "laptop", kDefaultMaxPayload, 250);
  Bytes hello;
  ASSERT_TRUE(server.start(&hello));
  Auth a;
  Bytes msg = encodeAuth(a);
  msg.back() = 1;
  ServerEvent ev;
  EXPECT_EQ(server.handle(parseOne(msg), &ev).code, StatusCode::kMalformed);
}

TEST(PhoneSession, ClientRespectsTheServerLimit) {
  Pair pair(testKey(), testKey(), 1000);
  ASSERT_TRUE(pair.handshake());
  Bytes msg;
  Bytes jpeg(1000 - kFrameFixedSize, 1);
  EXPECT_TRUE(pair.client.makeFrame(someInfo(), jpeg.data(), jpeg.size(), &msg));
  jpeg.push_back(1);
  EXPECT_EQ(pair.client.makeFrame(someInfo(), jpeg.data(), jpeg.size(), &msg).code, StatusCode::kTooLarge);
}

TEST(PhoneSession, ClientByeEndsTheSession) {
  Pair pair(testKey(), testKey());
  ASSERT_TRUE(pair.handshake());
  ServerEvent ev;
  ASSERT_TRUE(pair.toServer(encodeBye(Bye{0, "done"}), &ev));
  EXPECT_EQ(ev.kind, ServerEvent::Kind::kBye);
  EXPECT_EQ(ev.bye.reason, "done");
  Bytes f;
  ASSERT_TRUE(pair.client.makeFrame(someInfo(), kJpegStub.data(), kJpegStub.size(), &f));
  EXPECT_EQ(pair.toServer(f, &ev).code, StatusCode::kClosed);
}

// ---------------------------------------------------------------------------------------------------------------
// Clock sync

TEST(PhoneClockSync, RecoversOffsetUnderJitterWithin2ms) {
  for (int64_t true_offset : {int64_t{1'234'000'000}, int64_t{-1'234'000'000}}) {
    std::mt19937_64 rng(11);
    std::uniform_int_distribution<int64_t> base(1'000'000, 3'000'000);  // 1..3 ms each way
    std::bernoulli_distribution queued(0.7);                           // most exchanges wait in a queue ...
    std::exponential_distribution<double> queue_delay(1.0 / 20e6);     // ... 20 ms on average, per direction
    std::uniform_int_distribution<int64_t> hold(50'000, 2'000'000);     // phone processing
    auto delay = [&] { return base(rng) + (queued(rng) ? static_cast<int64_t>(queue_delay(rng)) : 0); };
    ClockSync sync;
    int64_t laptop = 5'000'000'000;
    for (int i = 0; i < 60; ++i) {  // 15 s of PINGs at 4 Hz
      laptop += 250'000'000;
      const int64_t t1 = laptop;
      const int64_t t2_true = t1 + delay();
      const int64_t t3_true = t2_true + hold(rng);
      const int64_t t4 = t3_true + delay();
      ASSERT_TRUE(sync.addSample(t1, t2_true + true_offset + 10'000'000'000, t3_true + true_offset + 10'000'000'000,
                                 t4));
    }
    const int64_t expected = true_offset + 10'000'000'000;
    ASSERT_TRUE(sync.valid());
    EXPECT_EQ(sync.sampleCount(), 60u);
    const int64_t err = std::llabs(sync.offsetNs() - expected);
    EXPECT_LT(err, 2'000'000) << sync.offsetNs();
    EXPECT_LE(err, sync.uncertaintyNs());  // the bound holds
    EXPECT_LT(sync.uncertaintyNs(), 5'000'000);
    EXPECT_EQ(sync.toLaptopNs(1000 + sync.offsetNs()), 1000);
    EXPECT_EQ(sync.toPhoneNs(1000), 1000 + sync.offsetNs());
  }
}

TEST(PhoneClockSync, ExactOnSymmetricDelays) {
  ClockSync sync;
  // offset 7 s, 4 ms each way, phone holds 1 ms.
  ASSERT_TRUE(sync.addSample(100'000'000, 7'104'000'000, 7'105'000'000, 109'000'000));
  EXPECT_EQ(sync.offsetNs(), 7'000'000'000);
  EXPECT_EQ(sync.uncertaintyNs(), 4'000'000);
  EXPECT_EQ(sync.best().roundTrip(), 8'000'000);
}

TEST(PhoneClockSync, KeepsTheMinimumRoundTripAndForgetsOldSamples) {
  ClockSync::Options o;
  o.window_ns = 10'000'000'000;
  ClockSync sync(o);
  // A very good sample at t=1 s with offset 50 ms.
  ASSERT_TRUE(sync.addSample(1'000'000'000, 1'050'100'000, 1'050'100'000, 1'000'200'000));
  EXPECT_EQ(sync.offsetNs(), 50'000'000);
  // Worse samples with another offset do not replace it...
  for (int i = 2; i <= 10; ++i) {
    const int64_t t1 = int64_t{i} * 1'000'000'000;
    ASSERT_TRUE(sync.addSample(t1, t1 + 80'005'000, t1 + 80'005'000, t1 + 10'000'000));
    EXPECT_EQ(sync.offsetNs(), 50'000'000) << i;
  }
  // ... until it leaves the window.
  ASSERT_TRUE(sync.addSample(12'000'000'000, 12'080'005'000, 12'080'005'000, 12'010'000'000));
  EXPECT_EQ(sync.offsetNs(), 75'005'000);
  EXPECT_EQ(sync.sampleCount(), 10u);
}

TEST(PhoneClockSync, RefusesInconsistentSamples) {
  ClockSync sync;
  EXPECT_FALSE(sync.addSample(100, 50, 60, 90));         // t4 < t1
  EXPECT_FALSE(sync.addSample(100, 60, 50, 200));        // t3 < t2
  EXPECT_FALSE(sync.addSample(100, 100, 300, 200));      // held longer than the round trip
  EXPECT_FALSE(sync.addSample(-1, 0, 0, 0));             // negative
  EXPECT_FALSE(sync.addSample(0, 0, 0, int64_t{1} << 62));  // out of range
  EXPECT_FALSE(sync.addSample(0, 0, 0, 2'000'000'000));  // round trip over 1 s
  EXPECT_FALSE(sync.valid());
  EXPECT_EQ(sync.toLaptopNs(123), 123);
  ASSERT_TRUE(sync.addSample(1000, 2000, 2000, 3000));
  EXPECT_FALSE(sync.addSample(10, 20, 20, 30));  // goes back in time
  EXPECT_EQ(sync.sampleCount(), 1u);
  sync.reset();
  EXPECT_FALSE(sync.valid());
}

// ---------------------------------------------------------------------------------------------------------------
// JPEG

// A test image: left half red, right half blue, a green bottom band; encoded here with libjpeg directly.
Bytes makeTestJpeg(int w, int h, bool gray = false, int quality = 95) {
  jpeg_compress_struct c;
  jpeg_error_mgr err;
  c.err = jpeg_std_error(&err);
  jpeg_create_compress(&c);
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&c, &buf, &size);
  c.image_width = static_cast<JDIMENSION>(w);
  c.image_height = static_cast<JDIMENSION>(h);
  c.input_components = gray ? 1 : 3;
  c.in_color_space = gray ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, quality, TRUE);
  jpeg_start_compress(&c, TRUE);
  std::vector<uint8_t> row(static_cast<size_t>(w) * (gray ? 1 : 3));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (gray) {
        row[static_cast<size_t>(x)] = x < w / 2 ? 40 : 200;
        continue;
      }
      uint8_t* p = &row[static_cast<size_t>(x) * 3];
      if (y >= h * 3 / 4) {
        p[0] = 0, p[1] = 255, p[2] = 0;
      } else if (x < w / 2) {
        p[0] = 255, p[1] = 0, p[2] = 0;
      } else {
        p[0] = 0, p[1] = 0, p[2] = 255;
      }
    }
    JSAMPROW r = row.data();
    jpeg_write_scanlines(&c, &r, 1);
  }
  jpeg_finish_compress(&c);
  jpeg_destroy_compress(&c);
  Bytes out(buf, buf + size);
  std::free(buf);
  return out;
}

// BGR at (x, y).
std::array<int, 3> pixel(const Image& im, int x, int y) {
  const uint8_t* p = im.data.data() + static_cast<size_t>(y) * im.step + static_cast<size_t>(x) * 3;
  return {p[0], p[1], p[2]};
}

TEST(PhoneJpeg, DecodesAtEveryScale) {
  const Bytes jpeg = makeTestJpeg(128, 96);
  int w = 0, h = 0;
  ASSERT_TRUE(readJpegSize(jpeg.data(), jpeg.size(), &w, &h));
  EXPECT_EQ(w, 128);
  EXPECT_EQ(h, 96);
  for (int denom : {1, 2, 4, 8}) {
    JpegDecodeOptions o;
    o.scale_denom = denom;
    Image im;
    const Status s = decodeJpeg(jpeg.data(), jpeg.size(), o, &im);
    ASSERT_TRUE(s) << s.describe();
    EXPECT_EQ(im.width, 128 / denom);
    EXPECT_EQ(im.height, 96 / denom);
    EXPECT_EQ(im.step, static_cast<size_t>(im.width) * 3);
    ASSERT_EQ(im.data.size(), im.step * static_cast<size_t>(im.height));
    const auto red = pixel(im, im.width / 4, im.height / 4);  // BGR
    EXPECT_LT(red[0], 60);
    EXPECT_LT(red[1], 60);
    EXPECT_GT(red[2], 190);
    const auto blue = pixel(im, im.width * 3 / 4, im.height / 4);
    EXPECT_GT(blue[0], 190);
    EXPECT_LT(blue[2], 60);
    const auto green = pixel(im, im.width / 2, im.height - 1);
    EXPECT_GT(green[1], 190);
    EXPECT_LT(green[0], 60);
  }
}

TEST(PhoneJpeg, OddSizesRoundUpAndGrayIsExpanded) {
  const Bytes jpeg = makeTestJpeg(101, 67, true);
  JpegDecodeOptions o;
  o.scale_denom = 4;
  Image im;
  ASSERT_TRUE(decodeJpeg(jpeg.data(), jpeg.size(), o, &im));
  EXPECT_EQ(im.width, 26);  // ceil(101 / 4)
  EXPECT_EQ(im.height, 17);
  const auto dark = pixel(im, 2, 8);
  EXPECT_EQ(dark[0], dark[1]);
  EXPECT_EQ(dark[1], dark[2]);
  EXPECT_LT(dark[0], 80);
}

TEST(PhoneJpeg, CorruptDataIsAnErrorNotACrash) {
  const Bytes jpeg = makeTestJpeg(64, 48);
  JpegDecodeOptions o;
  Image im;
  // Not a JPEG at all.
  const Bytes garbage = {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'};
  Status s = decodeJpeg(garbage.data(), garbage.size(), o, &im);
  EXPECT_EQ(s.code, StatusCode::kDecodeError);
  EXPECT_NE(s.message.find("libjpeg"), std::string::npos) << s.message;
  EXPECT_TRUE(im.data.empty());
  int w, h;
  EXPECT_EQ(readJpegSize(garbage.data(), garbage.size(), &w, &h).code, StatusCode::kDecodeError);
  EXPECT_EQ(decodeJpeg(nullptr, 0, o, &im).code, StatusCode::kDecodeError);
  // Truncated: an error when strict, a (gray-filled) image otherwise.
  const Bytes big = makeTestJpeg(256, 192);
  const Bytes cut(big.begin(), big.begin() + static_cast<long>(big.size() * 3 / 4));
  EXPECT_EQ(decodeJpeg(cut.data(), cut.size(), o, &im).code, StatusCode::kDecodeError);
  o.strict = false;
  const Status lenient = decodeJpeg(cut.data(), cut.size(), o, &im);
  EXPECT_TRUE(lenient) << lenient.describe();
  EXPECT_EQ(im.width, 256);
  o.strict = true;
  // Random corruption of the entropy-coded data, many times: errors or images, never a crash.
  std::mt19937 rng(3);
  int errors = 0;
  for (int i = 0; i < 200; ++i) {
    Bytes bad = jpeg;
    for (int k = 0; k < 10; ++k) bad[rng() % bad.size()] = static_cast<uint8_t>(rng());
    errors += decodeJpeg(bad.data(), bad.size(), o, &im).isOk() ? 0 : 1;
  }
  EXPECT_GT(errors, 0);
}

// What the receiver checks before publishing a frame nobody decodes (phone_receiver_node): a JPEG whose headers
// are fine but whose entropy-coded body is not passes readJpegSize and fails a 1/8-scale decode.
TEST(PhoneJpeg, CorruptBodyBehindAValidHeaderFailsTheEighthScaleCheck) {
  const Bytes good = makeTestJpeg(320, 240);
  size_t sos = 0;
  for (size_t i = 2; i + 3 < good.size(); ++i)
    if (good[i] == 0xFF && good[i + 1] == 0xDA) {
      sos = i;
      break;
    }
  ASSERT_GT(sos, 0u);
  const size_t body = sos + 2 + ((good[sos + 2] << 8) | good[sos + 3]);
  JpegDecodeOptions eighth;
  eighth.scale_denom = 8;
  Image im;
  ASSERT_TRUE(decodeJpeg(good.data(), good.size(), eighth, &im));
  EXPECT_EQ(im.width, 40);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    Bytes bad(good.begin(), good.begin() + static_cast<long>(body));
    const size_t n = trial % 2 ? good.size() - body - 2 : (good.size() - body) / 3;  // as long, or truncated
    for (size_t k = 0; k < n; ++k) bad.push_back(static_cast<uint8_t>(rng() % 255));  // no 0xFF: no markers
    bad.push_back(0xFF);
    bad.push_back(0xD9);
    int w = 0, h = 0;
    EXPECT_TRUE(readJpegSize(bad.data(), bad.size(), &w, &h));
    EXPECT_EQ(w, 320);
    const Status s = decodeJpeg(bad.data(), bad.size(), eighth, &im);
    EXPECT_EQ(s.code, StatusCode::kDecodeError) << "trial " << trial;
  }
}

TEST(PhoneJpeg, LimitsAndArguments) {
  const Bytes jpeg = makeTestJpeg(64, 48);
  JpegDecodeOptions o;
  Image im;
  o.scale_denom = 3;
  EXPECT_EQ(decodeJpeg(jpeg.data(), jpeg.size(), o, &im).code, StatusCode::kInvalidArgument);
  o.scale_denom = 1;
  o.max_pixels = 64 * 48 - 1;
  EXPECT_EQ(decodeJpeg(jpeg.data(), jpeg.size(), o, &im).code, StatusCode::kTooLarge);
}

TEST(PhoneJpeg, LibraryEncoderRoundTrip) {
  Image src;
  src.width = 40;
  src.height = 30;
  src.step = 40 * 3 + 8;  // padded rows
  src.data.assign(src.step * 30, 0);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) src.data[static_cast<size_t>(y) * src.step + static_cast<size_t>(x) * 3] = 220;
  }
  Bytes jpeg;
  ASSERT_TRUE(encodeJpeg(src.data.data(), 40, 30, src.step, 90, &jpeg));
  Image im;
  ASSERT_TRUE(decodeJpeg(jpeg.data(), jpeg.size(), JpegDecodeOptions(), &im));
  EXPECT_EQ(im.width, 40);
  EXPECT_EQ(im.height, 30);
  const auto p = pixel(im, 20, 15);
  EXPECT_GT(p[0], 200);  // blue stays blue
  EXPECT_LT(p[2], 30);
  EXPECT_EQ(encodeJpeg(src.data.data(), 40, 30, 10, 90, &jpeg).code, StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------------------------
// Latest frame slot

TEST(PhoneLatestFrame, KeepsTheNewestAndCountsDrops) {
  LatestFrame<int> slot;
  int v = 0;
  EXPECT_FALSE(slot.take(&v));
  EXPECT_FALSE(slot.put(1));
  EXPECT_TRUE(slot.put(2));
  EXPECT_TRUE(slot.put(3));
  EXPECT_EQ(slot.dropped(), 2u);
  ASSERT_TRUE(slot.take(&v));
  EXPECT_EQ(v, 3);
  EXPECT_FALSE(slot.take(&v));
  EXPECT_FALSE(slot.put(4));
  EXPECT_EQ(slot.dropped(), 2u);
  EXPECT_EQ(slot.putCount(), 4u);
  EXPECT_EQ(slot.takenCount(), 1u);
}

TEST(PhoneLatestFrame, ProducerConsumerAcrossThreads) {
  LatestFrame<int> slot;
  constexpr int kN = 20000;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (int i = 1; i <= kN; ++i) slot.put(i);
    done = true;
    slot.close();
  });
  int last = 0, taken = 0;
  for (;;) {
    int v;
    if (slot.waitTake(&v, std::chrono::milliseconds(50))) {
      EXPECT_GT(v, last);  // never an older frame after a newer one
      last = v;
      ++taken;
    } else if (done) {
      break;
    }
  }
  producer.join();
  int v;
  if (slot.take(&v)) {
    last = v;
    ++taken;
  }
  EXPECT_EQ(last, kN);
  EXPECT_EQ(static_cast<uint64_t>(taken) + slot.dropped(), static_cast<uint64_t>(kN));
}

}  // namespace
}  // namespace phone
}  // namespace uni_nav
