#include "uni_nav/phone/websocket.h"

#include <openssl/evp.h>
#include <openssl/sha.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <map>

namespace uni_nav {
namespace phone {

namespace {

constexpr char kWsGuid[] = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11";
constexpr size_t kMaxControl = 125;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t')) --b;
  return s.substr(a, b - a);
}

// Whether a comma-separated header value holds `token` (case-insensitive).
bool hasToken(const std::string& value, const std::string& token) {
  size_t start = 0;
  while (start <= value.size()) {
    size_t end = value.find(',', start);
    if (end == std::string::npos) end = value.size();
    if (lower(trim(value.substr(start, end - start))) == token) return true;
    start = end + 1;
  }
  return false;
}

bool validCloseCode(uint16_t c) {
  return (c >= 1000 && c <= 1003) || (c >= 1007 && c <= 1011) || (c >= 3000 && c <= 4999);
}

}  // namespace

std::string base64Encode(const uint8_t* data, size_t size) {
  std::string out(4 * ((size + 2) / 3), '\0');
  const int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(&out[0]), data, static_cast<int>(size));
  out.resize(static_cast<size_t>(std::max(n, 0)));
  return out;
}

bool base64Decode(const std::string& text, std::vector<uint8_t>* out) {
  if (text.empty() || text.size() % 4 != 0) return false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    const bool pad_ok = c == '=' && i >= text.size() - 2 && (i == text.size() - 1 || text[i + 1] == '=');
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '+' || c == '/' || pad_ok)) return false;
  }
  std::vector<uint8_t> buf(text.size() / 4 * 3);
  const int n = EVP_DecodeBlock(buf.data(), reinterpret_cast<const unsigned char*>(text.data()),
                                static_cast<int>(text.size()));
  if (n < 0) return false;
  size_t pad = 0;
  if (text[text.size() - 1] == '=') ++pad;
  if (text[text.size() - 2] == '=') ++pad;
  buf.resize(static_cast<size_t>(n) - pad);
  *out = std::move(buf);
  return true;
}

std::string webSocketAccept(const std::string& key) {
  const std::string s = key + kWsGuid;
  uint8_t digest[SHA_DIGEST_LENGTH];
  SHA1(reinterpret_cast<const unsigned char*>(s.data()), s.size(), digest);
  return base64Encode(digest, sizeof(digest));
}

std::vector<uint8_t> encodeWsFrame(WsOpcode opcode, const uint8_t* payload, size_t size, bool fin,
                                   const uint8_t* mask) {
  std::vector<uint8_t> out;
  out.reserve(size + 14);
  out.push_back(static_cast<uint8_t>((fin ? 0x80 : 0) | static_cast<uint8_t>(opcode)));
  const uint8_t m = mask ? 0x80 : 0;
  if (size < 126) {
    out.push_back(static_cast<uint8_t>(m | size));
  } else if (size <= 0xFFFF) {
    out.push_back(m | 126);
    out.push_back(static_cast<uint8_t>(size >> 8));
    out.push_back(static_cast<uint8_t>(size));
  } else {
    out.push_back(m | 127);
    for (int i = 7; i >= 0; --i) out.push_back(static_cast<uint8_t>(static_cast<uint64_t>(size) >> (8 * i)));
  }
  if (mask) out.insert(out.end(), mask, mask + 4);
  const size_t start = out.size();
  out.insert(out.end(), payload, payload + size);
  if (mask)
    for (size_t i = 0; i < size; ++i) out[start + i] ^= mask[i % 4];
  return out;
}

// ---- WsFrameReader ----

Status WsFrameReader::fail(WsClose code, StatusCode sc, const std::string& why) {
  close_code_ = code;
  error_ = Status(sc, "websocket frame at byte " + std::to_string(frame_offset_) + ": " + why);
  return error_;
}

Status WsFrameReader::checkHeader() {
  const uint8_t b0 = hdr_[0], b1 = hdr_[1];
  if (b0 & 0x70) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "reserved bits set (no extension)");
  const uint8_t op = b0 & 0x0F;
  fin_ = (b0 & 0x80) != 0;
  if (op == 1) return fail(WsClose::kUnsupportedData, StatusCode::kMalformed, "text frame (binary frames only)");
  if (op != 0 && op != 2 && op != 8 && op != 9 && op != 10) {
    return fail(WsClose::kProtocolError, StatusCode::kMalformed, "unknown opcode " + std::to_string(op));
  }
  opcode_ = static_cast<WsOpcode>(op);
  if (!(b1 & 0x80)) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "unmasked frame from the client");
  const uint8_t len7 = b1 & 0x7F;
  uint64_t len = len7;
  size_t p = 2;
  if (len7 == 126) {
    len = (uint64_t{hdr_[2]} << 8) | hdr_[3];
    p = 4;
    if (len < 126) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "non-minimal 16-bit length");
  } else if (len7 == 127) {
    len = 0;
    for (int i = 0; i < 8; ++i) len = (len << 8) | hdr_[2 + i];
    p = 10;
    if (len >> 63) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "64-bit length with the top bit set");
    if (len <= 0xFFFF) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "non-minimal 64-bit length");
  }
  std::memcpy(mask_, hdr_ + p, 4);
  const bool control = op >= 8;
  if (control) {
    if (!fin_) return fail(WsClose::kProtocolError, StatusCode::kMalformed, "fragmented control frame");
    if (len > kMaxControl) {
      return fail(WsClose::kProtocolError, StatusCode::kMalformed,
                  "control frame of " + std::to_string(len) + " bytes (at most 125)");
    }
  } else {
    if (len > max_frame_) {
      return fail(WsClose::kTooBig, StatusCode::kTooLarge,
                  "frame of " + std::to_string(len) + " bytes, over the limit of " + std::to_string(max_frame_));
    }
    if (opcode_ == WsOpcode::kContinuation && !in_message_) {
      return fail(WsClose::kProtocolError, StatusCode::kMalformed, "continuation frame without a message");
    }
    if (opcode_ == WsOpcode::kBinary && in_message_) {
      return fail(WsClose::kProtocolError, StatusCode::kMalformed, "new message inside a fragmented one");
    }
    in_message_ = !fin_;
  }
  remaining_ = len;
  mask_pos_ = 0;
  control_.clear();
  return Status::ok();
}

Status WsFrameReader::feed(const uint8_t* data, size_t size, std::vector<uint8_t>* app,
                           std::vector<Control>* controls) {
  if (!error_) return error_;
  size_t i = 0;
  while (i < size) {
    if (!in_payload_) {
      if (hdr_fill_ == 0) frame_offset_ = offset_;
      const size_t take = std::min(hdr_need_ - hdr_fill_, size - i);
      std::memcpy(hdr_ + hdr_fill_, data + i, take);
      hdr_fill_ += take;
      i += take;
      offset_ += take;
      if (hdr_fill_ < hdr_need_) break;
      if (hdr_need_ == 2) {
        const uint8_t len7 = hdr_[1] & 0x7F;
        hdr_need_ = 2 + (len7 == 126 ? 2 : len7 == 127 ? 8 : 0) + ((hdr_[1] & 0x80) ? 4 : 0);
        if (hdr_fill_ < hdr_need_) continue;
      }
      Status s = checkHeader();
      if (!s) return s;
      in_payload_ = true;
      hdr_fill_ = 0;
      hdr_need_ = 2;
    }
    const size_t take = static_cast<size_t>(std::min<uint64_t>(remaining_, size - i));
    const bool control = static_cast<uint8_t>(opcode_) >= 8;
    std::vector<uint8_t>& dst = control ? control_ : *app;
    const size_t start = dst.size();
    dst.insert(dst.end(), data + i, data + i + take);
    for (size_t k = 0; k < take; ++k) dst[start + k] ^= mask_[(mask_pos_ + k) % 4];
    mask_pos_ += take;
    remaining_ -= take;
    i += take;
    offset_ += take;
    if (remaining_ == 0) {
      in_payload_ = false;
      ++frames_;
      if (control) controls->push_back(Control{opcode_, std::move(control_)});
      control_.clear();
    }
  }
  return Status::ok();
}

// ---- the HTTP + WebSocket filter ----

namespace {

class WebSocketFilter : public StreamFilter {
 public:
  WebSocketFilter(const WebOptions& o, std::unique_ptr<StreamFilter> lower)
      : o_(o), lower_(std::move(lower)), reader_(o.max_frame) {}

  Status receive(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<uint8_t>* wire) override {
    if (!error_) return error_;
    Status lower_status;
    std::vector<uint8_t> plain;
    if (lower_) {
      lower_status = lower_->receive(data, size, &plain, wire);
      data = plain.data();
      size = plain.size();
    }
    Status s = handle(data, size, app, wire);
    if (!s) return error_ = s;
    if (!lower_status) return error_ = lower_status;
    return Status::ok();
  }

  void send(const uint8_t* data, size_t size, std::vector<uint8_t>* wire) override {
    if (closed_sent_) return;
    std::vector<uint8_t> frame = encodeWsFrame(WsOpcode::kBinary, data, size);
    if (!upgraded_) {
      held_.push_back(std::move(frame));
      return;
    }
    emit(frame, wire);
  }

  void finish(const std::string& reason, std::vector<uint8_t>* wire) override {
    if (upgraded_ && !closed_sent_) {
      const WsClose code = reader_error_ ? reader_.closeCode() : WsClose::kNormal;
      std::vector<uint8_t> payload = {static_cast<uint8_t>(static_cast<uint16_t>(code) >> 8),
                                      static_cast<uint8_t>(static_cast<uint16_t>(code))};
      // At most 123 bytes of reason, cut at a UTF-8 character boundary (the reasons are ASCII anyway).
      size_t n = std::min<size_t>(reason.size(), kMaxControl - 2);
      while (n > 0 && n < reason.size() && (static_cast<uint8_t>(reason[n]) & 0xC0) == 0x80) --n;
      payload.insert(payload.end(), reason.begin(), reason.begin() + static_cast<std::ptrdiff_t>(n));
      emit(encodeWsFrame(WsOpcode::kClose, payload.data(), payload.size()), wire);
      closed_sent_ = true;
    }
    if (lower_) lower_->finish(reason, wire);
  }

  bool isOpen() const override { return upgraded_ && !closed_sent_; }
  bool untouched() const override { return request_.empty() && !upgraded_ && !closed_sent_ && error_; }
  bool oversized() const override { return reader_error_ && reader_.closeCode() == WsClose::kTooBig; }

 private:
  void emit(const std::vector<uint8_t>& bytes, std::vector<uint8_t>* wire) {
    if (lower_) {
      lower_->send(bytes.data(), bytes.size(), wire);
    } else {
      wire->insert(wire->end(), bytes.begin(), bytes.end());
    }
  }

  void respond(int status, const std::string& text, const std::string& content_type, const std::string& body,
               const std::string& extra_headers, std::vector<uint8_t>* wire) {
    std::string r = "HTTP/1.1 " + std::to_string(status) + " " + text + "\r\n";
    r += "Content-Type: " + content_type + "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
    r += "Cache-Control: no-store\r\nReferrer-Policy: no-referrer\r\nX-Content-Type-Options: nosniff\r\n";
    r += extra_headers;
    r += "Connection: close\r\n\r\n";
    r += body;
    emit(std::vector<uint8_t>(r.begin(), r.end()), wire);
    closed_sent_ = true;
  }

  Status httpError(int status, const std::string& text, const std::string& why, std::vector<uint8_t>* wire,
                   const std::string& extra = "") {
    respond(status, text, "text/plain; charset=utf-8", why + "\n", extra, wire);
    return Status(StatusCode::kMalformed, "http: " + std::to_string(status) + " " + why);
  }

  Status handle(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<uint8_t>* wire) {
    if (upgraded_) return frames(data, size, app, wire);
    if (closed_sent_) return Status::ok();  // answered; the rest is discarded until the close
    request_.append(reinterpret_cast<const char*>(data), size);
    const size_t end = request_.find("\r\n\r\n");
    if (end == std::string::npos) {
      if (request_.size() > o_.max_request) {
        return httpError(431, "Request Header Fields Too Large",
                         "request head over " + std::to_string(o_.max_request) + " bytes", wire);
      }
      return Status::ok();
    }
    if (end + 4 > o_.max_request) {
      return httpError(431, "Request Header Fields Too Large",
                       "request head over " + std::to_string(o_.max_request) + " bytes", wire);
    }
    const std::string head = request_.substr(0, end + 2);
    const std::string rest = request_.substr(end + 4);
    request_.clear();
    // Request line.
    const size_t eol = head.find("\r\n");
    const std::string line = head.substr(0, eol);
    const size_t sp1 = line.find(' '), sp2 = line.rfind(' ');
    if (sp1 == std::string::npos || sp2 == sp1) return httpError(400, "Bad Request", "bad request line", wire);
    const std::string method = line.substr(0, sp1), target = line.substr(sp1 + 1, sp2 - sp1 - 1),
                      version = line.substr(sp2 + 1);
    if (version != "HTTP/1.1") return httpError(505, "HTTP Version Not Supported", "HTTP/1.1 only", wire);
    std::map<std::string, std::string> h;
    size_t pos = eol + 2;
    while (pos < head.size()) {
      const size_t e = head.find("\r\n", pos);
      const std::string field = head.substr(pos, e - pos);
      pos = e + 2;
      const size_t colon = field.find(':');
      if (colon == std::string::npos || colon == 0) return httpError(400, "Bad Request", "bad header line", wire);
      std::string& v = h[lower(field.substr(0, colon))];
      v += (v.empty() ? "" : ",") + trim(field.substr(colon + 1));
    }
    const std::string path = target.substr(0, target.find('?'));
    if (method != "GET") return httpError(405, "Method Not Allowed", "GET only", wire, "Allow: GET\r\n");
    if (path == "/" || path == "/index.html") {
      respond(200, "OK", "text/html; charset=utf-8", o_.page,
              "Content-Security-Policy: default-src 'self'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
              "img-src 'self' data:; connect-src 'self'\r\n",
              wire);
      return Status(StatusCode::kClosed, "page served");
    }
    if (path != o_.websocket_path) {
      respond(404, "Not Found", "text/plain; charset=utf-8", "not found\n", "", wire);
      return Status(StatusCode::kClosed, "not found: " + path.substr(0, 64));
    }
    if (!hasToken(h["upgrade"], "websocket") || !hasToken(h["connection"], "upgrade")) {
      return httpError(400, "Bad Request", "not a WebSocket upgrade", wire);
    }
    if (trim(h["sec-websocket-version"]) != "13") {
      return httpError(426, "Upgrade Required", "WebSocket version 13 only", wire, "Sec-WebSocket-Version: 13\r\n");
    }
    const std::string key = trim(h["sec-websocket-key"]);
    std::vector<uint8_t> raw_key;
    if (!base64Decode(key, &raw_key) || raw_key.size() != 16) {
      return httpError(400, "Bad Request", "Sec-WebSocket-Key is not 16 bytes of base64", wire);
    }
    if (o_.check_origin && h.count("origin")) {
      const std::string origin = lower(h["origin"]), host = lower(h["host"]);
      const size_t scheme = origin.find("://");
      if (host.empty() || scheme == std::string::npos || origin.substr(scheme + 3) != host) {
        return httpError(403, "Forbidden", "Origin does not match Host (a page of another site)", wire);
      }
    }
    std::string r = "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n";
    r += "Sec-WebSocket-Accept: " + webSocketAccept(key) + "\r\n\r\n";
    emit(std::vector<uint8_t>(r.begin(), r.end()), wire);
    upgraded_ = true;
    for (const auto& f : held_) emit(f, wire);
    held_.clear();
    return frames(reinterpret_cast<const uint8_t*>(rest.data()), rest.size(), app, wire);
  }

  Status frames(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<uint8_t>* wire) {
    if (closed_sent_) return Status::ok();  // our close is out: the rest is discarded
    std::vector<WsFrameReader::Control> controls;
    Status s = reader_.feed(data, size, app, &controls);
    for (auto& c : controls) {
      if (c.opcode == WsOpcode::kPing) {
        emit(encodeWsFrame(WsOpcode::kPong, c.payload.data(), c.payload.size()), wire);
      } else if (c.opcode == WsOpcode::kClose) {
        uint16_t code = 1005;
        if (c.payload.size() == 1) {
          reader_error_ = true;
          return Status(StatusCode::kMalformed, "websocket close frame of 1 byte");
        }
        if (c.payload.size() >= 2) {
          code = static_cast<uint16_t>((c.payload[0] << 8) | c.payload[1]);
          if (!validCloseCode(code)) {
            reader_error_ = true;
            return Status(StatusCode::kMalformed, "websocket close code " + std::to_string(code));
          }
        }
        // Answer with the same code (none: 1000) and close.
        const uint16_t echo = code == 1005 ? 1000 : code;
        const uint8_t p[2] = {static_cast<uint8_t>(echo >> 8), static_cast<uint8_t>(echo)};
        emit(encodeWsFrame(WsOpcode::kClose, p, 2), wire);
        closed_sent_ = true;
        std::string why(c.payload.begin() + std::min<size_t>(2, c.payload.size()), c.payload.end());
        for (char& ch : why) ch = (ch >= 0x20 && ch < 0x7F) ? ch : '?';
        return Status(StatusCode::kClosed, "the browser closed the WebSocket (" + std::to_string(code) +
                                               (why.empty() ? "" : " " + why) + ")");
      }  // a pong: nothing to do
    }
    if (!s) reader_error_ = true;
    return s;
  }

  WebOptions o_;
  std::unique_ptr<StreamFilter> lower_;
  WsFrameReader reader_;
  bool reader_error_ = false;
  std::string request_;
  bool upgraded_ = false;
  bool closed_sent_ = false;  ///< our close frame (or the HTTP answer) is out: nothing more is sent
  std::vector<std::vector<uint8_t>> held_;
  Status error_;
};

}  // namespace

std::unique_ptr<StreamFilter> makeWebSocketFilter(const WebOptions& options, std::unique_ptr<StreamFilter> lower) {
  return std::make_unique<WebSocketFilter>(options, std::move(lower));
}

}  // namespace phone
}  // namespace uni_nav
