#!/usr/bin/env node
// Writes the MCAP test fixtures and OUTDIR/manifest.json. Usage: node gen_fixtures.mjs OUTDIR
//
// Deterministic: fixed timestamps and seeded pseudo-random data, so two runs give byte-identical
// files. Files written by @mcap/core's McapWriter are the "independent implementation" fixtures;
// padded_records.mcap and private_opcodes.mcap are built byte by byte (lib.mjs HandWriter), since
// McapWriter cannot write them. Every count in the manifest is computed: expected values come
// from the generated content, and are checked against what an own byte-level scan of the written
// file finds (lib.mjs layout()) before the manifest is written.

import { mkdirSync, writeFileSync } from "node:fs";
import { join } from "node:path";
import { createRequire } from "node:module";
import { McapWriter, LIBRARY_IDENTIFIER } from "@mcap/core";
import {
  Rng,
  HandWriter,
  MemWritable,
  Op,
  OP_NAMES,
  b64,
  compress,
  compressionReady,
  concat,
  crc32,
  hex,
  layout,
  nsToTime,
  prettyJson,
  record,
  scanRecords,
  sha256,
  utf8,
  Cursor,
} from "./lib.mjs";
import {
  IMU_JSON_SCHEMA,
  ROS1_EXPECTED_MD5,
  fileDescriptorSet,
  protoTypeFromSet,
  ros1FullText,
  ros1Md5,
} from "./schemas.mjs";

const require = createRequire(import.meta.url);
const { MessageWriter } = require("@foxglove/rosmsg-serialization");
const { parse: parseRosmsg } = require("@foxglove/rosmsg");

const OUT = process.argv[2];
if (!OUT) {
  console.error("usage: node gen_fixtures.mjs OUTDIR");
  process.exit(2);
}

const LIBRARY = LIBRARY_IDENTIFIER; // McapWriter fixtures carry @mcap/core's own library string
const BASE = 1700000000000000000n; // 2023-11-14T22:13:20Z in ns: above 2^53, so times need 64 bits
const MS = 1000000n;
const SEC = 1000000000n;

function check(cond, what) {
  if (!cond) throw new Error(`internal check failed: ${what}`);
}


// ---------------------------------------------------------------------------------------------
// Content of the "standard" fixtures (chunked_*, mixed_compression, unchunked, no_summary and,
// through chunked_zstd, truncated_* / stub60 / bad_chunk_crc): 3 channels, interleaved, some
// messages out of log-time order (so chunks overlap in time), a few duplicate log times, and a
// sequence counter that wraps around 2^32.
function standardContent(count = 300) {
  const rng = new Rng(0x5eed0001);
  const imageSet = fileDescriptorSet("foxglove.CompressedImage", { withDeps: true });
  const imageType = protoTypeFromSet(imageSet.data, "foxglove.CompressedImage");
  const schemas = [
    {
      key: "imu",
      name: "uni_nav.ImuSample",
      encoding: "jsonschema",
      data: utf8(JSON.stringify(IMU_JSON_SCHEMA)),
    },
    {
      key: "image",
      name: "foxglove.CompressedImage",
      encoding: "protobuf",
      data: imageSet.data,
      descriptor_files: imageSet.files,
      dependencies: imageSet.dependencies,
    },
  ];
  const channels = [
    { key: "imu", topic: "/imu", messageEncoding: "json", schemaKey: "imu", metadata: [] },
    {
      key: "image",
      topic: "/camera/color/image_raw/compressed",
      messageEncoding: "protobuf",
      schemaKey: "image",
      metadata: [["frame_id", "camera_color_optical_frame"]],
    },
    { key: "events", topic: "/events", messageEncoding: "json", schemaKey: null, metadata: [["schema", "none"]] },
  ];
  const pattern = ["imu", "image", "imu", "events", "imu", "image"];
  const seq = { imu: 1, image: 0, events: 4294967291 }; // events wraps to 0 after 5 messages
  const OVERLAP = new Set([75, 140, 201, 262]); // pulled back 400 ms: earlier than the previous chunk's end
  const events = [];
  let prevLog = BASE;
  let eventCount = 0;
  for (let i = 0; i < count; i++) {
    const ch = pattern[i % 6];
    let logTime = BASE + BigInt(i) * 10n * MS;
    if (i % 17 === 5) logTime -= 35n * MS;
    if (OVERLAP.has(i)) logTime -= 400n * MS;
    if (i % 50 === 20) logTime = prevLog; // same log time as the message before (other channel)
    prevLog = logTime;
    const publishTime = logTime - (MS + BigInt(i % 5) * 250000n);
    const sequence = seq[ch] >>> 0;
    seq[ch] = (seq[ch] + 1) % 4294967296;
    let decoded, data;
    if (ch === "imu") {
      decoded = {
        stamp: nsToTime(publishTime),
        angular_velocity: { x: rng.num(-1, 1), y: rng.num(-1, 1), z: rng.num(-1, 1) },
        linear_acceleration: { x: rng.num(-2, 2), y: rng.num(-2, 2), z: rng.num(9.6, 10) },
      };
      data = utf8(JSON.stringify(decoded));
    } else if (ch === "image") {
      const img = rng.bytes(rng.int(48, 200));
      img.set([0xff, 0xd8, 0xff, 0xe0], 0);
      img.set([0xff, 0xd9], img.length - 2);
      const t = nsToTime(publishTime);
      const obj = { timestamp: { seconds: t.sec, nanos: t.nsec }, frame_id: "camera_color_optical_frame", data: img, format: "jpeg" };
      data = imageType.encode(imageType.fromObject(obj)).finish();
      decoded = { ...obj, data: b64(img) };
    } else {
      decoded = { event: eventCount % 10 === 0 ? "marker" : "tick", n: eventCount };
      if (eventCount === 7) decoded.note = "Grüße ✓ 🚀";
      eventCount++;
      data = utf8(JSON.stringify(decoded));
    }
    events.push({ type: "message", ch, sequence, logTime, publishTime, data, decoded });
    if (i === 40)
      events.push({
        type: "attachment",
        name: "calibration/camera.yaml",
        mediaType: "application/x-yaml",
        logTime: BASE + 400n * MS,
        createTime: BASE - 3600n * SEC,
        data: utf8(
          "image_width: 640\nimage_height: 480\ncamera_name: color\n" +
            "camera_matrix: {rows: 3, cols: 3, data: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]}\n",
        ),
      });
    if (i === 100)
      events.push({
        type: "metadata",
        name: "device",
        metadata: [
          ["manufacturer", "Google"],
          ["model", "Pixel 8"],
          ["os", "Android 14"],
          ["app", "uni-recorder 0.3.1"],
        ],
      });
    if (i === 210) {
      const png = concat([Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]), rng.bytes(120)]);
      events.push({
        type: "attachment",
        name: "thumbnail.png",
        mediaType: "image/png",
        logTime: BASE + 2100n * MS,
        createTime: BASE + 2100n * MS,
        data: png,
      });
    }
  }
  if (count >= 300)
    events.push({
      type: "metadata",
      name: "recording",
      metadata: [
        ["session", "2024-05-01_rollator_01"],
        ["operator", "Zoë"],
        ["empty_value", ""],
      ],
    });
  return { profile: "", schemas, channels, events };
}

// ---------------------------------------------------------------------------------------------
/** writes `content` with McapWriter; returns the bytes and the ids McapWriter assigned */
async function writeWithMcapWriter(content, opts = {}) {
  const {
    useChunks = true,
    compression = "zstd", // "zstd" | "lz4" | "" | "mixed"
    chunkSize = 6000,
    summary = true,
    attachmentsFirst = false,
    library = LIBRARY,
  } = opts;
  const w = new MemWritable();
  const compressionsUsed = [];
  const cycle = ["zstd", "lz4", ""];
  let compressChunk;
  if (compression !== "") {
    compressChunk = (data) => {
      const c = compression === "mixed" ? cycle[compressionsUsed.length % 3] : compression;
      compressionsUsed.push(c);
      return { compression: c, compressedData: compress(c, data) };
    };
  }
  const writer = new McapWriter({
    writable: w,
    useChunks,
    chunkSize,
    compressChunk,
    useStatistics: summary,
    useSummaryOffsets: summary,
    repeatSchemas: summary,
    repeatChannels: summary,
    useAttachmentIndex: summary,
    useMetadataIndex: summary,
    useChunkIndex: summary,
    useMessageIndex: true,
  });
  await writer.start({ profile: content.profile, library });
  const schemaIds = {};
  for (const s of content.schemas) {
    schemaIds[s.key] = await writer.registerSchema({ name: s.name, encoding: s.encoding, data: s.data });
  }
  const channelIds = {};
  for (const c of content.channels) {
    channelIds[c.key] = await writer.registerChannel({
      topic: c.topic,
      messageEncoding: c.messageEncoding,
      schemaId: c.schemaKey === null ? 0 : schemaIds[c.schemaKey],
      metadata: new Map(c.metadata),
    });
  }
  const events = attachmentsFirst
    ? [...content.events.filter((e) => e.type !== "message"), ...content.events.filter((e) => e.type === "message")]
    : content.events;
  for (const e of events) {
    if (e.type === "message") {
      await writer.addMessage({
        channelId: channelIds[e.ch],
        sequence: e.sequence,
        logTime: e.logTime,
        publishTime: e.publishTime,
        data: e.data,
      });
    } else if (e.type === "attachment") {
      await writer.addAttachment({
        name: e.name,
        mediaType: e.mediaType,
        logTime: e.logTime,
        createTime: e.createTime,
        data: e.data,
      });
    } else {
      await writer.addMetadata({ name: e.name, metadata: new Map(e.metadata) });
    }
  }
  await writer.end();
  return { bytes: w.bytes(), schemaIds, channelIds, compressionsUsed, events, library };
}

// ---------------------------------------------------------------------------------------------
// Manifest helpers.
const metaObj = (entries) => Object.fromEntries(entries);

function msgEntry(m, topicOf) {
  return {
    channel_id: m.channelId,
    topic: topicOf(m.channelId),
    sequence: m.sequence,
    log_time: m.logTime.toString(),
    publish_time: m.publishTime.toString(),
    data_hex: hex(m.data),
  };
}

function attEntry(a) {
  return {
    name: a.name,
    media_type: a.mediaType,
    log_time: a.logTime.toString(),
    create_time: a.createTime.toString(),
    data_hex: hex(a.data),
  };
}

function schemaEntry(s, id) {
  const e = { id, name: s.name, encoding: s.encoding, data_sha256: sha256(s.data), data_size: s.data.length };
  if (s.encoding !== "protobuf") e.data_text = new TextDecoder().decode(s.data);
  if (s.descriptor_files) {
    e.descriptor_files = s.descriptor_files;
    e.descriptor_dependencies = s.dependencies;
  }
  return e;
}

function channelEntry(c, id, schemaId) {
  return { id, topic: c.topic, message_encoding: c.messageEncoding, schema_id: schemaId, metadata: metaObj(c.metadata) };
}

/** expected manifest parts of a fixture written from `content` (file order = `events` order) */
function expected(content, ids, events) {
  const schemaIdOf = (c) => (c.schemaKey === null ? 0 : ids.schemaIds[c.schemaKey]);
  const topicById = new Map(content.channels.map((c) => [ids.channelIds[c.key], c.topic]));
  const topicOf = (id) => topicById.get(id);
  const msgs = events.filter((e) => e.type === "message").map((e) => ({ ...e, channelId: ids.channelIds[e.ch] }));
  const counts = new Map();
  for (const m of msgs) counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
  let start, end;
  for (const m of msgs) {
    if (start === undefined || m.logTime < start) start = m.logTime;
    if (end === undefined || m.logTime > end) end = m.logTime;
  }
  const attachments = events.filter((e) => e.type === "attachment");
  const metadata = events.filter((e) => e.type === "metadata");
  return {
    topicOf,
    profile: content.profile,
    schemas: content.schemas.map((s) => schemaEntry(s, ids.schemaIds[s.key])),
    channels: content.channels.map((c) => channelEntry(c, ids.channelIds[c.key], schemaIdOf(c))),
    messages: msgs.map((m) => msgEntry(m, topicOf)),
    decoded: msgs.map((m, index) => ({ index, channel_id: m.channelId, topic: topicOf(m.channelId), value: m.decoded })),
    attachments: attachments.map(attEntry),
    metadata: metadata.map((m) => ({ name: m.name, metadata: metaObj(m.metadata) })),
    statistics: {
      message_count: String(msgs.length),
      schema_count: content.schemas.length,
      channel_count: content.channels.length,
      attachment_count: attachments.length,
      metadata_count: metadata.length,
      message_start_time: String(start ?? 0n),
      message_end_time: String(end ?? 0n),
      channel_message_counts: Object.fromEntries([...counts].sort((a, b) => a[0] - b[0]).map(([k, v]) => [String(k), String(v)])),
    },
  };
}

/** messages, attachments and metadata a byte-level scan finds in `bytes`, in file order */
function scanned(bytes, topicOf) {
  const L = layout(bytes);
  const msgs = [...L.chunks.flatMap((c) => c.messages), ...(L.topMessages ?? [])];
  return {
    L,
    messages: msgs.map((m) => msgEntry(m, topicOf)),
    attachments: L.attachments.map(attEntry),
    metadata: L.metadata.map((m) => ({ name: m.name, metadata: metaObj(m.metadata) })),
  };
}

/** statistics entry with the Statistics record's field order (chunk_count after metadata_count) */
function withChunkCount(st, chunkCount) {
  const { message_start_time, message_end_time, channel_message_counts, ...counts } = st;
  return { ...counts, chunk_count: chunkCount, message_start_time, message_end_time, channel_message_counts };
}

function sameJson(a, b, what) {
  const ja = JSON.stringify(a);
  const jb = JSON.stringify(b);
  if (ja !== jb) {
    throw new Error(`internal check failed: ${what} differ\n  expected ${ja.slice(0, 400)}\n  found    ${jb.slice(0, 400)}`);
  }
}

function footerOf(bytes) {
  const c = new Cursor(bytes, bytes.length - 8 - 29);
  check(c.u8v() === Op.FOOTER, "footer opcode");
  c.u64();
  return { offset: bytes.length - 8 - 29, summaryStart: c.u64(), summaryOffsetStart: c.u64(), summaryCrc: c.u32() };
}

// ---------------------------------------------------------------------------------------------
const fixtures = [];
const sizes = {};

function emit(name, bytes, manifestEntry) {
  writeFileSync(join(OUT, name), bytes);
  sizes[name] = bytes.length;
  check(bytes.length < 2 * 1024 * 1024, `${name} < 2 MB`);
  fixtures.push({ file: name, size: bytes.length, sha256: sha256(bytes), ...manifestEntry });
}

/** one complete, undamaged fixture written by McapWriter from `content` */
async function mcapWriterFixture(name, description, content, opts, extra = {}) {
  const r = await writeWithMcapWriter(content, opts);
  const exp = expected(content, r, r.events);
  const found = scanned(r.bytes, exp.topicOf);
  check(found.L.complete, `${name} complete`);
  sameJson(found.messages, exp.messages, `${name} messages`);
  sameJson(found.attachments, exp.attachments, `${name} attachments`);
  sameJson(found.metadata, exp.metadata, `${name} metadata`);
  const chunks = found.L.chunks;
  const chunkCompressions = chunks.map((c) => c.compression);
  if (opts.useChunks !== false && (opts.compression ?? "zstd") !== "") sameJson(chunkCompressions, r.compressionsUsed, `${name} chunk compressions`);
  const hasSummary = opts.summary !== false;
  check((footerOf(r.bytes).summaryStart !== 0n) === hasSummary, `${name} summary presence`);
  const entry = {
    description,
    damaged: false,
    library: r.library,
    profile: exp.profile,
    has_summary: hasSummary,
    schemas: exp.schemas,
    channels: exp.channels,
    message_count: exp.messages.length,
    chunk_count: chunks.length,
    chunk_compressions: chunkCompressions,
    chunk_message_counts: chunks.map((c) => c.messages.length),
    statistics: hasSummary ? withChunkCount(exp.statistics, chunks.length) : null,
    attachments: exp.attachments,
    metadata: exp.metadata,
    ...extra,
    messages: exp.messages,
  };
  if (extra.withDecoded) {
    delete entry.withDecoded;
    entry.decoded = exp.decoded;
  }
  emit(name, r.bytes, entry);
  return { ...r, exp, found };
}

await compressionReady();
mkdirSync(OUT, { recursive: true });

// --- chunked_* ---------------------------------------------------------------------------------
const std = standardContent(300);
const TIME_NOTE =
  "chunks overlap in log time and messages inside a chunk are not in log-time order; some messages share a log time";
const zstdFix = await mcapWriterFixture(
  "chunked_zstd.mcap",
  `McapWriter, zstd chunks (chunkSize 6000), message/chunk/attachment/metadata indexes, statistics, summary offsets; 3 channels (json+jsonschema, protobuf foxglove.CompressedImage, json without schema = schema_id 0); ${TIME_NOTE}; /events sequence wraps from 4294967295 to 0`,
  std,
  { compression: "zstd" },
  { withDecoded: true, decoded_conventions: "json channels: the JSON object as written; protobuf: protobuf field names, google.protobuf.Timestamp as {seconds,nanos}, bytes as base64" },
);
{
  const ch = zstdFix.found.L.chunks;
  check(ch.length >= 5, "chunked_zstd has >= 5 chunks");
  let overlap = false;
  for (let i = 0; i < ch.length; i++)
    for (let j = i + 1; j < ch.length; j++) if (ch[j].messageStartTime < ch[i].messageEndTime) overlap = true;
  check(overlap, "chunks overlap in time");
  const inChunkDisorder = ch.some((c) => c.messages.some((m, k) => k > 0 && m.logTime < c.messages[k - 1].logTime));
  check(inChunkDisorder, "some chunk holds messages out of log-time order");
}
await mcapWriterFixture("chunked_lz4.mcap", `as chunked_zstd.mcap (same records and message content) but LZ4 frame chunks (lz4js)`, std, { compression: "lz4" }, { same_content_as: "chunked_zstd.mcap" });
await mcapWriterFixture("chunked_none.mcap", `as chunked_zstd.mcap but uncompressed chunks (compression "")`, std, { compression: "" }, { same_content_as: "chunked_zstd.mcap" });
await mcapWriterFixture(
  "mixed_compression.mcap",
  `as chunked_zstd.mcap but chunk compression cycles zstd, lz4, "" chunk by chunk (compressChunk callback)`,
  std,
  { compression: "mixed" },
  { same_content_as: "chunked_zstd.mcap" },
);
await mcapWriterFixture(
  "unchunked.mcap",
  "McapWriter useChunks:false: top-level Schema/Channel/Message records, no chunks and so no message/chunk indexes; summary with schemas, channels, statistics, attachment and metadata indexes. The attachments and metadata are written before the first message, which avoids the @mcap/core 2.2.2 bug that writes wrong AttachmentIndex/MetadataIndex offsets for records added after buffered messages, so their index offsets are correct. Readers must scan the data section for messages (no ChunkIndex although the statistics count messages).",
  std,
  { useChunks: false, attachmentsFirst: true },
  { same_messages_as: "chunked_zstd.mcap", attachment_index_offsets_correct: true },
);
await mcapWriterFixture(
  "no_summary.mcap",
  "McapWriter with statistics, summary offsets, repeated schemas/channels and all summary indexes off: zstd chunks with their MessageIndex records, attachments and metadata in the data section, DataEnd, then Footer with summary_start = 0 and summary_offset_start = 0 (summary_crc is not 0: McapWriter computes it over the footer prefix alone). Readers must scan.",
  std,
  { compression: "zstd", summary: false },
  { same_content_as: "chunked_zstd.mcap" },
);

// --- damaged copies of chunked_zstd.mcap ---------------------------------------------------------
const base = zstdFix.bytes;
const baseL = zstdFix.found.L;
const baseFooter = footerOf(base);
const topicOf = zstdFix.exp.topicOf;

/** manifest entry of what a recovering reader can keep from `bytes` (complete chunks only) */
function recoverable(bytes) {
  const L = layout(bytes);
  const schemas = new Map();
  const channels = new Map();
  const take = (r) => {
    const c = new Cursor(r.content);
    if (r.opcode === Op.SCHEMA) {
      const id = c.u16();
      const name = c.str();
      const encoding = c.str();
      const data = c.take(c.u32());
      if (!schemas.has(id)) {
        // same entry as in chunked_zstd.mcap's manifest (checked to describe these bytes)
        const full = zstdFix.exp.schemas.find((x) => x.id === id);
        check(full && full.name === name && full.encoding === encoding && full.data_sha256 === sha256(data), "schema as in source");
        schemas.set(id, full);
      }
    } else if (r.opcode === Op.CHANNEL) {
      const id = c.u16();
      const schemaId = c.u16();
      const topic = c.str();
      const enc = c.str();
      const md = c.strMap();
      if (!channels.has(id)) channels.set(id, { id, topic, message_encoding: enc, schema_id: schemaId, metadata: metaObj(md) });
    }
  };
  for (const r of L.records) take(r);
  for (const ch of L.chunks) for (const r of ch.innerRecords) take(r);
  let profile = null;
  const h = L.records.find((r) => r.opcode === Op.HEADER);
  if (h) profile = new Cursor(h.content).str();
  const msgs = L.chunks.flatMap((c) => c.messages);
  return {
    L,
    profile,
    schemas: [...schemas.values()],
    channels: [...channels.values()],
    messages: msgs.map((m) => msgEntry(m, topicOf)),
    attachments: L.attachments.map(attEntry),
    metadata: L.metadata.map((m) => ({ name: m.name, metadata: metaObj(m.metadata) })),
  };
}

function damagedEntry(description, bytes, extra = {}) {
  const rec = recoverable(bytes);
  // what the reader keeps must be the first messages of the intact file, in file order
  sameJson(rec.messages, zstdFix.exp.messages.slice(0, rec.messages.length), "recovered messages are a prefix");
  return {
    description,
    damaged: true,
    source: "chunked_zstd.mcap",
    profile: rec.profile,
    schemas: rec.schemas,
    channels: rec.channels,
    original_message_count: zstdFix.exp.messages.length,
    recoverable_message_count: rec.messages.length,
    message_count: rec.messages.length,
    chunk_count: rec.L.chunks.length,
    chunk_compressions: rec.L.chunks.map((c) => c.compression),
    chunk_message_counts: rec.L.chunks.map((c) => c.messages.length),
    attachments: rec.attachments,
    metadata: rec.metadata,
    ...extra,
    messages: rec.messages,
  };
}

function truncated(name, cut, description) {
  const bytes = base.slice(0, cut);
  emit(name, bytes, damagedEntry(description, bytes, { truncated_at: cut, original_size: base.length }));
}

const chunks = baseL.chunks;
const recs = baseL.records;
truncated("truncated_header.mcap", 20, "chunked_zstd.mcap cut at byte 20: magic complete, Header record cut inside its content; nothing is recoverable");
{
  const c1 = chunks[1];
  truncated(
    "truncated_mid_chunk.mcap",
    c1.offset + Math.floor(c1.length / 2),
    "chunked_zstd.mcap cut in the middle of the 2nd Chunk record (chunk index 1): only the messages of chunk 0 are complete",
  );
}
{
  const k = 2;
  let i = recs.findIndex((r) => r.offset === chunks[k].offset) + 1;
  while (recs[i].opcode === Op.MESSAGE_INDEX) i++;
  const cut = recs[i].offset; // end of the last MessageIndex of chunk k
  check(recs[i - 1].opcode === Op.MESSAGE_INDEX, "chunk 2 has message indexes");
  truncated(
    "truncated_after_chunk.mcap",
    cut,
    `chunked_zstd.mcap cut right after the 3rd chunk (chunk index ${k}) and its MessageIndex records, at a record boundary; the next record (${OP_NAMES[recs[i].opcode]}) is missing entirely`,
  );
}
{
  const cut = Number(baseFooter.summaryStart) + Math.floor((baseFooter.offset - Number(baseFooter.summaryStart)) / 2);
  truncated(
    "truncated_summary.mcap",
    cut,
    "chunked_zstd.mcap cut inside the summary section (half-way between summary_start and the Footer): the data section incl. DataEnd is complete, so every message is recoverable",
  );
}
truncated("truncated_magic.mcap", base.length - 4, "chunked_zstd.mcap without its last 4 bytes (the trailing magic is incomplete; Footer record complete): every message is recoverable");
truncated("stub60.mcap", 60, "the first 60 bytes of chunked_zstd.mcap (magic, Header, start of the next record)");

// --- bad chunk CRC -------------------------------------------------------------------------------
{
  const k = 2;
  const bytes = base.slice();
  const ch = chunks[k];
  const dv = new DataView(bytes.buffer);
  const stored = dv.getUint32(ch.crcFieldOffset, true);
  const corrupted = (stored ^ 0xa5a5a5a5) >>> 0;
  check(corrupted !== 0 && stored !== 0, "crc nonzero");
  dv.setUint32(ch.crcFieldOffset, corrupted, true);
  // recompute DataEnd's data_section_crc so that the chunk CRC is the only inconsistency
  const dataEndOffset = Number(baseFooter.summaryStart) - 13;
  check(bytes[dataEndOffset] === Op.DATA_END, "DataEnd position");
  dv.setUint32(dataEndOffset + 9, crc32(bytes.subarray(0, dataEndOffset)), true);
  const L = layout(bytes);
  check(L.chunks.filter((c) => !c.crcOk).length === 1 && !L.chunks[k].crcOk, "exactly one bad chunk");
  const kept = L.chunks.filter((c, i) => i !== k).flatMap((c) => c.messages).map((m) => msgEntry(m, topicOf));
  const entry = {
    description: `chunked_zstd.mcap with the stored uncompressed_crc of chunk ${k} (0-based) XORed with 0xA5A5A5A5; the chunk data is intact. DataEnd's data_section_crc was recomputed so that this is the only inconsistency. A reader validating CRCs must reject that chunk; recovering readers keep the other chunks' messages`,
    damaged: true,
    source: "chunked_zstd.mcap",
    profile: zstdFix.exp.profile,
    schemas: zstdFix.exp.schemas,
    channels: zstdFix.exp.channels,
    bad_chunk_index: k,
    bad_chunk_offset: ch.offset,
    bad_chunk_crc_field_offset: ch.crcFieldOffset,
    bad_chunk_stored_crc: corrupted,
    bad_chunk_actual_crc: stored,
    bad_chunk_message_count: ch.messages.length,
    original_message_count: zstdFix.exp.messages.length,
    recoverable_message_count: kept.length,
    message_count: kept.length,
    chunk_count: L.chunks.length,
    chunk_compressions: L.chunks.map((c) => c.compression),
    chunk_message_counts: L.chunks.map((c) => c.messages.length),
    attachments: zstdFix.exp.attachments,
    metadata: zstdFix.exp.metadata,
    messages: kept,
  };
  emit("bad_chunk_crc.mcap", bytes, entry);
}

// --- hand-built: padded records and private opcodes ------------------------------------------------
function handContent(channelIdMap, schemaIdMap) {
  const content = standardContent(48);
  const msgs = content.events.filter((e) => e.type === "message").map((e) => ({ ...e, channelId: channelIdMap[e.ch] }));
  const schemas = content.schemas.map((s) => ({ ...s, id: schemaIdMap[s.key] }));
  const channels = content.channels.map((c) => ({
    ...c,
    id: channelIdMap[c.key],
    schemaId: c.schemaKey === null ? 0 : schemaIdMap[c.schemaKey],
  }));
  const att = [
    ...standardContent(300).events.filter((e) => e.type !== "message"),
  ];
  return { content, msgs, schemas, channels, attachments: att.filter((e) => e.type === "attachment"), metadata: att.filter((e) => e.type === "metadata") };
}

function handManifest(hc, bytes, description, extra = {}) {
  const topicById = new Map(hc.channels.map((c) => [c.id, c.topic]));
  const tOf = (id) => topicById.get(id);
  const found = scanned(bytes, tOf);
  check(found.L.complete, "hand-built file complete");
  const counts = new Map();
  let start, end;
  for (const m of hc.written) {
    counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
    if (start === undefined || m.logTime < start) start = m.logTime;
    if (end === undefined || m.logTime > end) end = m.logTime;
  }
  const messages = hc.written.map((m) => msgEntry(m, tOf));
  sameJson(found.messages, messages, "hand-built messages");
  const attachments = hc.writtenAttachments.map(attEntry);
  sameJson(found.attachments, attachments, "hand-built attachments");
  const metadata = hc.writtenMetadata.map((m) => ({ name: m.name, metadata: metaObj(m.metadata) }));
  sameJson(found.metadata, metadata, "hand-built metadata");
  return {
    description,
    damaged: false,
    library: hc.library,
    profile: "",
    has_summary: true,
    schemas: hc.schemas.map((s) => schemaEntry(s, s.id)),
    channels: hc.channels.map((c) => channelEntry(c, c.id, c.schemaId)),
    message_count: messages.length,
    chunk_count: found.L.chunks.length,
    chunk_compressions: found.L.chunks.map((c) => c.compression),
    chunk_message_counts: found.L.chunks.map((c) => c.messages.length),
    statistics: withChunkCount({
      message_count: String(messages.length),
      schema_count: hc.schemas.length,
      channel_count: hc.channels.length,
      attachment_count: attachments.length,
      metadata_count: metadata.length,
      message_start_time: String(start),
      message_end_time: String(end),
      channel_message_counts: Object.fromEntries([...counts].sort((a, b) => a[0] - b[0]).map(([k, v]) => [String(k), String(v)])),
    }, found.L.chunks.length),
    attachments,
    metadata,
    ...extra,
    messages,
  };
}

const mcapMsg = (m) => ({ channelId: m.channelId, sequence: m.sequence, logTime: m.logTime, publishTime: m.publishTime, data: m.data });
const mcapAtt = (a) => ({ name: a.name, mediaType: a.mediaType, logTime: a.logTime, createTime: a.createTime, data: a.data });

{
  const hc = handContent({ imu: 1, image: 2, events: 3 }, { imu: 1, image: 2 });
  hc.library = "uni_nav gen_fixtures.mjs hand-built (padded records)";
  const rng = new Rng(0x9add0001);
  const padded = {};
  const PADDABLE = new Set([
    "Header", "Schema", "Channel", "Chunk", "MessageIndex", "ChunkIndex", "Statistics",
    "Attachment", "Metadata", "SummaryOffset", "AttachmentIndex", "MetadataIndex",
  ]);
  const w = new HandWriter({
    pad: (kind) => {
      check(PADDABLE.has(kind), `pad ${kind}`);
      padded[kind] = (padded[kind] ?? 0) + 1;
      return rng.bytes(rng.int(1, 13));
    },
  });
  const [s1, s2] = hc.schemas;
  const [c1, c2, c3] = hc.channels;
  const m = hc.msgs.map(mcapMsg);
  w.magic();
  w.header({ profile: "", library: hc.library });
  w.chunk("zstd", [{ schema: s1 }, { channel: c1 }, { schema: s2 }, { channel: c2 }, { channel: c3 }, ...m.slice(0, 16).map((x) => ({ message: x }))]);
  w.attachment(mcapAtt(hc.attachments[0]));
  w.metadata(hc.metadata[0]);
  w.chunk("", m.slice(16, 32).map((x) => ({ message: x })));
  w.chunk("lz4", m.slice(32).map((x) => ({ message: x })));
  w.attachment(mcapAtt(hc.attachments[1]));
  w.metadata(hc.metadata[1]);
  const bytes = w.finish();
  hc.written = hc.msgs;
  hc.writtenAttachments = hc.attachments;
  hc.writtenMetadata = hc.metadata;
  emit(
    "padded_records.mcap",
    bytes,
    handManifest(
      hc,
      bytes,
      "hand-built: every Header, Schema, Channel, Chunk, MessageIndex, ChunkIndex, Statistics, Attachment, Metadata, AttachmentIndex, MetadataIndex and SummaryOffset record carries 1-13 random trailing bytes after its known fields (record lengths, chunk_length, message_index_length, summary offsets and CRCs all include them); Message, DataEnd and Footer records are not padded. 3 chunks: zstd, none, lz4; schemas/channels inside chunk 0 and repeated in the summary",
      { padded_record_counts: padded },
    ),
  );
}

{
  const hc = handContent({ imu: 7, image: 300, events: 65535 }, { imu: 65535, image: 2 });
  hc.library = "uni_nav gen_fixtures.mjs hand-built (private opcodes)";
  const rng = new Rng(0x0bc0de01);
  const w = new HandWriter();
  const [s1, s2] = hc.schemas;
  const [c1, c2, c3] = hc.channels;
  const m = hc.msgs.map(mcapMsg);
  const unknowns = [];
  const u = (opcode, data, where) => {
    unknowns.push({ opcode, length: data.length, where });
    return { unknown: { opcode, data } };
  };
  w.magic();
  w.header({ profile: "", library: hc.library });
  for (const [op, data] of [
    [0x80, utf8("uni_nav private record 0x80")],
    [0xff, new Uint8Array(0)],
    [0x40, rng.bytes(16)],
  ]) {
    unknowns.push({ opcode: op, length: data.length, where: "data section", offset: w.position });
    w.unknown(op, data);
  }
  w.chunk("zstd", [
    u(0x81, utf8("before the first schema"), "chunk 0"),
    { schema: s1 },
    { channel: c1 },
    { schema: s2 },
    { channel: c2 },
    { channel: c3 },
    ...m.slice(0, 8).map((x) => ({ message: x })),
    u(0x40, rng.bytes(8), "chunk 0"),
    ...m.slice(8, 16).map((x) => ({ message: x })),
    u(0xc0, new Uint8Array(0), "chunk 0"),
  ]);
  unknowns.push({ opcode: 0x90, length: 300, where: "data section", offset: w.position });
  w.unknown(0x90, rng.bytes(300));
  w.attachment(mcapAtt(hc.attachments[0]));
  w.chunk("", [...m.slice(16, 24).map((x) => ({ message: x })), u(0xee, utf8("mid chunk"), "chunk 1"), ...m.slice(24).map((x) => ({ message: x }))]);
  w.metadata(hc.metadata[0]);
  const bytes = w.finish({
    between: (group) => {
      const op = { Schema: 0xfe, Statistics: 0x40, ChunkIndex: 0x80 }[group];
      if (op === undefined) return [];
      const data = utf8(`private record after the ${group} group`);
      unknowns.push({ opcode: op, length: data.length, where: `summary section, after the ${group} group` });
      return [record(op, data)];
    },
  });
  hc.written = hc.msgs;
  hc.writtenAttachments = [hc.attachments[0]];
  hc.writtenMetadata = [hc.metadata[0]];
  // own scan: the unknown records are where they were put
  const top = scanRecords(bytes, 8).records.filter((r) => r.opcode >= 0x10);
  check(top.length === unknowns.filter((x) => !x.where.startsWith("chunk")).length, "unknown top-level records");
  emit(
    "private_opcodes.mcap",
    bytes,
    handManifest(
      hc,
      bytes,
      "hand-built: records with private opcodes (0x80-0xFF, some with empty content) and the reserved unknown opcode 0x40 in the data section, inside both chunks (between schema/channel/message records; message indexes skip them) and in the summary section between groups; readers must skip them. Channel ids 7, 300, 65535; schema ids 65535 and 2",
      { unknown_records: unknowns },
    ),
  );
}

// --- ROS 1 ------------------------------------------------------------------------------------------
{
  const rng = new Rng(0x20500001);
  const imuText = ros1FullText("sensor_msgs/Imu");
  const strText = ros1FullText("std_msgs/String");
  const md5 = { "sensor_msgs/Imu": ros1Md5("sensor_msgs/Imu", imuText), "std_msgs/String": ros1Md5("std_msgs/String", strText) };
  for (const t of Object.keys(md5)) check(md5[t] === ROS1_EXPECTED_MD5[t], `md5 of ${t} text`);
  const imuWriter = new MessageWriter(parseRosmsg(imuText));
  const strWriter = new MessageWriter(parseRosmsg(strText));
  const content = {
    profile: "ros1",
    schemas: [
      { key: "imu", name: "sensor_msgs/Imu", encoding: "ros1msg", data: utf8(imuText) },
      { key: "str", name: "std_msgs/String", encoding: "ros1msg", data: utf8(strText) },
    ],
    channels: [
      {
        key: "imu",
        topic: "/imu/data",
        messageEncoding: "ros1",
        schemaKey: "imu",
        metadata: [
          ["md5sum", md5["sensor_msgs/Imu"]],
          ["callerid", "/phone_imu_bridge"],
          ["latching", "0"],
        ],
      },
      { key: "str", topic: "/recorder/status", messageEncoding: "ros1", schemaKey: "str", metadata: [] },
    ],
    events: [],
  };
  const base2 = 1714550400n * SEC; // 2024-05-01T08:00:00Z
  let strN = 0;
  for (let i = 0; i < 25; i++) {
    if (i % 5 === 4) {
      const logTime = base2 + BigInt(i) * 10n * MS + 3n * MS;
      const decoded = { data: strN === 2 ? "recording: Zürich ✓" : `recording: ok #${strN}` };
      events(content, "str", strN, logTime, logTime, strWriter.writeMessage(decoded), decoded);
      strN++;
    } else {
      const k = i - Math.floor(i / 5);
      const stampNs = base2 + BigInt(i) * 10n * MS;
      const cov = (d) => [d, 0, 0, 0, d, 0, 0, 0, d];
      const decoded = {
        header: { seq: k, stamp: nsToTime(stampNs), frame_id: "imu_link" },
        orientation: { x: rng.num(-0.1, 0.1), y: rng.num(-0.1, 0.1), z: rng.num(-1, 1), w: rng.num(0.5, 1) },
        orientation_covariance: k === 0 ? [-1, 0, 0, 0, 0, 0, 0, 0, 0] : cov(0.0025),
        angular_velocity: { x: rng.num(-1, 1), y: rng.num(-1, 1), z: rng.num(-1, 1) },
        angular_velocity_covariance: cov(0.0004),
        linear_acceleration: { x: rng.num(-2, 2), y: rng.num(-2, 2), z: rng.num(9.6, 10) },
        linear_acceleration_covariance: cov(0.01),
      };
      events(content, "imu", k, stampNs + 2n * MS, stampNs, imuWriter.writeMessage(decoded), decoded);
    }
  }
  await mcapWriterFixture(
    "ros1.mcap",
    'profile "ros1": sensor_msgs/Imu and std_msgs/String, schema encoding ros1msg (rosbag-style full text: the type\'s .msg text, then per dependency a line of 80 "=" and "MSG: pkg/Type"), message encoding ros1 (serialised with @foxglove/rosmsg-serialization). /imu/data has channel metadata md5sum/callerid/latching="0"; /recorder/status has NO channel metadata, so its md5 must be computed from the schema text. zstd chunks',
    content,
    { compression: "zstd", chunkSize: 1500 },
    {
      withDecoded: true,
      decoded_conventions: "ROS field names; time as {sec,nsec}; fixed arrays as JSON arrays; the message sequence equals header.seq on /imu/data",
      ros1_md5sums: md5,
      ros1_md5_verified: true,
      ros1_md5_note: "the md5sums above were computed from the schema texts in this file with the genmsg algorithm (gen_fixtures.mjs/schemas.mjs ros1Md5) and are equal to the published values for sensor_msgs/Imu (6a62c6daae103f4ff57a132d6f95cec2) and std_msgs/String (992ce8a1687cec8c8bd883ec73ca41d1)",
    },
  );
}

function events(content, ch, sequence, logTime, publishTime, data, decoded) {
  content.events.push({ type: "message", ch, sequence, logTime, publishTime, data, decoded });
}

// --- protobuf with and without FileDescriptorProto.dependency ------------------------------------
async function protobufFixture(name, withDeps) {
  const rng = new Rng(0x9b0f0001); // same values in both files
  const types = [
    ["img", "foxglove.CompressedImage", "/camera/color/image_raw/compressed"],
    ["depth", "foxglove.RawImage", "/camera/depth/image_raw"],
    ["pose", "foxglove.PoseInFrame", "/arkit/pose"],
    ["gps", "foxglove.LocationFix", "/gps/fix"],
  ];
  const content = { profile: "", schemas: [], channels: [], events: [] };
  const typeOf = {};
  for (const [key, msgName, topic] of types) {
    const set = fileDescriptorSet(msgName, { withDeps });
    content.schemas.push({ key, name: msgName, encoding: "protobuf", data: set.data, descriptor_files: set.files, dependencies: set.dependencies });
    content.channels.push({ key, topic, messageEncoding: "protobuf", schemaKey: key, metadata: [] });
    typeOf[key] = protoTypeFromSet(set.data, msgName);
  }
  const base3 = 1714550400n * SEC + 123456789n;
  const seqs = { img: 0, depth: 0, pose: 0, gps: 0 };
  for (let k = 0; k < 3; k++) {
    for (const [key] of types) {
      const logTime = base3 + BigInt(k) * 100n * MS + BigInt(Object.keys(seqs).indexOf(key)) * MS;
      const t = nsToTime(logTime - 500000n);
      const timestamp = { seconds: t.sec, nanos: t.nsec };
      let obj, decoded;
      if (key === "img") {
        const jpg = rng.bytes(40 + 10 * k);
        jpg.set([0xff, 0xd8, 0xff, 0xe0], 0);
        obj = { timestamp, frame_id: "camera_color_optical_frame", data: jpg, format: k === 2 ? "png" : "jpeg" };
        decoded = { ...obj, data: b64(jpg) };
      } else if (key === "depth") {
        const w = 4, h = 3;
        const px = new Uint8Array(w * h * 2);
        const dv = new DataView(px.buffer);
        for (let p = 0; p < w * h; p++) dv.setUint16(p * 2, 500 + 37 * p + 100 * k, true); // mm, little-endian
        obj = { timestamp, frame_id: "camera_depth_optical_frame", width: w, height: h, encoding: "16UC1", step: w * 2, data: px };
        decoded = { ...obj, data: b64(px) };
      } else if (key === "pose") {
        obj = {
          timestamp,
          frame_id: "arkit_world",
          pose: {
            position: { x: rng.num(-5, 5), y: rng.num(-5, 5), z: rng.num(0, 2) },
            orientation: { x: rng.num(-0.1, 0.1), y: rng.num(-0.1, 0.1), z: rng.num(-1, 1), w: rng.num(0.5, 1) },
          },
        };
        decoded = obj;
      } else {
        obj = {
          timestamp,
          frame_id: "gps",
          latitude: 47.376887 + k * 0.0001,
          longitude: 8.541694 + k * 0.0001,
          altitude: 408.5 + k,
          position_covariance: [4, 0, 0, 0, 4, 0, 0, 0, 9 + k],
          position_covariance_type: 2,
        };
        decoded = obj;
      }
      const T = typeOf[key];
      const err = T.verify(obj);
      check(err === null, `${key}: ${err}`);
      events(content, key, seqs[key]++, logTime, logTime - 500000n, T.encode(T.fromObject(obj)).finish(), decoded);
    }
  }
  await mcapWriterFixture(
    name,
    withDeps
      ? "protobuf channels foxglove.CompressedImage, RawImage (16UC1 4x3, little-endian mm), PoseInFrame, LocationFix; each schema is a binary google.protobuf.FileDescriptorSet with the message's file and all files it imports (dependencies first), and every FileDescriptorProto lists its imports in `dependency`"
      : "as protobuf_deps.mcap (same messages) but every FileDescriptorProto has an EMPTY `dependency` list (what protobufjs Root.toDescriptor() produces; libprotobuf's DescriptorPool rejects such files unless the reader adds the missing dependencies itself)",
    content,
    { compression: "zstd" },
    {
      withDecoded: true,
      decoded_conventions: "protobuf field names; google.protobuf.Timestamp as {seconds,nanos}; bytes as base64; enums as numbers (LocationFix.position_covariance_type 2 = DIAGONAL_KNOWN); proto3: fields equal to their default are not on the wire",
    },
  );
}
await protobufFixture("protobuf_deps.mcap", true);
await protobufFixture("protobuf_nodeps.mcap", false);

// --- manifest ----------------------------------------------------------------------------------------
const manifest = {
  generator: "test/mcap/js/gen_fixtures.mjs",
  mcap_library: LIBRARY_IDENTIFIER,
  conventions: {
    times: "log_time, publish_time, create_time and all statistics times are decimal strings of nanoseconds (they exceed 2^53)",
    bytes: "message data, attachment data: lowercase hex (data_hex); schema data: sha256 of the bytes (data_sha256) plus data_size, and data_text for text schemas; decoded bytes fields: base64",
    messages_order: "messages are listed in file order (the order of the Message records in the file). Log times are not monotonic in file order and some are equal, so compare a log-time-ordered read by sorting both sides on (log_time, channel_id, sequence)",
    metadata: "channel metadata and metadata records are JSON objects whose key order is the order in the file",
    statistics: "counts as JSON numbers except message_count and channel_message_counts values (decimal strings); keys of channel_message_counts are channel ids",
    damaged: "for damaged files `messages` are the messages a recovering reader must keep (those in chunks that are complete and, for bad_chunk_crc.mcap, not the bad chunk), in file order; recoverable_message_count = their number; schemas/channels/attachments/metadata are those whose records are complete",
    chunk_compressions: 'per chunk in file order: "zstd", "lz4" (LZ4 frame format) or "" (none); chunk_message_counts: Message records per chunk, same order; chunk_count counts the complete Chunk records',
  },
  fixtures,
};
writeFileSync(join(OUT, "manifest.json"), prettyJson(manifest, 4) + "\n");
for (const [k, v] of Object.entries(sizes)) console.log(`${String(v).padStart(8)}  ${k}`);
console.log(`wrote ${fixtures.length} fixtures and manifest.json to ${OUT}`);
