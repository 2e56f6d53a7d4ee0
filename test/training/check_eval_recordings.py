#!/usr/bin/python3
"""uni_eval_policy on recordings with their recovered trajectories (ctest uni_eval_policy_recordings).

usage: check_eval_recordings.py UNI_EVAL_POLICY BIN_DIR MODELS_DIR WORKDIR
  BIN_DIR: the tools' folder (uni_synth, uni_recover, uni_export, mcap_to_bag).

Two short uni_synth recordings are recovered with uni_recover (vio backend; each has a rejected segment), exported
with uni_export (every outing held out) and evaluated with a random-init GNM and the baselines twice: from the
folder (--data) and from the recordings (--recording). The two must give identical windows, goals, predictions,
tables, plots and metrics. Then: a different export option or the ground truth instead of the recovered trajectory
changes the tables (the comparison can fail), the exported folder is kept with --keep-export, and bad inputs exit
2 / 64 / 1 leaving nothing behind.
"""
import json
import os
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import folders as F  # noqa: E402

tool, bin_dir, models_dir, work = (os.path.abspath(a) for a in sys.argv[1:5])
gnm = os.path.join(models_dir, "gnm_random.pt")
check = F.Checks()


def run(cmd, expect=0):
    t0 = time.time()
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300)
    check(p.returncode == expect, "%s: exit %d (expected %d)\n%s" % (" ".join(map(str, cmd[1:]))[-200:], p.returncode,
                                                                     expect, p.stderr[-2000:]))
    print("%5.1f s  %s" % (time.time() - t0, " ".join(map(str, cmd))[-110:]))
    return p


def files(folder):
    out = {}
    for root, _dirs, names in os.walk(folder):
        for n in names:
            p = os.path.join(root, n)
            rel = os.path.relpath(p, folder)
            if not rel.startswith("export" + os.sep):
                with open(p, "rb") as f:
                    out[rel] = f.read()
    return out


def comparable_metrics(folder):
    j = json.load(open(os.path.join(folder, "metrics.json")))
    j.pop("options")
    for d in j["datasets"]:
        d.pop("folder")
        d.pop("split_file")
    for m in j["models"]:
        m.pop("inference_seconds")
    return j


if os.path.exists(work):
    shutil.rmtree(work)
os.makedirs(work)
os.chdir(work)
# The tools of this build first (uni_export finds mcap_to_bag beside itself), Debian's python3 for uni_export.
os.environ["PATH"] = bin_dir + os.pathsep + "/usr/bin" + os.pathsep + os.environ.get("PATH", "")

for name, seed, dur in (("walkA", 4, 30), ("walkB", 5, 20)):
    run([os.path.join(bin_dir, "uni_synth"), "--out", name + ".mcap", "--seed", seed, "--duration", dur, "--width", 320,
         "--height", 180, "--fps", 10, "--quiet"])
    run([os.path.join(bin_dir, "uni_recover"), name + ".mcap", "--backend", "vio", "--out", name])
    rep = json.load(open(name + ".report.json"))
    check(any(s["accepted"] for s in rep["segments"]) and any(not s["accepted"] for s in rep["segments"]),
          "%s: the recovery accepts one segment and rejects another (%s)" % (name, rep["segments"]))

# The folder input: uni_export with every outing held out, then --data.
run([os.path.join(bin_dir, "uni_export"), "exp", "walkA.mcap", "walkB.mcap", "--name", "syn", "--test-fraction", "1",
     "--quiet"])
common = ["--model", "random=" + gnm, "--compare", "gnm/random:cv", "--plots", "2", "--bootstrap", "200",
          "--threads", "2", "--stride", "2", "--quiet"]
baselines = ["--baselines", "still,cv", "--plots", "0", "--bootstrap", "200", "--stride", "2", "--quiet"]
run([tool, "--data", "exp/syn", "--out", "from_folder"] + common)
# The recordings input: the same recordings with their recovered trajectories (beside them: REC.report.json).
rec = ["--recording", "walkA.mcap", "--recording", "walkB.mcap", "--recordings-name", "syn"]
run([tool] + rec + ["--out", "from_recordings", "--keep-export"] + common)

a, b = files("from_folder"), files("from_recordings")
check(sorted(a) == sorted(b), "the same output files: %s vs %s" % (sorted(a), sorted(b)))
check("tables/comparison.csv" in a and any(k.startswith("plots/window_") for k in a), "tables and window plots")
for k in sorted(set(a) & set(b)):
    if k != "metrics.json":
        check(a[k] == b[k], "%s identical from the folder and from the recordings" % k)
check(comparable_metrics("from_folder") == comparable_metrics("from_recordings"),
      "metrics.json identical (but for the options, the paths and the inference time)")
windows = open("from_folder/windows.csv").read().splitlines()[1:]
trajs = sorted({w.split(",")[1] for w in windows})
check(len(windows) > 20 and trajs == ["walkA_seg1", "walkB_seg1"],
      "%d windows on the accepted segments only: %s" % (len(windows), trajs))

# --keep-export: the exported folder is OUT/export, and metrics.json names it; the scratch path appears nowhere.
mj = json.load(open("from_recordings/metrics.json"))
check(os.path.isfile("from_recordings/export/syn/walkA_seg1/traj_data.pkl"), "--keep-export keeps OUT/export")
check(mj["datasets"][0]["folder"] == os.path.join("from_recordings", "export", "syn"),
      "metrics.json names the kept export: %s" % mj["datasets"][0]["folder"])
check(mj["options"]["recordings"]["inputs"] == ["walkA.mcap", "walkB.mcap"], "metrics.json lists the recordings")
check(".partial" not in open("from_recordings/metrics.json").read(), "no scratch path in metrics.json")

# The comparison can fail: other export options, or the ground truth instead of the recovery, change the tables
# (windows.csv: the windows, goals and true waypoints; the baselines suffice to write it).
run([tool] + rec + ["--out", "other_option", "--export-option=--min-frames=46"] + baselines)
check(os.path.exists("other_option/windows.csv") and
      open("other_option/windows.csv").read() != open("from_folder/windows.csv").read(),
      "--export-option reaches uni_export (walkB's 45 frames left out)")
run([tool, "--recording", "walkA.mcap=walkA.tum", "--recording", "walkB.mcap=walkB.tum", "--recordings-name", "syn",
     "--out", "ground_truth"] + baselines)
check(os.path.exists("ground_truth/windows.csv") and
      open("ground_truth/windows.csv").read() != open("from_folder/windows.csv").read(),
      "REC.mcap=TRAJECTORY: the ground truth gives other metrics than the recovered trajectory")
check(not os.path.exists("other_option/export") and not os.path.exists("ground_truth/export"),
      "the export is removed without --keep-export")

# Both inputs together: one block each in the cross-dataset table.
run([tool, "--data", "exp/syn", "--recording", "walkA.mcap", "--recordings-name", "walk_a", "--out", "both",
     "--baselines", "still", "--plots", "0", "--bootstrap", "50", "--quiet"])
check(os.path.exists("both/metrics.json") and
      [d["name"] for d in json.load(open("both/metrics.json"))["datasets"]] == ["syn", "walk_a"],
      "folder + recordings: two datasets")

# Bad input and usage; nothing left behind.
os.makedirs("norec")
shutil.copy("walkA.mcap", "norec/lonely.mcap")
cases = [
    (["--recording", "norec/lonely.mcap", "--out", "x1"], 2, "no trajectory beside it"),
    (["--recording", "missing.mcap", "--out", "x2"], 2, "no such file"),
    (rec + ["--out", "x3", "--export-option=--name=other"], 64, "--recordings-name"),
    (rec + ["--out", "x4", "--recordings-name", "a/b"], 64, "without '/'"),
    (rec + ["--out", "x5", "--uni-export", os.path.join(work, "nope")], 1, "cannot run"),
    (["--data", "exp/syn"] + rec + ["--out", "x6"], 2, "given twice"),
]
for args, code, text in cases:
    p = run([tool] + args + ["--quiet"], expect=code)
    check(text in p.stderr, "%s: says '%s': %s" % (" ".join(args)[-60:], text, p.stderr.strip()[-300:]))
    check(not any(n.startswith("x") for n in os.listdir(".")), "nothing left after a failure (%s)" % args[-1])
h = run([tool, "--help"])
check("--recording" in h.stdout and "held out" in h.stdout, "--help describes --recording and its split")

sys.exit(check.finish())
