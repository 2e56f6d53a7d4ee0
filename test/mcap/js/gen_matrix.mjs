#!/usr/bin/env node
// The MCAP layout matrix: every combination of the optional layout features over small record
// sets, plus files whose summary breaks the spec or disagrees with the data section.
// Usage: node gen_matrix.mjs OUTDIR [--no-check]
//
// Per file OUTDIR/<name>.mcap an expectation OUTDIR/<name>.json says what was written (the truth a
// reader must find, whatever the summary says) and which spec rules the file breaks;
// OUTDIR/matrix.json lists the files. Written from the MCAP specification: @mcap/core's
// McapRecordBuilder / McapChunkBuilder serialise the records wherever they can (they write any
// layout, in any order, with `padRecords`); padded Chunk records and padded records inside chunks
// (which @mcap/core never pads) and the deliberately broken summaries are built byte by byte
// (lib.mjs `record`/`enc`). Unless --no-check, every file is read back with @mcap/core's
// McapStreamReader and must give exactly the expected records (files with a message before its
// channel, which McapStreamReader refuses, by the own byte-level scanner lib.mjs layout()).
//
// Layout features (a file name lists those it uses):
//   ch   messages, channels and schemas inside chunks (TenMessages: two chunks overlapping in time;
//        the second chunk's messages use the channel and schema of the first)
//   mx   MessageIndex records after each chunk        st   a Statistics record
//   rsh  Schema records repeated in the summary       rch  Channel records repeated in the summary
//   ax   AttachmentIndex records                      mdx  MetadataIndex records
//   chx  ChunkIndex records                           sum  Summary Offset records (one per group)
//   pad  extra bytes at the end of every record that may grow (all but Message, DataEnd, Footer)
// Combinations that make no sense for the data are left out: an index or repeated record of
// something the input lacks; chunks or chunk/message indexes without messages, channels or schemas;
// message/chunk indexes without chunks; summary offsets without a summary group.
// Record sets: NoData, OneSchemalessMessage, OneMessage, OneAttachment, OneMetadata, TenMessages.

import { mkdirSync, readdirSync, rmSync, writeFileSync } from "node:fs";
import { join } from "node:path";
import { McapChunkBuilder, McapRecordBuilder, McapStreamReader, Opcode } from "@mcap/core";
import { Bytes, concat, crc32, crc32Update, enc, hex, layout, prettyJson, record, utf8 } from "./lib.mjs";

const args = process.argv.slice(2);
const OUT = args.find((a) => !a.startsWith("--"));
const CHECK = !args.includes("--no-check");
if (!OUT) {
  console.error("usage: node gen_matrix.mjs OUTDIR [--no-check]");
  process.exit(2);
}

const LIBRARY = "uni_nav gen_matrix";
const BASE = 1700000000000000000n; // above 2^53: times need 64 bits
const PAD = Uint8Array.of(0x01, 0xfe, 0xfd, 0xfc, 0xfb); // byte-level padding (McapRecordBuilder adds 01 ff ff)

export const FEATURES = ["ch", "mx", "st", "rsh", "rch", "ax", "mdx", "chx", "sum", "pad"];

// Spec rules a summary can break (ids used in the expectations and named by `uni_mcap validate`).
export const RULES = {
  "statistics-needs-summary-channels":
    "Statistics with non-empty channel_message_counts: the summary MUST hold a copy of every Channel record, before the Statistics",
  "chunk-index-needs-summary-schemas-channels":
    "A Schema and Channel record MUST be in the summary for every message in a chunk indexed by a ChunkIndex",
  "summary-grouped-by-opcode": "All records in the summary section MUST be grouped by opcode",
  "channel-before-message": "A Channel record must occur in the file before any message on its channel",
  "message-channel-missing": "every message's channel must have a Channel record in the file",
  "channel-schema-missing": "every non-zero schema_id of a channel must have a Schema record in the file",
};

// ---------------------------------------------------------------------------------------------
// Record sets.
const schema1 = {
  type: "Schema",
  id: 1,
  name: "uni_nav.Example",
  encoding: "jsonschema",
  data: utf8('{"type":"object","properties":{"n":{"type":"integer"}}}'),
};
const channel1 = {
  type: "Channel",
  id: 1,
  schemaId: 1,
  topic: "/example",
  messageEncoding: "json",
  metadata: new Map([["origin", "gen_matrix"]]),
};
const textChannel = {
  type: "Channel",
  id: 3,
  schemaId: 0,
  topic: "/text",
  messageEncoding: "json",
  metadata: new Map(),
};
const message = (channelId, sequence, t) => ({
  type: "Message",
  channelId,
  sequence,
  logTime: BASE + t * 1000n,
  publishTime: BASE + t * 1000n - 7n,
  data: utf8(JSON.stringify({ n: sequence })),
});
const attachment = {
  type: "Attachment",
  name: "calibration.yaml",
  mediaType: "application/x-yaml",
  logTime: BASE + 5000n,
  createTime: BASE + 1000n,
  data: utf8("fx: 500.0\nfy: 500.0\n"),
};
const metadata = {
  type: "Metadata",
  name: "session",
  metadata: new Map([
    ["device", "gen_matrix"],
    ["operator", "uni_nav"],
  ]),
};
// Log times out of order, one tie (file order decides), chunks overlapping in time.
const TEN_TIMES = [4n, 1n, 6n, 6n, 0n, 9n, 3n, 8n, 2n, 7n];
const ten = TEN_TIMES.map((t, i) => message(1, i, t));

// `chunks`: how the chunked variant splits the records into chunks (a list of record counts).
const INPUTS = [
  { name: "NoData", records: [] },
  { name: "OneSchemalessMessage", records: [textChannel, message(3, 10, 2n)] },
  { name: "OneMessage", records: [schema1, channel1, message(1, 10, 2n)] },
  { name: "OneAttachment", records: [attachment] },
  { name: "OneMetadata", records: [metadata] },
  { name: "TenMessages", records: [schema1, channel1, ...ten], chunks: [8, 4] },
];

// ---------------------------------------------------------------------------------------------
// Writing.

/** The file being built: McapRecordBuilder serialises one record at a time, raw bytes go in as they are. */
class FileBuilder {
  constructor(pad) {
    this.rb = new McapRecordBuilder({ padRecords: pad });
    this.parts = [];
    this.length = 0;
  }
  raw(bytes) {
    const at = this.length;
    this.parts.push(bytes);
    this.length += bytes.length;
    return { offset: at, length: bytes.length };
  }
  emit(write) {
    write(this.rb);
    const bytes = Uint8Array.from(this.rb.buffer);
    this.rb.reset();
    return this.raw(bytes);
  }
  bytes() {
    return concat(this.parts);
  }
}

const bigMap = (m) => Object.fromEntries([...m].map(([k, v]) => [String(k), String(v)]));

/**
 * Writes one file. `f`: Set of features. `tweak` (broken files only) may change what goes where:
 *   chunkIndexSkip: Set of chunk numbers left out of the chunk index
 *   chunkIndexEdit(chunkIndex, number): returns the ChunkIndex record to write (lengths that lie)
 *   summaryChannelIds / summarySchemaIds: only these are repeated in the summary
 *   statistics(stats): returns the Statistics record to write (wrong counts)
 *   summaryOrder: list of group names in the order written; "Channel:split" writes the channels
 *     around the schemas (not grouped by opcode)
 *   attachmentIndexAt: "metadata" points the AttachmentIndex at the Metadata record
 *   topLevelAfterChunks: records written outside chunks after the chunks
 */
function writeFile(input, f, tweak = {}) {
  const pad = f.has("pad");
  const fb = new FileBuilder(pad);
  fb.raw(Uint8Array.from([0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a]));
  fb.emit((rb) => rb.writeHeader({ profile: "", library: LIBRARY }));

  const written = { schemas: [], channels: [], messages: [], attachments: [], metadata: [] };
  const chunkIndexes = [];
  const attachmentIndexes = [];
  const metadataIndexes = [];
  let chunkCount = 0;

  const note = (r) => {
    if (r.type === "Schema") written.schemas.push(r);
    else if (r.type === "Channel") written.channels.push(r);
    else if (r.type === "Message") written.messages.push(r);
  };
  const topLevel = (r) => {
    note(r);
    if (r.type === "Schema") fb.emit((rb) => rb.writeSchema(r));
    else if (r.type === "Channel") fb.emit((rb) => rb.writeChannel(r));
    else if (r.type === "Message") fb.emit((rb) => rb.writeMessage(r));
  };

  const writeChunk = (items) => {
    let inner;
    const indexes = new Map(); // channel -> [[logTime, offset]]
    let start;
    let end;
    for (const r of items) {
      if (r.type !== "Message") continue;
      if (start === undefined || r.logTime < start) start = r.logTime;
      if (end === undefined || r.logTime > end) end = r.logTime;
    }
    if (!pad) {
      const cb = new McapChunkBuilder({ useMessageIndex: true });
      for (const r of items) {
        note(r);
        if (r.type === "Schema") cb.addSchema(r);
        else if (r.type === "Channel") cb.addChannel(r);
        else cb.addMessage(r);
      }
      inner = Uint8Array.from(cb.buffer);
      for (const mi of cb.indices) if (mi.records.length > 0) indexes.set(mi.channelId, mi.records);
    } else {
      const parts = [];
      let at = 0;
      for (const r of items) {
        note(r);
        let bytes;
        if (r.type === "Schema") bytes = record(Opcode.SCHEMA, enc.schema(r), PAD);
        else if (r.type === "Channel") bytes = record(Opcode.CHANNEL, enc.channel({ ...r, metadata: [...r.metadata] }), PAD);
        else {
          if (!indexes.has(r.channelId)) indexes.set(r.channelId, []);
          indexes.get(r.channelId).push([r.logTime, BigInt(at)]);
          bytes = record(Opcode.MESSAGE, enc.message(r));
        }
        parts.push(bytes);
        at += bytes.length;
      }
      inner = concat(parts);
    }
    const chunk = {
      messageStartTime: start ?? 0n,
      messageEndTime: end ?? 0n,
      uncompressedSize: BigInt(inner.length),
      uncompressedCrc: crc32(inner),
      compression: "",
      records: inner,
    };
    const where = pad
      ? fb.raw(record(Opcode.CHUNK, enc.chunk({ ...chunk, uncompressedSize: inner.length }), PAD))
      : fb.emit((rb) => rb.writeChunk(chunk));
    const miStart = fb.length;
    const messageIndexOffsets = new Map();
    if (f.has("mx")) {
      for (const [channelId, records] of indexes) {
        messageIndexOffsets.set(channelId, BigInt(fb.length));
        fb.emit((rb) => rb.writeMessageIndex({ channelId, records }));
      }
    }
    const number = chunkCount++;
    if (f.has("chx") && !(tweak.chunkIndexSkip && tweak.chunkIndexSkip.has(number))) {
      (tweak.chunkIndexEdit ? (ci) => chunkIndexes.push(tweak.chunkIndexEdit(ci, number)) : (ci) => chunkIndexes.push(ci))({
        messageStartTime: chunk.messageStartTime,
        messageEndTime: chunk.messageEndTime,
        chunkStartOffset: BigInt(where.offset),
        chunkLength: BigInt(where.length),
        messageIndexOffsets,
        messageIndexLength: BigInt(fb.length - miStart),
        compression: "",
        compressedSize: BigInt(inner.length),
        uncompressedSize: BigInt(inner.length),
      });
    }
  };

  // Data section.
  const recs = input.records;
  const inChunks = (r) => f.has("ch") && (r.type === "Schema" || r.type === "Channel" || r.type === "Message");
  const chunkable = recs.filter(inChunks);
  let chunkAt = 0;
  const sizes = input.chunks ?? [chunkable.length];
  for (const r of recs) {
    if (inChunks(r)) {
      if (chunkable[chunkAt] === r) {
        for (const n of sizes) {
          writeChunk(chunkable.slice(chunkAt, chunkAt + n));
          chunkAt += n;
        }
      }
      continue;
    }
    if (r.type === "Attachment") {
      const { offset, length } = fb.emit((rb) => rb.writeAttachment(r));
      written.attachments.push({ ...r, offset });
      if (f.has("ax"))
        attachmentIndexes.push({
          offset: BigInt(offset),
          length: BigInt(length),
          logTime: r.logTime,
          createTime: r.createTime,
          dataSize: BigInt(r.data.length),
          name: r.name,
          mediaType: r.mediaType,
        });
    } else if (r.type === "Metadata") {
      const { offset, length } = fb.emit((rb) => rb.writeMetadata(r));
      written.metadata.push({ ...r, offset });
      if (f.has("mdx")) metadataIndexes.push({ offset: BigInt(offset), length: BigInt(length), name: r.name });
    } else {
      topLevel(r);
    }
  }
  for (const r of tweak.topLevelAfterChunks ?? []) topLevel(r);
  if (tweak.attachmentIndexAt === "metadata")
    for (const ai of attachmentIndexes) ai.offset = BigInt(written.metadata[0].offset);
  fb.emit((rb) => rb.writeDataEnd({ dataSectionCrc: crc32(fb.bytes()) }));

  // The truth, from what was written.
  const stats = {
    messageCount: BigInt(written.messages.length),
    schemaCount: new Set(written.schemas.map((s) => s.id)).size,
    channelCount: new Set(written.channels.map((c) => c.id)).size,
    attachmentCount: written.attachments.length,
    metadataCount: written.metadata.length,
    chunkCount,
    messageStartTime: written.messages.reduce((a, m) => (a === undefined || m.logTime < a ? m.logTime : a), undefined) ?? 0n,
    messageEndTime: written.messages.reduce((a, m) => (a === undefined || m.logTime > a ? m.logTime : a), undefined) ?? 0n,
    channelMessageCounts: new Map(),
  };
  for (const m of written.messages)
    stats.channelMessageCounts.set(m.channelId, (stats.channelMessageCounts.get(m.channelId) ?? 0n) + 1n);

  // Summary section.
  const summaryStart = fb.length;
  const groupsWritten = [];
  const offsets = [];
  const group = (name, opcode, emitters) => {
    if (emitters.length === 0) return;
    const start = fb.length;
    for (const e of emitters) e();
    groupsWritten.push(name);
    offsets.push({ groupOpcode: opcode, groupStart: BigInt(start), groupLength: BigInt(fb.length - start) });
  };
  const summarySchemas = f.has("rsh")
    ? written.schemas.filter((s) => !tweak.summarySchemaIds || tweak.summarySchemaIds.has(s.id))
    : [];
  const summaryChannels = f.has("rch")
    ? written.channels.filter((c) => !tweak.summaryChannelIds || tweak.summaryChannelIds.has(c.id))
    : [];
  const groups = {
    Schema: () => group("Schema", Opcode.SCHEMA, summarySchemas.map((s) => () => fb.emit((rb) => rb.writeSchema(s)))),
    Channel: () =>
      group("Channel", Opcode.CHANNEL, summaryChannels.map((c) => () => fb.emit((rb) => rb.writeChannel(c)))),
    Statistics: () =>
      f.has("st") &&
      group("Statistics", Opcode.STATISTICS, [
        () => fb.emit((rb) => rb.writeStatistics(tweak.statistics ? tweak.statistics(stats) : stats)),
      ]),
    MetadataIndex: () =>
      group("MetadataIndex", Opcode.METADATA_INDEX, metadataIndexes.map((m) => () => fb.emit((rb) => rb.writeMetadataIndex(m)))),
    AttachmentIndex: () =>
      group(
        "AttachmentIndex",
        Opcode.ATTACHMENT_INDEX,
        attachmentIndexes.map((a) => () => fb.emit((rb) => rb.writeAttachmentIndex(a))),
      ),
    ChunkIndex: () =>
      group("ChunkIndex", Opcode.CHUNK_INDEX, chunkIndexes.map((c) => () => fb.emit((rb) => rb.writeChunkIndex(c)))),
  };
  if (tweak.summaryOrder === "split-channels") {
    // Channel, Schema, Channel: the channel records are not one group.
    const [first, ...rest] = summaryChannels;
    const start = fb.length;
    fb.emit((rb) => rb.writeChannel(first));
    for (const s of summarySchemas) fb.emit((rb) => rb.writeSchema(s));
    for (const c of rest) fb.emit((rb) => rb.writeChannel(c));
    groupsWritten.push("Channel", "Schema");
    // no summary offsets for these: no group to point at
    void start;
    for (const name of ["Statistics", "MetadataIndex", "AttachmentIndex", "ChunkIndex"]) groups[name]();
  } else {
    for (const name of tweak.summaryOrder ?? ["Schema", "Channel", "Statistics", "MetadataIndex", "AttachmentIndex", "ChunkIndex"])
      groups[name]();
  }
  const hasSummary = fb.length !== summaryStart;
  let summaryOffsetStart = 0;
  if (f.has("sum") && offsets.length > 0) {
    summaryOffsetStart = fb.length;
    for (const so of offsets) fb.emit((rb) => rb.writeSummaryOffset(so));
  }
  let summaryCrc = 0;
  if (hasSummary) {
    const footerPrefix = new Bytes().u8(Opcode.FOOTER).u64(20).u64(summaryStart).u64(summaryOffsetStart).finish();
    summaryCrc = crc32Update(crc32(fb.bytes().subarray(summaryStart)), footerPrefix);
  }
  fb.emit((rb) =>
    rb.writeFooter({
      summaryStart: hasSummary ? BigInt(summaryStart) : 0n,
      summaryOffsetStart: BigInt(summaryOffsetStart),
      summaryCrc,
    }),
  );
  fb.raw(Uint8Array.from([0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a]));

  return {
    bytes: fb.bytes(),
    written,
    stats,
    chunkCount,
    summary: { groups: groupsWritten, summaryOffsets: summaryOffsetStart !== 0, summaryChannels, summarySchemas },
  };
}

// ---------------------------------------------------------------------------------------------
// Expectations.

function specViolations(f, out) {
  const v = new Set();
  const { written, summary } = out;
  const inSummaryCh = new Set(summary.summaryChannels.map((c) => c.id));
  const inSummarySc = new Set(summary.summarySchemas.map((s) => s.id));
  const channelById = new Map(written.channels.map((c) => [c.id, c]));
  if (f.has("st") && written.messages.length > 0) {
    // every channel with a message count must be in the summary
    const all = [...new Set(written.messages.map((m) => m.channelId))].every((id) => inSummaryCh.has(id));
    const allChannels = written.channels.every((c) => inSummaryCh.has(c.id));
    if (!all || !allChannels) v.add("statistics-needs-summary-channels");
  }
  if (f.has("chx") && f.has("ch")) {
    for (const m of written.messages) {
      const c = channelById.get(m.channelId);
      if (!inSummaryCh.has(m.channelId) || (c && c.schemaId !== 0 && !inSummarySc.has(c.schemaId)))
        v.add("chunk-index-needs-summary-schemas-channels");
    }
  }
  return v;
}

const jsonSchema = (s) => ({ id: s.id, name: s.name, encoding: s.encoding, data_hex: hex(s.data) });
const jsonChannel = (c) => ({
  id: c.id,
  schema_id: c.schemaId,
  topic: c.topic,
  message_encoding: c.messageEncoding,
  metadata: Object.fromEntries(c.metadata),
});
const jsonMessage = (m) => ({
  channel_id: m.channelId,
  sequence: m.sequence,
  log_time: String(m.logTime),
  publish_time: String(m.publishTime),
  data_hex: hex(m.data),
});
const jsonAttachment = (a) => ({
  name: a.name,
  media_type: a.mediaType,
  log_time: String(a.logTime),
  create_time: String(a.createTime),
  data_hex: hex(a.data),
});
const jsonMetadata = (m) => ({ name: m.name, metadata: Object.fromEntries(m.metadata) });
const jsonStats = (s) => ({
  message_count: String(s.messageCount),
  schema_count: s.schemaCount,
  channel_count: s.channelCount,
  attachment_count: s.attachmentCount,
  metadata_count: s.metadataCount,
  chunk_count: s.chunkCount,
  message_start_time: String(s.messageStartTime),
  message_end_time: String(s.messageEndTime),
  channel_message_counts: bigMap(s.channelMessageCounts),
});

function expectation(name, input, f, out, extra = {}) {
  const violations = new Set([...specViolations(f, out), ...(extra.violations ?? [])]);
  const { written } = out;
  const channelIds = new Set(written.channels.map((c) => c.id));
  return {
    name,
    file: `${name}.mcap`,
    input: input.name,
    features: FEATURES.filter((x) => f.has(x)),
    description: extra.description ?? "",
    header: { profile: "", library: LIBRARY },
    // Every record of the data section, in file order; messages: every Message record.
    schemas: written.schemas.map(jsonSchema),
    channels: written.channels.map(jsonChannel),
    messages: written.messages.map(jsonMessage),
    // Messages a reader can deliver (their channel exists somewhere in the file), file order.
    deliverable: written.messages.map((m, i) => [m, i]).filter(([m]) => channelIds.has(m.channelId)).map(([, i]) => i),
    attachments: written.attachments.map(jsonAttachment),
    metadata: written.metadata.map(jsonMetadata),
    statistics: jsonStats(out.stats),
    chunk_count: out.chunkCount,
    summary: { groups: out.summary.groups, summary_offsets: out.summary.summaryOffsets },
    // Spec rules broken (RULES ids): `uni_mcap validate` must say damaged and name each.
    violations: [...violations].sort(),
    // Other disagreements between summary and data that validate must report (words its message contains).
    index_damage: extra.indexDamage ?? [],
    // The summary's Statistics record does not tell the truth (info may repeat it).
    statistics_wrong: extra.statisticsWrong ?? false,
    size: out.bytes.length,
  };
}

// ---------------------------------------------------------------------------------------------
// The matrix.

function* combinations(input) {
  const has = (t) => input.records.some((r) => r.type === t);
  for (let mask = 0; mask < 1 << FEATURES.length; mask++) {
    const f = new Set(FEATURES.filter((_, i) => (mask >> i) & 1));
    if (f.has("ax") && !has("Attachment")) continue;
    if (f.has("mdx") && !has("Metadata")) continue;
    if (f.has("rsh") && !has("Schema")) continue;
    if (f.has("rch") && !has("Channel")) continue;
    if (!(has("Message") || has("Channel") || has("Schema")) && (f.has("ch") || f.has("chx") || f.has("mx"))) continue;
    if (f.has("sum") && !["chx", "rsh", "rch", "mdx", "ax", "st"].some((x) => f.has(x))) continue;
    if ((f.has("chx") || f.has("mx")) && !f.has("ch")) continue;
    yield f;
  }
}

// Files whose summary breaks the spec in other ways, or disagrees with the data section.
const twoChannels = {
  name: "TwoChannels",
  records: [
    schema1,
    channel1,
    message(1, 0, 3n),
    textChannel,
    message(3, 1, 1n),
    message(1, 2, 5n),
    message(3, 3, 4n),
    message(1, 4, 2n),
    message(3, 5, 6n),
  ],
  chunks: [5, 4],
};
const withoutTextChannel = {
  name: "MissingChannel",
  records: twoChannels.records.filter((r) => r !== textChannel),
  chunks: [4, 4],
};
const F = (s) => new Set(s.split(" "));
const BROKEN = [
  {
    name: "Broken-PartialChunkIndex",
    input: INPUTS[5],
    f: F("ch mx st rsh rch chx sum"),
    tweak: { chunkIndexSkip: new Set([0]) },
    description: "the chunk index lists only the second of two chunks",
    indexDamage: ["no ChunkIndex"],
  },
  {
    name: "Broken-ChunkIndexLengths",
    input: INPUTS[5],
    f: F("ch mx st rsh rch chx sum"),
    tweak: {
      chunkIndexEdit: (ci, n) => ({ ...ci, chunkLength: n === 0 ? ci.chunkLength + 16n : 0n }),
    },
    description: "the chunk index's chunk_length is 16 bytes too long for the first chunk and 0 for the second",
    indexDamage: ["ChunkIndex disagrees"],
  },
  {
    name: "Broken-PartialChannels",
    input: twoChannels,
    f: F("ch mx st rsh rch chx sum"),
    tweak: { summaryChannelIds: new Set([1]) },
    description: "the summary repeats one of the two channels; statistics count both",
  },
  {
    name: "Broken-MissingChannel",
    input: withoutTextChannel,
    f: F("ch mx st rsh rch chx sum"),
    description: "three messages on channel 3, which has no Channel record anywhere",
    violations: ["message-channel-missing"],
  },
  {
    name: "Broken-ChannelAfterMessage",
    input: { name: "ChannelAfterMessage", records: [schema1, message(1, 0, 1n), channel1, message(1, 1, 2n)] },
    f: F("st rsh rch sum"),
    description: "unchunked: a message comes before its Channel record",
    violations: ["channel-before-message"],
  },
  {
    name: "Broken-UngroupedSummary",
    input: twoChannels,
    f: F("ch mx st rsh rch chx"),
    tweak: { summaryOrder: "split-channels" },
    description: "summary: Channel, Schema, Channel (not grouped by opcode)",
    violations: ["summary-grouped-by-opcode"],
  },
  {
    name: "Broken-StatisticsBeforeChannels",
    input: twoChannels,
    f: F("ch mx st rsh rch chx sum"),
    tweak: { summaryOrder: ["Schema", "Statistics", "Channel", "ChunkIndex"] },
    description: "the Statistics record comes before the summary's Channel records",
    violations: ["statistics-needs-summary-channels"],
  },
  {
    name: "Broken-AttachmentIndexWrong",
    input: { name: "AttachmentAndMetadata", records: [attachment, metadata] },
    f: F("st ax mdx sum"),
    tweak: { attachmentIndexAt: "metadata" },
    description: "the AttachmentIndex points at the Metadata record",
    indexDamage: ["AttachmentIndex"],
  },
  {
    name: "Broken-MissingSchema",
    input: {
      name: "MissingSchema",
      records: [{ ...channel1, schemaId: 7 }, message(1, 0, 1n), message(1, 1, 2n)],
    },
    f: F("ch mx st rch chx sum"),
    description: "the channel refers to schema 7, which is not in the file",
    violations: ["channel-schema-missing"],
  },
  {
    name: "Broken-StatisticsWrong",
    input: INPUTS[5],
    f: F("ch mx st rsh rch chx sum"),
    tweak: {
      statistics: (s) => ({
        ...s,
        messageCount: s.messageCount - 3n,
        channelMessageCounts: new Map([[1, s.messageCount - 3n]]),
      }),
    },
    description: "the statistics count 7 of the 10 messages",
    indexDamage: ["Statistics disagree"],
    statisticsWrong: true,
  },
  {
    name: "Broken-MessageOutsideChunks",
    input: INPUTS[5],
    f: F("ch mx st rsh rch chx sum"),
    tweak: { topLevelAfterChunks: [message(1, 10, 5n)] },
    description: "chunk indexes, and one more message outside the chunks (allowed: 'should' be in chunks)",
  },
];

// ---------------------------------------------------------------------------------------------
// Read back with @mcap/core's McapStreamReader: it must see exactly the expected records.

function streamCheck(bytes, exp) {
  if (exp.violations.includes("message-channel-missing") || exp.violations.includes("channel-before-message")) {
    // McapStreamReader refuses a message before its channel: count them with the own byte-level scanner.
    const l = layout(bytes);
    const messages = [...(l.topMessages ?? []), ...l.chunks.flatMap((c) => c.messages)];
    if (!l.complete || messages.length !== exp.messages.length)
      throw new Error(`${exp.name}: byte-level scan finds ${messages.length} messages`);
    return;
  }
  const reader = new McapStreamReader({ validateCrcs: true });
  reader.append(bytes);
  const got = { schemas: [], channels: [], messages: [], attachments: [], metadata: [] };
  let dataEnd = false;
  for (let r; (r = reader.nextRecord()); ) {
    if (r.type === "DataEnd") dataEnd = true;
    if (dataEnd) continue; // the summary's repeated records are not data
    if (r.type === "Schema") got.schemas.push(jsonSchema(r));
    else if (r.type === "Channel") got.channels.push(jsonChannel(r));
    else if (r.type === "Message") got.messages.push(jsonMessage(r));
    else if (r.type === "Attachment") got.attachments.push(jsonAttachment(r));
    else if (r.type === "Metadata") got.metadata.push(jsonMetadata(r));
  }
  if (!reader.done()) throw new Error(`${exp.name}: McapStreamReader did not reach the end`);
  for (const k of Object.keys(got))
    if (JSON.stringify(got[k]) !== JSON.stringify(exp[k]))
      throw new Error(`${exp.name}: McapStreamReader ${k}: ${JSON.stringify(got[k])} vs ${JSON.stringify(exp[k])}`);
}

// ---------------------------------------------------------------------------------------------

mkdirSync(OUT, { recursive: true });
for (const old of readdirSync(OUT)) if (old.endsWith(".mcap") || old.endsWith(".json")) rmSync(join(OUT, old));
const list = [];
const emit = (name, input, f, tweak, extra) => {
  const out = writeFile(input, f, tweak);
  const exp = expectation(name, input, f, out, extra);
  if (CHECK) streamCheck(out.bytes, exp);
  writeFileSync(join(OUT, exp.file), out.bytes);
  writeFileSync(join(OUT, `${name}.json`), prettyJson(exp, 2) + "\n");
  list.push({ name, file: exp.file, matrix: !name.startsWith("Broken-"), violations: exp.violations });
};
for (const input of INPUTS)
  for (const f of combinations(input)) emit([input.name, ...[...f].sort()].join("-"), input, f, {}, {});
for (const b of BROKEN) emit(b.name, b.input, b.f, b.tweak ?? {}, b);

const matrix = list.filter((x) => x.matrix);
writeFileSync(
  join(OUT, "matrix.json"),
  prettyJson(
    {
      generator: "gen_matrix.mjs",
      features: FEATURES,
      rules: RULES,
      matrix_files: matrix.length,
      matrix_files_following_every_must: matrix.filter((x) => x.violations.length === 0).length,
      files: list,
    },
    2,
  ) + "\n",
);
console.log(
  `gen_matrix: ${list.length} files in ${OUT} (${matrix.length} matrix, ` +
    `${matrix.filter((x) => x.violations.length === 0).length} following every MUST; ${list.length - matrix.length} broken)` +
    (CHECK ? ", all read back by McapStreamReader" : ""),
);
