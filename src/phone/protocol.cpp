#include "uni_nav/phone/protocol.h"

#include <openssl/core_names.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/params.h>
#include <openssl/rand.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

namespace uni_nav {
namespace phone {

static_assert(std::numeric_limits<double>::is_iec559, "the protocol sends IEEE 754 doubles");

namespace {

constexpr char kAuthLabel[] = "uni_nav-auth";
constexpr char kC2sLabel[] = "uni_nav-c2s";
constexpr char kS2cLabel[] = "uni_nav-s2c";

ByteSpan label(const char* s) { return ByteSpan{reinterpret_cast<const uint8_t*>(s), std::strlen(s)}; }

// ---- little-endian writing and reading ----

void putU16(std::vector<uint8_t>* out, uint16_t v) {
  out->push_back(static_cast<uint8_t>(v));
  out->push_back(static_cast<uint8_t>(v >> 8));
}
void putU32(std::vector<uint8_t>* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void putU64(std::vector<uint8_t>* out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void putF64(std::vector<uint8_t>* out, double d) {
  uint64_t v;
  std::memcpy(&v, &d, sizeof(v));
  putU64(out, v);
}
void putBytes(std::vector<uint8_t>* out, const uint8_t* p, size_t n) {
  if (n > 0) out->insert(out->end(), p, p + n);
}

uint16_t getU16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t getU32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
uint64_t getU64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
double getF64(const uint8_t* p) {
  const uint64_t v = getU64(p);
  double d;
  std::memcpy(&d, &v, sizeof(d));
  return d;
}

void writeHeader(uint8_t* h, MessageType type, uint32_t payload_size) {
  std::memcpy(h, kMagic, 4);
  h[4] = kProtocolVersion;
  h[5] = static_cast<uint8_t>(type);
  h[6] = 0;
  h[7] = 0;
  for (int i = 0; i < 4; ++i) h[8 + i] = static_cast<uint8_t>(payload_size >> (8 * i));
}

// `out` holds kHeaderSize placeholder bytes followed by the payload: fills the header, appends the tag.
std::vector<uint8_t> finishMessage(std::vector<uint8_t> out, MessageType type, const Digest* key) {
  const size_t payload_size = out.size() - kHeaderSize;
  writeHeader(out.data(), type, static_cast<uint32_t>(payload_size));
  if (key != nullptr) {
    const Tag tag = messageTag(*key, out.data(), out.data() + kHeaderSize, payload_size);
    out.insert(out.end(), tag.begin(), tag.end());
  } else {
    out.insert(out.end(), kTagSize, 0);
  }
  return out;
}

std::vector<uint8_t> startMessage(size_t payload_reserve) {
  std::vector<uint8_t> out;
  out.reserve(kHeaderSize + payload_reserve + kTagSize);
  out.resize(kHeaderSize);
  return out;
}

Status sizeError(const char* what, size_t n, size_t lo, size_t hi) {
  std::string m = std::string(what) + " payload of " + std::to_string(n) + " bytes";
  if (lo == hi) {
    m += ", must be " + std::to_string(lo);
  } else {
    m += ", must be " + std::to_string(lo) + ".." + std::to_string(hi);
  }
  return Status(StatusCode::kBadLength, m);
}

Status checkTime(uint64_t t, const char* what, uint64_t offset) {
  if (t >= kMaxTimeNs) return Status(StatusCode::kMalformed, std::string(what) + " out of range", offset);
  return Status::ok();
}

bool allZero(const uint8_t* p, size_t n) {
  uint8_t acc = 0;
  for (size_t i = 0; i < n; ++i) acc |= p[i];
  return acc == 0;
}

const EVP_MAC* hmacAlgorithm() {
  static EVP_MAC* const mac = EVP_MAC_fetch(nullptr, "HMAC", nullptr);
  return mac;
}

}  // namespace

bool isKnownType(uint8_t type) {
  switch (static_cast<MessageType>(type)) {
    case MessageType::kHello:
    case MessageType::kAuth:
    case MessageType::kAuthOk:
    case MessageType::kBye:
    case MessageType::kFrame:
    case MessageType::kPing:
    case MessageType::kPong:
      return true;
  }
  return false;
}

bool isTagged(MessageType type) {
  return type == MessageType::kAuthOk || type == MessageType::kFrame || type == MessageType::kPing ||
         type == MessageType::kPong;
}

void payloadBounds(MessageType type, uint32_t max_payload, uint32_t* min_size, uint32_t* max_size) {
  uint32_t lo = 0, hi = 0;
  switch (type) {
    case MessageType::kHello: lo = kChallengeSize + 8; hi = lo + kMaxIdSize; break;
    case MessageType::kAuth: lo = kNonceSize + kDigestSize; hi = lo + kMaxIdSize; break;
    case MessageType::kAuthOk: lo = hi = 8; break;
    case MessageType::kBye: lo = 2; hi = 2 + kMaxReasonSize; break;
    case MessageType::kFrame: lo = kFrameFixedSize + 1; hi = max_payload; break;
    case MessageType::kPing: lo = hi = 16; break;
    case MessageType::kPong: lo = hi = 32; break;
  }
  *min_size = lo;
  *max_size = hi;
}

const char* toString(ByeCode code) {
  switch (code) {
    case ByeCode::kNormal: return "normal";
    case ByeCode::kAuthFailed: return "authentication failed";
    case ByeCode::kBusy: return "busy";
    case ByeCode::kProtocolError: return "protocol error";
    case ByeCode::kTimeout: return "timeout";
    case ByeCode::kTooLarge: return "too large";
    case ByeCode::kReplaced: return "replaced";
    case ByeCode::kShutdown: return "shutdown";
  }
  return "unknown";
}

// ---- crypto ----

Status randomBytes(uint8_t* out, size_t size) {
  if (size > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return Status(StatusCode::kInvalidArgument, "too many random bytes asked");
  }
  if (RAND_bytes(out, static_cast<int>(size)) != 1) {
    return Status(StatusCode::kIoError, "RAND_bytes failed");
  }
  return Status::ok();
}

Digest hmacSha256(const uint8_t* key, size_t key_size, std::initializer_list<ByteSpan> parts) {
  Digest out{};
  bool ok = false;
  const EVP_MAC* mac = hmacAlgorithm();
  EVP_MAC_CTX* ctx = mac != nullptr ? EVP_MAC_CTX_new(const_cast<EVP_MAC*>(mac)) : nullptr;
  if (ctx != nullptr) {
    char digest_name[] = "SHA256";
    const OSSL_PARAM params[] = {OSSL_PARAM_construct_utf8_string(OSSL_MAC_PARAM_DIGEST, digest_name, 0),
                                 OSSL_PARAM_construct_end()};
    ok = EVP_MAC_init(ctx, key, key_size, params) == 1;
    for (const ByteSpan& part : parts) {
      if (!ok) break;
      if (part.size > 0) ok = EVP_MAC_update(ctx, part.data, part.size) == 1;
    }
    size_t out_size = 0;
    if (ok) ok = EVP_MAC_final(ctx, out.data(), &out_size, out.size()) == 1 && out_size == out.size();
    EVP_MAC_CTX_free(ctx);
  }
  if (!ok) {
    // Never a predictable value (an all-zero digest would let anyone forge tags): fresh random bytes, which no
    // peer can match. Without a working RNG nothing here is safe.
    if (RAND_bytes(out.data(), static_cast<int>(out.size())) != 1) std::abort();
  }
  return out;
}

Digest authProof(const std::vector<uint8_t>& key, const Challenge& challenge, const Nonce& nonce,
                 const std::string& client_id) {
  return hmacSha256(key.data(), key.size(),
                    {label(kAuthLabel), {challenge.data(), challenge.size()}, {nonce.data(), nonce.size()},
                     {reinterpret_cast<const uint8_t*>(client_id.data()), client_id.size()}});
}

SessionKeys deriveSessionKeys(const std::vector<uint8_t>& key, const Challenge& challenge, const Nonce& nonce) {
  SessionKeys k;
  k.c2s = hmacSha256(key.data(), key.size(),
                     {label(kC2sLabel), {challenge.data(), challenge.size()}, {nonce.data(), nonce.size()}});
  k.s2c = hmacSha256(key.data(), key.size(),
                     {label(kS2cLabel), {challenge.data(), challenge.size()}, {nonce.data(), nonce.size()}});
  return k;
}

Tag messageTag(const Digest& session_key, const uint8_t* header, const uint8_t* payload, size_t payload_size) {
  const Digest d =
      hmacSha256(session_key.data(), session_key.size(), {{header, kHeaderSize}, {payload, payload_size}});
  Tag t;
  std::memcpy(t.data(), d.data(), kTagSize);
  return t;
}

bool constantTimeEqual(const uint8_t* a, const uint8_t* b, size_t size) { return CRYPTO_memcmp(a, b, size) == 0; }

// ---- encoders ----

std::array<uint8_t, kHeaderSize> encodeHeader(MessageType type, uint32_t payload_size) {
  std::array<uint8_t, kHeaderSize> h{};
  writeHeader(h.data(), type, payload_size);
  return h;
}

std::vector<uint8_t> encodeMessage(MessageType type, const std::vector<uint8_t>& payload, const Digest* key) {
  std::vector<uint8_t> out = startMessage(payload.size());
  putBytes(&out, payload.data(), payload.size());
  return finishMessage(std::move(out), type, key);
}

std::vector<uint8_t> encodeHello(const Hello& hello) {
  std::vector<uint8_t> out = startMessage(kChallengeSize + 8 + hello.server_id.size());
  putBytes(&out, hello.challenge.data(), hello.challenge.size());
  putU32(&out, hello.max_payload);
  putU32(&out, hello.ping_interval_ms);
  putBytes(&out, reinterpret_cast<const uint8_t*>(hello.server_id.data()), hello.server_id.size());
  return finishMessage(std::move(out), MessageType::kHello, nullptr);
}

std::vector<uint8_t> encodeAuth(const Auth& auth) {
  std::vector<uint8_t> out = startMessage(kNonceSize + kDigestSize + auth.client_id.size());
  putBytes(&out, auth.nonce.data(), auth.nonce.size());
  putBytes(&out, auth.proof.data(), auth.proof.size());
  putBytes(&out, reinterpret_cast<const uint8_t*>(auth.client_id.data()), auth.client_id.size());
  return finishMessage(std::move(out), MessageType::kAuth, nullptr);
}

std::vector<uint8_t> encodeBye(const Bye& bye) {
  std::vector<uint8_t> out = startMessage(2 + bye.reason.size());
  putU16(&out, bye.code);
  // Reasons are informative: cut to the limit rather than produce an invalid message.
  const size_t n = bye.reason.size() < kMaxReasonSize ? bye.reason.size() : kMaxReasonSize;
  putBytes(&out, reinterpret_cast<const uint8_t*>(bye.reason.data()), n);
  return finishMessage(std::move(out), MessageType::kBye, nullptr);
}

std::vector<uint8_t> encodeAuthOk(const AuthOk& ok, const Digest& s2c) {
  std::vector<uint8_t> out = startMessage(8);
  putU64(&out, ok.seq);
  return finishMessage(std::move(out), MessageType::kAuthOk, &s2c);
}

std::vector<uint8_t> encodeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, const Digest& c2s) {
  const size_t intr = info.has_intrinsics ? kIntrinsicsSize : 0;
  std::vector<uint8_t> out = startMessage(kFrameFixedSize + intr + jpeg_size);
  putU64(&out, info.seq);
  putU64(&out, info.capture_time_ns);
  putU32(&out, info.width);
  putU32(&out, info.height);
  putU32(&out, info.has_intrinsics ? kFrameFlagIntrinsics : 0u);
  putU32(&out, static_cast<uint32_t>(jpeg_size));
  if (info.has_intrinsics) {
    putF64(&out, info.intrinsics.fx);
    putF64(&out, info.intrinsics.fy);
    putF64(&out, info.intrinsics.cx);
    putF64(&out, info.intrinsics.cy);
  }
  putBytes(&out, jpeg, jpeg_size);
  return finishMessage(std::move(out), MessageType::kFrame, &c2s);
}

std::vector<uint8_t> encodePing(const Ping& ping, const Digest& s2c) {
  std::vector<uint8_t> out = startMessage(16);
  putU64(&out, ping.seq);
  putU64(&out, ping.t1_ns);
  return finishMessage(std::move(out), MessageType::kPing, &s2c);
}

std::vector<uint8_t> encodePong(const Pong& pong, const Digest& c2s) {
  std::vector<uint8_t> out = startMessage(32);
  putU64(&out, pong.seq);
  putU64(&out, pong.t1_ns);
  putU64(&out, pong.t2_ns);
  putU64(&out, pong.t3_ns);
  return finishMessage(std::move(out), MessageType::kPong, &c2s);
}

// ---- payload decoders ----

Status decodeHello(const uint8_t* p, size_t n, Hello* out) {
  uint32_t lo, hi;
  payloadBounds(MessageType::kHello, 0, &lo, &hi);
  if (n < lo || n > hi) return sizeError("HELLO", n, lo, hi);
  std::memcpy(out->challenge.data(), p, kChallengeSize);
  out->max_payload = getU32(p + kChallengeSize);
  out->ping_interval_ms = getU32(p + kChallengeSize + 4);
  out->server_id.assign(reinterpret_cast<const char*>(p + lo), n - lo);
  if (out->max_payload < kFrameFixedSize + 1) {
    return Status(StatusCode::kMalformed, "max_payload " + std::to_string(out->max_payload) + " too small",
                  kChallengeSize);
  }
  return Status::ok();
}

Status decodeAuth(const uint8_t* p, size_t n, Auth* out) {
  uint32_t lo, hi;
  payloadBounds(MessageType::kAuth, 0, &lo, &hi);
  if (n < lo || n > hi) return sizeError("AUTH", n, lo, hi);
  std::memcpy(out->nonce.data(), p, kNonceSize);
  std::memcpy(out->proof.data(), p + kNonceSize, kDigestSize);
  out->client_id.assign(reinterpret_cast<const char*>(p + lo), n - lo);
  return Status::ok();
}

Status decodeBye(const uint8_t* p, size_t n, Bye* out) {
  uint32_t lo, hi;
  payloadBounds(MessageType::kBye, 0, &lo, &hi);
  if (n < lo || n > hi) return sizeError("BYE", n, lo, hi);
  out->code = getU16(p);
  out->reason.assign(reinterpret_cast<const char*>(p + 2), n - 2);
  return Status::ok();
}

Status decodeAuthOk(const uint8_t* p, size_t n, AuthOk* out) {
  if (n != 8) return sizeError("AUTH_OK", n, 8, 8);
  out->seq = getU64(p);
  return Status::ok();
}

Status decodeFrame(const uint8_t* p, size_t n, Frame* out) {
  if (n < kFrameFixedSize + 1) {
    return sizeError("FRAME", n, kFrameFixedSize + 1, std::numeric_limits<uint32_t>::max());
  }
  FrameInfo& info = out->info;
  info.seq = getU64(p);
  info.capture_time_ns = getU64(p + 8);
  info.width = getU32(p + 16);
  info.height = getU32(p + 20);
  const uint32_t flags = getU32(p + 24);
  const uint32_t jpeg_len = getU32(p + 28);
  Status s = checkTime(info.capture_time_ns, "capture_time_ns", 8);
  if (!s) return s;
  if ((flags & ~kFrameFlagIntrinsics) != 0) {
    return Status(StatusCode::kMalformed, "unknown flag bits set", 24);
  }
  if ((info.width == 0) != (info.height == 0)) {
    return Status(StatusCode::kMalformed, "width and height must be both known or both 0", 16);
  }
  info.has_intrinsics = (flags & kFrameFlagIntrinsics) != 0;
  size_t pos = kFrameFixedSize;
  if (info.has_intrinsics) {
    if (n < pos + kIntrinsicsSize) return Status(StatusCode::kMalformed, "intrinsics flagged but missing", pos);
    double v[4];
    for (int i = 0; i < 4; ++i) {
      v[i] = getF64(p + pos + 8 * i);
      if (!std::isfinite(v[i])) {
        return Status(StatusCode::kMalformed, "non-finite intrinsics", pos + 8 * static_cast<size_t>(i));
      }
    }
    info.intrinsics = Intrinsics{v[0], v[1], v[2], v[3]};
    pos += kIntrinsicsSize;
  } else {
    info.intrinsics = Intrinsics{};
  }
  if (jpeg_len == 0 || jpeg_len != n - pos) {
    return Status(StatusCode::kMalformed,
                  "jpeg_len " + std::to_string(jpeg_len) + " but " + std::to_string(n - pos) +
                      " bytes follow (must be equal and > 0)",
                  28);
  }
  out->jpeg.assign(p + pos, p + n);
  return Status::ok();
}

Status decodePing(const uint8_t* p, size_t n, Ping* out) {
  if (n != 16) return sizeError("PING", n, 16, 16);
  out->seq = getU64(p);
  out->t1_ns = getU64(p + 8);
  return checkTime(out->t1_ns, "t1", 8);
}

Status decodePong(const uint8_t* p, size_t n, Pong* out) {
  if (n != 32) return sizeError("PONG", n, 32, 32);
  out->seq = getU64(p);
  out->t1_ns = getU64(p + 8);
  out->t2_ns = getU64(p + 16);
  out->t3_ns = getU64(p + 24);
  Status s = checkTime(out->t1_ns, "t1", 8);
  if (s) s = checkTime(out->t2_ns, "t2", 16);
  if (s) s = checkTime(out->t3_ns, "t3", 24);
  return s;
}

// ---- Parser ----

Status Parser::fail(Status s) {
  error_ = std::move(s);
  return error_;
}

Status Parser::checkHeader() {
  const uint64_t o = msg_offset_;
  if (header_[4] != kProtocolVersion) {
    return Status(StatusCode::kBadVersion,
                  "version " + std::to_string(header_[4]) + ", expected " + std::to_string(kProtocolVersion), o + 4);
  }
  if (!isKnownType(header_[5])) return Status(StatusCode::kBadType, messageTypeName(header_[5]), o + 5);
  const int type = header_[5];
  if (header_[6] != 0 || header_[7] != 0) {
    return Status(StatusCode::kMalformed, "reserved header bytes not 0", o + 6, type);
  }
  const uint32_t size = getU32(header_.data() + 8);
  if (size > max_payload_) {
    return Status(StatusCode::kTooLarge,
                  "declared payload " + std::to_string(size) + " bytes > limit " + std::to_string(max_payload_),
                  o + 8, type);
  }
  uint32_t lo, hi;
  payloadBounds(static_cast<MessageType>(type), max_payload_, &lo, &hi);
  if (size < lo || size > hi) {
    Status s = sizeError(messageTypeName(type).c_str(), size, lo, hi);
    s.offset = o + 8;
    s.msg_type = type;
    return s;
  }
  body_size_ = size + kTagSize;
  return Status::ok();
}

Status Parser::feed(const uint8_t* data, size_t size, const Handler& on_message) {
  if (!error_.isOk()) return error_;
  size_t pos = 0;
  while (pos < size) {
    if (!in_body_) {
      const size_t take = std::min(kHeaderSize - header_fill_, size - pos);
      std::memcpy(header_.data() + header_fill_, data + pos, take);
      for (size_t i = header_fill_; i < header_fill_ + take && i < 4; ++i) {
        if (header_[i] != kMagic[i]) {
          header_fill_ += take;
          return fail(Status(StatusCode::kBadMagic, "not a UNIP message", msg_offset_ + i));
        }
      }
      header_fill_ += take;
      pos += take;
      if (header_fill_ < kHeaderSize) break;
      Status s = checkHeader();
      if (!s) return fail(std::move(s));
      in_body_ = true;
      body_.clear();
    }
    // Grow geometrically, never beyond this message's declared size.
    const size_t take = std::min(body_size_ - body_.size(), size - pos);
    if (body_.size() + take > body_.capacity()) {
      size_t cap = std::max<size_t>(body_.capacity() * 2, 64 * 1024);
      cap = std::max(cap, body_.size() + take);
      body_.reserve(std::min(cap, body_size_));
    }
    body_.insert(body_.end(), data + pos, data + pos + take);
    pos += take;
    if (body_.size() < body_size_) break;

    Message m;
    m.offset = msg_offset_;
    m.header = header_;
    m.type = static_cast<MessageType>(header_[5]);
    std::memcpy(m.tag.data(), body_.data() + body_size_ - kTagSize, kTagSize);
    body_.resize(body_size_ - kTagSize);
    m.payload = std::move(body_);
    body_ = std::vector<uint8_t>();
    msg_offset_ += kHeaderSize + body_size_;
    header_fill_ = 0;
    in_body_ = false;
    body_size_ = 0;
    Status s = on_message(std::move(m));
    if (!s) return fail(std::move(s));
  }
  return Status::ok();
}

Status Parser::feed(const uint8_t* data, size_t size, std::vector<Message>* out) {
  return feed(data, size, [out](Message&& m) {
    out->push_back(std::move(m));
    return Status::ok();
  });
}

Status Parser::finish() const {
  if (!error_.isOk()) return error_;
  if (!inMessage()) return Status::ok();
  return Status(StatusCode::kTruncated, "stream ended after " + describeProgress(), offset(),
                header_fill_ >= 6 ? header_[5] : -1);
}

std::string Parser::describeProgress() const {
  if (!inMessage()) return "between messages at offset " + std::to_string(msg_offset_);
  if (!in_body_) {
    return std::to_string(header_fill_) + " of " + std::to_string(kHeaderSize) + " header bytes at offset " +
           std::to_string(msg_offset_);
  }
  return std::to_string(kHeaderSize + body_.size()) + " of " + std::to_string(kHeaderSize + body_size_) +
         " bytes of the " + messageTypeName(header_[5]) + " at offset " + std::to_string(msg_offset_);
}

// ---- SecureChannel ----

void SecureChannel::init(const Digest& send_key, const Digest& recv_key) {
  send_key_ = send_key;
  recv_key_ = recv_key;
  send_seq_ = 0;
  recv_seq_ = 0;
}

Status SecureChannel::open(const Message& m) {
  const int type = static_cast<int>(m.type);
  const uint64_t payload_offset = m.offset + kHeaderSize;
  const Tag expected = messageTag(recv_key_, m.header.data(), m.payload.data(), m.payload.size());
  if (!constantTimeEqual(expected.data(), m.tag.data(), kTagSize)) {
    return Status(StatusCode::kBadTag, "tag mismatch (wrong key, tampered, or from another session)",
                  payload_offset + m.payload.size(), type);
  }
  if (m.payload.size() < 8) return Status(StatusCode::kMalformed, "no sequence number", payload_offset, type);
  const uint64_t seq = getU64(m.payload.data());
  if (seq <= recv_seq_) {
    return Status(StatusCode::kReplay,
                  "sequence " + std::to_string(seq) + " not greater than the last accepted " +
                      std::to_string(recv_seq_) + " (replayed or reordered)",
                  payload_offset, type);
  }
  recv_seq_ = seq;
  return Status::ok();
}

// ---- ServerSession ----

namespace {

Status checkKey(const std::vector<uint8_t>& key) {
  if (key.size() < kMinKeySize) {
    return Status(StatusCode::kInvalidArgument,
                  "pre-shared key of " + std::to_string(key.size()) + " bytes, at least " +
                      std::to_string(kMinKeySize) + " needed");
  }
  return Status::ok();
}

// Shifts a payload decoder's relative offset to the stream.
Status relocate(Status s, const Message& m) {
  if (!s) {
    s.offset = (s.hasOffset() ? s.offset : 0) + m.offset + kHeaderSize;
    s.msg_type = static_cast<int>(m.type);
  }
  return s;
}

Status checkUntaggedTag(const Message& m) {
  if (!allZero(m.tag.data(), kTagSize)) {
    return Status(StatusCode::kMalformed, "the tag of an untagged message must be 16 zero bytes",
                  m.offset + kHeaderSize + m.payload.size(), static_cast<int>(m.type));
  }
  return Status::ok();
}

}  // namespace

ServerSession::ServerSession(std::vector<uint8_t> key, std::string server_id, uint32_t max_payload,
                             uint32_t ping_interval_ms)
    : key_(std::move(key)),
      server_id_(std::move(server_id)),
      max_payload_(max_payload),
      ping_interval_ms_(ping_interval_ms) {}

Status ServerSession::fail(Status s) {
  state_ = State::kFailed;
  error_ = s;
  return s;
}

Status ServerSession::start(std::vector<uint8_t>* hello) {
  Challenge c;
  Status s = randomBytes(c.data(), c.size());
  if (!s) return fail(std::move(s));
  return startWithChallenge(c, hello);
}

Status ServerSession::startWithChallenge(const Challenge& challenge, std::vector<uint8_t>* hello) {
  if (state_ != State::kIdle) return Status(StatusCode::kInvalidArgument, "session already started");
  Status s = checkKey(key_);
  if (!s) return fail(std::move(s));
  if (server_id_.size() > kMaxIdSize) return fail(Status(StatusCode::kInvalidArgument, "server_id too long"));
  if (max_payload_ < kFrameFixedSize + 1) return fail(Status(StatusCode::kInvalidArgument, "max_payload too small"));
  challenge_ = challenge;
  Hello h;
  h.challenge = challenge_;
  h.max_payload = max_payload_;
  h.ping_interval_ms = ping_interval_ms_;
  h.server_id = server_id_;
  *hello = encodeHello(h);
  state_ = State::kAwaitAuth;
  return Status::ok();
}

Status ServerSession::handle(Message&& m, ServerEvent* ev) {
  ev->kind = ServerEvent::Kind::kNone;
  if (state_ == State::kFailed) return error_;
  const int type = static_cast<int>(m.type);
  if (state_ == State::kIdle) return fail(Status(StatusCode::kUnexpected, "session not started", m.offset, type));
  if (!isTagged(m.type)) {
    Status s = checkUntaggedTag(m);
    if (!s) return fail(std::move(s));
  }
  if (m.type == MessageType::kBye) {
    Status s = relocate(decodeBye(m.payload.data(), m.payload.size(), &ev->bye), m);
    if (!s) return fail(std::move(s));
    ev->kind = ServerEvent::Kind::kBye;
    (void)fail(Status(StatusCode::kClosed, "the client said BYE", m.offset, type));
    return Status::ok();
  }
  if (state_ == State::kAwaitAuth) {
    if (m.type != MessageType::kAuth) {
      return fail(Status(StatusCode::kUnexpected, "expected AUTH, got " + messageTypeName(type), m.offset, type));
    }
    Auth auth;
    Status s = relocate(decodeAuth(m.payload.data(), m.payload.size(), &auth), m);
    if (!s) return fail(std::move(s));
    const Digest expected = authProof(key_, challenge_, auth.nonce, auth.client_id);
    if (!constantTimeEqual(expected.data(), auth.proof.data(), kDigestSize)) {
      return fail(Status(StatusCode::kAuthFailed, "wrong AUTH proof (the client does not have the key)",
                         m.offset + kHeaderSize + kNonceSize, type));
    }
    const SessionKeys keys = deriveSessionKeys(key_, challenge_, auth.nonce);
    channel_.init(keys.s2c, keys.c2s);
    client_id_ = auth.client_id;
    state_ = State::kEstablished;
    AuthOk ok;
    ok.seq = channel_.nextSendSeq();
    ev->reply = encodeAuthOk(ok, keys.s2c);
    ev->client_id = client_id_;
    ev->kind = ServerEvent::Kind::kAuthenticated;
    return Status::ok();
  }
  // Established.
  if (m.type != MessageType::kFrame && m.type != MessageType::kPong) {
    return fail(Status(StatusCode::kUnexpected, messageTypeName(type) + " is not allowed from the client here",
                       m.offset, type));
  }
  Status s = channel_.open(m);
  if (!s) return fail(std::move(s));
  if (m.type == MessageType::kFrame) {
    s = relocate(decodeFrame(m.payload.data(), m.payload.size(), &ev->frame), m);
    if (!s) return fail(std::move(s));
    ev->kind = ServerEvent::Kind::kFrame;
  } else {
    s = relocate(decodePong(m.payload.data(), m.payload.size(), &ev->pong), m);
    if (!s) return fail(std::move(s));
    ev->kind = ServerEvent::Kind::kPong;
  }
  return Status::ok();
}

Status ServerSession::makePing(uint64_t t1_ns, std::vector<uint8_t>* out) {
  if (state_ != State::kEstablished) return Status(StatusCode::kUnexpected, "PING before authentication");
  if (t1_ns >= kMaxTimeNs) return Status(StatusCode::kInvalidArgument, "t1 out of range");
  Ping p;
  p.seq = channel_.nextSendSeq();
  p.t1_ns = t1_ns;
  *out = encodePing(p, channel_.sendKey());
  return Status::ok();
}

// ---- ClientSession ----

ClientSession::ClientSession(std::vector<uint8_t> key, std::string client_id)
    : key_(std::move(key)), client_id_(std::move(client_id)) {}

Status ClientSession::fail(Status s) {
  state_ = State::kFailed;
  error_ = s;
  return s;
}

Status ClientSession::handle(Message&& m, ClientEvent* ev) { return dispatch(std::move(m), nullptr, ev); }

Status ClientSession::handleHelloWithNonce(Message&& m, const Nonce& nonce, ClientEvent* ev) {
  return dispatch(std::move(m), &nonce, ev);
}

Status ClientSession::dispatch(Message&& m, const Nonce* given_nonce, ClientEvent* ev) {
  ev->kind = ClientEvent::Kind::kNone;
  if (state_ == State::kFailed) return error_;
  const int type = static_cast<int>(m.type);
  if (!isTagged(m.type)) {
    Status s = checkUntaggedTag(m);
    if (!s) return fail(std::move(s));
  }
  if (m.type == MessageType::kBye) {
    Status s = relocate(decodeBye(m.payload.data(), m.payload.size(), &ev->bye), m);
    if (!s) return fail(std::move(s));
    ev->kind = ClientEvent::Kind::kBye;
    (void)fail(Status(StatusCode::kClosed, "the server said BYE", m.offset, type));
    return Status::ok();
  }
  switch (state_) {
    case State::kAwaitHello: {
      if (m.type != MessageType::kHello) {
        return fail(Status(StatusCode::kUnexpected, "expected HELLO, got " + messageTypeName(type), m.offset, type));
      }
      Status s = checkKey(key_);
      if (!s) return fail(std::move(s));
      if (client_id_.size() > kMaxIdSize) return fail(Status(StatusCode::kInvalidArgument, "client_id too long"));
      s = relocate(decodeHello(m.payload.data(), m.payload.size(), &hello_), m);
      if (!s) return fail(std::move(s));
      Auth auth;
      if (given_nonce != nullptr) {
        auth.nonce = *given_nonce;
      } else {
        s = randomBytes(auth.nonce.data(), auth.nonce.size());
        if (!s) return fail(std::move(s));
      }
      auth.client_id = client_id_;
      auth.proof = authProof(key_, hello_.challenge, auth.nonce, client_id_);
      const SessionKeys keys = deriveSessionKeys(key_, hello_.challenge, auth.nonce);
      channel_.init(keys.c2s, keys.s2c);
      ev->reply = encodeAuth(auth);
      ev->hello = hello_;
      ev->kind = ClientEvent::Kind::kHello;
      state_ = State::kAwaitAuthOk;
      return Status::ok();
    }
    case State::kAwaitAuthOk: {
      if (m.type != MessageType::kAuthOk) {
        return fail(
            Status(StatusCode::kUnexpected, "expected AUTH_OK, got " + messageTypeName(type), m.offset, type));
      }
      Status s = channel_.open(m);
      if (!s) {
        if (s.code == StatusCode::kBadTag) s.message = "AUTH_OK tag mismatch: the server does not have the key";
        return fail(std::move(s));
      }
      AuthOk ok;
      s = relocate(decodeAuthOk(m.payload.data(), m.payload.size(), &ok), m);
      if (!s) return fail(std::move(s));
      state_ = State::kEstablished;
      ev->kind = ClientEvent::Kind::kAuthenticated;
      return Status::ok();
    }
    case State::kEstablished: {
      if (m.type != MessageType::kPing) {
        return fail(Status(StatusCode::kUnexpected, messageTypeName(type) + " is not allowed from the server here",
                           m.offset, type));
      }
      Status s = channel_.open(m);
      if (!s) return fail(std::move(s));
      s = relocate(decodePing(m.payload.data(), m.payload.size(), &ev->ping), m);
      if (!s) return fail(std::move(s));
      ev->kind = ClientEvent::Kind::kPing;
      return Status::ok();
    }
    case State::kFailed:
      break;
  }
  return error_;
}

Status ClientSession::makeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size,
                                std::vector<uint8_t>* out, uint64_t* seq_out) {
  if (state_ != State::kEstablished) return Status(StatusCode::kUnexpected, "FRAME before authentication");
  const size_t payload = kFrameFixedSize + (info.has_intrinsics ? kIntrinsicsSize : 0) + jpeg_size;
  if (jpeg_size == 0) return Status(StatusCode::kInvalidArgument, "empty JPEG");
  if (payload > hello_.max_payload) {
    return Status(StatusCode::kTooLarge,
                  "FRAME payload " + std::to_string(payload) + " bytes > the server's limit " +
                      std::to_string(hello_.max_payload));
  }
  if (info.capture_time_ns >= kMaxTimeNs) return Status(StatusCode::kInvalidArgument, "capture time out of range");
  if ((info.width == 0) != (info.height == 0)) {
    return Status(StatusCode::kInvalidArgument, "width and height must be both known or both 0");
  }
  if (info.has_intrinsics) {
    const Intrinsics& k = info.intrinsics;
    if (!std::isfinite(k.fx) || !std::isfinite(k.fy) || !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
      return Status(StatusCode::kInvalidArgument, "non-finite intrinsics");
    }
  }
  FrameInfo sealed = info;
  sealed.seq = channel_.nextSendSeq();
  *out = encodeFrame(sealed, jpeg, jpeg_size, channel_.sendKey());
  if (seq_out != nullptr) *seq_out = sealed.seq;
  return Status::ok();
}

Status ClientSession::makePong(const Ping& ping, uint64_t t2_ns, uint64_t t3_ns, std::vector<uint8_t>* out) {
  if (state_ != State::kEstablished) return Status(StatusCode::kUnexpected, "PONG before authentication");
  if (t2_ns >= kMaxTimeNs || t3_ns >= kMaxTimeNs) return Status(StatusCode::kInvalidArgument, "time out of range");
  Pong p;
  p.seq = channel_.nextSendSeq();
  p.t1_ns = ping.t1_ns;
  p.t2_ns = t2_ns;
  p.t3_ns = t3_ns;
  *out = encodePong(p, channel_.sendKey());
  return Status::ok();
}

}  // namespace phone
}  // namespace uni_nav
