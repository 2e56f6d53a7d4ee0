// Shared helpers for the MCAP fixture scripts: CRC-32, a seeded PRNG, hex/base64, a
// byte-level MCAP record builder (for the hand-built fixtures) and a byte-level top-level
// record scanner (used to find cut points and to count what a recovering reader must keep).
//
// Everything here is written from the MCAP specification; it does not use @mcap/core, so the
// fixtures that @mcap/core writes are checked against an implementation that is not its own.

import { createHash } from "node:crypto";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);

export const MAGIC = Uint8Array.from([0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a]);

export const Op = Object.freeze({
  HEADER: 0x01,
  FOOTER: 0x02,
  SCHEMA: 0x03,
  CHANNEL: 0x04,
  MESSAGE: 0x05,
  CHUNK: 0x06,
  MESSAGE_INDEX: 0x07,
  CHUNK_INDEX: 0x08,
  ATTACHMENT: 0x09,
  ATTACHMENT_INDEX: 0x0a,
  STATISTICS: 0x0b,
  METADATA: 0x0c,
  METADATA_INDEX: 0x0d,
  SUMMARY_OFFSET: 0x0e,
  DATA_END: 0x0f,
});

export const OP_NAMES = Object.fromEntries(Object.entries(Op).map(([k, v]) => [v, k]));

// ---------------------------------------------------------------------------------------------
// CRC-32 (zlib / IEEE, reflected polynomial 0xEDB88320). zlib.crc32 only exists from Node 20.15 /
// 22, and the scripts must run on Node 18, so it is computed here.
const CRC_TABLE = (() => {
  const t = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    t[n] = c >>> 0;
  }
  return t;
})();

export function crc32Update(crc, bytes) {
  let c = crc ^ 0xffffffff;
  for (let i = 0; i < bytes.length; i++) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

export function crc32(bytes) {
  return crc32Update(0, bytes);
}

// ---------------------------------------------------------------------------------------------
// Seeded PRNG (mulberry32): the same seed gives the same sequence on every run and Node version.
export class Rng {
  constructor(seed) {
    this.s = seed >>> 0;
  }
  u32() {
    this.s = (this.s + 0x6d2b79f5) >>> 0;
    let t = this.s;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return (t ^ (t >>> 14)) >>> 0;
  }
  /** float in [0, 1) */
  float() {
    return this.u32() / 4294967296;
  }
  /** integer in [lo, hi] */
  int(lo, hi) {
    return lo + (this.u32() % (hi - lo + 1));
  }
  /** float in [lo, hi) rounded to `digits` decimals (so JSON text round-trips exactly) */
  num(lo, hi, digits = 6) {
    const f = 10 ** digits;
    return Math.round((lo + (hi - lo) * this.float()) * f) / f;
  }
  bytes(n) {
    const out = new Uint8Array(n);
    for (let i = 0; i < n; i++) out[i] = this.u32() & 0xff;
    return out;
  }
}

// ---------------------------------------------------------------------------------------------
export const hex = (u8) => Buffer.from(u8.buffer, u8.byteOffset, u8.byteLength).toString("hex");
export const b64 = (u8) => Buffer.from(u8.buffer, u8.byteOffset, u8.byteLength).toString("base64");
export const sha256 = (u8) => createHash("sha256").update(u8).digest("hex");
export const utf8 = (s) => new TextEncoder().encode(s);

export function concat(parts) {
  let n = 0;
  for (const p of parts) n += p.length;
  const out = new Uint8Array(n);
  let o = 0;
  for (const p of parts) {
    out.set(p, o);
    o += p.length;
  }
  return out;
}

/** nanoseconds (bigint) -> {sec, nsec} */
export function nsToTime(ns) {
  return { sec: Number(ns / 1000000000n), nsec: Number(ns % 1000000000n) };
}

/**
 * JSON text with objects/arrays pretty-printed down to `depth` levels; anything deeper is written
 * on one line. Keeps manifest.json readable (one message per line) without the size of full
 * indentation.
 */
export function prettyJson(value, depth = 3, indent = "") {
  if (depth <= 0 || value === null || typeof value !== "object") return JSON.stringify(value);
  const inner = indent + "  ";
  if (Array.isArray(value)) {
    if (value.length === 0) return "[]";
    return `[\n${value.map((v) => inner + prettyJson(v, depth - 1, inner)).join(",\n")}\n${indent}]`;
  }
  const keys = Object.keys(value).filter((k) => value[k] !== undefined);
  if (keys.length === 0) return "{}";
  return `{\n${keys
    .map((k) => `${inner}${JSON.stringify(k)}: ${prettyJson(value[k], depth - 1, inner)}`)
    .join(",\n")}\n${indent}}`;
}

// ---------------------------------------------------------------------------------------------
// Compression (zstd via @foxglove/wasm-zstd, LZ4 frame via lz4js; LZ4 frame decompression via
// @foxglove/wasm-lz4, which is liblz4's LZ4F decoder and so also accepts frames written by
// other encoders, e.g. with content size or checksums).
const zstd = require("@foxglove/wasm-zstd");
const lz4js = require("lz4js");
const wasmLz4 = require("@foxglove/wasm-lz4");

export async function compressionReady() {
  await zstd.isLoaded;
  await wasmLz4.isLoaded;
}

export function compress(compression, data) {
  switch (compression) {
    case "":
      return data;
    case "zstd":
      return new Uint8Array(zstd.compress(data, 3));
    case "lz4":
      return Uint8Array.from(lz4js.compress(data));
    default:
      throw new Error(`unsupported compression ${compression}`);
  }
}

export function decompress(compression, data, size) {
  switch (compression) {
    case "":
      return data;
    case "zstd":
      return new Uint8Array(zstd.decompress(data, Number(size)));
    case "lz4":
      return new Uint8Array(wasmLz4(data, Number(size)));
    default:
      throw new Error(`unsupported compression ${compression}`);
  }
}

/** decompress handlers in the shape McapIndexedReader / McapStreamReader want */
export const decompressHandlers = {
  zstd: (buf, size) => decompress("zstd", buf, size),
  lz4: (buf, size) => decompress("lz4", buf, size),
};

// ---------------------------------------------------------------------------------------------
// Byte-level writing.
export class Bytes {
  constructor() {
    this.parts = [];
    this.length = 0;
  }
  raw(u8) {
    this.parts.push(u8);
    this.length += u8.length;
    return this;
  }
  u8(v) {
    return this.raw(Uint8Array.of(v));
  }
  u16(v) {
    const b = new Uint8Array(2);
    new DataView(b.buffer).setUint16(0, v, true);
    return this.raw(b);
  }
  u32(v) {
    const b = new Uint8Array(4);
    new DataView(b.buffer).setUint32(0, v >>> 0, true);
    return this.raw(b);
  }
  u64(v) {
    const b = new Uint8Array(8);
    new DataView(b.buffer).setBigUint64(0, BigInt(v), true);
    return this.raw(b);
  }
  str(s) {
    const e = utf8(s);
    return this.u32(e.length).raw(e);
  }
  bytes32(u8) {
    return this.u32(u8.length).raw(u8);
  }
  bytes64(u8) {
    return this.u64(u8.length).raw(u8);
  }
  /** map<string,string>, entries in the given order */
  strMap(entries) {
    const inner = new Bytes();
    for (const [k, v] of entries) inner.str(k).str(v);
    return this.bytes32(inner.finish());
  }
  finish() {
    return concat(this.parts);
  }
}

/** one record: opcode u8, content length u64, content, then `pad` (trailing bytes, may be empty) */
export function record(opcode, content, pad = new Uint8Array(0)) {
  return new Bytes().u8(opcode).u64(content.length + pad.length).raw(content).raw(pad).finish();
}

export const enc = {
  header: (h) => new Bytes().str(h.profile).str(h.library).finish(),
  footer: (summaryStart, summaryOffsetStart, crc) =>
    new Bytes().u64(summaryStart).u64(summaryOffsetStart).u32(crc).finish(),
  schema: (s) => new Bytes().u16(s.id).str(s.name).str(s.encoding).bytes32(s.data).finish(),
  channel: (c) =>
    new Bytes()
      .u16(c.id)
      .u16(c.schemaId)
      .str(c.topic)
      .str(c.messageEncoding)
      .strMap(c.metadata)
      .finish(),
  message: (m) =>
    new Bytes()
      .u16(m.channelId)
      .u32(m.sequence)
      .u64(m.logTime)
      .u64(m.publishTime)
      .raw(m.data)
      .finish(),
  chunk: (c) =>
    new Bytes()
      .u64(c.messageStartTime)
      .u64(c.messageEndTime)
      .u64(c.uncompressedSize)
      .u32(c.uncompressedCrc)
      .str(c.compression)
      .bytes64(c.records)
      .finish(),
  messageIndex: (channelId, entries) => {
    const arr = new Bytes();
    for (const [t, off] of entries) arr.u64(t).u64(off);
    return new Bytes().u16(channelId).bytes32(arr.finish()).finish();
  },
  chunkIndex: (ci) => {
    const map = new Bytes();
    for (const [id, off] of ci.messageIndexOffsets) map.u16(id).u64(off);
    return new Bytes()
      .u64(ci.messageStartTime)
      .u64(ci.messageEndTime)
      .u64(ci.chunkStartOffset)
      .u64(ci.chunkLength)
      .bytes32(map.finish())
      .u64(ci.messageIndexLength)
      .str(ci.compression)
      .u64(ci.compressedSize)
      .u64(ci.uncompressedSize)
      .finish();
  },
  /** attachment content; the CRC covers the content bytes before the crc field */
  attachment: (a) => {
    const body = new Bytes()
      .u64(a.logTime)
      .u64(a.createTime)
      .str(a.name)
      .str(a.mediaType)
      .bytes64(a.data)
      .finish();
    return new Bytes().raw(body).u32(crc32(body)).finish();
  },
  attachmentIndex: (ai) =>
    new Bytes()
      .u64(ai.offset)
      .u64(ai.length)
      .u64(ai.logTime)
      .u64(ai.createTime)
      .u64(ai.dataSize)
      .str(ai.name)
      .str(ai.mediaType)
      .finish(),
  statistics: (s) => {
    const map = new Bytes();
    for (const [id, n] of s.channelMessageCounts) map.u16(id).u64(n);
    return new Bytes()
      .u64(s.messageCount)
      .u16(s.schemaCount)
      .u32(s.channelCount)
      .u32(s.attachmentCount)
      .u32(s.metadataCount)
      .u32(s.chunkCount)
      .u64(s.messageStartTime)
      .u64(s.messageEndTime)
      .bytes32(map.finish())
      .finish();
  },
  metadata: (m) => new Bytes().str(m.name).strMap(m.metadata).finish(),
  metadataIndex: (mi) => new Bytes().u64(mi.offset).u64(mi.length).str(mi.name).finish(),
  summaryOffset: (so) => new Bytes().u8(so.groupOpcode).u64(so.groupStart).u64(so.groupLength).finish(),
  dataEnd: (crc) => new Bytes().u32(crc).finish(),
};

// ---------------------------------------------------------------------------------------------
// Byte-level reading (own implementation, used to lay out cut points and to count).
export class Cursor {
  constructor(u8, offset = 0) {
    this.u8 = u8;
    this.dv = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
    this.o = offset;
  }
  left() {
    return this.u8.length - this.o;
  }
  u8v() {
    return this.dv.getUint8(this.o++);
  }
  u16() {
    const v = this.dv.getUint16(this.o, true);
    this.o += 2;
    return v;
  }
  u32() {
    const v = this.dv.getUint32(this.o, true);
    this.o += 4;
    return v;
  }
  u64() {
    const v = this.dv.getBigUint64(this.o, true);
    this.o += 8;
    return v;
  }
  take(n) {
    n = Number(n);
    if (n > this.left()) throw new Error(`field of ${n} bytes runs past its record`);
    const v = this.u8.subarray(this.o, this.o + n);
    this.o += n;
    return v;
  }
  str() {
    return new TextDecoder("utf-8", { fatal: true }).decode(this.take(this.u32()));
  }
  strMap() {
    const c = new Cursor(this.take(this.u32()));
    const out = [];
    while (c.left() > 0) out.push([c.str(), c.str()]);
    return out;
  }
}

/**
 * Walks the records of `u8` (a whole file, or the decompressed records of a chunk).
 * Returns {records: [{opcode, offset, length (whole record incl. 9-byte prefix), content}],
 * complete: whether it ended exactly at a record boundary, end: offset after the last whole record}.
 */
export function scanRecords(u8, start) {
  const records = [];
  let o = start;
  const dv = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
  while (o + 9 <= u8.length) {
    const opcode = u8[o];
    const len = dv.getBigUint64(o + 1, true);
    if (BigInt(o) + 9n + len > BigInt(u8.length)) break;
    const n = Number(len);
    records.push({ opcode, offset: o, length: 9 + n, content: u8.subarray(o + 9, o + 9 + n) });
    o += 9 + n;
  }
  return { records, complete: o === u8.length, end: o };
}

export function parseMessageContent(content) {
  const c = new Cursor(content);
  return {
    channelId: c.u16(),
    sequence: c.u32(),
    logTime: c.u64(),
    publishTime: c.u64(),
    data: content.subarray(22),
  };
}

export function parseChunkContent(content) {
  const c = new Cursor(content);
  const chunk = {
    messageStartTime: c.u64(),
    messageEndTime: c.u64(),
    uncompressedSize: c.u64(),
    uncompressedCrcOffset: c.o, // offset of the crc field inside the content
    uncompressedCrc: c.u32(),
    compression: c.str(),
  };
  chunk.records = c.take(c.u64());
  return chunk;
}

export function parseAttachmentContent(content) {
  const c = new Cursor(content);
  const a = { logTime: c.u64(), createTime: c.u64(), name: c.str(), mediaType: c.str() };
  a.data = c.take(c.u64());
  const crcEnd = c.o;
  a.crc = c.u32();
  a.crcOk = a.crc === 0 || a.crc === crc32(content.subarray(0, crcEnd));
  return a;
}

export function parseMetadataContent(content) {
  const c = new Cursor(content);
  return { name: c.str(), metadata: c.strMap() };
}

/**
 * Lays out a whole MCAP file (or a prefix of one, e.g. a truncated copy): the top-level records,
 * with each chunk decompressed and its messages listed. This is what a recovering reader that
 * keeps every complete chunk sees. `checkCrc`: a chunk whose uncompressed CRC does not match is
 * marked bad (crcOk false) and its messages are still listed.
 */
export function layout(u8) {
  const out = { magicOk: false, records: [], chunks: [], attachments: [], metadata: [], complete: false };
  if (u8.length < 8 || !MAGIC.every((b, i) => u8[i] === b)) return out;
  out.magicOk = true;
  const { records, end } = scanRecords(u8, 8);
  out.records = records;
  out.end = end;
  for (const r of records) {
    if (r.opcode === Op.CHUNK) {
      const ch = parseChunkContent(r.content);
      const data = decompress(ch.compression, ch.records, ch.uncompressedSize);
      const inner = scanRecords(data, 0);
      if (!inner.complete) throw new Error(`chunk at ${r.offset}: records do not end on a record boundary`);
      const messages = inner.records
        .filter((x) => x.opcode === Op.MESSAGE)
        .map((x) => ({ ...parseMessageContent(x.content), chunkOffset: x.offset }));
      out.chunks.push({
        offset: r.offset,
        length: r.length,
        compression: ch.compression,
        crcFieldOffset: r.offset + 9 + ch.uncompressedCrcOffset,
        uncompressedCrc: ch.uncompressedCrc,
        crcOk: ch.uncompressedCrc === 0 || ch.uncompressedCrc === crc32(data),
        messageStartTime: ch.messageStartTime,
        messageEndTime: ch.messageEndTime,
        innerRecords: inner.records,
        messages,
      });
    } else if (r.opcode === Op.ATTACHMENT) {
      out.attachments.push({ offset: r.offset, ...parseAttachmentContent(r.content) });
    } else if (r.opcode === Op.METADATA) {
      out.metadata.push({ offset: r.offset, ...parseMetadataContent(r.content) });
    } else if (r.opcode === Op.MESSAGE) {
      // unchunked file: top-level messages
      (out.topMessages ??= []).push(parseMessageContent(r.content));
    }
  }
  const last = records[records.length - 1];
  out.complete =
    last !== undefined &&
    last.opcode === Op.FOOTER &&
    end + 8 === u8.length &&
    MAGIC.every((b, i) => u8[end + i] === b);
  return out;
}

// ---------------------------------------------------------------------------------------------
/**
 * Hand-built MCAP writer (byte level), for files @mcap/core cannot write: padded records,
 * private/unknown opcodes. `pad(kind)` returns the trailing bytes to append to a record of that
 * kind (Message, DataEnd and Footer are never padded).
 */
export class HandWriter {
  constructor({ pad = () => new Uint8Array(0) } = {}) {
    this.out = new Bytes();
    this.pad = pad;
    this.schemas = new Map();
    this.channels = new Map();
    this.chunkIndexes = [];
    this.attachmentIndexes = [];
    this.metadataIndexes = [];
    this.stats = {
      messageCount: 0n,
      attachmentCount: 0,
      metadataCount: 0,
      chunkCount: 0,
      messageStartTime: undefined,
      messageEndTime: undefined,
      channelMessageCounts: new Map(),
    };
  }
  get position() {
    return this.out.length;
  }
  put(u8) {
    this.out.raw(u8);
  }
  magic() {
    this.put(MAGIC);
  }
  header(h) {
    this.put(record(Op.HEADER, enc.header(h), this.pad("Header")));
  }
  unknown(opcode, data) {
    this.put(record(opcode, data));
  }
  schemaRecord(s) {
    this.schemas.set(s.id, s);
    return record(Op.SCHEMA, enc.schema(s), this.pad("Schema"));
  }
  channelRecord(c) {
    this.channels.set(c.id, c);
    return record(Op.CHANNEL, enc.channel(c), this.pad("Channel"));
  }
  #count(m) {
    const s = this.stats;
    s.messageCount++;
    if (s.messageStartTime === undefined || m.logTime < s.messageStartTime) s.messageStartTime = m.logTime;
    if (s.messageEndTime === undefined || m.logTime > s.messageEndTime) s.messageEndTime = m.logTime;
    s.channelMessageCounts.set(m.channelId, (s.channelMessageCounts.get(m.channelId) ?? 0n) + 1n);
  }
  /**
   * items: [{schema}|{channel}|{message}|{unknown: {opcode, data}}] written inside one chunk,
   * followed by its MessageIndex records (one per channel that has messages, in first-seen order).
   */
  chunk(compression, items) {
    const inner = new Bytes();
    const indexes = new Map();
    let start, end;
    for (const it of items) {
      if (it.schema) inner.raw(this.schemaRecord(it.schema));
      else if (it.channel) inner.raw(this.channelRecord(it.channel));
      else if (it.unknown) inner.raw(record(it.unknown.opcode, it.unknown.data));
      else if (it.message) {
        const m = it.message;
        if (!indexes.has(m.channelId)) indexes.set(m.channelId, []);
        indexes.get(m.channelId).push([m.logTime, inner.length]);
        if (start === undefined || m.logTime < start) start = m.logTime;
        if (end === undefined || m.logTime > end) end = m.logTime;
        this.#count(m);
        inner.raw(record(Op.MESSAGE, enc.message(m)));
      } else throw new Error("bad chunk item");
    }
    const data = inner.finish();
    const compressed = compress(compression, data);
    const chunkStart = this.position;
    const chunkRec = record(
      Op.CHUNK,
      enc.chunk({
        messageStartTime: start ?? 0n,
        messageEndTime: end ?? 0n,
        uncompressedSize: data.length,
        uncompressedCrc: crc32(data),
        compression,
        records: compressed,
      }),
      this.pad("Chunk"),
    );
    this.put(chunkRec);
    const miStart = this.position;
    const miOffsets = new Map();
    for (const [id, entries] of indexes) {
      miOffsets.set(id, this.position);
      this.put(record(Op.MESSAGE_INDEX, enc.messageIndex(id, entries), this.pad("MessageIndex")));
    }
    this.stats.chunkCount++;
    this.chunkIndexes.push({
      messageStartTime: start ?? 0n,
      messageEndTime: end ?? 0n,
      chunkStartOffset: chunkStart,
      chunkLength: chunkRec.length,
      messageIndexOffsets: miOffsets,
      messageIndexLength: this.position - miStart,
      compression,
      compressedSize: compressed.length,
      uncompressedSize: data.length,
    });
    return { offset: chunkStart, length: chunkRec.length };
  }
  attachment(a) {
    const offset = this.position;
    const rec = record(Op.ATTACHMENT, enc.attachment(a), this.pad("Attachment"));
    this.put(rec);
    this.stats.attachmentCount++;
    this.attachmentIndexes.push({
      offset,
      length: rec.length,
      logTime: a.logTime,
      createTime: a.createTime,
      dataSize: a.data.length,
      name: a.name,
      mediaType: a.mediaType,
    });
  }
  metadata(m) {
    const offset = this.position;
    const rec = record(Op.METADATA, enc.metadata(m), this.pad("Metadata"));
    this.put(rec);
    this.stats.metadataCount++;
    this.metadataIndexes.push({ offset, length: rec.length, name: m.name });
  }
  /**
   * DataEnd, summary (schemas, channels, statistics, metadata/attachment/chunk indexes, each a
   * group with a SummaryOffset), Footer with summary CRC, magic. `between(groupName)` may return
   * extra (e.g. unknown-opcode) records to put after that group, outside any group.
   */
  finish({ between = () => [] } = {}) {
    const dataCrc = crc32(this.out.finish());
    this.put(record(Op.DATA_END, enc.dataEnd(dataCrc)));
    const summaryStart = this.position;
    const offsets = [];
    const group = (name, opcode, recs) => {
      if (recs.length === 0) return;
      const start = this.position;
      for (const r of recs) this.put(r);
      offsets.push({ groupOpcode: opcode, groupStart: start, groupLength: this.position - start });
      for (const r of between(name)) this.put(r);
    };
    group("Schema", Op.SCHEMA, [...this.schemas.values()].map((s) => record(Op.SCHEMA, enc.schema(s), this.pad("Schema"))));
    group("Channel", Op.CHANNEL, [...this.channels.values()].map((c) => record(Op.CHANNEL, enc.channel(c), this.pad("Channel"))));
    const s = this.stats;
    group("Statistics", Op.STATISTICS, [
      record(
        Op.STATISTICS,
        enc.statistics({
          ...s,
          schemaCount: this.schemas.size,
          channelCount: this.channels.size,
          messageStartTime: s.messageStartTime ?? 0n,
          messageEndTime: s.messageEndTime ?? 0n,
        }),
        this.pad("Statistics"),
      ),
    ]);
    group("MetadataIndex", Op.METADATA_INDEX, this.metadataIndexes.map((m) => record(Op.METADATA_INDEX, enc.metadataIndex(m), this.pad("MetadataIndex"))));
    group("AttachmentIndex", Op.ATTACHMENT_INDEX, this.attachmentIndexes.map((a) => record(Op.ATTACHMENT_INDEX, enc.attachmentIndex(a), this.pad("AttachmentIndex"))));
    group("ChunkIndex", Op.CHUNK_INDEX, this.chunkIndexes.map((c) => record(Op.CHUNK_INDEX, enc.chunkIndex(c), this.pad("ChunkIndex"))));
    const summaryOffsetStart = this.position;
    for (const so of offsets) this.put(record(Op.SUMMARY_OFFSET, enc.summaryOffset(so), this.pad("SummaryOffset")));
    const footerPrefix = new Bytes().u8(Op.FOOTER).u64(20).u64(summaryStart).u64(summaryOffsetStart).finish();
    const all = this.out.finish();
    let crc = crc32Update(0, all.subarray(summaryStart));
    crc = crc32Update(crc, footerPrefix);
    this.put(record(Op.FOOTER, enc.footer(summaryStart, summaryOffsetStart, crc)));
    this.magic();
    return this.out.finish();
  }
}

/** An in-memory IWritable for McapWriter. */
export class MemWritable {
  constructor() {
    this.parts = [];
    this.pos = 0n;
  }
  position() {
    return this.pos;
  }
  async write(buf) {
    this.parts.push(Uint8Array.from(buf)); // McapWriter reuses its buffer after write()
    this.pos += BigInt(buf.length);
  }
  bytes() {
    return concat(this.parts);
  }
}
