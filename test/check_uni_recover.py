#!/usr/bin/env python3
"""The trajectory tools end to end on a short uni_synth recording (160x90, 30 s, an occluded stretch):
uni_synth --tum-rgbd / --occlude, uni_da3_synth, uni_recover (da3, vio, a TUM RGB-D folder, --export-windows),
uni_eval_traj (a PREFIX, hand-made trajectories, outputs), damaged input and usage errors.

usage: check_uni_recover.py UNI_SYNTH UNI_DA3_SYNTH UNI_RECOVER UNI_EVAL_TRAJ WORKDIR
"""
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import unittest

TOOLS = {}
WORK = ""
REC = ""
HERE = os.path.dirname(os.path.abspath(__file__))


def run(tool, *args, expect=None):
    p = subprocess.run([TOOLS[tool]] + [str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       universal_newlines=True, timeout=600)
    # Never a crash (a signal) whatever the input.
    assert p.returncode >= 0, "%s %s: killed by signal %d\n%s" % (tool, args, -p.returncode, p.stderr)
    if expect is not None:
        assert p.returncode == expect, "%s %s: exit %d, expected %d\nstdout: %s\nstderr: %s" % (
            tool, " ".join(map(str, args)), p.returncode, expect, p.stdout[-2000:], p.stderr[-3000:])
    return p


def read_tum(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = line.split()
            assert len(v) == 8, line
            rows.append([float(x) for x in v])
    return rows


def write_tum(path, rows):
    with open(path, "w") as f:
        f.write("# test\n")
        for r in rows:
            f.write("%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % tuple(r))


def report(prefix):
    with open(prefix + ".report.json") as f:
        return json.load(f)


def no_partials(folder):
    left = [p for p in glob.glob(os.path.join(folder, "**"), recursive=True) if ".partial" in p]
    assert not left, left


def setUpModule():
    global REC
    REC = os.path.join(WORK, "rec.mcap")
    run("uni_synth", "--out", REC, "--seed", 4, "--duration", 30, "--width", 160, "--height", 90,
        "--render-scale", 1, "--occlude", "8:5", "--tum-rgbd", os.path.join(WORK, "tum"), "--tum-rgbd-rate", 4,
        "--quiet", expect=0)
    run("uni_da3_synth", REC, "--out", os.path.join(WORK, "da3"), "--process-res", 168, "--quiet", expect=0)


class Tools(unittest.TestCase):
    def test_help_and_usage(self):
        for t in TOOLS:
            p = run(t, "--help", expect=0)
            self.assertIn("usage:", p.stdout)
        run("uni_recover", expect=64)
        run("uni_recover", REC, "--out", os.path.join(WORK, "u"), expect=64)  # no backend
        p = run("uni_recover", REC, "--backend", "nope", "--out", os.path.join(WORK, "u"), expect=64)
        self.assertIn("unknown backend", p.stderr)
        p = run("uni_recover", REC, "--backend", "vio", "--out", os.path.join(WORK, "u"), "--set", "anchor.x=1",
                expect=64)
        self.assertIn("unknown option 'anchor.x'", p.stderr)
        p = run("uni_recover", REC, "--backend", "vio", "--out", os.path.join(WORK, "u"), "--set",
                "windows.overlap_frames=60", expect=64)
        self.assertIn("overlap_frames", p.stderr)
        p = run("uni_recover", REC, "--backend", "vio", "--out", os.path.join(WORK, "u"), "--param", "vio.x=1",
                expect=64)
        self.assertIn("vio.x", p.stderr)
        p = run("uni_recover", REC, "--backend", "da3", "--out", os.path.join(WORK, "u"), expect=64)
        self.assertIn("--da3-dir", p.stderr)
        p = run("uni_recover", "--list-options", expect=0)
        self.assertIn("anchor.saturation_m=4.9", p.stdout)
        run("uni_eval_traj", expect=64)
        run("uni_da3_synth", REC, expect=64)

    def test_da3_recovery_outputs_and_evaluation(self):
        out = os.path.join(WORK, "out", "da3")
        p = run("uni_recover", REC, "--backend", "da3", "--da3-dir", os.path.join(WORK, "da3"), "--out", out,
                expect=0)
        self.assertIn("uni_recover:", p.stderr)  # progress / summary on stderr
        no_partials(os.path.dirname(out))
        r = report(out)
        self.assertEqual(r["format"], "uni_recover report 1")
        self.assertEqual(r["backend"], "da3")
        self.assertEqual(r["frames"]["rate_hz"], 4.0)
        self.assertAlmostEqual(r["frames"]["selected"], 120, delta=1)
        self.assertIn("anchor.near_range_m", r["options"])
        self.assertTrue(os.path.exists(out + ".report.md"))
        for w in r["windows"]:
            for k in ("index", "first_frame", "last_frame", "t_start", "t_end", "status", "reason"):
                self.assertIn(k, w)
            if "join" in w:
                for k in ("rms", "rms_relative", "accepted"):
                    self.assertIn(k, w["join"])
        segs = r["segments"]
        self.assertEqual([s["index"] for s in segs], list(range(len(segs))))
        occ = (123456.0 + 8.0, 123456.0 + 13.0)
        accepted = [s for s in segs if s["accepted"]]
        self.assertGreaterEqual(len(accepted), 1)
        self.assertTrue(any(not s["accepted"] and s["reason"].startswith("no_metric_support")
                            and s["t_start"] < occ[1] and s["t_end"] > occ[0] for s in segs), segs)
        for s in segs:
            for k in ("index", "accepted", "reason", "t_start", "t_end", "frames", "windows", "scale",
                      "supported_frames"):
                self.assertIn(k, s)
            if not s["accepted"]:
                self.assertNotIn("file", s)
                self.assertIsNone(s["scale"])
                self.assertIn(s["reason"].split(":")[0], ("no_metric_support", "too_short", "estimator_failed",
                                                          "join_rejected", "metric_mismatch", "no_gravity"))
                continue
            self.assertEqual(s["file"], out + ".seg%d.tum" % s["index"])
            with open(s["file"]) as f:
                head = f.readline()
            self.assertTrue(head.startswith("# uni_recover"), head)
            self.assertIn("backend da3 segment %d" % s["index"], head)
            rows = read_tum(s["file"])
            self.assertEqual(len(rows), s["posed_frames"])
            self.assertEqual(rows[0][1:4], [0.0, 0.0, 0.0])  # origin = the first camera
            for a, b in zip(rows, rows[1:]):
                self.assertGreater(b[0], a[0])
            # 9 decimals of the recording clock.
            with open(s["file"]) as f:
                line = [l for l in f if not l.startswith("#")][0]
            self.assertEqual(len(line.split()[0].split(".")[1]), 9)
            # Nothing of the occluded stretch is accepted.
            for row in rows:
                self.assertFalse(occ[0] <= row[0] < occ[1], row[0])
        # uni_eval_traj on the PREFIX, with the scene (from the recording) for the extra rows.
        ev = os.path.join(WORK, "eval", "da3")
        p = run("uni_eval_traj", out, "--gt", os.path.join(WORK, "rec.tum"), "--out", ev, "--scene", REC, expect=0)
        self.assertIn("| Dataset | Method | Windows scored | Scale err. (%) | Metric ATE (m) |", p.stdout)
        self.assertIn("| uni_synth | da3 |", p.stdout)
        self.assertIn("occluded windows", p.stdout)
        for ext in (".json", ".md", ".csv", ".png"):
            self.assertTrue(os.path.exists(ev + ext), ev + ext)
        with open(ev + ".png", "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        with open(ev + ".json") as f:
            e = json.load(f)
        self.assertGreaterEqual(e["summary"]["scored"], 1)
        self.assertLess(e["summary"]["median_ate_m"], 0.2)
        self.assertLess(e["summary"]["median_scale_error_pct"], 5.0)
        with open(ev + ".csv") as f:
            self.assertTrue(f.readline().startswith("dataset,method,windows_scored"))

    def test_vio_backend_and_raw_vio(self):
        out = os.path.join(WORK, "out", "vio")
        run("uni_recover", REC, "--backend", "vio", "--out", out, "--write-vio", "--quiet", expect=0)
        r = report(out)
        self.assertGreater(r["vio"]["chunks"], 0)
        self.assertIn("implausible_share", r["vio"])
        self.assertTrue(os.path.exists(out + ".vio.tum"))
        self.assertAlmostEqual(len(read_tum(out + ".vio.tum")), r["frames"]["selected"], delta=1)
        # The occluded camera leaves the VIO alone in uni_synth, but the LiDAR has no support there.
        self.assertTrue(any(not s["accepted"] for s in r["segments"]))

    def test_export_windows_match_the_layout(self):
        d = os.path.join(WORK, "export")
        run("uni_recover", REC, "--export-windows", d, "--quiet", expect=0)
        wins = sorted(glob.glob(os.path.join(d, "window_*", "window.json")))
        ref = sorted(glob.glob(os.path.join(WORK, "da3", "window_*", "window.json")))
        self.assertEqual(len(wins), len(ref))
        for a, b in zip(wins, ref):
            with open(a) as f:
                wa = json.load(f)
            with open(b) as f:
                wb = json.load(f)
            self.assertEqual([x["stamp_ns"] for x in wa["frames"]], [x["stamp_ns"] for x in wb["frames"]])
            for x in wa["frames"]:
                with open(os.path.join(os.path.dirname(a), x["image"]), "rb") as f:
                    self.assertEqual(f.read(2), b"\xff\xd8")  # the recorded JPEG
        self.assertEqual(len(wins[0].split(os.sep)[-2]), len("window_000000"))

    def test_tum_rgbd_folder(self):
        tum = os.path.join(WORK, "tum")
        for f in ("rgb.txt", "depth.txt", "groundtruth.txt", "intrinsics.txt"):
            self.assertTrue(os.path.exists(os.path.join(tum, f)), f)
        out = os.path.join(WORK, "out", "tum")
        run("uni_recover", tum, "--backend", "da3", "--da3-dir", os.path.join(WORK, "da3"), "--out", out,
            "--quiet", expect=0)
        r = report(out)
        self.assertEqual(r["input"]["kind"], "tum_rgbd")
        self.assertGreaterEqual(sum(s["accepted"] for s in r["segments"]), 1)
        p = run("uni_eval_traj", out, "--gt", os.path.join(tum, "groundtruth.txt"), "--dataset", "TUM", expect=0)
        self.assertIn("| TUM | da3 |", p.stdout)
        # Without intrinsics: a clear error (bad input), then with them as options.
        bare = os.path.join(WORK, "tum_bare")
        shutil.rmtree(bare, ignore_errors=True)
        shutil.copytree(tum, bare)
        os.remove(os.path.join(bare, "intrinsics.txt"))
        p = run("uni_recover", bare, "--backend", "da3", "--da3-dir", os.path.join(WORK, "da3"), "--out",
                os.path.join(WORK, "out", "bare"), expect=2)
        self.assertIn("--tum-intrinsics", p.stderr)
        with open(os.path.join(tum, "intrinsics.txt")) as f:
            k = [l for l in f if not l.startswith("#")][0].split()[:4]
        run("uni_recover", bare, "--backend", "da3", "--da3-dir", os.path.join(WORK, "da3"), "--out",
            os.path.join(WORK, "out", "bare"), "--tum-intrinsics", ",".join(k), "--quiet", expect=0)

    def test_eval_hand_made(self):
        gt = read_tum(os.path.join(WORK, "rec.tum"))
        sub = gt[::8]  # 3.75 Hz
        c, s = math.cos(0.5), math.sin(0.5)
        moved = [[r[0] + 0.01, c * r[1] - s * r[2] + 3.0, s * r[1] + c * r[2] - 1.0, r[3] + 0.5] + r[4:] for r in sub]
        write_tum(os.path.join(WORK, "moved.tum"), moved)
        ev = os.path.join(WORK, "eval", "moved")
        run("uni_eval_traj", os.path.join(WORK, "moved.tum"), "--gt", os.path.join(WORK, "rec.tum"), "--rate-hz",
            3.75, "--out", ev, "--quiet", expect=0)
        with open(ev + ".json") as f:
            e = json.load(f)
        self.assertEqual(e["summary"]["scored"], e["summary"]["windows"])
        self.assertLess(e["summary"]["median_ate_m"], 1e-6)
        self.assertLess(e["summary"]["median_scale_error_pct"], 1e-4)
        scaled = [[r[0], 1.1 * r[1], 1.1 * r[2], 1.1 * r[3]] + r[4:] for r in sub]
        write_tum(os.path.join(WORK, "scaled.tum"), scaled)
        run("uni_eval_traj", os.path.join(WORK, "scaled.tum"), "--gt", os.path.join(WORK, "rec.tum"), "--rate-hz",
            3.75, "--out", ev, "--quiet", expect=0)
        with open(ev + ".json") as f:
            e = json.load(f)
        self.assertAlmostEqual(e["summary"]["median_scale_error_pct"], 10.0, places=4)
        # Unreadable estimate or truth: bad input.
        with open(os.path.join(WORK, "bad.tum"), "w") as f:
            f.write("1 2 3\n")
        p = run("uni_eval_traj", os.path.join(WORK, "bad.tum"), "--gt", os.path.join(WORK, "rec.tum"), expect=2)
        self.assertIn("bad.tum:1: expected 8 fields", p.stderr)
        run("uni_eval_traj", os.path.join(WORK, "nothing"), "--gt", os.path.join(WORK, "rec.tum"), expect=2)

    def test_damaged_input(self):
        da3 = os.path.join(WORK, "da3")
        # Not a file, not MCAP.
        run("uni_recover", os.path.join(WORK, "missing.mcap"), "--backend", "vio", "--out",
            os.path.join(WORK, "out", "x"), expect=2)
        junk = os.path.join(WORK, "junk.mcap")
        with open(junk, "wb") as f:
            f.write(os.urandom(5000))
        p = run("uni_recover", junk, "--backend", "vio", "--out", os.path.join(WORK, "out", "x"), expect=2)
        self.assertIn("junk.mcap", p.stderr)
        # Truncated: what is there is recovered, or a clear error; never a crash or a half file.
        with open(REC, "rb") as f:
            data = f.read()
        cut = os.path.join(WORK, "cut.mcap")
        with open(cut, "wb") as f:
            f.write(data[:int(len(data) * 0.55)])
        out = os.path.join(WORK, "out", "cut")
        p = run("uni_recover", cut, "--backend", "da3", "--da3-dir", da3, "--out", out)
        self.assertIn(p.returncode, (0, 2), p.stderr)
        no_partials(os.path.dirname(out))
        if p.returncode == 0:
            r = report(out)
            self.assertLess(r["frames"]["selected"], 120)
            self.assertGreater(r["frames"]["selected"], 0)
        else:
            self.assertIn("cut.mcap", p.stderr)
        # Missing depth: a profile without the depth stream -> every segment rejected for lack of metric support.
        with open(os.path.join(HERE, "..", "config", "recording_profile.yaml")) as f:
            profile = f.read()

        def without(text, stream):
            out_lines, skip = [], False
            for line in text.splitlines():
                if line.startswith("  %s:" % stream):
                    skip = True
                    continue
                if skip and line.startswith("    "):
                    continue
                skip = False
                out_lines.append(line)
            return "\n".join(out_lines) + "\n"

        def recover_with(name, text):
            path = os.path.join(WORK, name + ".yaml")
            with open(path, "w") as f:
                f.write(text)
            out = os.path.join(WORK, "out", name)
            run("uni_recover", REC, "--backend", "da3", "--da3-dir", da3, "--out", out, "--profile", path,
                "--quiet", expect=0)
            return report(out)

        r = recover_with("no_depth", without(without(profile, "depth"), "confidence"))
        self.assertEqual(r["frames"]["with_lidar"], 0)
        self.assertTrue(r["segments"])
        for s in r["segments"]:
            self.assertFalse(s["accepted"])
            self.assertTrue(s["reason"].startswith("no_metric_support"), s["reason"])
        # Missing intrinsics: no calibration streams -> no LiDAR support either, said in the report.
        r = recover_with("no_cal", without(without(profile, "rgb_calibration"), "depth_calibration"))
        self.assertGreater(r["input"]["without_lidar_intrinsics"], 0)
        self.assertFalse(any(s["accepted"] for s in r["segments"]))
        # Missing predictions: every window fails, the report says so, and the stale segment files of an earlier
        # run with this prefix are removed.
        out = os.path.join(WORK, "out", "stale")
        run("uni_recover", REC, "--backend", "da3", "--da3-dir", da3, "--out", out, "--quiet", expect=0)
        self.assertTrue(glob.glob(out + ".seg*.tum"))
        run("uni_recover", REC, "--backend", "da3", "--da3-dir", os.path.join(WORK, "nope"), "--out", out,
            "--quiet", expect=0)
        r = report(out)
        self.assertTrue(all(w["status"] == "failed" for w in r["windows"]))
        self.assertTrue(all(s["reason"].startswith("estimator_failed") for s in r["segments"]))
        self.assertFalse(glob.glob(out + ".seg*.tum"))


if __name__ == "__main__":
    if len(sys.argv) != 6:
        print(__doc__, file=sys.stderr)
        sys.exit(64)
    for k, v in zip(("uni_synth", "uni_da3_synth", "uni_recover", "uni_eval_traj"), sys.argv[1:5]):
        TOOLS[k] = v
    WORK = sys.argv[5]
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    unittest.main(argv=[sys.argv[0], "-v"])
