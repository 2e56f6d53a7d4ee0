#!/usr/bin/env python3
"""ctest uni_predict: the offline policy runner on the synthetic sample recording (ViNT with a goal image, GNM on a
topological map, NoMaD exploring) and on a bag of JPEG frames written here with python3-rosbag; CSV and bag outputs
consistent with each other and with the step rate; errors exit 2 without leaving outputs.
usage: check_uni_predict.py UNI_PREDICT MODELS_DIR SAMPLE_RECORDING WORKDIR"""
import csv
import io
import math
import os
import shutil
import subprocess
import sys

import rosbag
import rospy
from PIL import Image
from sensor_msgs.msg import CompressedImage

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print("FAIL:", what)


def run(args):
    p = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=600)
    return p.returncode, p.stdout


def noise_png(path, seed, size=(160, 120)):
    import random
    rnd = random.Random(seed)
    img = Image.frombytes("RGB", size, bytes(rnd.getrandbits(8) for _ in range(size[0] * size[1] * 3)))
    img.save(path)


def read_outputs(prefix, len_pred):
    rows = list(csv.DictReader(open(prefix + ".csv")))
    msgs = [(t, m) for _, m, t in rosbag.Bag(prefix + ".bag").read_messages(topics=["/waypoints"])]
    produced = [r for r in rows if r["produced"] == "1"]
    check(len(msgs) == len(produced), "%s: %d bag messages vs %d produced rows" % (prefix, len(msgs), len(produced)))
    steps = [float(r["step_time"]) for r in rows]
    for a, b in zip(steps, steps[1:]):
        if abs((b - a) - 0.25) > 1e-6:
            check(False, "%s: steps %.6f -> %.6f not 0.25 s apart" % (prefix, a, b))
            break
    for r, (t, m) in zip(produced, msgs):
        check(abs(m.header.stamp.to_sec() - float(r["capture_stamp"])) < 1e-5, "%s: bag stamp != csv stamp" % prefix)
        check(float(r["capture_stamp"]) <= float(r["step_time"]) + 1e-9, "%s: capture after the step" % prefix)
        check(len(m.poses) == len_pred, "%s: %d poses" % (prefix, len(m.poses)))
        for k in range(len_pred):
            check(math.isfinite(float(r["x%d" % k])) and math.isfinite(float(r["y%d" % k])), "%s: waypoint" % prefix)
            check(abs(float(r["x%d" % k]) - m.poses[k].position.x) < 1e-3, "%s: csv/bag x differ" % prefix)
    return rows, produced, msgs


def main():
    if len(sys.argv) != 5:
        print(__doc__)
        return 2
    tool, models, recording, work = sys.argv[1:]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    goal = os.path.join(work, "goal.png")
    noise_png(goal, 1)
    topomap = os.path.join(work, "topomap")
    os.makedirs(topomap)
    for i in range(12):
        noise_png(os.path.join(topomap, "%d.png" % i), 100 + i)

    # ViNT toward a goal image, 6 s of the recording: first prediction once 5 frames 0.25 s back exist.
    prefix = os.path.join(work, "vint")
    rc, out = run([tool, recording, "--model", os.path.join(models, "vint_random.pt"), "--goal-image", goal,
                   "--out", prefix, "--end", "6", "--quiet"])
    check(rc == 0, "vint run exit %d\n%s" % (rc, out))
    if rc == 0:
        rows, produced, _ = read_outputs(prefix, 5)
        check(len(rows) >= 23, "vint: %d steps in 6 s" % len(rows))
        check(rows[0]["produced"] == "0" and "context not full" in rows[0]["reason"], "vint: first step predicted")
        first = float(produced[0]["step_time"]) - float(rows[0]["step_time"]) if produced else -1
        check(abs(first - 1.25) < 0.3, "vint: first prediction %.2f s after the first frame (context 1.25 s)" % first)
        # The first full context encodes its 6 frames; every later step only its new frame (the encoding cache).
        check(produced and produced[0]["frames_encoded"] == "6", "vint: first full context not encoded once")
        check(all(r["frames_encoded"] == "1" for r in produced[1:]), "vint: a step encoded more than its new frame")
        check("RANDOM-INITIALISED" in out, "vint: summary does not flag the random model")
    # GNM on a topological map: the closest node is reported and stays in the map.
    prefix = os.path.join(work, "gnm")
    rc, out = run([tool, recording, "--model", os.path.join(models, "gnm_random.pt"), "--topomap", topomap,
                   "--out", prefix, "--end", "5", "--quiet"])
    check(rc == 0, "gnm run exit %d\n%s" % (rc, out))
    if rc == 0:
        rows, produced, _ = read_outputs(prefix, 5)
        check(all(0 <= int(r["closest_node"]) <= 11 for r in produced), "gnm: closest node outside the map")
    # NoMaD exploring (goal masked): 8 waypoints without heading.
    prefix = os.path.join(work, "nomad")
    rc, out = run([tool, recording, "--model", os.path.join(models, "nomad_random.pt"), "--explore",
                   "--out", prefix, "--end", "3", "--quiet", "--num-samples", "4"])
    check(rc == 0, "nomad run exit %d\n%s" % (rc, out))
    if rc == 0:
        rows, produced, msgs = read_outputs(prefix, 8)
        check(all(r["yaw0"] == "nan" for r in produced), "nomad: headings where the model has none")
        check(all(m.poses[0].orientation.w == 0.0 for _, m in msgs), "nomad: orientation not all zero")

    # A bag of JPEG frames at 10 Hz (header stamps), 3 s, with GNM and a goal image.
    bag_path = os.path.join(work, "frames.bag")
    with rosbag.Bag(bag_path, "w") as bag:
        for i in range(30):
            buf = io.BytesIO()
            noise_png(os.path.join(work, "f.png"), 1000 + i)
            Image.open(os.path.join(work, "f.png")).save(buf, format="JPEG", quality=90)
            m = CompressedImage()
            m.header.stamp = rospy.Time.from_sec(100.0 + i * 0.1)
            m.header.frame_id = "camera_optical"
            m.format = "jpeg"
            m.data = buf.getvalue()
            bag.write("/cam/image_raw/compressed", m, m.header.stamp)
    prefix = os.path.join(work, "bag_gnm")
    rc, out = run([tool, bag_path, "--model", os.path.join(models, "gnm_random.pt"), "--goal-image", goal,
                   "--out", prefix, "--quiet"])
    check(rc == 0, "bag run exit %d\n%s" % (rc, out))
    if rc == 0:
        rows, produced, _ = read_outputs(prefix, 5)
        check(len(produced) >= 5, "bag: %d predictions" % len(produced))
        check(all(abs(float(r["capture_stamp"]) * 10 - round(float(r["capture_stamp"]) * 10)) < 1e-4
                  for r in produced), "bag: stamps are not the frames' header stamps")

    # Errors: exit 2 (input) or 64 (usage), a clear reason, no outputs under the final names.
    for args, expect, code in [
            ([recording, "--model", "/nonexistent.pt", "--explore", "--out", os.path.join(work, "e1")], "cannot open",
             2),
            (["/nonexistent.mcap", "--model", os.path.join(models, "nomad_random.pt"), "--explore",
              "--out", os.path.join(work, "e2")], "nonexistent", 2),
            ([bag_path, "--model", os.path.join(models, "gnm_random.pt"), "--goal-image", goal, "--image-topic",
              "/nope", "--out", os.path.join(work, "e3")], "/nope", 2),
            ([recording, "--model", os.path.join(models, "vint_random.pt"), "--explore",
              "--out", os.path.join(work, "e4")], "NoMaD", 2),
            ([recording, "--model", os.path.join(models, "vint_random.pt"), "--out", os.path.join(work, "e5")],
             "exactly one", 64),
            ([recording, "--model", os.path.join(models, "vint_random.pt"), "--explore", "--rate", "fast",
              "--out", os.path.join(work, "e6")], "--rate needs a number", 64)]:
        rc, out = run([tool] + args)
        check(rc == code, "%s: exit %d (expected %d)\n%s" % (args, rc, code, out))
        check(expect in out, "%s: message lacks '%s':\n%s" % (args, expect, out))
        base = args[args.index("--out") + 1]
        check(not os.path.exists(base + ".csv") and not os.path.exists(base + ".bag"), "%s: outputs left" % args)
        check(not os.path.exists(base + ".csv.partial"), "%s: partial left" % args)
    rc, out = run([tool, "--help"])
    check(rc == 0 and "usage" in out, "--help")
    print("uni_predict: %d failures" % len(FAILURES))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
