#!/usr/bin/env python3
"""uni_audit end to end on synthetic recordings with known protocol violations (uni_synth --violation):

1. seed S, three recordings of the same scene: clean (the walker passes the staircase and turns away from the uncut
   curb), --violation staircase (climbs the door staircase, comes back down backwards), --violation curb (steps down
   the uncut curb into the road, turns, mounts it again); the violations' phases come from scene.json (attached);
2. heights from the IMU alone (the default) and from the trajectory (--trajectory rec.tum): the stair recording gives
   a stair candidate overlapping the ascent and one overlapping the descent, the curb recording curb candidates
   overlapping the descent and the mount, the clean one no candidate; JSON and Markdown reports, thumbnails (JPEG);
3. usage and bad input: exit codes 64 and 2.
Usage: check_uni_audit.py UNI_AUDIT UNI_SYNTH WORKDIR [--duration S] [SEED ...]
  (default 32 s, seed 1; several seeds and 60 s (the crossing with its curb-cut ramps included): a measurement)"""
import json
import os
import shutil
import struct
import subprocess
import sys

tool, synth, work = sys.argv[1:4]
rest = sys.argv[4:]
duration = "32"
if rest[:1] == ["--duration"]:
    duration, rest = rest[1], rest[2:]
seeds = [int(s) for s in rest] or [1]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what, flush=True)
    return cond


def run(args, timeout=600):
    p = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout, text=True)
    return p.returncode, p.stdout, p.stderr


def scene_json(mcap_path):
    """The scene.json attachment: Attachment records are top-level and uncompressed (name u32+bytes, media type
    u32+bytes, data u64+bytes); the first occurrence of the name whose data parses is it."""
    raw = open(mcap_path, "rb").read()
    needle = struct.pack("<I", len("scene.json")) + b"scene.json"
    pos = raw.find(needle)
    while pos >= 0:
        p = pos + len(needle)
        try:
            (n,) = struct.unpack_from("<I", raw, p)
            p += 4 + n
            (n,) = struct.unpack_from("<Q", raw, p)
            return json.loads(raw[p + 8:p + 8 + n])
        except Exception:
            pos = raw.find(needle, pos + 1)
    raise RuntimeError("no scene.json attachment in " + mcap_path)


def phases(scene, kind):
    for e in scene["route"]["events"]:
        if e["type"] == kind:
            return {p["name"]: (p["t_start"], p["t_end"]) for p in e["details"]["phases"]}
    return {}


def overlaps(c, interval, slack=1.0):
    return c["t_start"] <= interval[1] + slack and c["t_end"] >= interval[0] - slack


def audit(rec, extra, name):
    prefix = os.path.join(work, name)
    rc, _, err = run([tool, rec, "--out", prefix, "--quiet"] + extra)
    check(rc == 0, "%s: exit %d: %s" % (name, rc, err))
    j = json.load(open(prefix + ".audit.json"))
    check(os.path.isfile(prefix + ".audit.md"), name + ": Markdown report")
    for c in j["candidates"]:
        thumb = os.path.join(prefix + ".audit", c["thumbnail"])
        check(c["thumbnail"] and open(thumb, "rb").read(2) == b"\xff\xd8", "%s: thumbnail %s" % (name, thumb))
    return j


def main():
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    rows = []
    for seed in seeds:
        recs = {}
        for kind in ("clean", "staircase", "curb"):
            rec = os.path.join(work, "s%d_%s.mcap" % (seed, kind))
            args = [synth, "--out", rec, "--seed", str(seed), "--duration", duration, "--width", "160", "--height", "90",
                    "--render-scale", "1", "--quiet"]
            if kind != "clean":
                args += ["--violation", kind]
            rc, _, err = run(args)
            if not check(rc == 0, "uni_synth %s: %s" % (kind, err)):
                return
            recs[kind] = rec
        stairs = phases(scene_json(recs["staircase"]), "violation_staircase")
        curb = phases(scene_json(recs["curb"]), "violation_curb")
        check(set(stairs) == {"ascent", "descent"} and set(curb) == {"descent", "mount"}, "violation phases in scene.json")
        check(not phases(scene_json(recs["clean"]), "violation_staircase"), "no violation in the clean recording")
        for source, extra in (("imu", []), ("trajectory", ["--trajectory"])):
            res = {}
            for kind, rec in recs.items():
                x = list(extra)
                if x:
                    x.append(rec[:-5] + ".tum")
                res[kind] = audit(rec, x, "s%d_%s_%s" % (seed, kind, source))
            tag = "seed %d, heights %s" % (seed, source)
            cs = [c for c in res["staircase"]["candidates"] if c["type"] == "stairs"]
            up = [c for c in cs if c["direction"] == "up" and overlaps(c, stairs["ascent"])]
            down = [c for c in cs if c["direction"] == "down" and overlaps(c, stairs["descent"])]
            check(up and down, "%s: stair ascent %s and descent %s flagged: %s" % (tag, stairs["ascent"],
                                                                                 stairs["descent"], cs))
            cc = res["curb"]["candidates"]
            cdown = [c for c in cc if c["type"] == "curb" and c["direction"] == "down" and overlaps(c, curb["descent"])]
            cup = [c for c in cc if c["type"] == "curb" and c["direction"] == "up" and overlaps(c, curb["mount"])]
            check(cdown and cup, "%s: curb descent %s and mount %s flagged: %s" % (tag, curb["descent"], curb["mount"],
                                                                                 cc))
            true_pos = len(up) + len(down) + len(cdown) + len(cup)
            false_pos = (len(res["clean"]["candidates"]) + len(res["staircase"]["candidates"]) - len(up) - len(down) +
                         len(cc) - len(cdown) - len(cup))
            check(not res["clean"]["candidates"], "%s: the clean recording gives no candidate: %s" %
                  (tag, res["clean"]["candidates"]))
            rows.append((seed, source, (1 if up else 0) + (1 if down else 0) + (1 if cdown else 0) + (1 if cup else 0),
                         false_pos, true_pos))
    print("seed  heights     recall (of 4 events)  false positives (3 recordings, %s s each)" % duration)
    for seed, source, found, fp, _ in rows:
        print("%4d  %-10s  %d / 4                  %d" % (seed, source, found, fp))

    # Usage and bad input.
    rec = os.path.join(work, "s%d_clean.mcap" % seeds[0])
    junk = os.path.join(work, "junk.mcap")
    open(junk, "w").write("not an mcap file")
    badtum = os.path.join(work, "bad.tum")
    open(badtum, "w").write("1 2\n")
    for args, want, what in (([], 64, "no arguments"), ([rec, "--bogus"], 64, "unknown option"),
                             ([rec, "--height-source", "barometer"], 64, "bad height source"),
                             ([rec, "--height-source", "trajectory"], 64, "trajectory source without a trajectory"),
                             ([rec, "--min-step", "0.5"], 64, "min step above max step"),
                             ([os.path.join(work, "missing.mcap")], 2, "missing recording"),
                             ([junk], 2, "not MCAP"),
                             ([rec, "--trajectory", badtum], 2, "bad trajectory"),
                             ([rec, "--trajectory", os.path.join(work, "nothing")], 2, "missing trajectory")):
        rc, _, err = run([tool] + args + ["--out", os.path.join(work, "bad")])
        check(rc == want, "%s: exit %d (want %d): %s" % (what, rc, want, err.strip()[:200]))
    check(not os.path.exists(os.path.join(work, "bad.audit.json")), "nothing written after bad input")
    rc, text, _ = run([tool, "--help"])
    check(rc == 0 and "--trajectory" in text and "Exit status" in text, "--help")


if __name__ == "__main__":
    main()
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)
    if len(seeds) == 1:
        shutil.rmtree(work, ignore_errors=True)
    print("uni_audit: all checks passed")
