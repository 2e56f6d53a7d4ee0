#!/usr/bin/env node
// Self check of the fixtures and the manifest. Usage: node self_check.mjs [OUTDIR]
//
// Without OUTDIR: runs gen_fixtures.mjs twice into two temporary folders, checks that both runs
// wrote byte-identical files, then checks the first. With OUTDIR: checks the fixtures there.
// Checks, per fixture of manifest.json:
//   - size and sha256; the manifest's counts agree with its own lists;
//   - undamaged files: read_mcap.mjs (McapIndexedReader) reads exactly what the manifest says
//     (profile, schemas, channels, messages, attachments, metadata, statistics, chunks, data CRC),
//     McapStreamReader yields the manifest's messages in file order, and every `decoded` entry
//     decodes (JSON / protobufjs from the file's own FileDescriptorSet / rosmsg-serialization from
//     the file's own ros1msg text) to the stated values; FileDescriptorProto dependency lists and
//     ROS md5sums (via @foxglove/rosmsg's md5) are as stated;
//   - damaged files: read_mcap.mjs exits 1, and McapStreamReader recovers exactly the manifest's
//     messages (truncated files), or rejects exactly the stated chunk (bad_chunk_crc.mcap).
// Prints one line per check group and "N passed, M failed"; exits 1 if anything failed.

import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, readdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";
import { McapIndexedReader, McapStreamReader, TempBuffer } from "@mcap/core";
import { compressionReady, decompressHandlers, hex, sha256, b64 } from "./lib.mjs";
import { decodeFileDescriptorSet, protoTypeFromSet } from "./schemas.mjs";

const require = createRequire(import.meta.url);
const { MessageReader } = require("@foxglove/rosmsg-serialization");
const rosmsg = require("@foxglove/rosmsg");

const HERE = dirname(fileURLToPath(import.meta.url));
let passed = 0;
let failed = 0;
function ok(cond, what) {
  if (cond) passed++;
  else {
    failed++;
    console.log(`FAIL ${what}`);
  }
  return cond;
}
function eqJson(a, b, what) {
  const ja = JSON.stringify(a);
  const jb = JSON.stringify(b);
  if (ok(ja === jb, what)) return;
  if (Array.isArray(a) && Array.isArray(b)) {
    const i = a.findIndex((x, k) => JSON.stringify(x) !== JSON.stringify(b[k]));
    const at = i < 0 ? Math.min(a.length, b.length) : i;
    console.log(`  lengths ${a.length} / ${b.length}; first difference at [${at}]`);
    console.log(`  expected ${JSON.stringify(a[at])?.slice(0, 300)}\n  got      ${JSON.stringify(b[at])?.slice(0, 300)}`);
  } else console.log(`  expected ${ja.slice(0, 300)}\n  got      ${jb.slice(0, 300)}`);
}

/** deep equality ignoring object key order; typed arrays compare as arrays */
function norm(v) {
  if (ArrayBuffer.isView(v)) return Array.from(v);
  if (Array.isArray(v)) return v.map(norm);
  if (v && typeof v === "object") {
    return Object.fromEntries(Object.keys(v).sort().map((k) => [k, norm(v[k])]));
  }
  if (typeof v === "bigint") return Number(v);
  return v;
}
const deepEq = (a, b) => JSON.stringify(norm(a)) === JSON.stringify(norm(b));

const msgKey = (m) => `${m.log_time.padStart(20, "0")} ${String(m.channel_id).padStart(5, "0")} ${String(m.sequence).padStart(10, "0")} ${m.data_hex}`;
const sortMsgs = (a) => [...a].sort((x, y) => (msgKey(x) < msgKey(y) ? -1 : msgKey(x) > msgKey(y) ? 1 : 0));

function runReader(file) {
  try {
    const out = execFileSync(process.execPath, [join(HERE, "read_mcap.mjs"), file], {
      maxBuffer: 256 * 1024 * 1024,
      stdio: ["ignore", "pipe", "pipe"],
    });
    return { rc: 0, json: JSON.parse(out.toString()) };
  } catch (e) {
    return { rc: e.status ?? -1, stderr: String(e.stderr) };
  }
}

function streamMessages(bytes, validateCrcs) {
  const r = new McapStreamReader({ decompressHandlers, validateCrcs });
  r.append(bytes);
  const msgs = [];
  const channels = new Map();
  let error = null;
  try {
    for (let rec; (rec = r.nextRecord()); ) {
      if (rec.type === "Channel") channels.set(rec.id, rec);
      if (rec.type === "Message") msgs.push(rec);
    }
  } catch (e) {
    error = e;
  }
  const entry = (m) => ({
    channel_id: m.channelId,
    topic: channels.get(m.channelId)?.topic,
    sequence: m.sequence,
    log_time: m.logTime.toString(),
    publish_time: m.publishTime.toString(),
    data_hex: hex(m.data),
  });
  return { messages: msgs.map(entry), error, done: r.done() };
}

function checkDecoded(fx, read) {
  const schemas = new Map(read.schemas.map((s) => [s.id, s]));
  const channels = new Map(read.channels.map((c) => [c.id, c]));
  const cache = new Map();
  let bad = 0;
  for (const d of fx.decoded) {
    const m = fx.messages[d.index];
    const data = Buffer.from(m.data_hex, "hex");
    const ch = channels.get(m.channel_id);
    const sc = schemas.get(ch.schema_id);
    let value;
    if (ch.message_encoding === "json") value = JSON.parse(data.toString("utf8"));
    else if (ch.message_encoding === "protobuf") {
      if (!cache.has(sc.id)) cache.set(sc.id, protoTypeFromSet(Buffer.from(sc.data_hex, "hex"), sc.name));
      const T = cache.get(sc.id);
      value = T.toObject(T.decode(data), { longs: Number, bytes: String, enums: Number, defaults: false });
    } else if (ch.message_encoding === "ros1") {
      if (!cache.has(sc.id)) cache.set(sc.id, new MessageReader(rosmsg.parse(Buffer.from(sc.data_hex, "hex").toString("utf8"))));
      value = cache.get(sc.id).readMessage(data);
    } else throw new Error(`no decoder for ${ch.message_encoding}`);
    if (!deepEq(value, d.value)) {
      bad++;
      if (bad <= 3) console.log(`  decoded #${d.index} ${JSON.stringify(norm(value)).slice(0, 300)}\n  manifest   ${JSON.stringify(norm(d.value)).slice(0, 300)}`);
    }
  }
  ok(bad === 0, `${fx.file}: ${fx.decoded.length} decoded values (${bad} differ)`);
}

function checkDescriptorDeps(fx, read) {
  for (const s of read.schemas.filter((x) => x.encoding === "protobuf")) {
    const set = decodeFileDescriptorSet(Buffer.from(s.data_hex, "hex"));
    const m = fx.schemas.find((x) => x.id === s.id);
    const files = set.file.map((f) => f.name);
    eqJson(m.descriptor_files, files, `${fx.file}: schema ${s.name} descriptor files`);
    // which files each file really needs: the files defining the types its fields reference
    const definedIn = {};
    for (const f of set.file) for (const t of f.messageType ?? []) definedIn[`.${f.package}.${t.name}`] = f.name;
    for (const f of set.file) {
      const needs = new Set();
      const walk = (t) => {
        for (const fd of t.field ?? []) if (fd.typeName && definedIn[fd.typeName] && definedIn[fd.typeName] !== f.name) needs.add(definedIn[fd.typeName]);
        for (const n of t.nestedType ?? []) walk(n);
      };
      for (const t of f.messageType ?? []) walk(t);
      const deps = f.dependency ?? [];
      const expectDeps = fx.file.includes("nodeps") ? [] : [...needs].sort();
      eqJson(expectDeps, [...deps].sort(), `${fx.file}: ${f.name} dependency list`);
      eqJson(m.descriptor_dependencies[f.name], deps, `${fx.file}: ${f.name} dependency list as in manifest`);
    }
  }
}

function checkUndamaged(fx, bytes, read) {
  ok(read.rc === 0, `${fx.file}: read_mcap.mjs reads it${read.rc ? ` (rc ${read.rc}: ${read.stderr?.trim()})` : ""}`);
  if (read.rc !== 0) return;
  const r = read.json;
  eqJson(fx.profile, r.profile, `${fx.file}: profile`);
  if (fx.library) eqJson(fx.library, r.library, `${fx.file}: library`);
  eqJson(
    [...fx.schemas].sort((a, b) => a.id - b.id).map(({ id, name, encoding, data_sha256, data_size }) => ({ id, name, encoding, data_sha256, data_size })),
    r.schemas.map(({ id, name, encoding, data_sha256, data_size }) => ({ id, name, encoding, data_sha256, data_size })),
    `${fx.file}: schemas`,
  );
  for (const s of fx.schemas.filter((x) => x.data_text !== undefined)) {
    const got = r.schemas.find((x) => x.id === s.id);
    ok(got && Buffer.from(got.data_hex, "hex").toString("utf8") === s.data_text, `${fx.file}: schema ${s.id} data_text`);
  }
  eqJson([...fx.channels].sort((a, b) => a.id - b.id), r.channels, `${fx.file}: channels`);
  eqJson(sortMsgs(fx.messages), sortMsgs(r.messages), `${fx.file}: ${fx.messages.length} messages`);
  ok(r.messages.every((m, i) => i === 0 || BigInt(r.messages[i - 1].log_time) <= BigInt(m.log_time)), `${fx.file}: read in log-time order`);
  eqJson(fx.attachments, r.attachments, `${fx.file}: attachments`);
  eqJson(fx.metadata, r.metadata, `${fx.file}: metadata`);
  eqJson(fx.statistics, r.statistics, `${fx.file}: statistics`);
  if (r.chunks) eqJson(fx.chunk_compressions, r.chunks.map((c) => c.compression), `${fx.file}: chunk compressions (chunk indexes)`);
  ok(r.data_section_crc.ok !== false, `${fx.file}: data section CRC`);
  const st = streamMessages(bytes, true);
  ok(st.error === null && st.done, `${fx.file}: McapStreamReader reads to the end${st.error ? ` (${st.error.message})` : ""}`);
  eqJson(fx.messages, st.messages, `${fx.file}: McapStreamReader messages in file order`);
  if (fx.decoded) checkDecoded(fx, r);
  if (fx.schemas.some((s) => s.descriptor_dependencies)) checkDescriptorDeps(fx, r);
  if (fx.ros1_md5sums) {
    for (const s of r.schemas) {
      const md5 = rosmsg.md5(rosmsg.parse(Buffer.from(s.data_hex, "hex").toString("utf8")));
      eqJson(fx.ros1_md5sums[s.name], md5, `${fx.file}: md5 of ${s.name} (@foxglove/rosmsg)`);
      for (const c of r.channels.filter((x) => x.schema_id === s.id && x.metadata.md5sum !== undefined)) {
        eqJson(md5, c.metadata.md5sum, `${fx.file}: channel ${c.topic} md5sum metadata`);
      }
    }
    ok(r.channels.some((c) => Object.keys(c.metadata).length === 0), `${fx.file}: a channel without metadata`);
  }
}

async function checkDamaged(fx, bytes, read) {
  ok(read.rc === 1, `${fx.file}: read_mcap.mjs exits 1 (rc ${read.rc})`);
  ok(fx.recoverable_message_count === fx.messages.length, `${fx.file}: recoverable_message_count = messages listed`);
  if (fx.bad_chunk_index === undefined) {
    const st = streamMessages(bytes, true);
    ok(st.error === null && !st.done, `${fx.file}: McapStreamReader stops at the cut without error${st.error ? ` (${st.error.message})` : ""}`);
    eqJson(fx.messages, st.messages, `${fx.file}: McapStreamReader recovers the ${fx.messages.length} listed messages`);
    return;
  }
  const all = streamMessages(bytes, false);
  ok(all.error === null && all.done && all.messages.length === fx.original_message_count, `${fx.file}: without CRC checks all ${fx.original_message_count} messages read`);
  const upTo = streamMessages(bytes, true);
  ok(upTo.error && /CRC/i.test(upTo.error.message), `${fx.file}: CRC check rejects a chunk (${upTo.error?.message})`);
  const before = upTo.messages.length;
  const kept = [...all.messages.slice(0, before), ...all.messages.slice(before + fx.bad_chunk_message_count)];
  eqJson(fx.messages, kept, `${fx.file}: messages outside the bad chunk`);
  const reader = await McapIndexedReader.Initialize({ readable: new TempBuffer(bytes), decompressHandlers });
  const ci = reader.chunkIndexes[fx.bad_chunk_index];
  ok(ci && Number(ci.chunkStartOffset) === fx.bad_chunk_offset, `${fx.file}: bad_chunk_offset is chunk index ${fx.bad_chunk_index}'s offset`);
  const stored = new DataView(bytes.buffer, bytes.byteOffset).getUint32(fx.bad_chunk_crc_field_offset, true);
  ok(stored === fx.bad_chunk_stored_crc, `${fx.file}: stored crc at bad_chunk_crc_field_offset`);
  let n = 0;
  for await (const _ of reader.readMessages({ validateCrcs: false })) n++;
  ok(n === fx.original_message_count, `${fx.file}: McapIndexedReader without CRC checks reads ${n}`);
}

async function checkDir(dir) {
  const manifest = JSON.parse(readFileSync(join(dir, "manifest.json"), "utf8"));
  const listed = new Set(manifest.fixtures.map((f) => f.file));
  const onDisk = readdirSync(dir).filter((f) => f.endsWith(".mcap"));
  eqJson([...listed].sort(), onDisk.sort(), "manifest lists exactly the .mcap files");
  for (const fx of manifest.fixtures) {
    const [p0, f0] = [passed, failed];
    const bytes = new Uint8Array(readFileSync(join(dir, fx.file)));
    ok(bytes.length === fx.size && sha256(bytes) === fx.sha256, `${fx.file}: size and sha256`);
    ok(fx.message_count === fx.messages.length, `${fx.file}: message_count = messages listed`);
    ok(fx.chunk_count === fx.chunk_compressions.length, `${fx.file}: chunk_count = chunk_compressions listed`);
    ok(fx.chunk_message_counts.length === fx.chunk_count, `${fx.file}: chunk_message_counts listed per chunk`);
    if (fx.bad_chunk_index === undefined) {
      ok(fx.chunk_count === 0 || fx.chunk_message_counts.reduce((x, y) => x + y, 0) === fx.message_count, `${fx.file}: chunk_message_counts add up to message_count`);
    } else {
      ok(fx.chunk_message_counts[fx.bad_chunk_index] === fx.bad_chunk_message_count, `${fx.file}: bad_chunk_message_count`);
    }
    if (fx.statistics) ok(fx.statistics.message_count === String(fx.message_count), `${fx.file}: statistics.message_count`);
    const read = runReader(join(dir, fx.file));
    if (fx.damaged) await checkDamaged(fx, bytes, read);
    else checkUndamaged(fx, bytes, read);
    const extra = fx.damaged ? `recoverable ${fx.recoverable_message_count}/${fx.original_message_count}` : `${fx.message_count} messages${fx.decoded ? `, ${fx.decoded.length} decoded` : ""}`;
    console.log(`${failed === f0 ? "ok  " : "FAIL"} ${fx.file.padEnd(27)} ${String(passed - p0).padStart(3)} checks passed, ${failed - f0} failed (${extra})`);
  }
  return manifest;
}

await compressionReady();
let dir = process.argv[2];
const temps = [];
if (!dir) {
  const a = mkdtempSync(join(tmpdir(), "mcap-fx-a-"));
  const b = mkdtempSync(join(tmpdir(), "mcap-fx-b-"));
  temps.push(a, b);
  for (const d of [a, b]) execFileSync(process.execPath, [join(HERE, "gen_fixtures.mjs"), d], { stdio: ["ignore", "ignore", "inherit"] });
  const files = readdirSync(a).sort();
  eqJson(files, readdirSync(b).sort(), "both runs wrote the same files");
  let same = 0;
  for (const f of files) if (Buffer.compare(readFileSync(join(a, f)), readFileSync(join(b, f))) === 0) same++;
  if (ok(same === files.length, `two generator runs byte-identical (${same}/${files.length} files)`)) {
    console.log(`ok   two generator runs wrote byte-identical files (${files.length} files)`);
  }
  dir = a;
}
try {
  const m = await checkDir(dir);
  console.log(`checked ${m.fixtures.length} fixtures in ${dir}`);
} catch (e) {
  failed++;
  console.log(`FAIL ${e.stack ?? e}`);
} finally {
  for (const t of temps) rmSync(t, { recursive: true, force: true });
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
