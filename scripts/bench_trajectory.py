#!/usr/bin/env python3
"""bench_trajectory.py: the figures of metric trajectory recovery (issue 11) on uni_synth recordings.

Makes recordings (uni_synth, with an occluded and a carried stretch and frequent VIO failures), DA3-like
predictions (uni_da3_synth), runs uni_recover per backend and uni_eval_traj against the ground truth, and writes
the table in the paper's layout per backend plus the raw VIO: windows scored, median scale error (%), median metric
ATE (m), segments rejected and why; the same for the windows overlapping a VIO failure; whether every occluded and
carried stretch was rejected; the share of clean windows scored; throughput (recorded hours per wall-clock hour)
and peak memory of uni_recover against the recording's length.

usage: bench_trajectory.py --bin DIR --work DIR [--seeds 11,12,13,14,15] [--duration 600]
                           [--backends da3,vio] [--width 160 --height 90] [--fps 30] [--process-res 504]
                           [--memory-lengths 60] [--memory-backends vio] [--keep] [--out FILE.md]

A seed whose evaluations are already in WORK is not made again (an interrupted run resumes; --summarize only
writes the tables from what is there).

--bin is the folder with uni_synth, uni_da3_synth, uni_recover, uni_eval_traj (catkin_build/devel/lib/uni_nav).
A 600 s recording at 160x90 is about 2 GB and takes a few minutes of one core to make; recordings are deleted
after use unless --keep. Backends that need images at their detail (mono, rgbd) want --width 320 --height 180.
Not a test: nothing is asserted; the numbers go to the Markdown and JSON files.
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time


def run(cmd, log):
    t0 = time.time()
    p = subprocess.run([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       universal_newlines=True)
    wall = time.time() - t0
    with open(log, "a") as f:
        f.write("$ %s\n(exit %d, %.1f s)\n%s%s\n" % (" ".join(map(str, cmd)), p.returncode, wall, p.stdout[-4000:],
                                                    p.stderr[-4000:]))
    if p.returncode != 0:
        raise RuntimeError("%s failed (exit %d): %s" % (cmd[0], p.returncode, p.stderr[-2000:]))
    return p, wall


def peak_rss(stderr):
    m = re.findall(r"peak RSS (\d+) MiB", stderr)
    return int(m[-1]) if m else None


def median(v):
    return statistics.median(v) if v else float("nan")


def pooled(evals, subset=None):
    """Windows of several uni_eval_traj JSONs pooled: (scored, total, median scale error, median ATE)."""
    scored = total = 0
    se, ate = [], []
    for e in evals:
        for w in e["windows"]:
            if subset == "clean" and w["marks"]:
                continue
            if subset not in (None, "clean") and subset not in w["marks"]:
                continue
            total += 1
            if not w["scored"]:
                continue
            scored += 1
            ate.append(w["ate_m"])
            if w["scale_error_pct"] is not None:
                se.append(w["scale_error_pct"])
    return scored, total, median(se), median(ate)


def rejected(reports):
    counts = {}
    for r in reports:
        for s in r["segments"]:
            if not s["accepted"]:
                code = s["reason"].split(":")[0]
                counts[code] = counts.get(code, 0) + 1
    return counts


def events_rejected(report, intervals):
    """Each occluded / carried stretch (uni_eval_traj's intervals from scene.json): no accepted pose inside it (the
    carry's 1 s ramps excluded)."""
    eps = 1e-3  # the stamps and scene.json's times are the same clock, printed differently
    spans = [(e["t_start"] + eps, e["t_end"] - eps, "occluded") for e in intervals if e["kind"] == "occluded"]
    spans += [(e["t_start"] + 1.0, e["t_end"] - 1.0, "carried") for e in intervals if e["kind"] == "carried"]
    out = []
    for a, b, kind in spans:
        bad = 0
        for s in report["segments"]:
            if not s["accepted"]:
                continue
            with open(s["file"]) as f:
                for line in f:
                    if line.startswith("#"):
                        continue
                    t = float(line.split()[0])
                    bad += a <= t < b
        out.append((kind, bad == 0, bad))
    return out


def fmt(x, digits):
    return "-" if x != x else ("%." + str(digits) + "f") % x


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--seeds", default="11,12,13,14,15")
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--backends", default="da3,vio")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=90)
    ap.add_argument("--memory-lengths", default="60", help="extra recording lengths (s) for peak memory vs length")
    ap.add_argument("--memory-backends", default="vio", help="backends run on those (default %(default)s)")
    ap.add_argument("--fps", type=float, default=30.0, help="uni_synth camera rate (10 makes recordings 3x faster)")
    ap.add_argument("--process-res", type=int, default=504, help="uni_da3_synth depth grid (long side)")
    ap.add_argument("--summarize", action="store_true", help="only the tables, from the evaluations in WORK")
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    tool = {n: os.path.join(a.bin, n) for n in ("uni_synth", "uni_da3_synth", "uni_recover", "uni_eval_traj")}
    os.makedirs(a.work, exist_ok=True)
    log = os.path.join(a.work, "bench.log")
    seeds = [int(s) for s in a.seeds.split(",") if s]
    backends = [b for b in a.backends.split(",") if b]
    evals = {b: [] for b in backends + ["raw VIO"]}
    reports = {b: [] for b in backends}
    perf = {b: [] for b in backends}
    event_checks = {b: [] for b in backends}
    memory = []
    synth_wall = []

    def recording(seed, duration, events=True):
        rec = os.path.join(a.work, "rec_%d_%d.mcap" % (seed, duration))
        cmd = [tool["uni_synth"], "--out", rec, "--seed", seed, "--duration", duration, "--width", a.width,
               "--height", a.height, "--render-scale", 1, "--fps", a.fps, "--quiet"]
        if events:
            cmd += ["--occlude", "%g:6" % round(0.3 * duration), "--carry", "%g:8" % round(0.65 * duration),
                    "--vio-failures-per-minute", 1.7]
        _, w = run(cmd, log)
        synth_wall.append(w)
        return rec

    perf_file = os.path.join(a.work, "perf.json")
    saved = json.load(open(perf_file)) if os.path.exists(perf_file) else {"perf": {}, "memory": [], "synth_wall": []}
    for seed in seeds:
        d = int(a.duration)
        ev_files = {b: os.path.join(a.work, "eval", "%s_%d.json" % (b, seed)) for b in backends}
        if a.summarize or all(os.path.exists(f) for f in ev_files.values()):
            for b in backends:
                with open(ev_files[b]) as f:
                    evals[b].append(json.load(f))
                with open(os.path.join(a.work, "out", "%s_%d.report.json" % (b, seed))) as f:
                    reports[b].append(json.load(f))
                event_checks[b].extend(events_rejected(reports[b][-1], evals[b][-1]["intervals"]))
                if b == "vio":
                    with open(os.path.join(a.work, "eval", "rawvio_%d.json" % seed)) as f:
                        evals["raw VIO"].append(json.load(f))
                perf[b] += [tuple(x) for x in saved["perf"].get("%s_%d" % (b, seed), [])]
            continue
        rec = recording(seed, d)
        gt = rec[:-5] + ".tum"
        da3 = os.path.join(a.work, "da3_%d" % seed)
        if "da3" in backends:
            run([tool["uni_da3_synth"], rec, "--out", da3, "--seed", seed, "--process-res", a.process_res,
                 "--quiet"], log)
        for b in backends:
            out = os.path.join(a.work, "out", "%s_%d" % (b, seed))
            cmd = [tool["uni_recover"], rec, "--backend", b, "--out", out]
            if b == "da3":
                cmd += ["--da3-dir", da3]
            if b == "vio":
                cmd += ["--write-vio"]
            p, w = run(cmd, log)
            perf[b].append((d, w, peak_rss(p.stderr)))
            saved["perf"]["%s_%d" % (b, seed)] = [perf[b][-1]]
            with open(out + ".report.json") as f:
                rep = json.load(f)
            reports[b].append(rep)
            if b == "vio":
                evr = os.path.join(a.work, "eval", "rawvio_%d" % seed)
                run([tool["uni_eval_traj"], out + ".vio.tum", "--gt", gt, "--scene", rec, "--out", evr, "--method",
                     "raw VIO", "--quiet"], log)
                with open(evr + ".json") as f:
                    evals["raw VIO"].append(json.load(f))
            ev = os.path.join(a.work, "eval", "%s_%d" % (b, seed))
            run([tool["uni_eval_traj"], out, "--gt", gt, "--scene", rec, "--out", ev, "--method", b, "--quiet"], log)
            with open(ev + ".json") as f:
                evals[b].append(json.load(f))
            event_checks[b].extend(events_rejected(rep, evals[b][-1]["intervals"]))
        saved["synth_wall"] = saved.get("synth_wall", []) + synth_wall[-1:]
        with open(perf_file, "w") as f:
            json.dump(saved, f)
        if not a.keep:
            for p in (rec, gt):
                os.remove(p)
            shutil.rmtree(da3, ignore_errors=True)
        print("bench_trajectory: seed %d done" % seed, file=sys.stderr)
    if "vio" not in backends:
        del evals["raw VIO"]

    # Peak memory against the length (the recordings are read whole: this shows whether memory grows with them).
    for L in [int(x) for x in a.memory_lengths.split(",") if x] if not a.summarize else []:
        done = [m for m in saved["memory"] if m[1] == L]
        if done:
            memory += [tuple(m) for m in done]
            continue
        rec = recording(100 + L, L, events=False)
        for b in [x for x in a.memory_backends.split(",") if x]:
            out = os.path.join(a.work, "out", "mem_%s_%d" % (b, L))
            cmd = [tool["uni_recover"], rec, "--backend", b, "--out", out]
            if b == "da3":
                da3 = os.path.join(a.work, "da3_mem_%d" % L)
                run([tool["uni_da3_synth"], rec, "--out", da3, "--process-res", a.process_res, "--quiet"], log)
                cmd += ["--da3-dir", da3]
            p, w = run(cmd, log)
            memory.append((b, L, peak_rss(p.stderr), w))
            saved["memory"].append(memory[-1])
            with open(perf_file, "w") as f:
                json.dump(saved, f)
            if b == "da3" and not a.keep:
                shutil.rmtree(da3, ignore_errors=True)
        if not a.keep:
            os.remove(rec)
            os.remove(rec[:-5] + ".tum")
    for b in backends:
        for d, w, rss in perf[b]:
            memory.append((b, d, rss, w))

    # The tables.
    md = ["# Trajectory recovery on uni_synth recordings", ""]
    md.append("%d recordings of %g s (seeds %s) at %dx%d, %g fps, each with a 6 s occluded and an 8 s carried "
              "stretch and VIO failures at 1.7 per minute; DA3-like predictions at %d px; windows of 12 s (48 frames "
              "at 4 Hz) one after the other, pooled over the recordings (medians over all their windows)." % (
                  len(seeds), a.duration, a.seeds, a.width, a.height, a.fps, a.process_res))
    md.append("")
    md.append("| Dataset | Method | Windows scored | Scale err. (%) | Metric ATE (m) | Clean windows scored | "
              "Segments rejected (why) |")
    md.append("| --- | --- | ---: | ---: | ---: | ---: | --- |")
    res = {"seeds": seeds, "duration_s": a.duration, "rows": [], "failure_rows": [], "events": {}, "perf": {},
           "memory": memory}
    for b, e in evals.items():
        sc, tot, se, ate = pooled(e)
        csc, ctot, _, _ = pooled(e, "clean")
        rej = rejected(reports.get(b, []))
        why = ", ".join("%s %d" % kv for kv in sorted(rej.items())) if b in reports else "(no rejection)"
        md.append("| uni_synth | %s | %d/%d | %s | %s | %d/%d (%.1f%%) | %s |" % (
            b if b != "da3" else "da3 (DA3-like) + anchor", sc, tot, fmt(se, 2), fmt(ate, 4), csc, ctot,
            100.0 * csc / max(1, ctot), why))
        res["rows"].append({"method": b, "scored": sc, "windows": tot, "scale_error_pct": se, "ate_m": ate,
                            "clean_scored": csc, "clean_windows": ctot, "rejected": rej})
    md += ["", "Windows overlapping a VIO failure segment:", "",
           "| Method | Windows scored | Scale err. (%) | Metric ATE (m) |", "| --- | ---: | ---: | ---: |"]
    for b, e in evals.items():
        sc, tot, se, ate = pooled(e, "vio_failure")
        md.append("| %s | %d/%d | %s | %s |" % (b, sc, tot, fmt(se, 2), fmt(ate, 4)))
        res["failure_rows"].append({"method": b, "scored": sc, "windows": tot, "scale_error_pct": se, "ate_m": ate})
    md += ["", "Occluded and carried stretches (no accepted pose inside; the carry's 1 s ramps excluded):", ""]
    for b in backends:
        ok = [c for c in event_checks[b] if c[1]]
        md.append("- %s: %d of %d stretches rejected (%s)" % (b, len(ok), len(event_checks[b]), ", ".join(
            "%s %s" % (k, "ok" if g else "%d poses accepted" % n) for k, g, n in event_checks[b])))
        res["events"][b] = event_checks[b]
    md += ["", "VIO plausibility (the pipeline's check on every window): " + ", ".join(
        "%s: %d of %d chunks implausible" % (b, sum(r["vio"]["implausible_chunks"] for r in reports[b]),
                                             sum(r["vio"]["chunks"] for r in reports[b]))
        for b in backends[:1] if reports[b] and "vio" in reports[b][0])]
    md += ["", "| Backend | recorded hours per wall-clock hour (median) | peak RSS (MiB) by recording length |",
           "| --- | ---: | --- |"]
    for b in backends:
        rates = [d / w for d, w, _ in perf[b] if w > 0]
        mem = sorted((L, rss) for bb, L, rss, _ in memory if bb == b)
        md.append("| %s | %.0f | %s |" % (b, median(rates), ", ".join("%d s: %s" % (L, rss) for L, rss in mem)))
        res["perf"][b] = {"recorded_hours_per_hour": median(rates)}
    md += ["", "uni_synth: %.0f s wall per recording (median)." % median(saved.get("synth_wall", []))]
    text = "\n".join(md) + "\n"
    out = a.out or os.path.join(a.work, "results.md")
    with open(out, "w") as f:
        f.write(text)
    with open(os.path.splitext(out)[0] + ".json", "w") as f:
        json.dump(res, f, indent=1)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
