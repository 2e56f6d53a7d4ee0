#!/usr/bin/env python3
"""uni_topomap (topological maps from recordings and bags), end to end:

1. synthetic phone recordings (uni_synth, exact ground truth: the TUM file beside, scene.json attached):
   metres mode: the path length and the node count against the ground-truth path length, the travel between
   consecutive nodes, the VIO failure reported as a pose jump, no node while standing (the start; a curb stop in a
   longer recording); seconds mode (with --include-last, --max-width); images readable, of the expected size, in
   RGB order (node 0 against its JPEG, taken from the MCAP here and decoded with PIL); topomap.yaml consistent;
2. bags written here with python3-rosbag: CompressedImage (PNG, each frame marked with its number) + Odometry;
   the same poses on /tf only; sensor_msgs/Image rgb8 / bgr8 / mono8; an undecodable image; time going backwards;
3. errors: missing input, not a bag, usage, metres without poses, no image topic, existing output without --force
   (and --force replacing it), nothing left half written.
Usage: check_uni_topomap.py UNI_TOPOMAP UNI_SYNTH WORKDIR"""
import io
import json
import math
import os
import shutil
import struct
import subprocess
import sys

import numpy as np
import rosbag
import yaml
from genpy import Time
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from PIL import Image as PILImage
from sensor_msgs.msg import CompressedImage, Image
from tf2_msgs.msg import TFMessage

tool, synth, work = sys.argv[1:4]
failures = []
created = []  # paths made here, removed after a pass (kept for a look after a failure)


def mine(name):
    path = os.path.join(work, name)
    created.extend([path, path + ".partial"])
    return path


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what, flush=True)
    return cond


def run(args, expect=0, timeout=300):
    p = subprocess.run([tool] + args, capture_output=True, text=True, timeout=timeout)
    check(p.returncode == expect, "uni_topomap %s: exit %d (expected %d)\n%s%s" %
          (" ".join(args), p.returncode, expect, p.stdout[-3000:], p.stderr[-3000:]))
    return p


def fresh(name):
    path = mine(name)
    for p in (path, path + ".partial"):
        if os.path.isdir(p):
            shutil.rmtree(p)
        elif os.path.exists(p):
            os.remove(p)
    return path


def load_map(path, what):
    """topomap.yaml + the images; checks the layout and the yaml's consistency with the images."""
    check(not os.path.exists(path + ".partial"), what + ": .partial left behind")
    if not check(os.path.isfile(os.path.join(path, "topomap.yaml")), what + ": no topomap.yaml"):
        return None, []
    with open(os.path.join(path, "topomap.yaml")) as f:
        meta = yaml.safe_load(f)
    nodes = meta["nodes"]
    pngs = sorted(n for n in os.listdir(path) if n.endswith(".png"))
    check(pngs == sorted("%d.png" % i for i in range(len(nodes))),
          what + ": images %s for %d nodes" % (pngs, len(nodes)))
    check(set(os.listdir(path)) == set(pngs) | {"topomap.yaml"}, what + ": other files " + str(os.listdir(path)))
    images = []
    for i, n in enumerate(nodes):
        check(n["index"] == i and n["image"] == "%d.png" % i, what + ": node %d is %s" % (i, n))
        im = PILImage.open(os.path.join(path, n["image"]))
        im.load()
        check(im.mode == "RGB", what + ": %s is %s" % (n["image"], im.mode))
        images.append(np.asarray(im.convert("RGB")))
        if meta["image_size"] is not None:
            check(list(im.size) == meta["image_size"], what + ": %s is %s, yaml says %s" %
                  (n["image"], im.size, meta["image_size"]))
    stamps = [n["stamp"] for n in nodes]
    check(all(b > a for a, b in zip(stamps, stamps[1:])), what + ": node stamps not increasing")
    check(meta["format"] == "uni_nav topomap" and meta["format_version"] == 1, what + ": format")
    check(all(set(j) == {"stamp", "distance_m", "dt_s", "counted"} for j in meta["pose_jumps"]),
          what + ": pose_jumps")
    spacing = meta["spacing"]["value"]
    if meta["spacing"]["mode"] == "metres":
        d = [n["distance_m"] for n in nodes if not n.get("final")]
        check(d[0] == 0.0, what + ": node 0 distance %s" % d[0])
        check(all(b - a >= spacing - 1e-4 for a, b in zip(d, d[1:])), what + ": path between nodes below the spacing")
        check(d[-1] <= meta["path_length_m"] + 1e-3, what + ": distance beyond the path length")
    else:
        s = [n["stamp"] for n in nodes if not n.get("final")]
        check(all(b - a >= spacing - 1e-6 for a, b in zip(s, s[1:])), what + ": node stamps closer than the spacing")
    return meta, images


# --- MCAP helpers (attachments; the first RGB message's JPEG) ---------------------------------------------------------
def mcap_records(data, pos, end):
    while pos + 9 <= end:
        op = data[pos]
        (n,) = struct.unpack_from("<Q", data, pos + 1)
        yield op, data[pos + 9:pos + 9 + n]
        pos += 9 + n


def mcap_string(b, p):
    (n,) = struct.unpack_from("<I", b, p)
    return b[p + 4:p + 4 + n].decode(), p + 4 + n


def attachments(path):
    with open(path, "rb") as f:
        data = f.read()
    out = {}
    for op, body in mcap_records(data, 8, len(data)):
        if op == 0x09:  # Attachment: log_time, create_time, name, media_type, data
            name, p = mcap_string(body, 16)
            _, p = mcap_string(body, p)
            (n,) = struct.unpack_from("<Q", body, p)
            out[name] = body[p + 8:p + 8 + n]
        elif op == 0x02:  # Footer
            break
    return out


def protobuf_field(buf, wanted):
    """The bytes of length-delimited field `wanted` of a protobuf message (first occurrence)."""
    p = 0

    def varint():
        nonlocal p
        v, shift = 0, 0
        while True:
            b = buf[p]
            p += 1
            v |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return v

    while p < len(buf):
        key = varint()
        field, wire = key >> 3, key & 7
        if wire == 0:
            varint()
        elif wire == 1:
            p += 8
        elif wire == 5:
            p += 4
        elif wire == 2:
            n = varint()
            if field == wanted:
                return buf[p:p + n]
            p += n
        else:
            raise ValueError("wire type %d" % wire)
    return None


def first_jpeg(path, topic):
    """(log_time, JPEG bytes) of the first message on `topic` (foxglove.CompressedImage, protobuf: data = field 2),
    from the first chunk that has one (zstd chunks decompressed with the zstd CLI)."""
    with open(path, "rb") as f:
        data = f.read()
    channels = {}
    for op, body in mcap_records(data, 8, len(data)):
        if op == 0x04:  # Channel (outside chunks): id, schema_id, topic, ...
            (cid,) = struct.unpack_from("<H", body, 0)
            channels[cid], _ = mcap_string(body, 4)
        if op != 0x06:  # Chunk
            continue
        p = 28
        comp, p = mcap_string(body, p)
        (n,) = struct.unpack_from("<Q", body, p)
        payload = body[p + 8:p + 8 + n]
        if comp == "zstd":
            payload = subprocess.run(["zstd", "-d", "-c"], input=payload, capture_output=True, check=True).stdout
        for iop, rec in mcap_records(payload, 0, len(payload)):
            if iop == 0x04:  # Channel: id, schema_id, topic, ...
                (cid,) = struct.unpack_from("<H", rec, 0)
                channels[cid], _ = mcap_string(rec, 4)
            elif iop == 0x05:  # Message: channel_id, sequence, log_time, publish_time, data
                (cid,) = struct.unpack_from("<H", rec, 0)
                if channels.get(cid) == topic:
                    (log_time,) = struct.unpack_from("<Q", rec, 6)
                    return log_time, protobuf_field(rec[22:], 2)
    return None, None


def tum_path(path):
    """Ground truth: stamps and the cumulative 2D path length (x, y of the REP-103 world)."""
    t, s, last = [], [], None
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                continue
            v = [float(x) for x in line.split()]
            s.append(0.0 if last is None else s[-1] + math.hypot(v[1] - last[1], v[2] - last[2]))
            t.append(v[0])
            last = v
    return t, s


def gt_at(t, s, stamp):
    i = min(range(len(t)), key=lambda k: abs(t[k] - stamp))
    check(abs(t[i] - stamp) < 1e-6, "node stamp %.9f is not a frame stamp of the ground truth" % stamp)
    return s[i]


# --- 1. synthetic recordings ------------------------------------------------------------------------------------------
def synthetic():
    rec = mine("syn.mcap")
    mine("syn.tum")
    for p in (rec, rec[:-5] + ".tum"):
        if os.path.exists(p):
            os.remove(p)
    p = subprocess.run([synth, "--out", rec, "--seed", "3", "--duration", "12", "--quiet"], capture_output=True,
                       text=True, timeout=600)
    if not check(p.returncode == 0, "uni_synth: " + p.stderr[-2000:]):
        return
    scene = json.loads(attachments(rec)["scene.json"])
    t, s = tum_path(rec[:-5] + ".tum")
    fps = scene["clock"]["camera_rate_hz"]
    vio = scene["vio"]
    failure = vio["failure"]
    L_gt = s[-1]

    # Metres. Expected path length: the ground truth's, scaled by the VIO's scale error (scene.json; 0.4 % 1 sigma).
    # What the odometer may differ by (its design, topomap_builder.h): the causal smoothing (0.25 s) lags by half its
    # window, <= 0.15 m of travel at the end (<= 1.3 m/s); the 2 cm dead band; the VIO's own random walks (1 cm/sqrt(m)
    # in position, 0.05 deg/sqrt(m) in yaw: path length changes of a few mm over 10 m) and 0.5 mm jitter; the failure
    # segment: a jump is removed (its step includes up to ~0.15 m of noise and walking) and its 5 cm relocalisation
    # noise, averaged over 0.25 s, still adds a few cm. Tolerance: 0.3 m + 1 % of the length. Without the smoothing and
    # the jump removal the path would be ~16 m (the noise alone adds ~6 m); counting the raw steps is what this catches.
    D = 1.0
    out = fresh("syn_metres")
    p = run(["--quiet", rec, "--spacing-m", str(D), "--out", out])
    meta, images = load_map(out, "synthetic metres")
    if meta:
        L_exp = L_gt * (1.0 + vio["drift"]["scale_error"])
        tol = 0.3 + 0.01 * L_exp
        L = meta["path_length_m"]
        check(abs(L - L_exp) <= tol, "synthetic metres: path length %.3f m, expected %.3f +- %.3f m "
              "(ground truth %.3f)" % (L, L_exp, tol, L_gt))
        # Node count: a node each time the odometer has gone D since the last one, which it exceeds by less than one
        # frame's travel (<= 1.3 m/s / fps; the odometer advances every frame while walking): at most
        # floor(L / D) + 1, at least floor(L / (D + 1.3 / fps)) + 1 nodes, over the range of L above.
        n = len(meta["nodes"])
        lo = int((L_exp - tol) // (D + 1.3 / fps)) + 1
        hi = int((L_exp + tol) // D) + 1
        check(lo <= n <= hi, "synthetic metres: %d nodes, expected %d..%d (path %.2f m, spacing %.1f m)" %
              (n, lo, hi, L_exp, D))
        # Ground-truth travel between consecutive nodes: D, + the overshoot (< 1.3 m/s / fps), +- 1.6 % (4 sigma of the
        # scale error), +- the smoothing lag's change with speed (< 0.15 m; up to that much more for the first gap,
        # from standing still) and the relocalisation noise (a few cm).
        g = [gt_at(t, s, nd["stamp"]) for nd in meta["nodes"]]
        for i in range(1, len(g)):
            gap = g[i] - g[i - 1]
            slack = 0.1 + 0.016 * D + 1.3 / fps + (0.15 if i == 1 else 0.0)
            check(abs(gap - D) <= slack, "synthetic metres: ground-truth travel %.3f m between nodes %d and %d "
                  "(spacing %.1f m +- %.3f)" % (gap, i - 1, i, D, slack))
        # Standing still at the start (stops: 'start' 0..1 s): only node 0 there.
        for stop in scene["route"]["stops"]:
            inside = [nd["index"] for nd in meta["nodes"] if stop["t_start"] - 1e-6 <= nd["stamp"] <= stop["t_end"]]
            check(inside in ([0], []) if stop["reason"] == "start" else not inside,
                  "synthetic metres: nodes %s while standing (%s)" % (inside, stop["reason"]))
        # The VIO failure: a relocalisation jump is reported at its first frame and not counted; a frozen estimate
        # catching up is travel.
        jumps = meta["pose_jumps"]
        if failure["kind"] == "jump":
            step = math.hypot(failure["jump_world_m"][0], failure["jump_world_m"][1])
            check(len(jumps) == 1, "synthetic metres: pose jumps %s, expected one" % jumps)
            if jumps:
                j = jumps[0]
                check(abs(j["stamp"] - (scene["clock"]["start_s"] + failure["frame_start"] / fps)) < 1e-6,
                      "synthetic metres: jump at %.6f, failure starts at frame %d" %
                      (j["stamp"], failure["frame_start"]))
                check(abs(j["distance_m"] - step) < 0.3 and not j["counted"],
                      "synthetic metres: jump %s vs %.3f m" % (j, step))
        else:
            check(not jumps, "synthetic metres: pose jumps %s for a %s failure" % (jumps, failure["kind"]))
        check("jump" in p.stdout if jumps else True, "synthetic metres: the summary does not report the jump")
        check(meta["source_type"] == "mcap" and meta["image_topic"] == "/camera/rgb/compressed" and
              meta["pose_source"]["type"] == "vio" and meta["pose_source"]["topic"] == "/arkit/pose",
              "synthetic metres: source %s" % {k: meta[k] for k in ("source_type", "image_topic", "pose_source")})
        check(meta["source"] == os.path.abspath(rec) and meta["spacing"] == {"mode": "metres", "value": D},
              "synthetic metres: source / spacing %s %s" % (meta["source"], meta["spacing"]))
        check(meta["image_size"] == [1280, 720] and meta["frames"] == scene["clock"]["frames"],
              "synthetic metres: image size %s, frames %s" % (meta["image_size"], meta["frames"]))
        check(all(abs(nd["message_time"] - nd["stamp"]) < 1e-6 for nd in meta["nodes"]),
              "synthetic metres: message times (log_time = stamp in uni_synth recordings)")
        # Every node has its VIO pose (REP-103 world, origin at the start: node 0 there).
        for nd in meta["nodes"]:
            check(all(k in nd for k in ("x", "y", "yaw", "distance_m")), "synthetic metres: node without pose %s" % nd)
        check(math.hypot(meta["nodes"][0]["x"], meta["nodes"][0]["y"]) < 0.01,
              "synthetic metres: node 0 not at the origin")
        # RGB order: node 0 (the first frame) against its JPEG decoded by PIL.
        log_time, jpeg = first_jpeg(rec, "/camera/rgb/compressed")
        if check(jpeg is not None, "no JPEG found in the recording"):
            check(abs(log_time * 1e-9 - meta["nodes"][0]["stamp"]) < 1e-6, "node 0 is not the first frame")
            ref = np.asarray(PILImage.open(io.BytesIO(jpeg)).convert("RGB")).astype(np.int16)
            img = images[0].astype(np.int16)
            diff = np.abs(img - ref).mean()
            swapped = np.abs(img[:, :, ::-1] - ref).mean()
            check(diff < 1.0 and swapped > 3 * diff + 1.0,
                  "node 0 vs its JPEG: mean difference %.3f (channels swapped: %.3f)" % (diff, swapped))

    # Seconds (1 s), with the final frame and downscaled: a node every 30 frames from the first, and the last frame.
    out = fresh("syn_seconds")
    run(["--quiet", rec, "--spacing-s", "1", "--out", out, "--include-last", "--max-width", "320"])
    meta, images = load_map(out, "synthetic seconds")
    if meta:
        frames = scene["clock"]["frames"]
        expect = [i * fps for i in range(int((frames - 1) // fps) + 1)]
        if expect[-1] != frames - 1:
            expect.append(frames - 1)
        got = [round((nd["stamp"] - scene["clock"]["start_s"]) * fps) for nd in meta["nodes"]]
        check(got == [round(e) for e in expect], "synthetic seconds: node frames %s, expected %s" % (got, expect))
        check(meta["nodes"][-1].get("final") is True and sum(1 for nd in meta["nodes"] if nd.get("final")) == 1,
              "synthetic seconds: the final frame is not marked")
        check(meta["image_size"] == [320, 180] and meta["source_image_size"] == [1280, 720] and
              meta["max_width"] == 320,
              "synthetic seconds: sizes %s %s" % (meta["image_size"], meta["source_image_size"]))
        check(all(im.shape == (180, 320, 3) for im in images), "synthetic seconds: image shapes")
        # Positions are recorded in seconds mode too (the recording has poses).
        check(all("x" in nd for nd in meta["nodes"]), "synthetic seconds: nodes without poses")
        # --start / --end: seconds after the start of the recording, end exclusive.
        out = fresh("syn_range")
        run(["--quiet", rec, "--spacing-s", "1", "--out", out, "--start", "2", "--end", "5"])
        m2, _ = load_map(out, "synthetic range")
        if m2:
            rel = [round(nd["stamp"] - scene["clock"]["start_s"], 6) for nd in m2["nodes"]]
            check(rel == [2.0, 3.0, 4.0], "synthetic range: node times %s" % rel)

    # A longer recording (small images, faster) with a stop at an uncut curb: no node while standing in metres mode
    # (after the 0.25 s smoothing window has caught up with the stop); seconds mode keeps adding them.
    rec2 = mine("syn_long.mcap")
    mine("syn_long.tum")
    if os.path.exists(rec2):
        os.remove(rec2)
    p = subprocess.run([synth, "--out", rec2, "--seed", "3", "--duration", "30", "--width", "320", "--height", "180",
                        "--quiet"], capture_output=True, text=True, timeout=600)
    if not check(p.returncode == 0, "uni_synth (long): " + p.stderr[-2000:]):
        return
    scene2 = json.loads(attachments(rec2)["scene.json"])
    stops = [st for st in scene2["route"]["stops"] if st["reason"] != "start" and st["duration_s"] >= 1.0]
    check(stops, "the long recording has no stop (scene.json)")
    out = fresh("syn_long_metres")
    run(["--quiet", rec2, "--spacing-m", "0.25", "--out", out])
    meta, _ = load_map(out, "long metres")
    out = fresh("syn_long_seconds")
    run(["--quiet", rec2, "--spacing-s", "0.5", "--out", out])
    meta_s, _ = load_map(out, "long seconds")
    if meta and meta_s:
        W = meta["odometer"]["smoothing_s"]
        fps2 = scene2["clock"]["camera_rate_hz"]
        for st in stops:
            a, b = st["t_start"] + W + 1.0 / fps2, st["t_end"]
            inside = [nd["stamp"] for nd in meta["nodes"] if a < nd["stamp"] <= b]
            check(not inside, "long metres: nodes at %s while standing %.2f..%.2f s (%s)" %
                  (inside, st["t_start"], b, st["reason"]))
            timed = [nd["stamp"] for nd in meta_s["nodes"] if a < nd["stamp"] <= b]
            check(len(timed) >= int((b - a) / 0.5),
                  "long seconds: %d nodes during the %.1f s stop" % (len(timed), b - a))


# --- 2. bags ----------------------------------------------------------------------------------------------------------
T0 = 1000.0  # header stamps; bag times are 5 ms later
FPS = 20
SECONDS = 20.0
W, H = 64, 48


def route_pose(t):
    """Standing 0..2 s; 2..8 s along x at 0.9 m/s; standing 8..13 s, turning on the spot 9..12 s from 0 to 90 deg;
    13..18 s along y at 0.9 m/s; standing. 9.9 m of path."""
    r = t - T0
    x = 0.9 * min(max(r - 2.0, 0.0), 6.0)
    y = 0.9 * min(max(r - 13.0, 0.0), 5.0)
    yaw = (math.pi / 2) * min(max((r - 9.0) / 3.0, 0.0), 1.0)
    return x, y, yaw


def frame_rgb(k):
    """Left half red, right half blue, the top-left 8x8 square grey with the frame number."""
    a = np.zeros((H, W, 3), np.uint8)
    a[:, :W // 2] = (255, 0, 0)
    a[:, W // 2:] = (0, 0, 255)
    a[:8, :8] = k % 256
    return a


def png(a):
    b = io.BytesIO()
    PILImage.fromarray(a).save(b, format="PNG")
    return b.getvalue()


def quat(yaw):
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def write_bag(path, images=True, odom=True, tf=False, raw=False, corrupt=(), backwards_at=None):
    n_frames = int(SECONDS * FPS) + 1
    with rosbag.Bag(path, "w") as bag:
        if tf:
            st = TFMessage()
            s = TransformStamped()
            s.header.stamp = Time.from_sec(T0)
            s.header.frame_id = "base_link"
            s.child_frame_id = "camera"
            s.transform.translation.z = 0.8
            s.transform.rotation.w = 1.0
            st.transforms.append(s)
            bag.write("/tf_static", st, Time.from_sec(T0))
        events = []
        if odom or tf:
            for i in range(int(SECONDS * 50) + 1):
                events.append((T0 + i / 50.0, "pose", i))
        if images:
            for k in range(n_frames):
                events.append((T0 + k / FPS, "image", k))
        events.sort(key=lambda e: (e[0], e[1] == "image"))
        for t, kind, k in events:
            if kind == "pose":
                x, y, yaw = route_pose(t)
                if odom:
                    o = Odometry()
                    o.header.stamp = Time.from_sec(t)
                    o.header.frame_id = "odom"
                    o.child_frame_id = "base_link"
                    o.pose.pose.position.x, o.pose.pose.position.y = x, y
                    q = o.pose.pose.orientation
                    q.x, q.y, q.z, q.w = quat(yaw)
                    bag.write("/odom", o, Time.from_sec(t + 0.005))
                if tf:
                    m = TFMessage()
                    s = TransformStamped()
                    s.header.stamp = Time.from_sec(t)
                    s.header.frame_id = "odom"
                    s.child_frame_id = "base_link"
                    s.transform.translation.x, s.transform.translation.y = x, y
                    q = s.transform.rotation
                    q.x, q.y, q.z, q.w = quat(yaw)
                    m.transforms.append(s)
                    bag.write("/tf", m, Time.from_sec(t + 0.005))
                continue
            stamp = t if backwards_at is None or k != backwards_at else t - 0.5
            if raw:
                # A depth topic first (skipped by the default choice), then rgb8, bgr8, mono8 of the same frame.
                a = frame_rgb(k)
                d = Image(height=H, width=W, encoding="32FC1", step=4 * W, data=bytes(4 * W * H))
                d.header.stamp = Time.from_sec(stamp)
                bag.write("/camera/depth/image_raw", d, Time.from_sec(t + 0.005))
                for topic, enc, data, step in (("/camera/rgb/image_raw", "rgb8", a.tobytes(), 3 * W),
                                               ("/camera/bgr/image_raw", "bgr8", a[:, :, ::-1].tobytes(), 3 * W),
                                               ("/camera/mono/image_raw", "mono8", a[:, :, 0].tobytes(), W)):
                    m = Image(height=H, width=W, encoding=enc, step=step, data=data)
                    m.header.stamp = Time.from_sec(stamp)
                    m.header.frame_id = "camera"
                    bag.write(topic, m, Time.from_sec(t + 0.005))
            else:
                m = CompressedImage()
                m.header.stamp = Time.from_sec(stamp)
                m.header.frame_id = "camera"
                m.format = "png"
                m.data = b"\x89PNG garbage" if k in corrupt else png(frame_rgb(k))
                bag.write("/camera/image_raw/compressed", m, Time.from_sec(t + 0.005))


def frame_of(stamp):
    return int(round((stamp - T0) * FPS))


def check_bag_map(meta, images, what, pose_type):
    for nd, im in zip(meta["nodes"], images):
        k = frame_of(nd["stamp"])
        check(abs(nd["stamp"] - (T0 + k / FPS)) < 1e-6, what + ": stamp %.9f is not a frame's" % nd["stamp"])
        check(abs(nd["message_time"] - nd["stamp"] - 0.005) < 1e-6, what + ": message_time %s" % nd["message_time"])
        # The image of that very frame, in RGB order.
        check(int(im[0, 0, 0]) == k % 256 and tuple(im[24, 10]) == (255, 0, 0) and tuple(im[24, 50]) == (0, 0, 255),
              what + ": node %d image: marker %d (frame %d), pixels %s %s" %
              (nd["index"], im[0, 0, 0], k, tuple(im[24, 10]), tuple(im[24, 50])))
        if pose_type:
            x, y, yaw = route_pose(nd["stamp"])
            check(abs(nd["x"] - x) < 1e-3 and abs(nd["y"] - y) < 1e-3 and abs(nd["yaw"] - yaw) < 1e-3,
                  what + ": node %d pose (%s, %s, %s), expected (%.4f, %.4f, %.4f)" % (nd["index"], nd["x"], nd["y"],
                                                                                    nd["yaw"], x, y, yaw))
    check(meta["pose_source"]["type"] == pose_type if pose_type else meta["pose_source"]["type"] == "none",
          what + ": pose source %s" % meta["pose_source"])


def bags():
    bag = mine("route.bag")
    write_bag(bag)
    # Metres: 9.9 m of path; a node every 1 m since the last, exceeded by less than a frame's travel (0.045 m at
    # 0.9 m/s and 20 Hz): 10 nodes (0 .. 9, 9 gaps of 1.00..1.045 m = 9.0..9.4 m < 9.9 m < 10 m). None while standing
    # (0..2 s, 8..13 s turning on the spot, after the 0.25 s smoothing window) .
    out = fresh("bag_metres")
    run(["--quiet", bag, "--spacing-m", "1", "--out", out])
    meta, images = load_map(out, "bag metres")
    clean_nodes = []
    if meta:
        clean_nodes = [nd["stamp"] for nd in meta["nodes"]]
        check(len(meta["nodes"]) == 10, "bag metres: %d nodes, expected 10" % len(meta["nodes"]))
        check(abs(meta["path_length_m"] - 9.9) < 0.01,
              "bag metres: path length %s, expected 9.9" % meta["path_length_m"])
        check_bag_map(meta, images, "bag metres", "odometry")
        standing = [nd["stamp"] - T0 for nd in meta["nodes"][1:]
                    if nd["stamp"] - T0 <= 2.0 or 8.0 + 0.25 + 1.0 / FPS < nd["stamp"] - T0 <= 13.0]
        check(not standing, "bag metres: nodes while standing at %s s" % standing)
        check(meta["image_topic"] == "/camera/image_raw/compressed" and
              meta["image_type"] == "sensor_msgs/CompressedImage" and meta["pose_source"]["topic"] == "/odom" and
              meta["source_type"] == "bag",
              "bag metres: topics %s %s" % (meta["image_topic"], meta["pose_source"]))
        check(meta["image_size"] == [W, H] and not meta["pose_jumps"] and meta["undecodable_images"] == 0,
              "bag metres: %s %s %s" % (meta["image_size"], meta["pose_jumps"], meta["undecodable_images"]))

    # Seconds (2 s), with --include-last: frames 0, 40, ..., 400 (the last frame is a node already).
    out = fresh("bag_seconds")
    run(["--quiet", bag, "--spacing-s", "2", "--out", out, "--include-last"])
    meta, images = load_map(out, "bag seconds")
    if meta:
        check([frame_of(nd["stamp"]) for nd in meta["nodes"]] == list(range(0, 401, 40)),
              "bag seconds: frames %s" % [frame_of(nd["stamp"]) for nd in meta["nodes"]])
        check_bag_map(meta, images, "bag seconds", "odometry")

    # An undecodable image where node 3 was: skipped, counted, reported; the next frame takes its place.
    if len(clean_nodes) > 4:
        bad = frame_of(clean_nodes[3])
        bag_bad = mine("corrupt.bag")
        write_bag(bag_bad, corrupt=(bad,))
        out = fresh("bag_corrupt")
        p = run([bag_bad, "--spacing-m", "1", "--out", out, "--quiet"])
        meta, images = load_map(out, "bag corrupt")
        if meta:
            got = [frame_of(nd["stamp"]) for nd in meta["nodes"]]
            check(got[3] == bad + 1 and got[:3] == [frame_of(s) for s in clean_nodes[:3]],
                  "bag corrupt: node frames %s, frame %d undecodable" % (got, bad))
            check(meta["undecodable_images"] == 1, "bag corrupt: undecodable_images %s" % meta["undecodable_images"])
            check("did not decode" in p.stdout, "bag corrupt: not reported: " + p.stdout)
            check_bag_map(meta, images, "bag corrupt", "odometry")

    # The same poses on /tf (+ /tf_static) only: the same nodes, from odom -> base_link.
    bag_tf = mine("tf.bag")
    write_bag(bag_tf, odom=False, tf=True)
    out = fresh("bag_tf")
    run(["--quiet", bag_tf, "--spacing-m", "1", "--out", out])
    meta, images = load_map(out, "bag tf")
    if meta:
        check([nd["stamp"] for nd in meta["nodes"]] == clean_nodes, "bag tf: nodes differ from the odometry's")
        check(meta["pose_source"]["frame"] == "odom" and meta["pose_source"]["child_frame"] == "base_link",
              "bag tf: frames %s" % meta["pose_source"])
        check_bag_map(meta, images, "bag tf", "tf")

    # sensor_msgs/Image: the default topic skips the depth image; rgb8, bgr8, mono8 all written in RGB order.
    bag_raw = mine("raw.bag")
    write_bag(bag_raw, odom=False, raw=True)
    out = fresh("bag_raw")
    run(["--quiet", bag_raw, "--spacing-s", "5", "--out", out])
    meta, images = load_map(out, "bag raw")
    if meta:
        check(meta["image_topic"] == "/camera/rgb/image_raw" and meta["image_type"] == "sensor_msgs/Image",
              "bag raw: default topic %s" % meta["image_topic"])
        check([frame_of(nd["stamp"]) for nd in meta["nodes"]] == [0, 100, 200, 300, 400], "bag raw: nodes")
        check_bag_map(meta, images, "bag raw", None)
    out = fresh("bag_bgr")
    run(["--quiet", bag_raw, "--spacing-s", "5", "--out", out, "--image-topic", "/camera/bgr/image_raw"])
    meta, images = load_map(out, "bag bgr8")
    if meta:
        check_bag_map(meta, images, "bag bgr8", None)
    out = fresh("bag_mono")
    run(["--quiet", bag_raw, "--spacing-s", "5", "--out", out, "--image-topic", "/camera/mono/image_raw"])
    meta, images = load_map(out, "bag mono8")
    if meta:
        check(all((im[24, 10] == (255, 255, 255)).all() and (im[24, 50] == (0, 0, 0)).all() for im in images),
              "bag mono8: grey levels")
    # 32FC1 is not an image for a map: every node fails to decode -> no node, exit 2, nothing written.
    out = fresh("bag_depth")
    p = run(["--quiet", bag_raw, "--spacing-s", "5", "--out", out, "--image-topic", "/camera/depth/image_raw"],
            expect=2)
    check("did not decode" in p.stderr and "32FC1" in p.stderr, "bag depth: message: " + p.stderr)
    check(not os.path.exists(out) and not os.path.exists(out + ".partial"), "bag depth: output left behind")

    # Metres mode without poses: exit 2, a clear message, nothing written.
    out = fresh("bag_no_poses")
    p = run([bag_raw, "--spacing-m", "1", "--out", out], expect=2)
    check("needs poses" in p.stderr and "--spacing-s" in p.stderr and "Odometry" in p.stderr,
          "metres without poses: message: " + p.stderr)
    check(not os.path.exists(out) and not os.path.exists(out + ".partial"), "metres without poses: output left behind")

    # No image topic.
    bag_odom = mine("odom_only.bag")
    write_bag(bag_odom, images=False)
    out = fresh("bag_no_images")
    p = run([bag_odom, "--spacing-s", "1", "--out", out], expect=2)
    check("no image topic" in p.stderr, "no image topic: message: " + p.stderr)
    p = run([bag, "--spacing-s", "1", "--out", out, "--image-topic", "/nope"], expect=2)
    check("/nope" in p.stderr and "/camera/image_raw/compressed" in p.stderr, "unknown image topic: " + p.stderr)
    p = run([bag, "--spacing-s", "1", "--out", out, "--image-topic", "/odom"], expect=2)
    check("nav_msgs/Odometry" in p.stderr, "image topic of another type: " + p.stderr)

    # Time going backwards (header stamps): exit 2 naming the stamp; nothing written.
    bag_back = mine("backwards.bag")
    write_bag(bag_back, backwards_at=100)
    out = fresh("bag_backwards")
    p = run([bag_back, "--spacing-s", "1", "--out", out], expect=2)
    check("backwards" in p.stderr and "1004.500000000" in p.stderr, "backwards time: message: " + p.stderr)
    check(not os.path.exists(out) and not os.path.exists(out + ".partial"), "backwards time: output left behind")
    return bag


# --- 3. errors and the output directory -------------------------------------------------------------------------------
def errors(bag):
    out = fresh("err_out")
    p = run([os.path.join(work, "missing.bag"), "--spacing-s", "1", "--out", out], expect=2)
    check("no such file" in p.stderr, "missing input: " + p.stderr)
    check(not os.path.exists(out), "missing input: output created")
    text = mine("not_a_bag.txt")
    with open(text, "w") as f:
        f.write("hello\n")
    p = run([text, "--spacing-s", "1", "--out", out], expect=2)
    check("neither a ROS bag nor an MCAP" in p.stderr, "not a bag: " + p.stderr)
    for args in ([bag, "--out", out], [bag, "--spacing-s", "1", "--spacing-m", "1", "--out", out],
                 [bag, "--spacing-s", "1"], [bag, "--spacing-s", "0", "--out", out],
                 [bag, "--spacing-s", "x", "--out", out], [bag, "--spacing-s", "1", "--out", out, "--bogus"],
                 ["--spacing-s", "1", "--out", out]):
        p = run(args, expect=64)
        check("--help" in p.stderr, "usage error %s: %s" % (args, p.stderr))
    p = run(["--help"])
    check("--spacing-m" in p.stdout and "--include-last" in p.stdout, "--help")
    check(not os.path.exists(out), "usage errors: output created")

    # An existing, non-empty output: refused without --force (left as it was); replaced with it.
    os.makedirs(out)
    with open(os.path.join(out, "keep.txt"), "w") as f:
        f.write("old map\n")
    p = run([bag, "--spacing-s", "5", "--out", out], expect=2)
    check("--force" in p.stderr and os.path.exists(os.path.join(out, "keep.txt")) and len(os.listdir(out)) == 1,
          "existing output without --force: " + p.stderr)
    check(not os.path.exists(out + ".partial"), "existing output: .partial left behind")
    run(["--quiet", bag, "--spacing-s", "5", "--out", out, "--force"])
    meta, _ = load_map(out, "--force")
    check(not os.path.exists(os.path.join(out, "keep.txt")) and meta is not None and len(meta["nodes"]) == 5,
          "--force did not replace the output")
    # An empty directory is no map to lose: used without --force; a stale .partial is removed.
    out2 = fresh("err_empty")
    os.makedirs(out2)
    os.makedirs(out2 + ".partial")
    with open(os.path.join(out2 + ".partial", "junk.png"), "w") as f:
        f.write("junk")
    run(["--quiet", bag, "--spacing-s", "5", "--out", out2 + "/"])
    meta, _ = load_map(out2, "empty output directory")
    check(meta is not None and len(meta["nodes"]) == 5, "empty output directory not used")
    # A file in the way.
    out3 = fresh("err_file")
    with open(out3, "w") as f:
        f.write("x")
    run([bag, "--spacing-s", "5", "--out", out3], expect=2)
    run(["--quiet", bag, "--spacing-s", "5", "--out", out3, "--force"])
    check(os.path.isdir(out3), "--force over a file")


def main():
    os.makedirs(work, exist_ok=True)
    synthetic()
    bag = bags()
    errors(bag)
    if failures:
        print("%d failure(s)" % len(failures))
        return 1
    for p in created:
        if os.path.isdir(p) and not os.path.islink(p):
            shutil.rmtree(p)
        elif os.path.lexists(p):
            os.remove(p)
    print("uni_topomap: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
