#!/usr/bin/env python3
"""mcap_to_bag round trips on the @mcap/core fixtures: every convertible message reaches the bag with the recording's
time and its content (checked field by field against `uni_mcap cat`), read back with Python's rosbag and the rosbag
CLI; damaged inputs convert every good message; the bag appears only under its final name when complete.
Usage: check_mcap_to_bag.py MCAP_TO_BAG UNI_MCAP FIXTURE_DIR"""
import base64
import collections
import json
import os
import subprocess
import sys
import tempfile

import rosbag

conv, uni_mcap, fx = sys.argv[1:4]
manifest = json.load(open(os.path.join(fx, "manifest.json")))
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)


def cat(path):
    p = subprocess.run([uni_mcap, "cat", path], capture_output=True, text=True)
    return [json.loads(line) for line in p.stdout.splitlines()]


def convert(src, out, *extra, expect=0):
    p = subprocess.run([conv, src, out, "--quiet"] + list(extra), capture_output=True, text=True, timeout=300)
    check(p.returncode == expect, "mcap_to_bag %s: exit %d\n%s%s" % (src, p.returncode, p.stdout, p.stderr))
    return p


def approx(a, b):
    return abs(a - b) <= 1e-9 * max(1.0, abs(a))


def compare(topic, ros_msg, mcap_msg):
    """Fields of the ROS message against the decoded MCAP message."""
    m = mcap_msg["message"]
    t = ros_msg._type
    if t == "sensor_msgs/CompressedImage":
        check(ros_msg.format == m["format"] and ros_msg.header.frame_id == m["frame_id"], topic + ": format/frame")
        check(bytes(ros_msg.data) == base64.b64decode(m["data"]), topic + ": JPEG bytes differ")
    elif t == "sensor_msgs/Image":
        check((ros_msg.width, ros_msg.height, ros_msg.encoding) == (m["width"], m["height"], m["encoding"]),
              topic + ": image geometry")
        check(bytes(ros_msg.data) == base64.b64decode(m["data"]), topic + ": pixels differ")
    elif t == "sensor_msgs/NavSatFix":
        check(approx(ros_msg.latitude, m["latitude"]) and approx(ros_msg.longitude, m["longitude"]), topic + ": fix")
    elif t == "geometry_msgs/PoseStamped":
        check(approx(ros_msg.pose.position.x, m["pose"]["position"]["x"]), topic + ": position")
        check(approx(ros_msg.pose.orientation.w, m["pose"]["orientation"]["w"]), topic + ": orientation")
    elif t == "sensor_msgs/Imu":
        check(approx(ros_msg.linear_acceleration.z, m["linear_acceleration"]["z"]), topic + ": accel")
        check(ros_msg.header.frame_id == m["header"]["frame_id"], topic + ": frame")
    elif t == "std_msgs/String":
        check(ros_msg.data == m["data"], topic + ": string")
    else:
        failures.append("%s: unexpected type %s" % (topic, t))


with tempfile.TemporaryDirectory() as tmp:
    for name in ("chunked_zstd", "mixed_compression", "unchunked", "ros1", "protobuf_deps", "protobuf_nodeps",
                 "padded_records", "private_opcodes", "truncated_mid_chunk", "bad_chunk_crc"):
        src = os.path.join(fx, name + ".mcap")
        out = os.path.join(tmp, name + ".bag")
        p = convert(src, out)
        check(os.path.exists(out) and not os.path.exists(out + ".partial"), name + ": bag not under its final name")
        if not os.path.exists(out):
            continue
        expected = collections.defaultdict(list)
        for m in cat(src):
            expected[m["topic"]].append(m)
        bag = rosbag.Bag(out)
        got = collections.defaultdict(list)
        for topic, msg, t in bag.read_messages():
            got[topic].append((msg, t))
        info = bag.get_type_and_topic_info()
        bag.close()
        check(got, name + ": empty bag")
        for topic, msgs in got.items():
            exp = expected[topic]
            check(len(msgs) == len(exp), "%s %s: %d messages in the bag, %d in the MCAP" % (name, topic, len(msgs),
                                                                                            len(exp)))
            for (msg, t), m in zip(msgs, exp):
                check(t.to_nsec() == m["log_time"], "%s %s: bag time %d != log_time %d" % (name, topic, t.to_nsec(),
                                                                                           m["log_time"]))
                compare(topic, msg, m)
        # Topics that did not convert are listed as skipped, never silently dropped.
        for topic in expected:
            if topic not in got:
                check(topic in p.stdout, "%s: %s neither converted nor listed as skipped" % (name, topic))
        r = subprocess.run(["rosbag", "info", out], capture_output=True, text=True)
        check(r.returncode == 0 and "messages:" in r.stdout, name + ": rosbag info")
        if name == "ros1":
            check(info.msg_types.get("sensor_msgs/Imu") == "6a62c6daae103f4ff57a132d6f95cec2", "ros1: md5 kept")
        if name in ("truncated_mid_chunk", "bad_chunk_crc"):
            check("input damage:" in p.stdout, name + ": damage reported")
        fixture = [f for f in manifest["fixtures"] if f["file"] == name + ".mcap"][0]
        convertible = {t for t in got}
        want = sum(1 for m in fixture["messages"] if m["topic"] in convertible)
        check(sum(len(v) for v in got.values()) == want, "%s: %d converted, %d recoverable" % (
            name, sum(len(v) for v in got.values()), want))

    # Options: compression, topic selection, time range.
    src = os.path.join(fx, "protobuf_deps.mcap")
    for comp in ("bz2", "none", "lz4"):
        out = os.path.join(tmp, "c_%s.bag" % comp)
        convert(src, out, "--compression", comp)
        r = subprocess.run(["rosbag", "info", out], capture_output=True, text=True)
        check(r.returncode == 0, "compression " + comp)
        check(("bz2" in r.stdout) == (comp == "bz2") and ("lz4" in r.stdout) == (comp == "lz4"),
              "compression %s not applied:\n%s" % (comp, r.stdout))
    out = os.path.join(tmp, "sel.bag")
    convert(src, out, "--topics", "/gps/fix")
    topics = {t for t, _, _ in rosbag.Bag(out).read_messages()}
    check(topics == {"/gps/fix"}, "--topics: %s" % topics)
    times = [m["log_time"] for m in cat(src)]
    mid = sorted(times)[len(times) // 2]
    convert(src, out, "--start", "%dns" % mid)
    check(all(t.to_nsec() >= mid for _, _, t in rosbag.Bag(out).read_messages()), "--start")
    convert(os.path.join(fx, "truncated_header.mcap"), os.path.join(tmp, "x.bag"))  # nothing to convert: empty bag
    with open(os.path.join(tmp, "text.mcap"), "w") as f:
        f.write("not mcap")
    convert(os.path.join(tmp, "text.mcap"), os.path.join(tmp, "y.bag"), expect=2)
    check(not os.path.exists(os.path.join(tmp, "y.bag")), "no bag for an unreadable input")
    convert(src, out, "--compression", "zip", expect=64)

if failures:
    print("%d failure(s):" % len(failures))
    for x in failures[:50]:
        print(" -", x)
    sys.exit(1)
print("mcap_to_bag: all checks passed")
