"""The phone side of the UNIP phone RGB protocol, written from docs/phone-protocol.md alone (stdlib only), for the
rostests: an honest phone (PhoneClient) and adversarial helpers (garbage, oversized lengths, wrong key, stalls,
replays, bad tags). Nothing here is shared with the C++ implementation (src/phone/), so the two check each other.

All integers little-endian. Message = 12-byte header ("UNIP", version 1, type, reserved u16 0, payload_len u32)
+ payload + 16-byte tag (HMAC-SHA256(direction key, header || payload)[:16] for AUTH_OK/FRAME/PING/PONG, 16 zero
bytes for HELLO/AUTH/BYE)."""
import hashlib
import hmac
import os
import select
import socket
import struct
import time

MAGIC = b"UNIP"
VERSION = 1
HEADER_SIZE = 12
TAG_SIZE = 16
HELLO, AUTH, AUTH_OK, BYE, FRAME, PING, PONG = 0x01, 0x02, 0x03, 0x04, 0x10, 0x11, 0x12
TYPE_NAMES = {HELLO: "HELLO", AUTH: "AUTH", AUTH_OK: "AUTH_OK", BYE: "BYE", FRAME: "FRAME", PING: "PING",
              PONG: "PONG"}
TAGGED = {AUTH_OK, FRAME, PING, PONG}
BYE_NORMAL, BYE_AUTH_FAILED, BYE_BUSY, BYE_PROTOCOL, BYE_TIMEOUT, BYE_TOO_LARGE, BYE_REPLACED, BYE_SHUTDOWN = range(8)
BYE_NAMES = ["normal", "authentication failed", "busy", "protocol error", "timeout", "too large", "replaced",
             "shutdown"]
HANDSHAKE_LIMIT = 256
FLAG_INTRINSICS = 1
# payload_len bounds of the messages a phone may receive (laptop -> phone)
SERVER_BOUNDS = {HELLO: (40, 104), AUTH_OK: (8, 8), BYE: (2, 202), PING: (16, 16)}


class ProtocolViolation(Exception):
    """The laptop sent something the document does not allow (a finding about the server)."""


class Closed(Exception):
    """The connection ended. bye: (code, reason) if the laptop said BYE before closing, else None."""

    def __init__(self, what, bye=None):
        super().__init__(what if bye is None else "%s: BYE %d (%s): %s" % (
            what, bye[0], BYE_NAMES[bye[0]] if bye[0] < len(BYE_NAMES) else "?", bye[1]))
        self.bye = bye


# ---- primitives ----

def load_key(path):
    """The pre-shared key of a key file (docs/phone-protocol.md, "Key file"): hex text (hex digits and whitespace
    only, an even number of digits, >= 16 bytes) decoded; otherwise raw bytes (>= 16, not printable text) as they are.
    Raises ValueError for anything else, as the receiver refuses it."""
    raw = open(path, "rb").read()
    text = b"".join(raw.split())
    if raw and all(c in b"0123456789abcdefABCDEF \t\n\r\v\f" for c in raw):
        if len(text) % 2 or len(text) < 32:
            raise ValueError("%s: hex key of %d digits (an even number >= 32 needed)" % (path, len(text)))
        return bytes.fromhex(text.decode("ascii"))
    if len(raw) < 16 or all(0x20 <= c < 0x7F for c in text):
        raise ValueError("%s: neither a hex key nor >= 16 raw random bytes" % path)
    return raw


def hmac256(key, *parts):
    return hmac.new(key, b"".join(parts), hashlib.sha256).digest()


def auth_proof(key, challenge, nonce, client_id):
    return hmac256(key, b"uni_nav-auth", challenge, nonce, client_id)


def session_keys(key, challenge, nonce):
    """(c2s, s2c)."""
    return hmac256(key, b"uni_nav-c2s", challenge, nonce), hmac256(key, b"uni_nav-s2c", challenge, nonce)


def header(msg_type, payload_len, version=VERSION, reserved=0, magic=MAGIC):
    return magic + struct.pack("<BBHI", version, msg_type, reserved, payload_len)


def tag_of(direction_key, hdr, payload):
    return hmac256(direction_key, hdr, payload)[:TAG_SIZE]


def message(msg_type, payload, direction_key=None):
    hdr = header(msg_type, len(payload))
    return hdr + payload + (tag_of(direction_key, hdr, payload) if direction_key is not None else bytes(TAG_SIZE))


def frame_payload(seq, capture_ns, jpeg, width=0, height=0, intrinsics=None):
    """FRAME payload: seq, capture_time_ns, width, height, flags, jpeg_len [, fx fy cx cy] , jpeg."""
    flags = FLAG_INTRINSICS if intrinsics is not None else 0
    p = struct.pack("<QQIIII", seq, capture_ns, width, height, flags, len(jpeg))
    if intrinsics is not None:
        p += struct.pack("<dddd", *intrinsics)
    return p + jpeg


def bye_payload(code, reason=b""):
    return struct.pack("<H", code) + reason[:200]


def fake_jpeg(marker, size=120):
    """SOI + a COM segment holding `marker` + EOI: JPEG-shaped bytes that carry a searchable marker (no image)."""
    body = (marker * (size // max(1, len(marker)) + 1))[:max(size, len(marker))]
    return b"\xff\xd8\xff\xfe" + struct.pack(">H", len(body) + 2) + body + b"\xff\xd9"


def mark_jpeg(jpeg, marker):
    """A real JPEG with a COM segment holding `marker` inserted after SOI (still decodes, carries the marker)."""
    assert jpeg[:2] == b"\xff\xd8"
    return jpeg[:2] + b"\xff\xfe" + struct.pack(">H", len(marker) + 2) + marker + jpeg[2:]


def corrupt_body_jpeg(marker, seed, size=(320, 240)):
    """A real JPEG's headers (SOI .. SOS, with a COM segment holding `marker`) followed by random entropy-coded data
    (no 0xFF, so no markers) and EOI: readable dimensions, an undecodable image."""
    import io
    import random
    from PIL import Image
    rnd = random.Random(seed)
    buf = io.BytesIO()
    Image.frombytes("RGB", size, bytes(rnd.getrandbits(8) for _ in range(size[0] * size[1] * 3))).save(
        buf, "JPEG", quality=85)
    good = buf.getvalue()
    sos = good.index(b"\xff\xda")
    body = sos + 2 + struct.unpack(">H", good[sos + 2:sos + 4])[0]
    junk = bytes(rnd.randrange(255) for _ in range(len(good) - body - 2))
    return mark_jpeg(good[:body] + junk + b"\xff\xd9", marker)


# ---- reading ----

class Reader:
    """Reads whole messages from a socket, checking each header before reading its body (as the doc asks)."""

    def __init__(self, sock):
        self.sock = sock
        self.buf = b""
        self.offset = 0  # stream offset of the next unread byte

    def _fill(self, n, deadline):
        while len(self.buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise socket.timeout("timed out with %d of %d bytes" % (len(self.buf), n))
            r, _, _ = select.select([self.sock], [], [], left)
            if not r:
                continue
            try:
                chunk = self.sock.recv(65536)
            except (ConnectionResetError, BrokenPipeError) as e:
                raise Closed("connection reset (%s)" % e)
            if not chunk:
                raise Closed("the laptop closed the connection" + (
                    " inside a message (%d bytes read)" % len(self.buf) if self.buf else ""))
            self.buf += chunk

    def read(self, timeout, limit=HANDSHAKE_LIMIT):
        """(type, header bytes, payload, tag, stream offset). Raises Closed at the end of the stream."""
        deadline = time.monotonic() + timeout
        self._fill(HEADER_SIZE, deadline)
        hdr = self.buf[:HEADER_SIZE]
        magic, (version, t, reserved, n) = hdr[:4], struct.unpack("<BBHI", hdr[4:])
        where = "offset %d" % self.offset
        if magic != MAGIC:
            raise ProtocolViolation("%s: bad magic %r" % (where, magic))
        if version != VERSION:
            raise ProtocolViolation("%s: version %d" % (where, version))
        if t not in SERVER_BOUNDS:
            raise ProtocolViolation("%s: type 0x%02x is not a laptop -> phone message" % (where, t))
        if reserved != 0:
            raise ProtocolViolation("%s: reserved %d" % (where, reserved))
        lo, hi = SERVER_BOUNDS[t]
        if n > limit or not lo <= n <= hi:
            raise ProtocolViolation("%s: %s payload_len %d outside %d..%d" % (where, TYPE_NAMES[t], n, lo, hi))
        total = HEADER_SIZE + n + TAG_SIZE
        self._fill(total, deadline)
        payload, tag = self.buf[HEADER_SIZE:HEADER_SIZE + n], self.buf[HEADER_SIZE + n:total]
        self.buf = self.buf[total:]
        off = self.offset
        self.offset += total
        if t not in TAGGED and tag != bytes(TAG_SIZE):
            raise ProtocolViolation("%s: untagged %s with a non-zero tag" % (where, TYPE_NAMES[t]))
        return t, hdr, payload, tag, off


def parse_bye(payload):
    return struct.unpack("<H", payload[:2])[0], payload[2:].decode("utf-8", "replace")


def parse_hello(payload):
    challenge = payload[:32]
    max_payload, ping_ms = struct.unpack("<II", payload[32:40])
    return {"challenge": challenge, "max_payload": max_payload, "ping_interval_ms": ping_ms,
            "server_id": payload[40:].decode("utf-8", "replace")}


def connect_socket(host, port, timeout=5.0):
    s = socket.create_connection((host, port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    s.settimeout(None)
    return s


def read_until_close(sock, timeout=5.0, reader=None):
    """Reads (and ignores) laptop messages until the connection closes. Returns (bye, seconds, types seen):
    bye = (code, reason) or None. Raises socket.timeout if it stays open."""
    reader = reader or Reader(sock)
    t0 = time.monotonic()
    seen = []
    bye = None
    while True:
        try:
            t, _, payload, _, _ = reader.read(max(0.01, timeout - (time.monotonic() - t0)))
        except Closed:
            return bye, time.monotonic() - t0, seen
        seen.append(t)
        if t == BYE:
            bye = parse_bye(payload)


# ---- the phone ----

class PhoneClient:
    """An honest phone: connect() does HELLO / AUTH / AUTH_OK (verifying its tag); send_frame() seals FRAMEs;
    service() answers PINGs with PONGs (t2 when read, t3 just before writing). clock_offset_ns shifts this phone's
    clock (time.monotonic_ns, CLOCK_MONOTONIC) like a real phone's. Any BYE raises Closed with .bye set."""

    def __init__(self, host, port, key, client_id=b"py-phone", clock_offset_ns=0):
        self.host, self.port, self.key = host, port, key
        self.client_id = client_id if isinstance(client_id, bytes) else client_id.encode()
        self.clock_offset_ns = clock_offset_ns
        self.sock = None
        self.reader = None
        self.hello = None
        self.c2s = self.s2c = None
        self.send_seq = 0
        self.recv_seq = 0
        self.established = False
        self.bye = None
        self.pings = 0
        self.ping_seqs = []
        self.auth_ok_seq = None

    def now(self):
        return time.monotonic_ns() + self.clock_offset_ns

    # handshake
    def connect(self, wait_auth_ok=True, nonce=None, timeout=5.0):
        self.sock = connect_socket(self.host, self.port, timeout)
        self.reader = Reader(self.sock)
        t, _, payload, _, _ = self._read(timeout)
        if t != HELLO:
            raise ProtocolViolation("first message is %s, not HELLO" % TYPE_NAMES.get(t, t))
        self.hello = parse_hello(payload)
        if self.hello["max_payload"] < 33:
            raise ProtocolViolation("max_payload %d too small" % self.hello["max_payload"])
        nonce = nonce if nonce is not None else os.urandom(32)
        challenge = self.hello["challenge"]
        proof = auth_proof(self.key, challenge, nonce, self.client_id)
        self.c2s, self.s2c = session_keys(self.key, challenge, nonce)
        self.sock.sendall(message(AUTH, nonce + proof + self.client_id))
        if wait_auth_ok:
            self.await_auth_ok(timeout)
        return self

    def await_auth_ok(self, timeout=5.0):
        t, hdr, payload, tag, off = self._read(timeout)
        if t != AUTH_OK:
            raise ProtocolViolation("expected AUTH_OK, got %s" % TYPE_NAMES.get(t, t))
        self._open(hdr, payload, tag, "AUTH_OK")
        self.auth_ok_seq = struct.unpack("<Q", payload)[0]
        self.established = True

    def _open(self, hdr, payload, tag, what):
        """Verifies a laptop message's tag (s2c) and that its seq increases."""
        if not hmac.compare_digest(tag_of(self.s2c, hdr, payload), tag):
            raise ProtocolViolation("%s tag mismatch: the laptop does not have the key" % what)
        seq = struct.unpack("<Q", payload[:8])[0]
        if seq <= self.recv_seq:
            raise ProtocolViolation("%s seq %d not > %d (replay from the laptop?)" % (what, seq, self.recv_seq))
        self.recv_seq = seq

    def _read(self, timeout):
        try:
            msg = self.reader.read(timeout)
        except Closed as e:
            self.established = False
            raise Closed(str(e), self.bye)
        if msg[0] == BYE:
            self.bye = parse_bye(msg[2])
            self.established = False
            # the laptop closes after a BYE: read to the end so the caller sees the whole story
            try:
                read_until_close(self.sock, 2.0, self.reader)
            except (socket.timeout, ProtocolViolation):
                pass
            self.close_socket()
            raise Closed("the laptop said BYE", self.bye)
        return msg

    # traffic
    def service(self, timeout=0.0, answer=True):
        """Handles laptop messages for up to `timeout` s (at least what is already buffered)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if not self.reader.buf:
                r, _, _ = select.select([self.sock], [], [], max(0.0, left))
                if not r:
                    return
            t2 = self.now()
            t, hdr, payload, tag, _ = self._read(max(1.0, left))
            if t != PING:
                raise ProtocolViolation("%s after AUTH_OK" % TYPE_NAMES.get(t, t))
            self._open(hdr, payload, tag, "PING")
            seq, t1 = struct.unpack("<QQ", payload)
            self.ping_seqs.append(seq)
            self.pings += 1
            if answer:
                self.send_seq += 1
                t3 = self.now()
                self.sock.sendall(message(PONG, struct.pack("<QQQQ", self.send_seq, t1, t2, t3), self.c2s))
            if time.monotonic() >= deadline and not self.reader.buf:
                return

    def seal_frame(self, jpeg, capture_ns=None, width=0, height=0, intrinsics=None, seq=None):
        """A FRAME's bytes (not sent). seq: None = next in order (and counted); otherwise used as given."""
        if seq is None:
            self.send_seq += 1
            seq = self.send_seq
        capture_ns = self.now() if capture_ns is None else capture_ns
        return message(FRAME, frame_payload(seq, capture_ns, jpeg, width, height, intrinsics), self.c2s)

    def send_frame(self, jpeg, **kw):
        """Answers pending PINGs, sends one FRAME; returns its bytes (for replays)."""
        self.service(0.0)
        data = self.seal_frame(jpeg, **kw)
        self.send_raw(data)
        return data

    def send_raw(self, data):
        try:
            self.sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError) as e:
            raise Closed("send failed (%s)" % e, self.bye)

    def stream(self, jpegs, rate=30.0, **kw):
        """Sends each JPEG at `rate` Hz, answering PINGs in between; returns the FRAME bytes sent."""
        sent = []
        t0 = time.monotonic()
        for i, j in enumerate(jpegs):
            self.service(max(0.0, t0 + i / rate - time.monotonic()))
            sent.append(self.send_frame(j, **kw))
        return sent

    def close(self, code=BYE_NORMAL, reason=b"py-phone closing"):
        if self.sock is not None:
            try:
                self.sock.sendall(message(BYE, bye_payload(code, reason)))
            except OSError:
                pass
        self.close_socket()

    def close_socket(self):
        if self.sock is not None:
            try:
                self.sock.close()
            except OSError:
                pass
        self.sock = None
        self.established = False

    def wait_close(self, timeout=5.0, answer=False):
        """Waits for the laptop to end the session (answering PINGs if `answer`); returns (bye, seconds)."""
        t0 = time.monotonic()
        try:
            while time.monotonic() - t0 < timeout:
                self.service(0.05, answer=answer)
        except Closed as e:
            return e.bye, time.monotonic() - t0
        raise socket.timeout("the laptop did not close within %.1f s" % timeout)


# ---- adversaries (each returns what the laptop answered: (bye, seconds, types seen)) ----

def _hostile(host, port, data, timeout=5.0, read_hello_first=True):
    s = connect_socket(host, port)
    try:
        reader = Reader(s)
        if read_hello_first:
            t = reader.read(timeout)[0]
            if t != HELLO:
                raise ProtocolViolation("first message %s" % TYPE_NAMES.get(t, t))
        try:
            s.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass
        return read_until_close(s, timeout, reader)
    finally:
        s.close()


def send_garbage(host, port, data=b"GET /video.mjpg HTTP/1.1\r\nHost: x\r\n\r\n", **kw):
    return _hostile(host, port, data, **kw)


def send_oversized(host, port, msg_type=FRAME, length=0x7FFFFFF0, **kw):
    """A well-formed header declaring a huge payload, then a little of it: refused before the body is read."""
    return _hostile(host, port, header(msg_type, length) + b"\0" * 64, **kw)


def send_bad_header(host, port, version=VERSION, reserved=0, msg_type=AUTH, length=64, **kw):
    return _hostile(host, port, header(msg_type, length, version=version, reserved=reserved) + b"\0" * (length + 16),
                    **kw)


def wrong_key_client(host, port, key=None, client_id=b"wrong-key", pipelined_jpeg=None):
    """Authenticates with another key (and, if given, immediately sends a FRAME sealed with the keys that key
    derives). Returns (bye, seconds)."""
    c = PhoneClient(host, port, key or os.urandom(32), client_id)
    t0 = time.monotonic()
    c.connect(wait_auth_ok=False)
    if pipelined_jpeg is not None:
        c.send_raw(c.seal_frame(pipelined_jpeg))
    try:
        c.await_auth_ok()
    except Closed as e:
        return e.bye, time.monotonic() - t0
    c.close()
    raise ProtocolViolation("AUTH_OK for a wrong key")


def stall_in_handshake(host, port, sent=b"", timeout=8.0):
    """Connects, reads HELLO, sends `sent` (e.g. half an AUTH) and waits for the laptop to give up."""
    return _hostile(host, port, sent, timeout=timeout)


def known_answer_vector():
    """docs/phone-protocol.md "Example": recomputes every value and returns {name: (got, expected)}."""
    key, challenge, nonce = bytes(range(32)), bytes(range(0xa0, 0xc0)), bytes(range(0x40, 0x60))
    c2s, s2c = session_keys(key, challenge, nonce)
    hello = message(HELLO, challenge + struct.pack("<II", 8388608, 250) + b"laptop")
    auth = message(AUTH, nonce + auth_proof(key, challenge, nonce, b"phone-1") + b"phone-1")
    auth_ok = message(AUTH_OK, struct.pack("<Q", 1), s2c)
    frame = message(FRAME, frame_payload(1, 123456789, bytes.fromhex("ffd8ffd9"), 640, 480), c2s)
    doc = {
        "hello": ("554e4950010100002e000000" + bytes(range(0xa0, 0xc0)).hex() + "00008000fa000000" "6c6170746f70" +
                  "00" * 16),
        "proof": "324efe62c396fd59ca806f949375cd468fe9ceba3a8ac6f7de8fe55aa1aeceb0",
        "auth": ("554e49500102000047000000" + bytes(range(0x40, 0x60)).hex() +
                 "324efe62c396fd59ca806f949375cd468fe9ceba3a8ac6f7de8fe55aa1aeceb0" + "70686f6e652d31" + "00" * 16),
        "c2s_key": "45d5ed9ae07b069cb04e0732ab59546a9bb1611c37921dd31dbbf37712ef4ee9",
        "s2c_key": "b03deec78274e0cde0f24531442e9faa1714a9e7427b87d57deccfed6be3417a",
        "auth_ok": "554e495001030000080000000100000000000000fe31619e06cbdb7f4db6954850a6dbeb",
        "frame": ("554e49500110000024000000" "0100000000000000" "15cd5b0700000000" "80020000e0010000"
                  "0000000004000000" "ffd8ffd9" "c87d7a370f87804138c91fa45646b041"),
    }
    got = {"hello": hello.hex(), "proof": auth_proof(key, challenge, nonce, b"phone-1").hex(), "auth": auth.hex(),
           "c2s_key": c2s.hex(), "s2c_key": s2c.hex(), "auth_ok": auth_ok.hex(), "frame": frame.hex()}
    return {k: (got[k], doc[k]) for k in doc}
