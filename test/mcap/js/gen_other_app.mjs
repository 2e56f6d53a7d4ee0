#!/usr/bin/env node
// Writes a phone recording in "the other app's" conventions (config/recording_profile_other_app.yaml) with
// @mcap/core's McapWriter, an implementation independent of ours, and a JSON file of everything it wrote, for
// test/check_recording_to_bag.py to compare mcap_to_bag's bag against.
//
// Conventions of that app (docs/recording-profile.md, "Another app"): JSON channels with Foxglove JSON schemas;
// RGB on /rgb, intrinsics on /camera_info; depth /depth as 16UC1 millimetres (0 and 65535 = no depth), rows padded;
// confidence /depth_confidence mono8; the pose as a FrameTransform world -> phone on /tf in REP-103 axes (plus a
// transform to another child, which readers must ignore); sensor_msgs/Imu in ros1 encoding on /imu (body axes);
// /location LocationFix; /microphone RawAudio; metadata "recording". Its own clock (log_time = capture time).
//
// Usage: node gen_other_app.mjs OUT.mcap OUT.json
import { writeFileSync } from "node:fs";
import { McapWriter } from "@mcap/core";
import { MemWritable, Rng, b64, compress, compressionReady, nsToTime, utf8 } from "./lib.mjs";
import { ROS1_EXPECTED_MD5, ros1FullText } from "./schemas.mjs";

const [outMcap, outJson] = process.argv.slice(2);
if (!outMcap || !outJson) {
  console.error("usage: node gen_other_app.mjs OUT.mcap OUT.json");
  process.exit(2);
}

// Minimal JSON Schemas in the Foxglove shape: bytes fields are base64 strings.
const time = { type: "object", properties: { sec: { type: "integer" }, nsec: { type: "integer" } } };
const bytes = { type: "string", contentEncoding: "base64" };
const SCHEMAS = {
  "foxglove.CompressedImage": { timestamp: time, frame_id: { type: "string" }, data: bytes, format: { type: "string" } },
  "foxglove.RawImage": {
    timestamp: time, frame_id: { type: "string" }, width: { type: "integer" }, height: { type: "integer" },
    encoding: { type: "string" }, step: { type: "integer" }, data: bytes,
  },
  "foxglove.CameraCalibration": {
    timestamp: time, frame_id: { type: "string" }, width: { type: "integer" }, height: { type: "integer" },
    distortion_model: { type: "string" }, D: { type: "array" }, K: { type: "array" }, R: { type: "array" },
    P: { type: "array" },
  },
  "foxglove.FrameTransform": {
    timestamp: time, parent_frame_id: { type: "string" }, child_frame_id: { type: "string" },
    translation: { type: "object" }, rotation: { type: "object" },
  },
  "foxglove.LocationFix": {
    timestamp: time, frame_id: { type: "string" }, latitude: { type: "number" }, longitude: { type: "number" },
    altitude: { type: "number" }, position_covariance: { type: "array" }, position_covariance_type: { type: "integer" },
  },
  "foxglove.RawAudio": {
    timestamp: time, data: bytes, format: { type: "string" }, sample_rate: { type: "integer" },
    number_of_channels: { type: "integer" },
  },
};

// ROS 1 serialisation of sensor_msgs/Imu.
function ros1Imu(m) {
  const frame = utf8(m.header.frame_id);
  const buf = new ArrayBuffer(16 + frame.length + 8 * (4 + 9 + 3 + 9 + 3 + 9));
  const dv = new DataView(buf);
  let o = 0;
  const u32 = (v) => { dv.setUint32(o, v, true); o += 4; };
  const f64 = (v) => { dv.setFloat64(o, v, true); o += 8; };
  u32(0);
  u32(m.header.stamp.sec);
  u32(m.header.stamp.nsec);
  u32(frame.length);
  new Uint8Array(buf, o, frame.length).set(frame);
  o += frame.length;
  for (const k of ["x", "y", "z", "w"]) f64(m.orientation[k]);
  m.orientation_covariance.forEach(f64);
  for (const k of ["x", "y", "z"]) f64(m.angular_velocity[k]);
  m.angular_velocity_covariance.forEach(f64);
  for (const k of ["x", "y", "z"]) f64(m.linear_acceleration[k]);
  m.linear_acceleration_covariance.forEach(f64);
  return new Uint8Array(buf);
}

await compressionReady();
const w = new MemWritable();
const writer = new McapWriter({
  writable: w,
  useChunks: true,
  chunkSize: 16384,
  compressChunk: (data) => ({ compression: "lz4", compressedData: compress("lz4", data) }),
});
await writer.start({ profile: "", library: "other-app recorder (test fixture, @mcap/core)" });

const channels = {};
async function channel(topic, schemaName, encoding) {
  let schemaId;
  if (encoding === "ros1") {
    schemaId = await writer.registerSchema({ name: schemaName, encoding: "ros1msg", data: utf8(ros1FullText(schemaName)) });
  } else {
    const schema = { title: schemaName, type: "object", properties: SCHEMAS[schemaName] };
    schemaId = await writer.registerSchema({ name: schemaName, encoding: "jsonschema", data: utf8(JSON.stringify(schema)) });
  }
  const metadata = encoding === "ros1" ? new Map([["md5sum", ROS1_EXPECTED_MD5[schemaName]]]) : new Map();
  channels[topic] = { id: await writer.registerChannel({ topic, messageEncoding: encoding === "ros1" ? "ros1" : "json", schemaId, metadata }), seq: 0 };
}
await channel("/camera_info", "foxglove.CameraCalibration", "json");
await channel("/rgb", "foxglove.CompressedImage", "json");
await channel("/depth/camera_info", "foxglove.CameraCalibration", "json");
await channel("/depth", "foxglove.RawImage", "json");
await channel("/depth_confidence", "foxglove.RawImage", "json");
await channel("/tf", "foxglove.FrameTransform", "json");
await channel("/imu", "sensor_msgs/Imu", "ros1");
await channel("/location", "foxglove.LocationFix", "json");
await channel("/microphone", "foxglove.RawAudio", "json");

const START = 5000n * 1000000000n + 250000000n; // the app's clock at the first sample (ns)
const START_UNIX = 1777640400000000000n;
await writer.addMetadata({
  name: "recording",
  metadata: new Map([["device", "Pixel 8"], ["app", "other-app recorder 2.1"], ["start_unix_time_ns", START_UNIX.toString()]]),
});

const written = {}; // topic -> [{log_time, message}]
async function add(topic, logTime, message, data) {
  const c = channels[topic];
  const payload = data ?? utf8(JSON.stringify(message));
  await writer.addMessage({ channelId: c.id, sequence: c.seq++, logTime, publishTime: logTime, data: payload });
  (written[topic] ??= []).push({ log_time: logTime.toString(), message });
}
const stamp = (ns) => {
  const t = nsToTime(ns);
  return { sec: t.sec, nsec: t.nsec };
};

const rng = new Rng(0x07ea0a99);
const FRAMES = 10, DW = 8, DH = 6, STEP = DW * 2 + 4; // padded depth rows
const cal = (ns, w_, h_, f, frame) => ({
  timestamp: stamp(ns), frame_id: frame, width: w_, height: h_, distortion_model: "plumb_bob", D: [0, 0, 0, 0, 0],
  K: [f, 0, w_ / 2 - 0.5, 0, f, h_ / 2 - 0.5, 0, 0, 1], R: [1, 0, 0, 0, 1, 0, 0, 0, 1],
  P: [f, 0, w_ / 2 - 0.5, 0, 0, f, h_ / 2 - 0.5, 0, 0, 0, 1, 0],
});
for (let k = 0; k < FRAMES; k++) {
  const t = START + BigInt(k) * 100000000n; // 10 Hz
  if (k === 0) {
    await add("/camera_info", t, cal(t, 64, 48, 52.5, "phone_camera"));
    await add("/depth/camera_info", t, cal(t, DW, DH, 6.5625, "phone_depth"));
  }
  const jpg = rng.bytes(64 + k);
  jpg.set([0xff, 0xd8, 0xff, 0xe0], 0);
  await add("/rgb", t, { timestamp: stamp(t), frame_id: "phone_camera", data: b64(jpg), format: "jpeg" });
  // Depth in mm: mostly 400..4800, with no-depth (0, 65535), too near (50 mm), too far (6000 mm) and a pixel
  // whose confidence is low; padding bytes 0xEE (never read).
  const depth = new Uint8Array(STEP * DH).fill(0xee);
  const dv = new DataView(depth.buffer);
  const conf = new Uint8Array(DW * DH);
  for (let p = 0; p < DW * DH; p++) {
    const special = [0, 65535, 50, 6000];
    const mm = p < 4 ? special[(p + k) % 4] : 400 + ((p * 97 + k * 13) % 4400);
    dv.setUint16(Math.floor(p / DW) * STEP + (p % DW) * 2, mm, true);
    conf[p] = p === 5 + (k % 3) ? 0 : 1 + ((p + k) % 2);
  }
  await add("/depth", t, { timestamp: stamp(t), frame_id: "phone_depth", width: DW, height: DH, encoding: "16UC1", step: STEP, data: b64(depth) });
  await add("/depth_confidence", t, { timestamp: stamp(t), frame_id: "phone_depth", width: DW, height: DH, encoding: "mono8", step: DW, data: b64(conf) });
  // The phone walks forward (x) turning left; REP-103 axes; a second transform (world -> other) is ignored.
  const yaw = 0.05 * k;
  await add("/tf", t, {
    timestamp: stamp(t), parent_frame_id: "world", child_frame_id: "phone",
    translation: { x: 0.12 * k, y: 0.01 * k * k, z: 0.8 },
    rotation: { x: 0, y: 0, z: Math.sin(yaw / 2), w: Math.cos(yaw / 2) },
  });
  await add("/tf", t + 1000000n, {
    timestamp: stamp(t + 1000000n), parent_frame_id: "world", child_frame_id: "other",
    translation: { x: 9, y: 9, z: 9 }, rotation: { x: 0, y: 0, z: 0, w: 1 },
  });
  for (let j = 0; j < 3; j++) {
    const ti = t + BigInt(j) * 33333333n + 2000000n;
    const imu = {
      header: { stamp: stamp(ti), frame_id: "phone_imu" },
      orientation: { x: 0, y: 0, z: 0, w: 1 }, orientation_covariance: [-1, 0, 0, 0, 0, 0, 0, 0, 0],
      angular_velocity: { x: rng.num(-0.01, 0.01), y: rng.num(-0.01, 0.01), z: 0.5 },
      angular_velocity_covariance: [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6],
      linear_acceleration: { x: rng.num(-0.2, 0.2), y: rng.num(-0.2, 0.2), z: 9.80665 + rng.num(-0.1, 0.1) },
      linear_acceleration_covariance: [4e-4, 0, 0, 0, 4e-4, 0, 0, 0, 4e-4],
    };
    await add("/imu", ti, imu, ros1Imu(imu));
  }
  if (k % 5 === 0) {
    await add("/location", t + 3000000n, {
      timestamp: stamp(t + 3000000n), frame_id: "phone_gps", latitude: 47.3769 + 1e-5 * k, longitude: 8.5417,
      altitude: 410.0, position_covariance: [9, 0, 0, 0, 9, 0, 0, 0, 25], position_covariance_type: 2,
    });
  }
  const pcm = new Uint8Array(320);
  for (let i = 0; i < pcm.length; i++) pcm[i] = (i * 7 + k) & 0xff;
  await add("/microphone", t + 4000000n, { timestamp: stamp(t + 4000000n), data: b64(pcm), format: "pcm-s16", sample_rate: 16000, number_of_channels: 1 });
}
await writer.end();
writeFileSync(outMcap, w.bytes());
writeFileSync(outJson, JSON.stringify({ start_unix_time_ns: START_UNIX.toString(), depth_step: STEP, messages: written }, null, 1) + "\n");
console.log(`wrote ${outMcap} (${Object.values(written).reduce((a, v) => a + v.length, 0)} messages) and ${outJson}`);
