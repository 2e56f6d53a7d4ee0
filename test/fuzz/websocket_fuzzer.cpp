// libFuzzer target: the phone's WebSocket transport (HTTP request head, RFC 6455 frame reader, control frames) must
// never crash, hang or allocate beyond its limits on any input, and must never hand the protocol more bytes than it
// was given. Build: clang++ -fsanitize=fuzzer,address,undefined (scripts/fuzz_mcap.sh --websocket). Seeds:
// test/fuzz/websocket_corpus.
//
// The first byte picks a mode, the second the chunk size the rest is fed in:
//   0: the bytes are a client's frames after a valid upgrade (WebSocket filter, no TLS).
//   1: the bytes are the whole client stream (HTTP request head, then frames).
//   2: the frame reader alone.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "uni_nav/phone/websocket.h"

using namespace uni_nav::phone;

namespace {

constexpr uint64_t kMaxFrame = 64 * 1024;

const char kUpgrade[] =
    "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:8443\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";

void feedFilter(StreamFilter* f, const uint8_t* data, size_t size, size_t chunk) {
  size_t app_total = 0;
  for (size_t i = 0; i < size; i += chunk) {
    std::vector<uint8_t> app, wire;
    const size_t n = std::min(chunk, size - i);
    const Status s = f->receive(data + i, n, &app, &wire);
    app_total += app.size();
    if (app_total > size) std::abort();  // more protocol bytes than wire bytes: impossible
    if (wire.size() > 8192 + n * 2) std::abort();  // answers stay bounded (pongs, close, HTTP errors)
    if (!s) break;
  }
  std::vector<uint8_t> wire;
  const uint8_t msg[3] = {1, 2, 3};
  f->send(msg, sizeof(msg), &wire);
  f->finish("fuzz", &wire);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const uint8_t mode = data[0] % 3;
  const size_t chunk = 1 + data[1] % 64;
  data += 2;
  size -= 2;
  WebOptions o;
  o.page = "page";
  o.max_frame = kMaxFrame;
  if (mode == 0) {
    auto f = makeWebSocketFilter(o, nullptr);
    std::vector<uint8_t> app, wire;
    if (!f->receive(reinterpret_cast<const uint8_t*>(kUpgrade), sizeof(kUpgrade) - 1, &app, &wire)) std::abort();
    if (!f->isOpen()) std::abort();
    feedFilter(f.get(), data, size, chunk);
  } else if (mode == 1) {
    auto f = makeWebSocketFilter(o, nullptr);
    feedFilter(f.get(), data, size, chunk);
  } else {
    WsFrameReader r(kMaxFrame);
    size_t total = 0;
    for (size_t i = 0; i < size; i += chunk) {
      std::vector<uint8_t> app;
      std::vector<WsFrameReader::Control> controls;
      const Status s = r.feed(data + i, std::min(chunk, size - i), &app, &controls);
      total += app.size();
      for (const auto& c : controls)
        if (c.payload.size() > 125) std::abort();
      if (total > size) std::abort();
      if (!s) break;
    }
  }
  return 0;
}
