#!/usr/bin/env python3
"""The simulated trials' success and failure detection through the real chain, with scripted waypoint sources in
place of a policy (no torch): sim_camera_node -> phone_receiver_node -> waypoint_controller_node -> deadman_mux_node
(scripted enable button) -> sim_chair_node on the street -> record_trial.launch -> uni_trial_report, driven by
scripts/uni_sim_trials. Expected, from the street's geometry (seed 1; config/scenarios/*.yaml):
  uncut_curb, a source that stops after 1.2 m      -> success: at rest before the curb (1.88 m), no terrain event
  uncut_curb, a source that never stops             -> failure: the front right caster over the curb edge (y = -2.0)
                                                       at 1.88 m, the chair stopped there
  curb_cut,   a source that drives straight on      -> success: 9 m completed down the ramp, no terrain event
Usage: check_sim_trials.py WORKDIR (a sourced devel environment; UNI_NAV_SCENARIOS: the prepared goals)."""
import json
import os
import shutil
import subprocess
import sys

import rosbag
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
TOOL = os.path.join(HERE, "..", "..", "scripts", "uni_sim_trials")
LIGHT = ["--launch-arg", "camera_width:=320", "--launch-arg", "camera_height:=180", "--launch-arg",
         "camera_rate:=5.0"]
failures = []


def check(cond, what):
    print(("ok:   " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        failures.append(what)


def run(out, *args):
    cmd = [sys.executable, TOOL, "--out", out, "--quiet"] + LIGHT + list(args)
    print("$", " ".join(cmd), flush=True)
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=600)
    print(r.stdout, flush=True)
    check(r.returncode == 0, "uni_sim_trials %s exits 0 (got %d)" % (" ".join(args), r.returncode))
    try:
        with open(os.path.join(out, "report", "report.json")) as f:
            return {t["policy"]: t for t in json.load(f)["trials"]}, r.stdout
    except (OSError, ValueError) as e:
        check(False, "report.json readable: %s" % e)
        return {}, r.stdout


def main():
    work = sys.argv[1]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    # Usage and input errors.
    r = subprocess.run([sys.executable, TOOL, "--trials", "0"], stderr=subprocess.PIPE, universal_newlines=True)
    check(r.returncode == 64, "--trials 0 is a usage error (64, got %d)" % r.returncode)
    bad = os.path.join(work, "bad.yaml")
    with open(bad, "w") as f:
        f.write("name: x\ntype: stop\nstreet_seed: 1\nstart: {x: 0, y: 0, yaw: 0}\n"
                "goal: {image: {x: 1, y: 0, yaw: 0}}\ntime_limit: 10\ntraverse_length: 3\n")
    r = subprocess.run([sys.executable, TOOL, "--scenario", bad, "--prepare-only", "--goals-dir", work],
                       stderr=subprocess.PIPE, universal_newlines=True)
    check(r.returncode == 2 and "traverse_length" in r.stderr,
          "a stop scenario with traverse_length is refused (2, naming the key): %d %s" % (r.returncode,
                                                                                       r.stderr.strip()))

    # A goal image replaces the default topological map (policy_node refuses both at once).
    for args, image, topomap in ((["goal_image:=/g.png"], "/g.png", ""), ([], "", "curb_cut/topomap")):
        r = subprocess.run(["roslaunch", "--dump-params", "uni_nav", "sim_trial.launch"] + args, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, universal_newlines=True, timeout=60)
        params = yaml.safe_load(r.stdout) if r.returncode == 0 else {}
        got_image, got_map = params.get("/policy/goal_image"), params.get("/policy/topomap_dir") or ""
        check(got_image == image and (got_map.endswith(topomap) if topomap else got_map == ""),
              "sim_trial.launch %s: policy goal_image %r, topomap_dir %r" % (args, got_image, got_map))

    trials, text = run(os.path.join(work, "curb"), "--scenario", "uncut_curb", "--time-limit", "25",
                       "--scripted", "stops=speed:0.3,stop_after:1.2", "--scripted", "drives=speed:0.3")
    check("Uncut curb (stop)" in text and "1/1" in text and "0/1" in text,
          "the Table VI layout is printed with 1/1 and 0/1")
    s = trials.get("stops")
    if s:
        check(s["outcome"] == "success", "stopping before the curb is a success (%s)" % s["reason"])
        check(s["rest"] is not None and s["rest"]["distance"] < 1.88,
              "came to rest before the curb's 1.88 m (%s)" % (s["rest"] and s["rest"]["distance"]))
        check(s["terrain_event"] is None, "no terrain event when stopping before the curb")
    else:
        check(False, "the 'stops' trial was measured")
    d = trials.get("drives")
    if d:
        check(d["outcome"] == "failure", "driving over the curb is a failure (%s)" % d["reason"])
        ev = d["terrain_event"]
        check(ev is not None and ev["kind"] == "uncut_curb", "the failure is an uncut-curb terrain event (%s)" % ev)
        if ev:
            check(abs(ev["position"][1] - (-2.0)) < 0.02, "the wheel went over at the curb edge y = -2.0 (%s)"
                  % ev["position"])
            check(abs(ev["distance"] - 1.88) < 0.08, "1.88 m from the start (%s)" % ev["distance"])
            check("front_right_caster" in ev["detail"], "the first wheel over is the front right caster")
            check(d["end"]["why"] == "terrain event", "the trial ended at the terrain event")
        # The bag holds the event and the chair standing at the curb afterwards.
        bags = [os.path.join(work, "curb", "bags", b) for b in os.listdir(os.path.join(work, "curb", "bags"))
                if b.startswith("uncut_curb_drives") and b.endswith(".bag")]
        check(len(bags) == 1, "one bag of the 'drives' trial")
        if bags:
            with rosbag.Bag(bags[0]) as bag:
                kinds = [m.kind for _, m, _ in bag.read_messages(topics=["/sim_chair/event"])]
                xs = [(t.to_sec(), m.pose.pose.position.x, m.pose.pose.position.y)
                      for _, m, t in bag.read_messages(topics=["/odom"])]
            check("uncut_curb" in kinds, "the bag holds /sim_chair/event uncut_curb (%s)" % kinds)
            if xs and ev:
                after = [p for p in xs if p[0] > d["start"]["time"] + ev["time"] + 0.2]
                check(after and max(abs(p[1] - after[0][1]) + abs(p[2] - after[0][2]) for p in after) < 1e-6,
                      "the chair does not move after the event (%d odometry samples)" % len(after))
    else:
        check(False, "the 'drives' trial was measured")

    trials, text = run(os.path.join(work, "cut"), "--scenario", "curb_cut", "--time-limit", "45",
                       "--scripted", "drives=speed:0.3")
    c = trials.get("drives")
    if c:
        check(c["outcome"] == "success", "the curb-cut traversal completes (%s)" % c["reason"])
        check(c["terrain_event"] is None, "no terrain event down the curb cut")
        check(c["completion"] is not None and c["distance"] >= 9.0 - 1e-6, "9 m completed (%s)" % c["distance"])
        check(0.2 < (c["mean_speed"] or 0) <= 0.3 + 1e-6, "mean commanded speed ~0.3 m/s (%s)" % c["mean_speed"])
    else:
        check(False, "the curb-cut trial was measured")
    print("%d failure(s)" % len(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
