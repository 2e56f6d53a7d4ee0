#!/usr/bin/env python3
"""Corpus throughput of uni_corpus (issue 16's figures): N uni_synth recordings through every step with -j J
(recorded hours per wall-clock hour, per step and for the run), uni_corpus' own overhead (its wall time outside the
tools, and a second run that has nothing to do), and optionally the same corpus through a single-node Slurm on this
machine (test/corpus/slurm_local.py) for the Slurm run's wall time.

usage: source scripts/env.sh && python3 scripts/bench_corpus.py [--count 5] [--duration 600] [--size 320x180] [--fps 10]
           [-j 2] [--slurm] [--work DIR] [--steps ...]

The recordings are made once (kept in WORK/rec, reused when the parameters match). Trajectories: uni_synth's exact
ground truth (--trajectory-source ground-truth) until uni_recover is installed; with --recover the real uni_recover
runs. Writes WORK/bench_corpus.json and prints a Markdown table.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time

here = os.path.dirname(os.path.realpath(__file__))
root = os.path.dirname(here)
sys.path.insert(0, os.path.join(root, "test", "corpus"))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--count", type=int, default=5)
    p.add_argument("--duration", type=float, default=600)
    p.add_argument("--size", default="320x180")
    p.add_argument("--fps", type=float, default=10)
    p.add_argument("-j", "--jobs", type=int, default=2)
    p.add_argument("--steps", default="validate,recover,anonymize,export,report,audit")
    p.add_argument("--recover", action="store_true", help="run uni_recover instead of using the ground truth")
    p.add_argument("--slurm", action="store_true", help="also through a single-node Slurm on this machine")
    p.add_argument("--work", default=os.path.join(os.environ.get("UNI_NAV_BUILD", os.path.join(root, "catkin_build")),
                                                  "bench_corpus"))
    p.add_argument("--tool-dir", default=None, help="the tools (default: $UNI_NAV_BUILD/devel/lib/uni_nav)")
    a = p.parse_args()
    tools = a.tool_dir or os.path.join(os.environ.get("UNI_NAV_BUILD", os.path.join(root, "catkin_build")),
                                       "devel", "lib", "uni_nav")
    corpus = [sys.executable, os.path.join(tools, "uni_corpus")]
    w, h = a.size.split("x")
    os.makedirs(os.path.join(a.work, "rec"), exist_ok=True)
    os.chdir(a.work)

    # Recordings (made once).
    params = {"count": a.count, "duration": a.duration, "size": a.size, "fps": a.fps}
    made = {}
    try:
        made = json.load(open("rec/params.json"))
    except (OSError, ValueError):
        pass
    entries = []
    for i in range(1, a.count + 1):
        path = "rec/r%d.mcap" % i
        if made != params or not os.path.isfile(path):
            t0 = time.monotonic()
            subprocess.run([os.path.join(tools, "uni_synth"), "--out", path, "--seed", str(i), "--duration",
                            str(a.duration), "--width", w, "--height", h, "--fps", str(a.fps), "--quiet"], check=True)
            sys.stderr.write("bench_corpus: %s made in %.0f s\n" % (path, time.monotonic() - t0))
        entries.append({"path": path, "outing": "o%d" % i, "operator": "op%d" % (i % 3), "city": "c%d" % (i % 2),
                        "rig": "A" if i % 2 else "B", "split": "test" if i == a.count else "train"})
    with open("rec/params.json", "w") as f:
        json.dump(params, f)
    import yaml
    with open("corpus.yaml", "w") as f:
        yaml.safe_dump({"recordings": entries}, f)
    sizes = [os.path.getsize(e["path"]) for e in entries]

    base = ["run", "corpus.yaml", "--steps", a.steps]
    if not a.recover:
        base += ["--trajectory-source", "ground-truth"]
    results = {"params": params, "jobs": a.jobs, "steps": a.steps, "mcap_bytes": sizes,
               "load_before": os.getloadavg()}

    def timed(args, env=None):
        t0 = time.monotonic()
        pr = subprocess.run(corpus + args, capture_output=True, text=True, env=env)
        wall = time.monotonic() - t0
        if pr.returncode != 0:
            sys.stderr.write(pr.stdout + pr.stderr)
            raise SystemExit("uni_corpus failed (exit %d)" % pr.returncode)
        return wall

    shutil.rmtree("out", ignore_errors=True)
    wall = timed(base + ["--out", "out", "-j", str(a.jobs)])
    s = json.load(open("out/summary.json"))
    results["local"] = {"wall_s": wall, "summary_steps": s["steps"], "overhead": s["overhead"],
                        "corpus_steps": s["corpus_steps"], "recorded_h": s["recorded_h_finished"],
                        "recorded_h_per_wall_h": s["recorded_h_finished"] * 3600.0 / wall}
    results["load_after"] = os.getloadavg()
    wall2 = timed(base + ["--out", "out", "-j", str(a.jobs)])
    results["noop_wall_s"] = wall2

    if a.slurm:
        import slurm_local
        shutil.rmtree("out_slurm", ignore_errors=True)
        with slurm_local.SlurmCluster(cpus=os.cpu_count() or 2) as c:
            wall3 = None
            t0 = time.monotonic()
            pr = subprocess.run(corpus + base + ["--out", "out_slurm", "--slurm", "--wait", "--slurm-cpus-per-task",
                                                 "1", "--slurm-mem", "2G"], capture_output=True, text=True, env=c.env)
            wall3 = time.monotonic() - t0
            if pr.returncode != 0:
                sys.stderr.write(pr.stdout + pr.stderr)
        ss = json.load(open("out_slurm/summary.json"))
        results["slurm"] = {"wall_s": wall3, "finished": ss["finished"], "rc": pr.returncode,
                            "recorded_h_per_wall_h": ss["recorded_h_finished"] * 3600.0 / wall3}

    with open("bench_corpus.json", "w") as f:
        json.dump(results, f, indent=1)
    loc = results["local"]
    print("%d x %.0f s uni_synth %s at %g fps (%.0f MB each), -j %d, load %.1f -> %.1f"
          % (a.count, a.duration, a.size, a.fps, sum(sizes) / len(sizes) / 1e6, a.jobs, results["load_before"][0],
             results["load_after"][0]))
    print("")
    print("| step | recordings | tool wall s (sum) | CPU s (sum) | recorded h per wall h (one process) |")
    print("|---|---|---|---|---|")
    for step, ps in loc["summary_steps"].items():
        print("| %s | %d | %.1f | %.1f | %s |" % (step, ps["ran"], ps["wall_s"], ps["cpu_s"],
                                                 "%.1f" % ps["recorded_h_per_wall_h"]
                                                 if ps["recorded_h_per_wall_h"] else "-"))
    for step, e in loc["corpus_steps"].items():
        print("| %s (corpus) | %s | %.1f | | |" % (step, e.get("recordings"), e.get("wall_s") or 0.0))
    o = loc["overhead"]
    print("")
    print("run: %.1f s wall for %.3f recorded h: %.1f recorded h per wall-clock h with -j %d"
          % (loc["wall_s"], loc["recorded_h"], loc["recorded_h_per_wall_h"], a.jobs))
    print("uni_corpus overhead: %.2f s of %.1f s recording-worker time (%.2f %%); a second run with nothing to do: "
          "%.2f s" % (o["overhead_s"], o["wall_s"], 100.0 * (o["overhead_share"] or 0), wall2))
    if "slurm" in results:
        print("Slurm (single node, %d CPUs): %.1f s wall, %d finished (%.1f recorded h per wall h)"
              % (os.cpu_count() or 2, results["slurm"]["wall_s"], results["slurm"]["finished"],
                 results["slurm"]["recorded_h_per_wall_h"]))


if __name__ == "__main__":
    main()
