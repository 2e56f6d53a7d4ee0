#!/usr/bin/env node
// Benchmark baseline: reads all messages of FILE with @mcap/core's McapIndexedReader (zstd and
// lz4 handlers, CRCs validated, as read_mcap.mjs does) and prints one JSON object:
//   {file, seconds_per_run: [...], warmup_runs, messages, message_bytes, uncompressed_bytes,
//    compressed_bytes, file_bytes, node}
// Usage: node bench_read.mjs FILE [--repeat N] [--warmup W]   (defaults: N = 5, W = 1)
//
// One run = open the file, McapIndexedReader.Initialize (footer, summary), read every message
// in log-time order through the chunk/message indexes, touch each message's data, close. Runs
// read from the file (the page cache is warm after the warm-up run). The median is left to the
// caller. uncompressed_bytes = sum of the chunks' uncompressed_size (from the chunk indexes);
// compressed_bytes = sum of their compressed_size; message_bytes = sum of message data lengths.
// The file must have a summary with chunk indexes (exit 1 otherwise).

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { compressionReady, decompressHandlers } from "./lib.mjs";

function usage() {
  console.error("usage: node bench_read.mjs FILE [--repeat N] [--warmup W]");
  process.exit(2);
}

const args = process.argv.slice(2);
let file;
let repeat = 5;
let warmup = 1;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--repeat") repeat = Number(args[++i]);
  else if (args[i] === "--warmup") warmup = Number(args[++i]);
  else if (!file && !args[i].startsWith("--")) file = args[i];
  else usage();
}
if (!file || !Number.isInteger(repeat) || repeat < 1 || !Number.isInteger(warmup) || warmup < 0) usage();

async function readAll() {
  const fh = await open(file, "r");
  try {
    const { size } = await fh.stat();
    const readable = {
      size: async () => BigInt(size),
      read: async (offset, length) => {
        const buf = new Uint8Array(Number(length));
        const { bytesRead } = await fh.read(buf, 0, buf.length, Number(offset));
        if (bytesRead !== buf.length) throw new Error(`short read at ${offset}`);
        return buf;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    if (reader.chunkIndexes.length === 0 && (reader.statistics?.messageCount ?? 1n) > 0n) {
      throw new Error("file has no chunk indexes: McapIndexedReader cannot read its messages");
    }
    let messages = 0;
    let messageBytes = 0;
    let checksum = 0;
    for await (const m of reader.readMessages({ validateCrcs: true })) {
      messages++;
      messageBytes += m.data.byteLength;
      if (m.data.byteLength > 0) checksum = (checksum + m.data[m.data.byteLength - 1]) | 0;
    }
    let uncompressed = 0n;
    let compressed = 0n;
    for (const c of reader.chunkIndexes) {
      uncompressed += c.uncompressedSize;
      compressed += c.compressedSize;
    }
    return { messages, messageBytes, uncompressed, compressed, size, checksum };
  } finally {
    await fh.close();
  }
}

try {
  await compressionReady();
  for (let i = 0; i < warmup; i++) await readAll();
  const seconds = [];
  let last;
  for (let i = 0; i < repeat; i++) {
    const t0 = process.hrtime.bigint();
    last = await readAll();
    const t1 = process.hrtime.bigint();
    seconds.push(Number(t1 - t0) / 1e9);
  }
  process.stdout.write(
    JSON.stringify({
      file,
      seconds_per_run: seconds,
      warmup_runs: warmup,
      messages: last.messages,
      message_bytes: last.messageBytes,
      uncompressed_bytes: Number(last.uncompressed),
      compressed_bytes: Number(last.compressed),
      file_bytes: last.size,
      node: process.version,
    }) + "\n",
  );
} catch (err) {
  console.error(`bench_read: ${file}: ${err?.message ?? err}`);
  process.exit(1);
}
