#!/usr/bin/env python3
"""uni_corpus on a real Slurm (issue 16): a single-node cluster on localhost (Debian's munge + slurm-wlm, configured
here in a temporary folder: slurm_local.py), the 3-recording corpus plus one unreadable recording through
`uni_corpus run --slurm --wait`: one sbatch --array task per recording and a collect job (afterany). Checks that each
recording ran in its own array task, the failed task did not stop the others, the collect job wrote the summary,
the dataset and the report over the finished part; a second submission holds only the recording that is not up to
date. If Slurm cannot start here the test FAILS (with the daemons' logs), it does not pass. The daemons, and any job
process, are stopped on every exit path; the test checks that none is left.
Usage: check_uni_corpus_slurm.py UNI_CORPUS UNI_SYNTH WORK_DIR"""
import json
import os
import sys
import time

import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import slurm_local  # noqa: E402
from corpus_checks import check, finish, fresh_work_with_recordings, run  # noqa: E402

corpus_tool, synth, work = (os.path.abspath(a) for a in sys.argv[1:4])
UC = [sys.executable, corpus_tool]


fresh_work_with_recordings(work, synth)
with open("rec/r4.mcap", "wb") as f:
    f.write(os.urandom(200000))
entries = [{"path": "rec/r%d.mcap" % i, "outing": "o%d" % i, "operator": "op%d" % (i % 2), "city": "bern",
            "rig": "A", "split": "test" if i == 3 else "train"} for i in (1, 2, 3, 4)]
with open("corpus.yaml", "w") as f:
    yaml.safe_dump({"recordings": entries}, f)

SLURM_RUN = ["run", "corpus.yaml", "--out", "out", "--trajectory-source", "ground-truth", "--slurm", "--wait",
             "--slurm-cpus-per-task", "1", "--slurm-mem", "1500M", "--slurm-time", "00:20:00",
             "--report-args=--no-plots", "--corpus-report-args=--no-plots"]

cluster = slurm_local.SlurmCluster(cpus=2)
try:
    try:
        t0 = time.monotonic()
        cluster.start(timeout=90)
        print("single-node Slurm up in %.1f s (%s)" % (time.monotonic() - t0, cluster.dir))
    except slurm_local.SlurmError as e:
        check(False, "Slurm could not start on this machine -- this test needs a working single-node Slurm:\n%s" % e)
        raise SystemExit(1)
    t0 = time.monotonic()
    p = run(UC + SLURM_RUN, expect=1, env=cluster.env)
    wall = time.monotonic() - t0
    print("corpus through Slurm: %.1f s wall (3 recordings + 1 unreadable, 2 CPUs)" % wall)
    print(p.stdout)
    s = json.load(open("out/summary.json")) if os.path.isfile("out/summary.json") else {}
    check(s.get("finished") == 3 and s.get("failed") == 1, "3 finished, 1 failed: %s" % s.get("this_run"))
    jobs = json.load(open("out/slurm/jobs.json"))
    check(len(jobs) == 1 and jobs[0]["tasks"] == 4, "one array of 4 tasks: %s" % jobs)
    array_job = jobs[0]["array_job"]
    seen_tasks = set()
    for i in (1, 2, 3, 4):
        st = json.load(open("out/recordings/r%d/status.json" % i))
        sl = st.get("slurm") or {}
        check(sl.get("array_job") == array_job, "r%d ran in array job %s: %s" % (i, array_job, sl))
        seen_tasks.add(sl.get("array_task"))
        check(st["state"] == ("failed" if i == 4 else "done"), "r%d: %s %s" % (i, st["state"], st.get("reason")))
    check(seen_tasks == {"0", "1", "2", "3"}, "one array task per recording: %s" % sorted(map(str, seen_tasks)))
    r4 = json.load(open("out/recordings/r4/status.json"))
    check("unreadable" in r4.get("reason", ""), "r4's reason: %s" % r4.get("reason"))
    logs = os.listdir("out/slurm/logs")
    check(sum(1 for f in logs if f.startswith("%s_" % array_job) and not f.endswith("_collect.log")) == 4,
          "a log per array task: %s" % logs)
    check(s.get("collected_by", "").startswith("slurm job %s" % jobs[0]["collect_job"]),
          "the collect job wrote the summary: %s" % s.get("collected_by"))
    meta = json.load(open("out/dataset/uni/uni_export.json"))
    check(sorted({t["outing"] for t in meta["trajectories"]}) == ["o1", "o2", "o3"]
          and meta["splits"]["test_outings"] == ["o3"], "the dataset over the finished part, o3 held out")
    check(os.path.isfile("out/report/report.json"), "the corpus report")
    check("failed: r4: validate" in p.stdout, "the submitter prints the failure: " + p.stdout)
    # A second submission: the three finished recordings are left out, r4 (failed on bad input) alone.
    p = run(UC + SLURM_RUN, expect=1, env=cluster.env)
    jobs = json.load(open("out/slurm/jobs.json"))
    check(len(jobs) == 2 and jobs[1]["tasks"] == 1, "second submission: one task: %s" % jobs[-1:])
    tasks = open(os.path.join("out/slurm", [f for f in os.listdir("out/slurm") if f.endswith(".tasks")
                                            and f.startswith(json.load(open("out/summary.json"))["run_id"])][0])).read()
    check(tasks.split() == ["r4"], "second submission holds r4 only: %r" % tasks)
    s = json.load(open("out/summary.json"))
    check(s["this_run"]["skipped"] == 3 and s["this_run"]["failed"] == 1, "second run: %s" % s["this_run"])
    # Dry run against the same cluster: nothing submitted.
    p = run(UC + SLURM_RUN + ["--dry-run"], env=cluster.env)
    check("#SBATCH --array=0-0" in p.stdout and len(json.load(open("out/slurm/jobs.json"))) == 2,
          "dry run prints, submits nothing")
finally:
    cluster.stop()
    left = cluster.leftover()
    check(not left, "every Slurm daemon and job process stopped: %s" % left)
    check(not os.path.exists(cluster.dir), "the cluster's temporary folder removed")

finish()
