#!/usr/bin/env node
// Reads an MCAP file with @mcap/core and prints one JSON object to stdout:
//   {file, reader, profile, library, schemas, channels, messages, attachments, metadata,
//    statistics, chunks, data_section_crc}
// Usage: node read_mcap.mjs FILE
//
// McapIndexedReader (zstd and lz4 decompress handlers, CRCs validated) reads the summary, the
// messages (through the chunk and message indexes, in log-time order), the attachments and the
// metadata (through their indexes). Two kinds of valid file have no chunk index to read messages
// through; for these the messages (and, without a summary, everything else) come from
// McapStreamReader scanning the file, and "reader" says so:
//   - a file without a summary (footer summary_start = 0): reader "stream (no summary)";
//   - an unchunked file (summary without ChunkIndex records although it has messages):
//     reader "indexed + stream (unchunked)".
// Anything @mcap/core rejects (truncated file, bad CRC, bad index, ...) ends with exit status 1
// and the error on stderr; so does a DataEnd data_section_crc (when not 0) that does not match the
// data section (@mcap/core itself does not check that one). Used to check that files written by the C++ writer read back.
//
// Output conventions: times are decimal strings of nanoseconds; data is lowercase hex; metadata
// maps are objects in file order; messages are in log-time order (ties as @mcap/core yields them;
// in the stream cases a stable sort of file order by log time).

import { open } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { compressionReady, crc32, decompressHandlers, hex, sha256 } from "./lib.mjs";

const file = process.argv[2];
if (!file || process.argv.length > 3) {
  console.error("usage: node read_mcap.mjs FILE");
  process.exit(2);
}

const s = (v) => v.toString();
const obj = (map) => Object.fromEntries(map);

function schemaOut(x) {
  return { id: x.id, name: x.name, encoding: x.encoding, data_sha256: sha256(x.data), data_size: x.data.length, data_hex: hex(x.data) };
}
function channelOut(x) {
  return { id: x.id, topic: x.topic, message_encoding: x.messageEncoding, schema_id: x.schemaId, metadata: obj(x.metadata) };
}
function messageOut(x, channels) {
  return {
    channel_id: x.channelId,
    topic: channels.get(x.channelId)?.topic ?? null,
    sequence: x.sequence,
    log_time: s(x.logTime),
    publish_time: s(x.publishTime),
    data_hex: hex(x.data),
  };
}
function attachmentOut(x) {
  return { name: x.name, media_type: x.mediaType, log_time: s(x.logTime), create_time: s(x.createTime), data_hex: hex(x.data) };
}
function metadataOut(x) {
  return { name: x.name, metadata: obj(x.metadata) };
}
function statisticsOut(x) {
  if (!x) return null;
  return {
    message_count: s(x.messageCount),
    schema_count: x.schemaCount,
    channel_count: x.channelCount,
    attachment_count: x.attachmentCount,
    metadata_count: x.metadataCount,
    chunk_count: x.chunkCount,
    message_start_time: s(x.messageStartTime),
    message_end_time: s(x.messageEndTime),
    channel_message_counts: Object.fromEntries(
      [...x.channelMessageCounts].sort((a, b) => a[0] - b[0]).map(([k, v]) => [String(k), s(v)]),
    ),
  };
}

/** every record of the file through McapStreamReader (chunks decompressed, CRCs validated) */
function streamRecords(bytes) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  const out = [];
  for (let r; (r = reader.nextRecord()); ) out.push(r);
  if (!reader.done()) throw new Error(`file ends inside a record (${reader.bytesRemaining()} bytes left unparsed)`);
  return out;
}

async function main() {
  await compressionReady();
  const fh = await open(file, "r");
  try {
    const { size } = await fh.stat();
    const readable = {
      size: async () => BigInt(size),
      read: async (offset, length) => {
        if (offset + length > BigInt(size)) throw new Error(`read past end of file (${offset} + ${length} > ${size})`);
        const buf = new Uint8Array(Number(length));
        const { bytesRead } = await fh.read(buf, 0, buf.length, Number(offset));
        if (bytesRead !== buf.length) throw new Error(`short read at ${offset}`);
        return buf;
      },
    };
    let indexed;
    try {
      indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    } catch (err) {
      if (!/File is not indexed/.test(String(err?.message))) throw err;
    }
    const result = { file };
    if (!indexed) {
      // valid file without summary: scan it
      const bytes = await readable.read(0n, BigInt(size));
      const records = streamRecords(bytes);
      const header = records.find((r) => r.type === "Header");
      const channels = new Map();
      const schemas = new Map();
      for (const r of records) {
        if (r.type === "Schema" && !schemas.has(r.id)) schemas.set(r.id, r);
        if (r.type === "Channel" && !channels.has(r.id)) channels.set(r.id, r);
      }
      const messages = records.filter((r) => r.type === "Message");
      messages.sort((a, b) => (a.logTime < b.logTime ? -1 : a.logTime > b.logTime ? 1 : 0));
      const dataEnd = records.find((r) => r.type === "DataEnd");
      Object.assign(result, {
        reader: "stream (no summary)",
        profile: header.profile,
        library: header.library,
        schemas: [...schemas.values()].sort((a, b) => a.id - b.id).map(schemaOut),
        channels: [...channels.values()].sort((a, b) => a.id - b.id).map(channelOut),
        messages: messages.map((m) => messageOut(m, channels)),
        attachments: records.filter((r) => r.type === "Attachment").map(attachmentOut),
        metadata: records.filter((r) => r.type === "Metadata").map(metadataOut),
        statistics: null,
        chunks: null,
        data_section_crc: dataEndCrc(bytes, dataEnd, records),
      });
    } else {
      const r = indexed;
      let messages = [];
      let readerName = "indexed";
      for await (const m of r.readMessages({ validateCrcs: true })) messages.push(m);
      const hasMessages = r.statistics ? r.statistics.messageCount > 0n : true;
      if (r.chunkIndexes.length === 0 && hasMessages) {
        // unchunked: messages are top-level records; the summary cannot lead to them
        const bytes = await readable.read(0n, BigInt(size));
        messages = streamRecords(bytes).filter((x) => x.type === "Message");
        messages.sort((a, b) => (a.logTime < b.logTime ? -1 : a.logTime > b.logTime ? 1 : 0));
        readerName = "indexed + stream (unchunked)";
      }
      const attachments = [];
      for await (const a of r.readAttachments({ validateCrcs: true })) attachments.push(a);
      const metadata = [];
      for await (const m of r.readMetadata()) metadata.push(m);
      const dataEndOffset = r.dataEndOffset;
      let dataCrc = { stored: r.dataSectionCrc ?? 0, computed: null, ok: null };
      if (r.dataSectionCrc !== undefined) {
        const head = await readable.read(0n, dataEndOffset);
        dataCrc.computed = crc32(head);
        dataCrc.ok = dataCrc.computed === r.dataSectionCrc;
      }
      Object.assign(result, {
        reader: readerName,
        profile: r.header.profile,
        library: r.header.library,
        schemas: [...r.schemasById.values()].sort((a, b) => a.id - b.id).map(schemaOut),
        channels: [...r.channelsById.values()].sort((a, b) => a.id - b.id).map(channelOut),
        messages: messages.map((m) => messageOut(m, r.channelsById)),
        attachments: attachments.map(attachmentOut),
        metadata: metadata.map(metadataOut),
        statistics: statisticsOut(r.statistics),
        chunks: r.chunkIndexes.map((c) => ({
          offset: s(c.chunkStartOffset),
          length: s(c.chunkLength),
          compression: c.compression,
          compressed_size: s(c.compressedSize),
          uncompressed_size: s(c.uncompressedSize),
          message_start_time: s(c.messageStartTime),
          message_end_time: s(c.messageEndTime),
          message_index_channels: [...c.messageIndexOffsets.keys()].sort((a, b) => a - b),
        })),
        data_section_crc: dataCrc,
      });
    }
    if (result.data_section_crc.ok === false) {
      throw new Error(`DataEnd data_section_crc ${result.data_section_crc.stored} != crc32 of the data section ${result.data_section_crc.computed}`);
    }
    process.stdout.write(JSON.stringify(result) + "\n");
  } finally {
    await fh.close();
  }
}

/** DataEnd's stored CRC vs crc32 of everything before the DataEnd record (stream case) */
function dataEndCrc(bytes, dataEnd, records) {
  if (!dataEnd) return { stored: null, computed: null, ok: null };
  if (dataEnd.dataSectionCrc === 0) return { stored: 0, computed: null, ok: null };
  // DataEnd is 13 bytes; it is followed by the (empty) summary and the 29-byte Footer + 8-byte magic
  const footer = records.find((r) => r.type === "Footer");
  const end = footer && footer.summaryStart === 0n ? bytes.length - 8 - 29 - 13 : null;
  if (end === null || bytes[end] !== 0x0f) return { stored: dataEnd.dataSectionCrc, computed: null, ok: null };
  const computed = crc32(bytes.subarray(0, end));
  return { stored: dataEnd.dataSectionCrc, computed, ok: computed === dataEnd.dataSectionCrc };
}

main().catch((err) => {
  console.error(`read_mcap: ${file}: ${err?.message ?? err}`);
  process.exit(1);
});
