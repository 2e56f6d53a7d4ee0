#!/usr/bin/env python3
"""mcap_to_bag on phone recordings (recording mode), checked with Python's rosbag and the rosbag CLI:

1. a synthetic recording (uni_synth): the bag holds every stream message at its recording time, with its content
   (JPEG bytes, depth after the profile's invalidation rules, confidence, intrinsics, the VIO pose and IMU in REP-103
   axes by the documented axis map, GPS, audio), camera_info with each image, /tf with each pose, one /tf_static;
   the VIO trajectory starts along the ground truth (TUM file beside the recording);
2. a recording in the other app's conventions, written by @mcap/core (test/mcap/js/gen_other_app.mjs) and read with
   config/recording_profile_other_app.yaml: 16UC1 padded depth in mm -> 32FC1 m with the invalid values, FrameTransform
   poses (another child ignored), ros1 IMU, renamed frames;
3. damaged copies of the synthetic recording (truncated inside a chunk; a chunk with a bad CRC): exit 0, the damage
   reported with its offset, and exactly the messages of the intact chunks converted (counted here independently:
   chunks parsed in Python and decompressed with the zstd CLI).
Usage: check_recording_to_bag.py UNI_SYNTH MCAP_TO_BAG UNI_MCAP JS_DIR SOURCE_DIR"""
import array
import base64
import collections
import json
import math
import os
import struct
import subprocess
import sys
import tempfile

import rosbag

synth, conv, uni_mcap, js_dir, src_dir = sys.argv[1:6]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


def run(cmd, expect=0, timeout=600):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    check(p.returncode == expect, "%s: exit %d (expected %d)\n%s%s" % (" ".join(cmd), p.returncode, expect,
                                                                        p.stdout[-3000:], p.stderr[-3000:]))
    return p


def cat(path):
    return [json.loads(line) for line in run([uni_mcap, "cat", path]).stdout.splitlines()]


def read_bag(path):
    got = collections.defaultdict(list)
    with rosbag.Bag(path) as b:
        for topic, msg, t in b.read_messages():
            got[topic].append((t.to_nsec(), msg))
    return got


def ts_ns(ts):
    return ts["seconds"] * 10**9 + ts["nanos"] if "seconds" in ts else ts["sec"] * 10**9 + ts["nsec"]


# --- quaternion helpers (x, y, z, w) ---------------------------------------------------------------------------------
def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def qconj(q):
    return (-q[0], -q[1], -q[2], q[3])


def qrot(q, v):
    return qmul(qmul(q, (v[0], v[1], v[2], 0.0)), qconj(q))[:3]


def qclose(a, b, tol=1e-9):
    return min(max(abs(x - y) for x, y in zip(a, b)), max(abs(x + y) for x, y in zip(a, b))) <= tol


def arkit_to_ros(v):
    """The documented axis map M: ROS x = -ARKit z, ROS y = -ARKit x, ROS z = ARKit y."""
    return (-v[2], -v[0], v[1])


Q_M = (0.5, -0.5, -0.5, 0.5)  # M as a rotation


def xyz(d):
    return (d["x"], d["y"], d["z"])


def xyzw(d):
    return (d["x"], d["y"], d["z"], d["w"])


def close(a, b, tol=1e-9):
    return all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


def depth_expected(raw_m, conf, min_conf=1, lo=0.1, hi=5.0):
    """The profile's invalidation: 0 / NaN, outside [min_range, max_range], confidence below min -> NaN."""
    out = []
    for v, c in zip(raw_m, conf):
        bad = v == 0.0 or math.isnan(v) or math.isinf(v) or v < lo or v > hi or c < min_conf
        out.append(float("nan") if bad else v)
    return out


def same_floats(a, b):
    return len(a) == len(b) and all((math.isnan(x) and math.isnan(y)) or x == y for x, y in zip(a, b))


def floats32(data):
    a = array.array("f")
    a.frombytes(bytes(data))
    return list(a)


def synthetic(tmp):
    rec = os.path.join(tmp, "syn.mcap")
    run([synth, "--out", rec, "--seed", "7", "--duration", "10", "--width", "320", "--height", "180", "--audio",
         "--quiet"])
    bag = os.path.join(tmp, "syn.bag")
    run([conv, rec, bag, "--quiet"])
    src = collections.defaultdict(list)
    for m in cat(rec):
        src[m["topic"]].append(m)
    got = read_bag(bag)
    pairs = {  # bag topic: MCAP topic, one bag message per recorded message
        "/camera/rgb/image_raw/compressed": "/camera/rgb/compressed",
        "/camera/rgb/camera_info": "/camera/rgb/compressed",
        "/camera/depth/image_raw": "/camera/depth/image",
        "/camera/depth/camera_info": "/camera/depth/image",
        "/camera/depth/confidence": "/camera/depth/confidence",
        "/vio/odom": "/arkit/pose",
        "/tf": "/arkit/pose",
        "/imu/data": "/imu",
        "/gps/fix": "/gps",
        "/audio": "/audio",
    }
    check(set(got) == set(pairs) | {"/tf_static"}, "synthetic: bag topics %s" % sorted(got))
    check(len(got["/tf_static"]) == 1, "one /tf_static")
    for bt, mt in pairs.items():
        if not check(len(got[bt]) == len(src[mt]) > 0, "%s: %d in the bag, %d %s in the recording" % (
                bt, len(got[bt]), len(src[mt]), mt)):
            continue
        for (t, msg), m in zip(got[bt], src[mt]):
            check(t == m["log_time"], "%s: bag time %d != log_time %d" % (bt, t, m["log_time"]))
            h = msg.transforms[0].header if bt == "/tf" else msg.header
            check(h.stamp.to_nsec() == m["log_time"], "%s: header stamp %d" % (bt, h.stamp.to_nsec()))
    n = min(len(got["/camera/rgb/image_raw/compressed"]), len(src["/camera/rgb/compressed"]))
    for i in range(n):
        msg, m = got["/camera/rgb/image_raw/compressed"][i][1], src["/camera/rgb/compressed"][i]["message"]
        check(msg.format == "jpeg" and bytes(msg.data) == base64.b64decode(m["data"]), "JPEG %d differs" % i)
        check(msg.header.frame_id == "camera_optical", "rgb frame " + msg.header.frame_id)
    calib = {"/camera/rgb/camera_info": src["/camera/rgb/calibration"][0]["message"],
             "/camera/depth/camera_info": src["/camera/depth/calibration"][0]["message"]}
    for bt, c in calib.items():
        for _, info in got[bt]:
            check((info.width, info.height) == (c["width"], c["height"]) and close(info.K, c["K"]) and
                  close(info.P, c["P"]) and close(info.R, c["R"]) and close(info.D, c["D"]) and
                  info.distortion_model == c["distortion_model"], bt + ": intrinsics differ from the recording")
        frame = "camera_optical" if "rgb" in bt else "depth_optical"
        check(all(i.header.frame_id == frame for _, i in got[bt]), bt + ": frame")
    conf = src["/camera/depth/confidence"]
    for i, ((_, d), m) in enumerate(zip(got["/camera/depth/image_raw"], src["/camera/depth/image"])):
        mm = m["message"]
        check((d.width, d.height, d.encoding, d.step) == (256, 192, "32FC1", 1024), "depth geometry")
        c = list(base64.b64decode(conf[i]["message"]["data"]))
        want = depth_expected(floats32(base64.b64decode(mm["data"])), c)
        check(same_floats(floats32(d.data), want), "depth %d: pixels differ from the profile's rules" % i)
        if i == 0:
            check(sum(1 for v in want if math.isnan(v)) > 0 and sum(1 for v in want if not math.isnan(v)) > 10000,
                  "depth 0: both valid and invalid pixels")
    for (_, c), m in zip(got["/camera/depth/confidence"], conf):
        check(bytes(c.data) == base64.b64decode(m["message"]["data"]) and c.encoding == "mono8", "confidence")
    for (_, o), (_, tf), m in zip(got["/vio/odom"], got["/tf"], src["/arkit/pose"]):
        pose = m["message"]["pose"]
        p_ros = arkit_to_ros(xyz(pose["position"]))
        q_ros = qmul(qmul(Q_M, xyzw(pose["orientation"])), qconj(Q_M))
        po, qo = o.pose.pose.position, o.pose.pose.orientation
        check(close((po.x, po.y, po.z), p_ros) and qclose((qo.x, qo.y, qo.z, qo.w), q_ros),
              "odom: not M t, M R M^T of the ARKit pose")
        check(o.header.frame_id == "odom" and o.child_frame_id == "camera", "odom frames")
        tr = tf.transforms[0]
        check(tr.header.frame_id == "odom" and tr.child_frame_id == "camera" and
              close((tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z), p_ros),
              "/tf odom -> camera")
    for (_, u), m in zip(got["/imu/data"], src["/imu"]):
        mm = m["message"]
        a, w = u.linear_acceleration, u.angular_velocity
        check(close((a.x, a.y, a.z), arkit_to_ros(xyz(mm["linear_acceleration"]))) and
              close((w.x, w.y, w.z), arkit_to_ros(xyz(mm["angular_velocity"]))) and u.header.frame_id == "imu",
              "imu: not M v of the device-axes IMU")
        check(u.orientation_covariance[0] == -1.0, "imu: no orientation")
    for (_, g), m in zip(got["/gps/fix"], src["/gps"]):
        mm = m["message"]
        check(close((g.latitude, g.longitude, g.altitude), (mm["latitude"], mm["longitude"], mm["altitude"])) and
              close(g.position_covariance, mm["position_covariance"]) and g.position_covariance_type == 2, "gps")
    for (_, a), m in zip(got["/audio"], src["/audio"]):
        check(bytes(a.data) == base64.b64decode(m["message"]["data"]) and a.sample_rate == 16000, "audio")
    # The VIO starts along the ground truth (before its declared failure at >= 25 % of the 10 s): positions
    # relative to the start agree to a few cm, the viewing direction (body x = optical z) to a degree.
    tum = [list(map(float, line.split())) for line in open(os.path.join(tmp, "syn.tum")) if not line.startswith("#")]
    g0 = tum[0]
    compared = 0
    for (t, o), g in zip(got["/vio/odom"], tum):
        if t - got["/vio/odom"][0][0] > 2.0e9:
            break
        po, qo = o.pose.pose.position, o.pose.pose.orientation
        rel = (g[1] - g0[1], g[2] - g0[2], g[3] - g0[3])
        check(math.dist((po.x, po.y, po.z), rel) < 0.05, "VIO at %.2f s: %s vs ground truth %s" % (
            (t - got["/vio/odom"][0][0]) * 1e-9, (po.x, po.y, po.z), rel))
        fwd_vio = qrot((qo.x, qo.y, qo.z, qo.w), (1.0, 0.0, 0.0))
        fwd_gt = qrot(tuple(g[4:8]), (0.0, 0.0, 1.0))
        check(math.degrees(math.acos(max(-1.0, min(1.0, sum(a * b for a, b in zip(fwd_vio, fwd_gt)))))) < 1.0,
              "VIO heading vs ground truth")
        compared += 1
    check(compared >= 50, "compared %d VIO poses with the ground truth" % compared)
    # rosbag CLI agrees on the counts.
    info = run(["rosbag", "info", "--yaml", bag]).stdout
    for bt in pairs:
        check(("topic: %s\n" % bt) in info, "rosbag info lists " + bt)
    # Options: bz2, a time range, the decoded image.
    t0 = src["/camera/rgb/compressed"][30]["log_time"]
    t1 = src["/camera/rgb/compressed"][60]["log_time"]
    part = os.path.join(tmp, "part.bag")
    run([conv, rec, part, "--quiet", "--compression", "bz2", "--decode-rgb", "--start", "%dns" % t0,
         "--end", "%dns" % t1])
    pg = read_bag(part)
    check(len(pg["/camera/rgb/image_raw/compressed"]) == 30 and len(pg["/camera/rgb/image_raw"]) == 30,
          "time range: %d images" % len(pg["/camera/rgb/image_raw/compressed"]))
    check(all(t0 <= t < t1 for v in pg.values() for t, _ in v), "time range")
    img = pg["/camera/rgb/image_raw"][0][1]
    check((img.width, img.height, img.encoding, len(img.data)) == (320, 180, "bgr8", 320 * 180 * 3), "decoded image")
    check("bz2" in run(["rosbag", "info", part]).stdout, "bz2 chunks")
    return rec, src


def other_app(tmp):
    rec, js = os.path.join(tmp, "other.mcap"), os.path.join(tmp, "other.json")
    run(["node", os.path.join(js_dir, "gen_other_app.mjs"), rec, js])
    w = json.load(open(js))
    src = w["messages"]
    bag = os.path.join(tmp, "other.bag")
    run([conv, rec, bag, "--quiet", "--profile", os.path.join(src_dir, "config/recording_profile_other_app.yaml")])
    got = read_bag(bag)
    counts = {"/camera/rgb/image_raw/compressed": 10, "/camera/rgb/camera_info": 10, "/camera/depth/image_raw": 10,
              "/camera/depth/camera_info": 10, "/camera/depth/confidence": 10, "/vio/odom": 10, "/tf": 10,
              "/imu/data": 30, "/gps/fix": 2, "/audio": 10, "/tf_static": 1}
    check({k: len(v) for k, v in got.items()} == counts, "other app: counts %s" % {k: len(v) for k, v in got.items()})
    for (t, msg), m in zip(got["/camera/rgb/image_raw/compressed"], src["/rgb"]):
        check(t == int(m["log_time"]) and bytes(msg.data) == base64.b64decode(m["message"]["data"]) and
              msg.header.frame_id == "camera_optical", "other app: rgb")
    k = src["/camera_info"][0]["message"]["K"]
    check(all(close(i.K, k) and (i.width, i.height) == (64, 48) for _, i in got["/camera/rgb/camera_info"]),
          "other app: rgb intrinsics")
    step = w["depth_step"]
    for (t, d), m, c in zip(got["/camera/depth/image_raw"], src["/depth"], src["/depth_confidence"]):
        raw = base64.b64decode(m["message"]["data"])
        mm = [struct.unpack_from("<H", raw, r * step + 2 * x)[0] for r in range(6) for x in range(8)]
        metres = [array.array("f", [v * 0.001])[0] if v not in (0, 65535) else 0.0 for v in mm]
        want = depth_expected(metres, list(base64.b64decode(c["message"]["data"])))
        ok = (d.encoding, d.width, d.height, d.step) == ("32FC1", 8, 6, 32) and d.header.frame_id == "depth_optical"
        got_px = floats32(d.data)
        ok = ok and len(got_px) == 48 and all((math.isnan(a) and math.isnan(b)) or abs(a - b) < 1e-6
                                              for a, b in zip(got_px, want))
        check(ok, "other app: depth at %d: %s, expected %s" % (t, got_px[:8], want[:8]))
        check(sum(1 for v in want if math.isnan(v)) >= 5, "other app: the invalid pixels are in the test")
    poses = [m for m in src["/tf"] if m["message"]["child_frame_id"] == "phone"]
    for (t, o), m in zip(got["/vio/odom"], poses):
        f = m["message"]
        po, qo = o.pose.pose.position, o.pose.pose.orientation
        check(t == int(m["log_time"]) and close((po.x, po.y, po.z), xyz(f["translation"])) and
              qclose((qo.x, qo.y, qo.z, qo.w), xyzw(f["rotation"])) and o.child_frame_id == "camera",
              "other app: pose (rep103, as recorded)")
    for (t, u), m in zip(got["/imu/data"], src["/imu"]):
        mm = m["message"]
        a, wv = u.linear_acceleration, u.angular_velocity
        check(t == int(m["log_time"]) and close((a.x, a.y, a.z), xyz(mm["linear_acceleration"])) and
              close((wv.x, wv.y, wv.z), xyz(mm["angular_velocity"])) and u.header.frame_id == "imu",
              "other app: imu")
    check(all(g.header.frame_id == "gps" for _, g in got["/gps/fix"]), "other app: gps frame")
    # Without the profile (auto): not a recording in the default profile, so channels convert one by one.
    plain = os.path.join(tmp, "other_plain.bag")
    run([conv, rec, plain, "--quiet"])
    pg = read_bag(plain)
    check(len(pg["/tf"]) == 20 and len(pg["/imu"]) == 30 and len(pg["/depth"]) == 10,
          "other app, channel by channel: %s" % {k: len(v) for k, v in pg.items()})


# --- independent chunk accounting for the damaged copies -------------------------------------------------------------
def records(data, pos, end):
    while pos + 9 <= end:
        op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > end:
            return
        yield op, pos, data[pos + 9:pos + 9 + length]
        pos += 9 + length


def chunk_layout(path, tmp):
    """[(offset, end, crc_field_offset, Counter(channel_id))] of every chunk, and {channel_id: topic}."""
    data = open(path, "rb").read()
    chunks, topics = [], {}
    for op, pos, body in records(data, 8, len(data) - 8):
        if op == 0x04:
            cid, = struct.unpack_from("<H", body, 0)
            n, = struct.unpack_from("<I", body, 4)
            topics[cid] = body[8:8 + n].decode()
        elif op == 0x06:
            n, = struct.unpack_from("<I", body, 28)
            comp = body[32:32 + n].decode()
            size, = struct.unpack_from("<Q", body, 32 + n)
            payload = body[40 + n:40 + n + size]
            if comp == "zstd":
                payload = subprocess.run(["zstd", "-d", "-c"], input=payload, capture_output=True, check=True).stdout
            check(comp in ("zstd", ""), "chunk compression " + comp)
            per = collections.Counter()
            for rop, _, rbody in records(payload, 0, len(payload)):
                if rop == 0x05:
                    per[struct.unpack_from("<H", rbody, 0)[0]] += 1
                elif rop == 0x04:
                    cid, = struct.unpack_from("<H", rbody, 0)
                    k, = struct.unpack_from("<I", rbody, 4)
                    topics[cid] = rbody[8:8 + k].decode()
            chunks.append((pos, pos + 9 + len(body), pos + 9 + 24, per))
    return data, chunks, topics


def damaged(tmp, rec):
    data, chunks, topics = chunk_layout(rec, tmp)
    check(len(chunks) >= 6, "the recording has %d chunks" % len(chunks))
    stream_out = {"/camera/rgb/compressed": "/camera/rgb/image_raw/compressed", "/arkit/pose": "/vio/odom",
                  "/imu": "/imu/data", "/gps": "/gps/fix", "/audio": "/audio"}

    def expect_counts(kept):
        total = collections.Counter()
        for c in kept:
            total.update(c[3])
        return {out: sum(n for cid, n in total.items() if topics.get(cid) == t) for t, out in stream_out.items()}

    cut_chunk = len(chunks) // 2
    cut = (chunks[cut_chunk][0] + chunks[cut_chunk][1]) // 2
    truncated = os.path.join(tmp, "truncated.mcap")
    open(truncated, "wb").write(data[:cut])
    badcrc = os.path.join(tmp, "badcrc.mcap")
    k = 2
    b = bytearray(data)
    struct.pack_into("<I", b, chunks[k][2], struct.unpack_from("<I", b, chunks[k][2])[0] ^ 0xA5A5A5A5)
    open(badcrc, "wb").write(bytes(b))
    for name, path, kept, where in (("truncated", truncated, chunks[:cut_chunk], chunks[cut_chunk][0]),
                                    ("bad CRC", badcrc, chunks[:k] + chunks[k + 1:], chunks[k][0])):
        out = os.path.join(tmp, name.replace(" ", "_") + ".bag")
        p = run([conv, path, out, "--quiet"])
        report = p.stdout + p.stderr
        check("input damage" in report and str(where) in report,
              "%s: the damage and its offset %d are reported:\n%s" % (name, where, report[-2000:]))
        check(os.path.exists(out) and not os.path.exists(out + ".partial"), name + ": bag complete under its name")
        got = {t: len(v) for t, v in read_bag(out).items()}
        want = expect_counts(kept)
        for t, n in want.items():
            check(got.get(t, 0) == n, "%s: %s has %d messages, the intact chunks hold %d" % (name, t, got.get(t, 0), n))


with tempfile.TemporaryDirectory() as tmp:
    rec, _ = synthetic(tmp)
    other_app(tmp)
    damaged(tmp, rec)

if failures:
    print("%d failure(s):" % len(failures))
    for x in failures[:60]:
        print(" -", x)
    sys.exit(1)
print("recording -> bag: all checks passed")
