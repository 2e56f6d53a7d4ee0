// The phone RGB streaming protocol (docs/phone-protocol.md): message layouts, encoders, an incremental parser, the
// HMAC helpers and the authenticated session of both sides. No sockets (server.h, client.h) and no ROS here.
//
// Every message: header (magic "UNIP", version u8, type u8, reserved u16 = 0, payload length u32; little-endian)
// + payload + a 16-byte tag. Tagged types (AUTH_OK, FRAME, PING, PONG) carry HMAC-SHA256 truncated to 16 bytes,
// keyed with the session key of their direction, over header || payload; their payload starts with a sequence
// number that strictly increases per session and direction. HELLO, AUTH and BYE carry a tag of 16 zero bytes.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <string>
#include <vector>

#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

constexpr uint8_t kMagic[4] = {'U', 'N', 'I', 'P'};
constexpr uint8_t kProtocolVersion = 1;
constexpr size_t kHeaderSize = 12;
constexpr size_t kTagSize = 16;        ///< HMAC-SHA256 truncated to its first 16 bytes
constexpr size_t kChallengeSize = 32;  ///< server's random challenge (HELLO)
constexpr size_t kNonceSize = 32;      ///< client's random nonce (AUTH)
constexpr size_t kDigestSize = 32;     ///< HMAC-SHA256 output
constexpr size_t kMinKeySize = 16;     ///< pre-shared keys shorter than this are refused
constexpr size_t kMaxIdSize = 64;      ///< server_id / client_id, bytes of UTF-8
constexpr size_t kMaxReasonSize = 200; ///< BYE reason, bytes of UTF-8
constexpr uint32_t kDefaultMaxPayload = 8u << 20;
/// The parser limit until the session is authenticated: the largest handshake message (AUTH) fits, a FRAME does not.
constexpr uint32_t kHandshakeMaxPayload = 256;
constexpr size_t kFrameFixedSize = 32;  ///< seq, capture_time_ns, width, height, flags, jpeg_len
constexpr size_t kIntrinsicsSize = 32;  ///< fx, fy, cx, cy (f64)
constexpr uint32_t kFrameFlagIntrinsics = 1u;  ///< FRAME flags bit 0: intrinsics present
constexpr uint64_t kMaxTimeNs = 1ull << 62;    ///< times on the wire must be below this (146 years)

enum class MessageType : uint8_t {
  kHello = 0x01,   ///< server -> client, untagged
  kAuth = 0x02,    ///< client -> server, untagged (carries its own proof)
  kAuthOk = 0x03,  ///< server -> client, tagged
  kBye = 0x04,     ///< either way, untagged, advisory: the sender closes
  kFrame = 0x10,   ///< client -> server, tagged
  kPing = 0x11,    ///< server -> client, tagged
  kPong = 0x12,    ///< client -> server, tagged
};

bool isKnownType(uint8_t type);
bool isTagged(MessageType type);
/// Smallest and largest payload a message of this type may declare (max_payload bounds FRAME).
void payloadBounds(MessageType type, uint32_t max_payload, uint32_t* min_size, uint32_t* max_size);

using Digest = std::array<uint8_t, kDigestSize>;
using Tag = std::array<uint8_t, kTagSize>;
using Challenge = std::array<uint8_t, kChallengeSize>;
using Nonce = std::array<uint8_t, kNonceSize>;

/// Why a side closes (BYE code).
enum class ByeCode : uint16_t {
  kNormal = 0,
  kAuthFailed = 1,
  kBusy = 2,
  kProtocolError = 3,
  kTimeout = 4,
  kTooLarge = 5,
  kReplaced = 6,
  kShutdown = 7,
};
const char* toString(ByeCode code);

struct Hello {
  Challenge challenge{};
  uint32_t max_payload = kDefaultMaxPayload;  ///< the largest FRAME payload the server accepts
  uint32_t ping_interval_ms = 0;
  std::string server_id;
};

struct Auth {
  Nonce nonce{};
  Digest proof{};  ///< authProof(key, challenge, nonce, client_id)
  std::string client_id;
};

struct AuthOk {
  uint64_t seq = 0;
};

struct Bye {
  uint16_t code = 0;  ///< a ByeCode (unknown values are kept)
  std::string reason;
};

struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;  ///< pixels, of the image as sent (width x height)
};

struct FrameInfo {
  uint64_t seq = 0;              ///< assigned by the session when sealing
  uint64_t capture_time_ns = 0;  ///< phone monotonic clock
  uint32_t width = 0;            ///< 0 = unknown
  uint32_t height = 0;           ///< 0 = unknown
  bool has_intrinsics = false;
  Intrinsics intrinsics;
};

struct Frame {
  FrameInfo info;
  std::vector<uint8_t> jpeg;
};

struct Ping {
  uint64_t seq = 0;
  uint64_t t1_ns = 0;  ///< server (laptop) monotonic send time
};

struct Pong {
  uint64_t seq = 0;
  uint64_t t1_ns = 0;  ///< echoed from the PING
  uint64_t t2_ns = 0;  ///< phone monotonic time the PING was received
  uint64_t t3_ns = 0;  ///< phone monotonic time the PONG was sent
};

/// One complete message as parsed (not yet authenticated).
struct Message {
  uint64_t offset = 0;  ///< stream offset of its first header byte
  std::array<uint8_t, kHeaderSize> header{};
  MessageType type = MessageType::kHello;
  std::vector<uint8_t> payload;
  Tag tag{};
};

// ---- crypto helpers (OpenSSL) ----

/// Cryptographically secure random bytes (RAND_bytes).
Status randomBytes(uint8_t* out, size_t size);

struct ByteSpan {
  const uint8_t* data;
  size_t size;
};
/// HMAC-SHA256(key, parts[0] || parts[1] || ...).
Digest hmacSha256(const uint8_t* key, size_t key_size, std::initializer_list<ByteSpan> parts);
/// AUTH proof: HMAC(key, "uni_nav-auth" || challenge || nonce || client_id).
Digest authProof(const std::vector<uint8_t>& key, const Challenge& challenge, const Nonce& nonce,
                 const std::string& client_id);
struct SessionKeys {
  Digest c2s{};  ///< HMAC(key, "uni_nav-c2s" || challenge || nonce): tags of client -> server messages
  Digest s2c{};  ///< HMAC(key, "uni_nav-s2c" || challenge || nonce): tags of server -> client messages
};
SessionKeys deriveSessionKeys(const std::vector<uint8_t>& key, const Challenge& challenge, const Nonce& nonce);
/// First 16 bytes of HMAC(session_key, header || payload).
Tag messageTag(const Digest& session_key, const uint8_t* header, const uint8_t* payload, size_t payload_size);
/// Constant-time comparison (CRYPTO_memcmp).
bool constantTimeEqual(const uint8_t* a, const uint8_t* b, size_t size);

// ---- encoders: complete messages, header + payload + tag ----

/// Header + payload + tag; tagged with `key` when not null, else 16 zero bytes.
std::vector<uint8_t> encodeMessage(MessageType type, const std::vector<uint8_t>& payload, const Digest* key);
std::vector<uint8_t> encodeHello(const Hello& hello);
std::vector<uint8_t> encodeAuth(const Auth& auth);
std::vector<uint8_t> encodeBye(const Bye& bye);
std::vector<uint8_t> encodeAuthOk(const AuthOk& ok, const Digest& s2c);
std::vector<uint8_t> encodeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, const Digest& c2s);
std::vector<uint8_t> encodePing(const Ping& ping, const Digest& s2c);
std::vector<uint8_t> encodePong(const Pong& pong, const Digest& c2s);
/// Just the 12-byte header of a message (tests and the simulator build hostile ones with it).
std::array<uint8_t, kHeaderSize> encodeHeader(MessageType type, uint32_t payload_size);

// ---- payload decoders: strict (exact sizes, reserved bits 0, strings within limits). Offsets in the returned
// status are relative to the payload start. ----

Status decodeHello(const uint8_t* p, size_t n, Hello* out);
Status decodeAuth(const uint8_t* p, size_t n, Auth* out);
Status decodeBye(const uint8_t* p, size_t n, Bye* out);
Status decodeAuthOk(const uint8_t* p, size_t n, AuthOk* out);
Status decodeFrame(const uint8_t* p, size_t n, Frame* out);
Status decodePing(const uint8_t* p, size_t n, Ping* out);
Status decodePong(const uint8_t* p, size_t n, Pong* out);

/// Incremental parser of a byte stream into messages. Checks the header as soon as its 12 bytes are in (magic byte
/// by byte): a bad magic, version, type, reserved field or a declared length over the limit is an error before any
/// of the body is read. Holds at most one message (header + at most max_payload + 16 bytes, grown as bytes arrive,
/// so a lying length costs only what is actually sent). Errors are sticky.
class Parser {
 public:
  explicit Parser(uint32_t max_payload = kDefaultMaxPayload) : max_payload_(max_payload) {}

  /// Applies from the next header on (a handler may raise it after an AUTH, before the next message is parsed).
  void setMaxPayload(uint32_t max_payload) { max_payload_ = max_payload; }
  uint32_t maxPayload() const { return max_payload_; }

  /// Called for each complete message, in order; a non-ok return stops the parser (sticky) and is returned.
  using Handler = std::function<Status(Message&&)>;
  Status feed(const uint8_t* data, size_t size, const Handler& on_message);
  /// Appends every complete message to *out.
  Status feed(const uint8_t* data, size_t size, std::vector<Message>* out);
  /// The stream ended: kTruncated if it ended inside a message.
  Status finish() const;

  uint64_t offset() const { return msg_offset_ + header_fill_ + body_.size(); }  ///< bytes consumed so far
  bool inMessage() const { return header_fill_ > 0; }
  size_t bufferCapacity() const { return body_.capacity(); }
  const Status& error() const { return error_; }
  /// "412 of 90028 bytes of the FRAME at offset 1000" / "5 of 12 header bytes at offset 0" / "between messages".
  std::string describeProgress() const;

 private:
  Status fail(Status s);
  Status checkHeader();

  uint32_t max_payload_;
  uint64_t msg_offset_ = 0;
  std::array<uint8_t, kHeaderSize> header_{};
  size_t header_fill_ = 0;
  bool in_body_ = false;
  size_t body_size_ = 0;  ///< payload + tag of the current message
  std::vector<uint8_t> body_;
  Status error_;
};

/// Sequence numbers and tags of one direction of an established session.
class SecureChannel {
 public:
  void init(const Digest& send_key, const Digest& recv_key);
  /// Next sequence number to send (1, 2, ...).
  uint64_t nextSendSeq() { return ++send_seq_; }
  const Digest& sendKey() const { return send_key_; }
  /// Verifies a received tagged message: tag first (constant time), then seq > the last accepted one.
  Status open(const Message& m);
  uint64_t lastReceivedSeq() const { return recv_seq_; }

 private:
  Digest send_key_{};
  Digest recv_key_{};
  uint64_t send_seq_ = 0;
  uint64_t recv_seq_ = 0;
};

/// What an accepted client message was.
struct ServerEvent {
  enum class Kind { kNone, kAuthenticated, kFrame, kPong, kBye };
  Kind kind = Kind::kNone;
  std::vector<uint8_t> reply;  ///< kAuthenticated: the AUTH_OK to send (after the caller's one-source check)
  std::string client_id;       ///< kAuthenticated
  Frame frame;                 ///< kFrame
  Pong pong;                   ///< kPong
  Bye bye;                     ///< kBye
};

/// Server side: HELLO with a fresh challenge -> verify AUTH -> verify every message's tag and sequence number.
/// Any error is sticky: the caller sends BYE and closes.
class ServerSession {
 public:
  enum class State { kIdle, kAwaitAuth, kEstablished, kFailed };

  ServerSession(std::vector<uint8_t> key, std::string server_id, uint32_t max_payload, uint32_t ping_interval_ms);

  /// Makes a random challenge and returns the HELLO to send.
  Status start(std::vector<uint8_t>* hello);
  /// As start(), with a given challenge (known-answer tests, fuzzing).
  Status startWithChallenge(const Challenge& challenge, std::vector<uint8_t>* hello);
  /// Handles one parsed message from the client.
  Status handle(Message&& m, ServerEvent* ev);
  /// A PING stamped t1 (established only).
  Status makePing(uint64_t t1_ns, std::vector<uint8_t>* out);
  /// The parser limit for the client's next message: kHandshakeMaxPayload until established.
  uint32_t receiveLimit() const { return state_ == State::kEstablished ? max_payload_ : kHandshakeMaxPayload; }
  State state() const { return state_; }
  const std::string& clientId() const { return client_id_; }

 private:
  Status fail(Status s);

  std::vector<uint8_t> key_;
  std::string server_id_;
  uint32_t max_payload_;
  uint32_t ping_interval_ms_;
  State state_ = State::kIdle;
  Challenge challenge_{};
  std::string client_id_;
  SecureChannel channel_;
  Status error_;
};

/// What an accepted server message was.
struct ClientEvent {
  enum class Kind { kNone, kHello, kAuthenticated, kPing, kBye };
  Kind kind = Kind::kNone;
  std::vector<uint8_t> reply;  ///< kHello: the AUTH to send
  Hello hello;                 ///< kHello
  Ping ping;                   ///< kPing: answer with makePong
  Bye bye;                     ///< kBye
};

/// Client (phone) side: answer HELLO with AUTH -> verify AUTH_OK (proves the server knows the key) -> verify PINGs;
/// seals FRAMEs and PONGs.
class ClientSession {
 public:
  enum class State { kAwaitHello, kAwaitAuthOk, kEstablished, kFailed };

  ClientSession(std::vector<uint8_t> key, std::string client_id);

  Status handle(Message&& m, ClientEvent* ev);
  /// As handle() for a HELLO, with a given nonce (known-answer tests, fuzzing).
  Status handleHelloWithNonce(Message&& m, const Nonce& nonce, ClientEvent* ev);
  /// A sealed FRAME (info.seq is assigned; *seq_out receives it). kTooLarge over the server's limit.
  Status makeFrame(const FrameInfo& info, const uint8_t* jpeg, size_t jpeg_size, std::vector<uint8_t>* out,
                   uint64_t* seq_out = nullptr);
  /// A sealed PONG answering `ping` (t2: when it was received, t3: now, phone clock).
  Status makePong(const Ping& ping, uint64_t t2_ns, uint64_t t3_ns, std::vector<uint8_t>* out);
  /// The parser limit for the server's messages (all small).
  uint32_t receiveLimit() const { return kHandshakeMaxPayload; }
  State state() const { return state_; }
  const Hello& hello() const { return hello_; }

 private:
  Status fail(Status s);
  Status dispatch(Message&& m, const Nonce* nonce, ClientEvent* ev);

  std::vector<uint8_t> key_;
  std::string client_id_;
  State state_ = State::kAwaitHello;
  Hello hello_;
  SecureChannel channel_;
  Status error_;
};

}  // namespace phone
}  // namespace uni_nav
