#!/usr/bin/env python3
"""The training-data figures (issue 12's closing note) on synthetic recordings: trajectories, frames, the share of
near-stationary windows and the same after visualnav-transformer's own cutting rule, export throughput (recorded
hours per wall-clock hour), and peak memory (RSS) of uni_export and mcap_to_bag on two recording lengths.

usage: source scripts/env.sh && scripts/bench_training_data.py [--dir DIR] [--count 5] [--duration 600]
       [--size 320x180] [--fps 30] [--perf-fps 30] [--long 1800]

Makes the recordings once (uni_synth seeds 1..count at --fps; seed 1 at --perf-fps and seed 101 of --long seconds
at --perf-fps for the throughput and memory runs; kept in DIR), runs uni_export on the set (split 0.2 by outing) and
uni_dataset_report over it, then mcap_to_bag and uni_export alone on the two --perf-fps recordings. Writes DIR/bench_training_data.json and .md. Peak RSS from wait4() (a process
and the children it waited for: uni_export's includes mcap_to_bag's). Not a test: it takes minutes to an hour."""
import argparse
import json
import os
import subprocess
import sys
import time

here = os.path.dirname(os.path.realpath(__file__))
root = os.path.dirname(here)


def tool(name):
    for d in (os.path.join(root, "catkin_build", "devel", "lib", "uni_nav"), here):
        p = os.path.join(d, name)
        if os.path.exists(p):
            return p
    sys.exit("bench_training_data: %s not built (cmake --build catkin_build --target %s)" % (name, name))


def timed(cmd):
    """-> (wall s, stdout); fails loudly."""
    t0 = time.time()
    p = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate()
    wall = time.time() - t0
    if p.returncode != 0:
        sys.exit("bench_training_data: %s failed (%d):\n%s%s" % (" ".join(map(str, cmd)), p.returncode, out, err))
    return wall, out


def timed_rss(cmd):
    t0 = time.time()
    pid = os.fork()
    if pid == 0:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os.execv(str(cmd[0]), [str(c) for c in cmd])
    _, status, ru = os.wait4(pid, 0)
    wall = time.time() - t0
    if status != 0:
        sys.exit("bench_training_data: %s failed (status %d)" % (" ".join(map(str, cmd)), status))
    return wall, ru.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", default="/tmp/bench_training_data")
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--duration", type=float, default=600)
    ap.add_argument("--size", default="320x180")
    ap.add_argument("--fps", type=float, default=30, help="camera rate of the figure set")
    ap.add_argument("--perf-fps", type=float, default=30, help="camera rate of the throughput / memory recordings")
    ap.add_argument("--long", type=float, default=1800, help="the long recording for the memory comparison (s); 0 "
                    "skips it")
    a = ap.parse_args()
    w, h = a.size.split("x")
    os.makedirs(a.dir, exist_ok=True)
    synth, m2b = tool("uni_synth"), tool("mcap_to_bag")
    export, report = os.path.join(here, "uni_export"), os.path.join(here, "uni_dataset_report")
    uni_mcap = tool("uni_mcap")

    def recording(seed, duration, fps):
        path = os.path.join(a.dir, "rec%d_%ds_%gfps.mcap" % (seed, duration, fps))
        if not os.path.exists(path):
            print("making %s ..." % path, flush=True)
            timed([synth, "--out", path, "--seed", seed, "--duration", duration, "--width", w, "--height", h,
                   "--fps", fps, "--quiet"])
        return path

    recs = [recording(s, int(a.duration), a.fps) for s in range(1, a.count + 1)]
    res = {"recordings": recs, "size": a.size, "fps": a.fps, "duration_s": a.duration, "perf_fps": a.perf_fps,
           "machine": os.uname().nodename, "load_before": os.getloadavg()}

    out = os.path.join(a.dir, "export")
    print("uni_export on %d recordings ..." % len(recs), flush=True)
    wall, rss = timed_rss([export, out, *recs, "--test-fraction", "0.2", "--seed", "0", "--mcap-to-bag", m2b,
                           "--overwrite", "--quiet"])
    meta = json.load(open(os.path.join(out, "uni", "uni_export.json")))
    st = meta["stationary"]
    recorded_h = len(recs) * a.duration / 3600.0
    res["export"] = {"wall_s": wall, "peak_rss_mib": rss, "recorded_hours": recorded_h,
                     "recorded_hours_per_wall_hour": recorded_h / (wall / 3600.0),
                     "trajectories": len(meta["trajectories"]), "frames": meta["frames"],
                     "stationary_share": st["share"], "windows": st["windows"],
                     "stationary_windows": st["stationary_windows"], "visualnav_cut": st["visualnav_cut"],
                     "metric_waypoint_spacing": meta["data_config"]["metric_waypoint_spacing"],
                     "splits": {k: meta["splits"][k] for k in ("train_outings", "test_outings")}}
    print("uni_dataset_report ...", flush=True)
    rep_dir = os.path.join(a.dir, "report")
    timed([report, *recs, "--out", rep_dir, "--name", "synthetic", "--uni-mcap", uni_mcap, "--overwrite", "--quiet"])
    res["report"] = json.load(open(os.path.join(rep_dir, "report.json")))["totals"]

    lengths = []
    if a.long > 0:
        lengths.append((recording(101, int(a.long), a.perf_fps), a.long))
    lengths.append((recording(1, int(a.duration), a.perf_fps), a.duration))
    res["memory"] = []
    for rec, dur in lengths:
        print("memory on %s ..." % rec, flush=True)
        bags = os.path.join(a.dir, "bags_mem")
        subprocess.run(["rm", "-rf", bags])
        w1, r1 = timed_rss([m2b, rec, bags, "--trajectory", rec[:-5] + ".tum", "--quiet"])
        o = os.path.join(a.dir, "export_mem")
        w2, r2 = timed_rss([export, o, rec, "--test-fraction", "0", "--mcap-to-bag", m2b, "--overwrite", "--quiet"])
        w3, r3 = timed_rss([export, o, bags, "--test-fraction", "0", "--overwrite", "--quiet"])
        res["memory"].append({"recording": rec, "duration_s": dur, "mcap_size_mb": os.path.getsize(rec) / 1e6,
                              "recorded_hours_per_wall_hour": dur / w2,
                              "mcap_to_bag": {"wall_s": w1, "peak_rss_mib": r1},
                              "uni_export_from_recording": {"wall_s": w2, "peak_rss_mib": r2},
                              "uni_export_from_bags": {"wall_s": w3, "peak_rss_mib": r3}})
        subprocess.run(["rm", "-rf", bags, o])

    with open(os.path.join(a.dir, "bench_training_data.json"), "w") as f:
        json.dump(res, f, indent=1)
    e, vn = res["export"], res["export"]["visualnav_cut"]
    lines = ["# Training-data figures (%d uni_synth recordings of %g s, %s at %g fps; load %.1f before)" % (
                 len(recs), a.duration, a.size, a.fps, res["load_before"][0]), "",
             "| | trajectories | frames (4 Hz) | near-stationary windows |", "|---|---|---|---|",
             "| uni_export (stops kept) | %d | %d | %.2f %% (%d of %d) |" % (
                 e["trajectories"], e["frames"], 100 * e["stationary_share"], e["stationary_windows"], e["windows"]),
             "| after visualnav's filter_backwards | %d | %d (%.1f %% deleted) | %.2f %% (%d of %d) |" % (
                 vn["trajectories"], vn["frames"], 100 * vn["deleted_share"], 100 * vn["stationary_share"],
                 vn["stationary_windows"], vn["windows"]), "",
             "Export: %.2f recorded hours in %.0f s wall = %.1f recorded hours per wall-clock hour, peak RSS %.0f MiB "
             "(uni_export + mcap_to_bag); metric_waypoint_spacing %.4f m." % (
                 e["recorded_hours"], e["wall_s"], e["recorded_hours_per_wall_hour"], e["peak_rss_mib"],
                 e["metric_waypoint_spacing"]), "",
             "At %g fps (wall, peak RSS):" % a.perf_fps, "",
             "| recording | MCAP | mcap_to_bag | uni_export from the recording (recorded h / wall h) | from the bags |",
             "|---|---|---|---|---|"]
    for m in res["memory"]:
        lines.append("| %g s | %.0f MB | %.0f s, %.0f MiB | %.0f s (%.0f), %.0f MiB | %.0f s, %.0f MiB |" % (
            m["duration_s"], m["mcap_size_mb"], m["mcap_to_bag"]["wall_s"], m["mcap_to_bag"]["peak_rss_mib"],
            m["uni_export_from_recording"]["wall_s"], m["recorded_hours_per_wall_hour"],
            m["uni_export_from_recording"]["peak_rss_mib"],
            m["uni_export_from_bags"]["wall_s"], m["uni_export_from_bags"]["peak_rss_mib"]))
    with open(os.path.join(a.dir, "bench_training_data.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
