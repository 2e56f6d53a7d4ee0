// libFuzzer target: the phone RGB protocol parser, the server and client sessions, the payload decoders, clock
// sync and the JPEG decoder must never crash, hang or allocate beyond their limits on any input.
// Build: clang++ -fsanitize=fuzzer,address,undefined. Seeds: test/fuzz/phone_corpus (one per mode below).
//
// The first byte picks a mode:
//   0: the bytes are a client -> server stream: parser (fed in pseudo-random chunks) + ServerSession;
//      the same bytes as a server -> client stream: parser + ClientSession.
//   1: a real handshake first (fixed challenge and nonce), then the bytes are records [type u8][len u16][payload]
//      sealed with the session key: authenticated but arbitrary payloads reach the decoders and clock sync.
//   2: the payload decoders and the JPEG decoder directly.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "uni_nav/phone/clock_sync.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/protocol.h"

using namespace uni_nav::phone;

namespace {

constexpr uint32_t kFuzzMaxPayload = 1u << 20;

std::vector<uint8_t> key() { return std::vector<uint8_t>(32, 0x33); }

Challenge challenge() {
  Challenge c;
  for (size_t i = 0; i < c.size(); ++i) c[i] = static_cast<uint8_t>(i);
  return c;
}

Nonce nonce() {
  Nonce n;
  for (size_t i = 0; i < n.size(); ++i) n[i] = static_cast<uint8_t>(0x80 + i);
  return n;
}

void check(bool ok) {
  if (!ok) __builtin_trap();
}

// Feeds `data` in chunks of pseudo-random sizes; every message goes to `handle`.
template <typename H>
void feedChunked(Parser* p, const uint8_t* data, size_t size, uint32_t seed, H&& handle) {
  const uint64_t start = p->offset();  // the parser may have seen the handshake already
  size_t pos = 0;
  while (pos < size) {
    seed = seed * 1103515245u + 12345u;
    const size_t n = std::min<size_t>(size - pos, 1 + (seed >> 16) % 512);
    const Status s = p->feed(data + pos, n, handle);
    check(p->bufferCapacity() <= static_cast<size_t>(kFuzzMaxPayload) + kTagSize);
    if (!s) {
      check(p->error().code == s.code);
      return;
    }
    pos += n;
  }
  check(p->offset() == start + size);
  (void)p->finish();
}

void rawStreams(const uint8_t* data, size_t size) {
  ServerSession server(key(), "fuzz", kFuzzMaxPayload, 100);
  std::vector<uint8_t> hello;
  check(server.startWithChallenge(challenge(), &hello).isOk());
  Parser sp(server.receiveLimit());
  ClockSync sync;
  feedChunked(&sp, data, size, static_cast<uint32_t>(size), [&](Message&& m) {
    ServerEvent ev;
    Status s = server.handle(std::move(m), &ev);
    sp.setMaxPayload(server.receiveLimit());
    if (s && ev.kind == ServerEvent::Kind::kPong) {
      (void)sync.addSample(static_cast<int64_t>(ev.pong.t1_ns), static_cast<int64_t>(ev.pong.t2_ns),
                          static_cast<int64_t>(ev.pong.t3_ns), 1000);
    }
    return s;
  });

  ClientSession client(key(), "fuzz-phone");
  Parser cp(client.receiveLimit());
  feedChunked(&cp, data, size, static_cast<uint32_t>(size) ^ 0x5555u, [&](Message&& m) {
    ClientEvent ev;
    return client.handleHelloWithNonce(std::move(m), nonce(), &ev);
  });
}

void authenticated(const uint8_t* data, size_t size) {
  ServerSession server(key(), "fuzz", kFuzzMaxPayload, 100);
  ClientSession client(key(), "fuzz-phone");
  std::vector<uint8_t> hello;
  check(server.startWithChallenge(challenge(), &hello).isOk());
  Parser sp(server.receiveLimit());
  Parser cp(client.receiveLimit());
  std::vector<Message> msgs;
  check(cp.feed(hello.data(), hello.size(), &msgs).isOk() && msgs.size() == 1);
  ClientEvent cev;
  check(client.handleHelloWithNonce(std::move(msgs[0]), nonce(), &cev).isOk());
  msgs.clear();
  check(sp.feed(cev.reply.data(), cev.reply.size(), &msgs).isOk() && msgs.size() == 1);
  ServerEvent sev;
  check(server.handle(std::move(msgs[0]), &sev).isOk() && sev.kind == ServerEvent::Kind::kAuthenticated);
  sp.setMaxPayload(server.receiveLimit());
  const SessionKeys keys = deriveSessionKeys(key(), challenge(), nonce());

  // Records -> a sealed stream.
  std::vector<uint8_t> stream;
  size_t pos = 0;
  while (pos + 3 <= size) {
    const uint8_t type = data[pos];
    size_t len = static_cast<size_t>(data[pos + 1]) | (static_cast<size_t>(data[pos + 2]) << 8);
    pos += 3;
    len = std::min(len, size - pos);
    const std::vector<uint8_t> payload(data + pos, data + pos + len);
    pos += len;
    const bool tagged = isKnownType(type) && isTagged(static_cast<MessageType>(type));
    const std::vector<uint8_t> msg =
        encodeMessage(static_cast<MessageType>(type), payload, tagged ? &keys.c2s : nullptr);
    stream.insert(stream.end(), msg.begin(), msg.end());
  }
  ClockSync sync;
  feedChunked(&sp, stream.data(), stream.size(), static_cast<uint32_t>(size), [&](Message&& m) {
    ServerEvent ev;
    Status s = server.handle(std::move(m), &ev);
    if (s && ev.kind == ServerEvent::Kind::kFrame) check(!ev.frame.jpeg.empty());
    if (s && ev.kind == ServerEvent::Kind::kPong) {
      const Status c = sync.addSample(static_cast<int64_t>(ev.pong.t1_ns), static_cast<int64_t>(ev.pong.t2_ns),
                                      static_cast<int64_t>(ev.pong.t3_ns), static_cast<int64_t>(ev.pong.t3_ns));
      if (c && sync.valid()) (void)sync.toLaptopNs(static_cast<int64_t>(ev.pong.t2_ns));
    }
    return s;
  });
}

void decoders(const uint8_t* data, size_t size) {
  Hello h;
  (void)decodeHello(data, size, &h);
  Auth a;
  (void)decodeAuth(data, size, &a);
  Bye b;
  (void)decodeBye(data, size, &b);
  AuthOk ok;
  (void)decodeAuthOk(data, size, &ok);
  Frame f;
  (void)decodeFrame(data, size, &f);
  Ping p;
  (void)decodePing(data, size, &p);
  Pong q;
  (void)decodePong(data, size, &q);
  int w = 0, hgt = 0;
  (void)readJpegSize(data, size, &w, &hgt);
  if (size > 0) {
    JpegDecodeOptions o;
    o.scale_denom = 1 << (data[0] % 4);
    o.max_pixels = 1u << 20;
    o.strict = (data[0] & 0x10) != 0;
    Image im;
    if (decodeJpeg(data, size, o, &im).isOk()) {
      check(im.data.size() == im.step * static_cast<size_t>(im.height));
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t mode = data[0] % 3;
  ++data;
  --size;
  switch (mode) {
    case 0: rawStreams(data, size); break;
    case 1: authenticated(data, size); break;
    default: decoders(data, size); break;
  }
  return 0;
}
