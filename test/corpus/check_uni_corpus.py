#!/usr/bin/env python3
"""uni_corpus end to end (issue 16) on three short uni_synth recordings (320x180, 10 fps), with the real tools:
uni_mcap validate, the ground-truth trajectory (uni_synth's exact REC.tum) and, once, uni_recover's (vio backend), uni_anonymize,
mcap_to_bag --trajectory, uni_dataset_report, uni_audit, and at the corpus level uni_export and uni_dataset_report.

1. a full run (YAML manifest with outings, operators, cities, rigs, split hints; -j 2): every recording done, every
   step's outputs where the docs say, the dataset holds the three outings with the test-hinted one held out;
2. a second run does nothing: every step skipped, no output file touched, the corpus steps skipped; a changed step
   option re-runs exactly that step and the ones after it that read it;
3. a run killed with SIGKILL (the whole process group, tools included) while a recording is in flight, restarted:
   it completes, the recordings finished before the kill are not redone, and every output equals the clean run's
   (byte for byte; JSON with wall-clock fields removed);
4. one recording made unreadable: reported failed with the reason (validate: unreadable), the others complete, the
   dataset and report cover the finished part; in an existing tree too;
5. uni_recover missing ("uni_recover not found"), bad manifests, usage errors, the CSV manifest, a folder, an
   unexpected error in one recording (the others complete), status, the Slurm --dry-run script.
Usage: check_uni_corpus.py UNI_CORPUS UNI_SYNTH WORK_DIR"""
import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from corpus_checks import check, finish, fresh_work_with_recordings, run  # noqa: E402

corpus_tool, synth, work = (os.path.abspath(a) for a in sys.argv[1:4])
# Run with this interpreter (Debian's python3), not whatever "python3" PATH finds first.
UC = [sys.executable, corpus_tool]
# Keep the tests light: no plots in the per-recording reports, small anonymizer work.
LIGHT = ["--report-args=--no-plots", "--corpus-report-args=--no-plots"]
STEPS = "validate,recover,anonymize,export,report,audit"


def corpus(out, manifest, *extra, expect=0, jobs=2):
    return run(UC + ["run", manifest, "--out", out, "-j", str(jobs), "--trajectory-source", "ground-truth",
                     "--steps", STEPS] + LIGHT + list(extra), expect=expect)


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def status(out, name):
    with open(os.path.join(out, "recordings", name, "status.json")) as f:
        return json.load(f)


# Files that say how a run went rather than what it made (times, pids, logs, locks).
BOOKKEEPING = ("status.json", "summary.json", "summary.md", "corpus.json", "corpus_status.json")


def output_files(out):
    """{relative path: (size, mtime_ns)} of the outputs under OUT (bookkeeping and logs left out)."""
    files = {}
    for root, dirs, names in os.walk(out):
        rel_root = os.path.relpath(root, out)
        parts = rel_root.split(os.sep)
        if "logs" in parts or "slurm" in parts:
            continue
        for n in names:
            if n in BOOKKEEPING or n.endswith(".lock"):
                continue
            p = os.path.join(root, n)
            st = os.stat(p)
            files[os.path.normpath(os.path.join(rel_root, n))] = (st.st_size, st.st_mtime_ns)
    return files


# JSON fields that hold wall-clock times of a tool's own run (uni_export: created_unix; uni_anonymize's report:
# seconds, detect_seconds, reencode_seconds, frames_per_second); everything else must be equal.
TIME_KEYS = {"created_unix", "seconds", "detect_seconds", "reencode_seconds", "frames_per_second"}


def strip_times(v):
    if isinstance(v, dict):
        return {k: strip_times(x) for k, x in v.items() if k not in TIME_KEYS}
    if isinstance(v, list):
        return [strip_times(x) for x in v]
    return v


def content(path):
    with open(path, "rb") as f:
        data = f.read()
    if path.endswith(".json"):
        try:
            return json.dumps(strip_times(json.loads(data)), sort_keys=True)
        except ValueError:
            pass
    return hashlib.sha256(data).hexdigest()


def tree_differences(a, b):
    """-> (files only in one tree, files whose content differs, number of files compared)."""
    fa, fb = output_files(a), output_files(b)
    differ = [f for f in sorted(set(fa) & set(fb)) if content(os.path.join(a, f)) != content(os.path.join(b, f))]
    return sorted(set(fa) ^ set(fb)), differ, len(fa)


# --- Recordings and manifests ---------------------------------------------------------------------------------------
fresh_work_with_recordings(work, synth)
entries = [{"path": "rec/r1.mcap", "outing": "o1", "operator": "ann", "city": "zurich", "rig": "A",
            "split": "train"},
           {"path": "rec/r2.mcap", "outing": "o2", "operator": "ben", "city": "bern", "rig": "B", "split": "train"},
           {"path": "rec/r3.mcap", "outing": "o3", "operator": "ann", "city": "bern", "rig": "A", "split": "test"}]
with open("corpus.yaml", "w") as f:
    yaml.safe_dump({"recordings": entries}, f)
NAMES = ["r1", "r2", "r3"]

# --- 1. A full run --------------------------------------------------------------------------------------------------
t0 = time.monotonic()
p = corpus("out", "corpus.yaml")
print("full run: %.1f s" % (time.monotonic() - t0))
s = summary("out")
check(s["finished"] == 3 and s["failed"] == 0 and s["this_run"]["done"] == 3,
      "full run: 3 done: %s" % json.dumps(s["this_run"]))
for n in NAMES:
    st = status("out", n)
    check(st["state"] == "done", "%s done: %s" % (n, st.get("reason")))
    check(sorted(st["steps"]) == sorted(STEPS.split(",")), "%s: every step recorded: %s" % (n, sorted(st["steps"])))
    for step in STEPS.split(","):
        check(os.path.isdir(os.path.join("out/recordings", n, step)), "%s/%s folder" % (n, step))
        check(not os.path.exists(os.path.join("out/recordings", n, step + ".partial")), "%s/%s: no .partial" % (n, step))
    R = os.path.join("out/recordings", n)
    check(open(os.path.join(R, "validate/validate.txt")).read().find(": ok (") >= 0, "%s: validate says ok" % n)
    check(json.load(open(os.path.join(R, "validate/info.json")))["duration_s"] > 5, "%s: info.json" % n)
    check(open(os.path.join(R, "recover", n + ".tum")).read() == open("rec/%s.tum" % n).read(),
          "%s: the ground truth is the trajectory" % n)
    check(os.path.getsize(os.path.join(R, "anonymize", n + ".mcap")) > 100000, "%s: anonymized recording" % n)
    rep = json.load(open(os.path.join(R, "anonymize", n + ".anonymize.json")))
    check(rep.get("rgb_frames", 0) >= 55, "%s: anonymizer saw the frames: %s" % (n, rep.get("rgb_frames")))
    outing = "o" + n[1]
    check(os.path.isfile(os.path.join(R, "export", outing + "_seg0.bag")), "%s: training bag %s_seg0.bag" % (n, outing))
    bags = json.load(open(os.path.join(R, "export", outing + ".training_bags.json")))
    check(bags.get("recording", "").endswith("anonymize/%s.mcap" % n),
          "%s: bags cut from the anonymized recording: %s" % (n, bags.get("recording")))
    check(os.path.isfile(os.path.join(R, "report/report/report.json")), "%s: report" % n)
    check(os.path.isfile(os.path.join(R, "audit", n + ".audit.json")), "%s: audit" % n)
    check(st["recorded_s"] and 5 < st["recorded_s"] < 7, "%s: recorded seconds %s" % (n, st.get("recorded_s")))
meta = json.load(open("out/dataset/uni/uni_export.json"))
check(sorted({t["outing"] for t in meta["trajectories"]}) == ["o1", "o2", "o3"], "dataset: three outings")
check(meta["splits"]["test_outings"] == ["o3"] and meta["splits"]["train_outings"] == ["o1", "o2"],
      "dataset: the test-hinted outing held out: %s" % meta["splits"])
test_names = open("out/dataset/data_splits/uni/test/traj_names.txt").read().split()
check(test_names and all(t.startswith("o3_") for t in test_names), "dataset: test split %s" % test_names)
report = json.load(open("out/report/report.json"))
check(os.path.isfile("out/report/report.md") and "o3" in open("out/report/report.md").read(), "corpus report")
check(s["corpus_steps"]["dataset"]["result"] == "done" and s["corpus_steps"]["corpus_report"]["result"] == "done",
      "corpus steps done: %s" % s["corpus_steps"])
md = open("out/summary.md").read()
check("| r3 | o3 | ann | bern | A | test | done | done |" in md, "summary.md row of r3")
check("## By city" in md and "| bern | 2 | 2 |" in md, "summary.md groups by city")
for step in STEPS.split(","):
    check(s["steps"][step]["ran"] == 3 and s["steps"][step]["recorded_h_per_wall_h"], "step %s: 3 ran, throughput"
          % step)
check(s["overhead"]["recordings"] == 3 and 0 <= s["overhead"]["overhead_s"] < s["overhead"]["wall_s"],
      "overhead measured: %s" % s["overhead"])
check("3 finished, 0 failed" in p.stdout, "run prints the result: " + p.stdout)

# --- 2. A second run does nothing ------------------------------------------------------------------------------------
def log_mtimes(out):
    """Every step's and corpus step's log (a step that runs rewrites its log): {path: mtime_ns}."""
    found = {}
    for root, _dirs, names in os.walk(out):
        if os.path.basename(root) == "logs":
            for n in names:
                found[os.path.join(root, n)] = os.stat(os.path.join(root, n)).st_mtime_ns
    return found


before = output_files("out")
logs_before = log_mtimes("out")
t0 = time.monotonic()
p = corpus("out", "corpus.yaml")
print("second run: %.1f s" % (time.monotonic() - t0))
s = summary("out")
check(s["this_run"]["skipped"] == 3 and s["this_run"]["done"] == 0, "second run: 3 skipped: %s" % s["this_run"])
check(all(v["ran"] == 0 for v in s["steps"].values()), "second run: no step ran: %s" % s["steps"])
check(all(v["result"] == "skipped" for v in s["corpus_steps"].values()), "second run: corpus steps skipped")
check(log_mtimes("out") == logs_before and len(logs_before) == 3 * 6 + 2, "second run: no tool ran (no log "
      "rewritten; %d logs)" % len(logs_before))
after = output_files("out")
check(after == before, "second run: no output file written (sizes and mtimes unchanged; changed: %s)"
      % sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)))

# A changed option of one step re-runs that step and what reads it, nothing else.
p = corpus("out", "corpus.yaml", "--audit-args=--min-height 0.3")
s = summary("out")
check(s["steps"]["audit"]["ran"] == 3 and all(s["steps"][x]["ran"] == 0 for x in STEPS.split(",") if x != "audit"),
      "changed audit options: only audit re-ran: %s" % {k: v["ran"] for k, v in s["steps"].items()})
check(s["corpus_steps"]["dataset"]["result"] == "skipped", "changed audit options: dataset unchanged")
shutil.copy("rec/r2.mcap", "r2_saved.mcap")  # for part 4

# --- 3. Killed mid-way and restarted ----------------------------------------------------------------------------------
os.rename("out", "out_ref")
killed_during = None
proc = subprocess.Popen(UC + ["run", "corpus.yaml", "--out", "out", "-j", "1", "--trajectory-source", "ground-truth",
                              "--steps", STEPS, "--audit-args=--min-height 0.3"] + LIGHT,
                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
deadline = time.monotonic() + 300
while time.monotonic() < deadline and proc.poll() is None:
    try:
        first_done = json.load(open("out/recordings/r1/status.json"))["state"] == "done"
    except (OSError, ValueError, KeyError):
        first_done = False
    if first_done:
        partial = [d for n in ("r2", "r3") for d in
                   (os.listdir(os.path.join("out/recordings", n)) if os.path.isdir(os.path.join("out/recordings", n))
                    else []) if d.endswith(".partial")]
        if partial:
            killed_during = partial
            os.killpg(proc.pid, signal.SIGKILL)
            break
    time.sleep(0.02)
proc.wait()
check(killed_during is not None, "killed while a step was in flight (proc exit %s)" % proc.returncode)
print("killed during %s" % killed_during)
check(not os.path.exists("out/summary.json"), "the killed run wrote no summary")
# What the kill left: every step folder under its final name is a finished step (status done, outputs as recorded);
# anything in flight is a .partial.
for n in NAMES:
    R = os.path.join("out/recordings", n)
    if not os.path.isdir(R):
        continue
    try:
        steps_done = {k: v for k, v in json.load(open(os.path.join(R, "status.json")))["steps"].items()
                      if v.get("state") == "done"}
    except (OSError, ValueError, KeyError):
        steps_done = {}
    for step in STEPS.split(","):
        if os.path.isdir(os.path.join(R, step)):
            folder_files = sorted(os.path.relpath(os.path.join(r, f), os.path.join(R, step))
                                  for r, _d, fs in os.walk(os.path.join(R, step)) for f in fs)
            check(step in steps_done and sorted(steps_done[step]["outputs"]) == folder_files,
                  "after the kill: %s/%s under its final name is a finished step" % (n, step))
p = run(UC + ["run", "corpus.yaml", "--out", "out", "-j", "1", "--trajectory-source", "ground-truth", "--steps",
              STEPS, "--audit-args=--min-height 0.3"] + LIGHT)
s = summary("out")
check(s["finished"] == 3, "restart: 3 finished: %s" % s["this_run"])
check(status("out", "r1")["last_run"]["result"] == "skipped", "restart: r1 (done before the kill) not redone")
check(not any(d.endswith((".partial", ".old")) for n in NAMES for d in os.listdir(os.path.join("out/recordings", n))),
      "restart: no half-written step folder left")
only, differ, n_files = tree_differences("out_ref", "out")
check(not only and not differ, "killed + restarted vs clean run: identical outputs (only in one: %s; differ: %s)"
      % (only, differ))
print("compared %d output files" % n_files)
check(n_files > 100, "the comparison covers the outputs (%d files)" % n_files)
# The comparison can fail: a changed output and a missing one are seen.
shutil.rmtree("out")
shutil.copytree("out_ref", "out_mod")
with open("out_mod/recordings/r2/recover/r2.tum", "a") as f:
    f.write("# changed\n")
os.remove("out_mod/recordings/r3/export/o3_seg0.bag")
only, differ, _n = tree_differences("out_ref", "out_mod")
check(differ == ["recordings/r2/recover/r2.tum"] and only == ["recordings/r3/export/o3_seg0.bag"],
      "the tree comparison sees a changed and a missing file: %s %s" % (differ, only))
shutil.rmtree("out_mod")
os.rename("out_ref", "out")

# --- 4. One recording unreadable --------------------------------------------------------------------------------------
with open("rec/r2.mcap", "r+b") as f:  # the magic, the header and every chunk: random bytes (same size)
    size = os.path.getsize("rec/r2.mcap")
    f.write(os.urandom(size))
p = corpus("fresh", "corpus.yaml", expect=1)
s = summary("fresh")
r2 = status("fresh", "r2")
check(r2["state"] == "failed" and r2["reason"].startswith("validate: uni_mcap validate: unreadable"),
      "unreadable r2 failed with the reason: %s" % r2.get("reason"))
check(status("fresh", "r1")["state"] == "done" and status("fresh", "r3")["state"] == "done",
      "the others complete")
check(s["finished"] == 2 and s["failed"] == 1 and s["this_run"]["failed"] == 1, "summary: 2 done, 1 failed")
check("failed: r2: validate" in p.stdout, "the run names the failure: " + p.stdout)
meta = json.load(open("fresh/dataset/uni/uni_export.json"))
check(sorted({t["outing"] for t in meta["trajectories"]}) == ["o1", "o3"], "dataset over the finished part")
check("| r2 | o2 | ben | bern | B | train | failed | failed |" in open("fresh/summary.md").read(), "summary.md: r2 failed")
# In the existing tree: r2 fails now, r1 and r3 are skipped, the dataset is rebuilt without o2.
p = corpus("out", "corpus.yaml", "--audit-args=--min-height 0.3", expect=1)
s = summary("out")
check(s["this_run"] == {"done": 0, "skipped": 2, "failed": 1, "not_run": 0, "busy": 0},
      "existing tree, r2 unreadable: %s" % s["this_run"])
meta = json.load(open("out/dataset/uni/uni_export.json"))
check(sorted({t["outing"] for t in meta["trajectories"]}) == ["o1", "o3"], "existing tree: dataset without o2")
# Not retried while unchanged (bad input); retried once the file is back.
p = corpus("out", "corpus.yaml", "--audit-args=--min-height 0.3", expect=1)
check("not retried" in status("out", "r2")["reason"], "bad input not retried: " + status("out", "r2")["reason"])
shutil.copy("r2_saved.mcap", "rec/r2.mcap")
p = corpus("out", "corpus.yaml", "--audit-args=--min-height 0.3")
check(summary("out")["finished"] == 3, "r2 restored: 3 finished")

# --- 5. Errors, other inputs, status, dry run -------------------------------------------------------------------------
p = run(UC + ["run", "corpus.yaml", "--out", "norecover", "--tool", "uni_recover=/nonexistent/uni_recover"], expect=1)
check("uni_recover not found" in p.stderr and "--trajectory-source ground-truth" in p.stderr,
      "uni_recover missing: clear message: " + p.stderr)
check(not os.path.exists("norecover"), "uni_recover missing: nothing written")
p = run(UC + ["run", "corpus.yaml", "--out", "x", "--steps", "export"], expect=64)
check("export needs recover" in p.stderr, "export without recover refused: " + p.stderr)
p = run(UC + ["run", "corpus.yaml", "--out", "x", "--steps", "validate,bogus", "-j", "0"], expect=64)
check("bogus" in p.stderr and "-j" in p.stderr, "every problem listed: " + p.stderr)
with open("bad.yaml", "w") as f:
    yaml.safe_dump([{"path": "rec/r1.mcap", "outing": "o1", "split": "test"},
                    {"path": "rec/r1.mcap", "outing": "o1", "split": "train", "colour": "red"}], f)
p = run(UC + ["run", "bad.yaml", "--out", "x"], expect=2)
check("name 'r1' is also entry 1" in p.stderr and "both train and test" in p.stderr and "colour" in p.stderr,
      "bad manifest: every problem: " + p.stderr)
check(not os.path.exists("x"), "bad manifest: nothing written")
with open("corpus.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=["path", "outing", "operator", "city", "rig", "split"])
    w.writeheader()
    for e in entries[:2]:
        w.writerow(e)
p = run(UC + ["run", "corpus.csv", "--out", "csvout", "--trajectory-source", "ground-truth", "--steps",
              "validate,recover,export", "--corpus-steps", "dataset"])
s = summary("csvout")
check(s["finished"] == 2 and s["recordings_detail"][1]["operator"] == "ben", "CSV manifest: 2 done")
# The real recovery: uni_recover (the vio backend: DA3's predictions need a GPU) -> export -> report, on a recording
# long enough for its 48-frame windows; the accepted segments become the dataset's trajectories.
os.makedirs("reclong")
run([synth, "--out", "reclong/walk.mcap", "--seed", 4, "--duration", 40, "--width", 320, "--height", 180, "--fps", 10,
     "--quiet"])
p = run(UC + ["run", "reclong", "--out", "recovered", "--backend", "vio", "--steps", "validate,recover,export,report",
              "--corpus-steps", "dataset"])
rep = json.load(open("recovered/recordings/walk/recover/walk.report.json"))
accepted = ["walk_seg%d" % seg["index"] for seg in rep["segments"] if seg["accepted"]]
exported = sorted(d for d in os.listdir("recovered/dataset/uni") if os.path.isdir(os.path.join("recovered/dataset/uni", d)))
check(summary("recovered")["finished"] == 1 and rep["format"] == "uni_recover report 1" and rep["backend"] == "vio",
      "uni_recover through uni_corpus: done, its report: %s" % p.stdout)
check(accepted and all(any(e.startswith(a) for e in exported) for a in accepted) and
      all(any(e.startswith(a) for a in accepted) for e in exported),
      "the accepted segments %s are the exported trajectories %s" % (accepted, exported))
rejected = [seg for seg in rep["segments"] if not seg["accepted"]]
check(all(len(seg["reason"].split(":", 1)[1].strip()) > 10 for seg in rejected),
      "every rejected segment says why: %s" % [seg["reason"] for seg in rejected])
p = run(UC + ["run", "rec", "--out", "folderout", "--trajectory-source", "ground-truth", "--steps", "validate",
              "--corpus-steps", "none"])
check(summary("folderout")["finished"] == 3, "a folder: 3 recordings")
# An unexpected error in one recording (its status file cannot be written: a folder stands at its name) fails that
# recording only, with the reason, and the run's exit status says so.
os.makedirs("brokenout/recordings/r1/status.json")
p = run(UC + ["run", "corpus.yaml", "--out", "brokenout", "--trajectory-source", "ground-truth", "--steps", "validate",
              "--corpus-steps", "none"], expect=1)
s = summary("brokenout")
check(s["this_run"]["done"] == 2 and s["this_run"]["failed"] == 1 and "failed: r1: uni_corpus: IsADirectoryError"
      in p.stdout, "an unexpected error fails its recording only: %s %s" % (s["this_run"], p.stdout))
p = run(UC + ["status", "out"])
check("3 finished" in p.stdout, "status: " + p.stdout)
p = run(UC + ["run", "corpus.yaml", "--out", "dry", "--trajectory-source", "ground-truth", "--slurm", "--dry-run",
              "--slurm-partition", "cpu", "--slurm-cpus-per-task", "4", "--slurm-mem", "16G", "--slurm-time",
              "08:00:00", "--slurm-max-running", "2", "--slurm-option=--qos=long", "--slurm-setup",
              "source /opt/uni_nav/setup.bash"])
for line in ("#SBATCH --array=0-2%2", "#SBATCH --cpus-per-task=4", "#SBATCH --mem=16G", "#SBATCH --time=08:00:00",
             "#SBATCH --partition=cpu", "#SBATCH --qos=long", "source /opt/uni_nav/setup.bash",
             "task %s --tasks" % os.path.abspath("dry"), "--dependency=afterany:", "collect %s" % os.path.abspath("dry")):
    check(line in p.stdout, "dry run prints %r" % line)
check(not os.path.exists("dry/slurm"), "dry run submits and writes no job")
p = run(UC + ["--help"])
check("sbatch" in p.stdout or "Slurm" in p.stdout, "--help")
p = run(UC + ["run", "--help"])
check("--slurm-mem" in p.stdout and "--trajectory-source" in p.stdout, "run --help")

finish()
