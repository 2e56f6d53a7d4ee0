#!/usr/bin/env python3
"""uni_trial_report (closed-loop trial outcomes from trial bags), end to end and its pure functions:

1. unit tests of trial_report.py (beside the tool): rest detection at its boundaries (a zero run of exactly rest_time,
   one sample shorter, interrupted by one nonzero sample, ended by a release / by the end of the recording, the
   angular tolerance, the mux no longer forwarding the policy), interventions (release while moving, also when the
   zero of the release cycle arrives before the mux state; release after a rest; teleop; before the start), the mean
   speed window, distances, the trial start, evaluate_trial's verdicts at the feature distance, the table;
2. synthetic trial bags (make_trial_bags.py, run here into a fresh folder) through the tool with --manifest: per
   trial the outcome, the trial start, the rest onset, the distance, the mean commanded speed and the interventions
   against values computed here from the generating profiles (exact integrals of the piecewise-linear speeds, not the
   tool's code), the success table cells against the outcomes the bags were made to have, PNGs valid, nothing
   .partial left; the truncated, the not-a-bag and the no-/cmd_vel bags reported as clear errors naming the file
   while the good bags are still reported (exit 1);
3. the single-bag form (one scenario, several bags; --feature-distance, --rest-time; no --type; without the uni_nav
   messages on PYTHONPATH) and usage errors (exit 64), --help.
Usage: check_trial_report.py UNI_TRIAL_REPORT WORKDIR      (about 10 s)"""
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile

tool, workroot = os.path.abspath(sys.argv[1]), sys.argv[2]
HERE = os.path.dirname(os.path.abspath(__file__))
# The module under test from the source folder (the tool is the devel space's relay, which runs scripts/ itself).
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
sys.path.insert(0, HERE)
import make_trial_bags as gen  # noqa: E402  (the generating parameters)
import trial_report as tr  # noqa: E402  (the module under test)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what, flush=True)
    return cond


def near(a, b, tol, what):
    ok = a is not None and b is not None and abs(a - b) <= tol
    return check(ok, "%s: %r, expected %r +- %g" % (what, a, b, tol))


def run(args, expect, env=None, cwd=None):
    p = subprocess.run([tool] + args, capture_output=True, text=True, timeout=120, env=env, cwd=cwd)
    check(p.returncode == expect, "uni_trial_report %s: exit %d (expected %d)\n%s\n%s" %
          (" ".join(args), p.returncode, expect, p.stdout[-3000:], p.stderr[-3000:]))
    return p


# --- 1. Pure functions. -----------------------------------------------------------------------------------------------
T_NS = 1700000001 * 10 ** 9
DT_NS = 50 * 10 ** 6  # 20 Hz


def grid(values, first=0):
    """[(t, value)] at 20 Hz, times as a bag gives them (integer nanoseconds, then seconds)."""
    return [((T_NS + (first + i) * DT_NS) / 1e9, v) for i, v in enumerate(values)]


def unit_tests():
    rt = 1.0
    # A zero run of exactly rest_time (20 samples, the next one nonzero 1.00 s after the first zero) is a rest.
    cmd = grid([0.3] * 10 + [0.0] * 20 + [0.3] * 5)
    r = tr.find_rest(cmd, cmd[0][0], rt)
    check(r is not None and r.onset == cmd[10][0], "zero run of exactly rest_time: rest at its start (%r)" % (r,))
    check(r is not None and r.ended_by == "moving command", "rest ended by the nonzero command (%r)" % (r,))
    cmd = grid([0.3] * 10 + [0.0] * 19 + [0.3] * 5)
    check(tr.find_rest(cmd, cmd[0][0], rt) is None, "zero run 0.05 s shorter than rest_time: no rest")
    # Interrupted by one nonzero sample: two 0.6 s runs are no 1 s rest; each is a 0.6 s rest.
    cmd = grid([0.3] * 10 + [0.0] * 12 + [0.3] + [0.0] * 12 + [0.3] * 5)
    check(tr.find_rest(cmd, cmd[0][0], rt) is None, "zero run interrupted by one nonzero sample: no rest")
    r = tr.find_rest(cmd, cmd[0][0], 0.6)
    check(r is not None and r.onset == cmd[10][0], "rest_time 0.6: the first of the two runs (%r)" % (r,))
    cmd = grid([0.3] * 10 + [0.0] * 12 + [0.3] + [0.0] * 30)
    r = tr.find_rest(cmd, cmd[0][0], rt)
    check(r is not None and r.onset == cmd[23][0], "the rest starts after the interrupting sample (%r)" % (r,))
    # The recording ends during the run: its last command closes it.
    cmd = grid([0.3] * 10 + [0.0] * 21)
    r = tr.find_rest(cmd, cmd[0][0], rt)
    check(r is not None and r.ended_by == "end of recording" and r.onset == cmd[10][0],
          "rest reaching the end of the recording (%r)" % (r,))
    check(tr.find_rest(grid([0.3] * 10 + [0.0] * 20), cmd[0][0], rt) is None,
          "a 0.95 s zero run at the end of the recording is no rest")
    # The enable button released during the run ends it.
    cmd = grid([0.3] * 10 + [0.0] * 40)
    en = [(t, i < 20) for i, (t, _) in enumerate(cmd)]
    check(tr.find_rest(cmd, cmd[0][0], rt, enable=en) is None, "release 0.5 s into the zero run: no rest")
    en = [(t, i < 30) for i, (t, _) in enumerate(cmd)]
    r = tr.find_rest(cmd, cmd[0][0], rt, enable=en)
    check(r is not None and r.ended_by == "enable button released" and abs(r.duration - 1.0) < 1e-6,
          "release 1.0 s into the zero run: a rest ended by the release (%r)" % (r,))
    check(tr.find_rest(cmd, cmd[0][0], rt, enable=[(cmd[0][0], False)]) is None, "button never held: no rest")
    # The mux not forwarding the policy (safety chain stop) is no rest of the policy's.
    po = [(t, i < 12) for i, (t, _) in enumerate(cmd)]
    check(tr.find_rest(cmd, cmd[0][0], rt, policy=po) is None, "zeros while the mux does not forward the policy")
    # Angular tolerance.
    cmd = grid([(0.3, 0.0)] * 10 + [(0.0, 0.1)] * 30)
    check(tr.find_rest(cmd, cmd[0][0], rt) is None, "turning on the spot (0.1 rad/s) is no rest")
    cmd = grid([(0.3, 0.0)] * 10 + [(0.0, 0.04)] * 30)
    check(tr.find_rest(cmd, cmd[0][0], rt) is not None, "0.04 rad/s is within the angular tolerance")
    # A rest before `after` (the first motion) is not looked at.
    cmd = grid([0.0] * 30 + [0.3] * 10 + [0.0] * 25)
    r = tr.find_rest(cmd, tr.first_motion(cmd, cmd[0][0]), rt)
    check(r is not None and r.onset == cmd[40][0], "zeros before the first motion are no rest (%r)" % (r,))

    # Interventions.
    cmd = grid([0.3] * 20 + [0.0] * 20)
    en = [(t, i < 20) for i, (t, _) in enumerate(cmd)]
    iv = tr.find_interventions(cmd, cmd[0][0], enable=en)
    check(len(iv) == 1 and iv[0].kind == "release" and iv[0].time == cmd[20][0],
          "release while moving: one intervention at the first released sample (%r)" % (iv,))
    # The zero of the release cycle received 1 ms before the mux state that shows the release.
    cmd2 = cmd[:20] + [(cmd[20][0] - 0.001, 0.0)] + cmd[21:]
    iv = tr.find_interventions(cmd2, cmd[0][0], enable=en)
    check(len(iv) == 1 and iv[0].kind == "release", "release while moving, zero received first (%r)" % (iv,))
    cmd = grid([0.3] * 10 + [0.0] * 30)
    en = [(t, i < 35) for i, (t, _) in enumerate(cmd)]
    check(tr.find_interventions(cmd, cmd[0][0], enable=en) == [], "release after the chair came to rest: none")
    cmd = grid([0.3] * 20 + [0.0] * 20)
    en = [(t, i < 20) for i, (t, _) in enumerate(cmd)]
    check(tr.find_interventions(cmd, cmd[25][0], enable=en) == [], "release before the trial start: none")
    ms = [(t, tr.MuxSample("policy" if i < 15 else "teleop", i < 15, True, "teleop" if i >= 15 else "forwarding"))
          for i, (t, _) in enumerate(cmd)]
    iv = tr.find_interventions(cmd, cmd[0][0], mux=ms)
    check(len(iv) == 1 and iv[0].kind == "teleop" and iv[0].time == cmd[15][0], "switch to teleop (%r)" % (iv,))

    # Mean speed: zeros before and in between count, the zeros after stopping do not.
    cmd = grid([0.0] * 3 + [0.2] * 10 + [0.0] * 2 + [0.3] * 5 + [0.0] * 10)
    m = tr.mean_speed(cmd, cmd[0][0], cmd[-1][0] + 1)
    near(m, (10 * 0.2 + 5 * 0.3) / 20.0, 1e-9, "mean speed, trailing zeros excluded")
    check(tr.mean_speed(cmd, cmd[25][0], cmd[-1][0] + 1) is None, "mean speed of zeros only: None")

    # Distances.
    near(tr.commanded_path(grid([0.2] * 10))[-1][1], 9 * 0.05 * 0.2, 1e-6, "commanded path length")
    near(tr.odom_path([(0, (0, 0)), (1, (3, 4)), (2, (3, 0))])[-1][1], 9.0, 1e-12, "odometry path length")
    near(tr.time_at([(0.0, 0.0), (1.0, 1.0), (2.0, 1.0)], 0.25), 0.25, 1e-12, "time at a distance")
    check(tr.time_at([(0.0, 0.0), (1.0, 1.0)], 1.5) is None, "distance never reached: None")

    # Trial start.
    cmd = grid([0.0] * 5 + [0.2] * 5)
    check(tr.find_trial_start(cmd) == (cmd[5][0], "cmd_vel"), "trial start without mux state: first motion")
    ms = [(t, tr.MuxSample("policy" if i >= 3 else "none", i >= 3, i >= 3, "")) for i, (t, _) in enumerate(cmd)]
    check(tr.find_trial_start(cmd, ms) == (cmd[3][0], "mux"), "trial start: the mux forwards the policy")

    # evaluate_trial: 0.5 m/s for 2 s (1.0 m by the commanded speed), then at rest, button held throughout.
    cmd = grid([0.5] * 40 + [0.0] * 30)
    en = [(cmd[0][0], True)]
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="stop", feature_distance=1.01)
    check(res["outcome"] == "success" and res["distance_source"] == "cmd_vel", "stop, rest at 1.00 m < 1.01 m")
    near(res["rest"]["distance"], 1.0, 1e-6, "rest distance from the commanded speed")
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="stop", feature_distance=1.0)
    check(res["outcome"] == "failure" and "beyond the feature" in res["reason"], "stop, rest at the feature: "
          "failure (%s)" % res["reason"])
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="traverse", traverse_length=0.5)
    check(res["outcome"] == "success", "traverse 0.5 of 1.0 m: success")
    near(res["completion"]["time"], 1.0, 1e-6, "traverse completion time")
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="traverse", traverse_length=1.5)
    check(res["outcome"] == "failure" and "did not complete" in res["reason"], "traverse 1.5 m: failure")
    # A simulated chair's terrain event (docs/closed-loop-simulation.md): before the rest it fails a stop trial, after
    # it it does not; before the completion it fails a traverse trial, after it it does not.
    cmd_t = lambda i: cmd[i][0]  # noqa: E731
    hit = [(cmd_t(30), tr.TerrainHit("uncut_curb", "front_right_caster went down", (1.0, -2.0)))]
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="stop", feature_distance=1.01, events=hit)
    check(res["outcome"] == "failure" and "hit the terrain" in res["reason"] and res["end"]["why"] == "terrain event",
          "stop, terrain event before the rest: failure (%s)" % res["reason"])
    near(res["terrain_event"]["distance"], 0.75, 1e-6, "terrain event distance")
    late = [(cmd_t(65), hit[0][1])]
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="stop", feature_distance=1.01, events=late)
    check(res["outcome"] == "success" and res["terrain_event"] is not None, "stop, event after the rest: success")
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="traverse", traverse_length=0.5, events=hit)
    check(res["outcome"] == "success", "traverse completed before the event: success (%s)" % res["reason"])
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="traverse", traverse_length=0.9, events=hit)
    check(res["outcome"] == "failure" and "before completing" in res["reason"],
          "traverse, event before the completion: failure (%s)" % res["reason"])
    res = tr.evaluate_trial(cmd, joy_enable=en, kind="stop", feature_distance=1.01, events=[])
    check(res["terrain_event"] is None and res["outcome"] == "success", "no event: as before")
    try:
        tr.evaluate_trial(grid([0.0] * 10))
        check(False, "all-zero commands: TrialError expected")
    except tr.TrialError as e:
        check("no trial start" in str(e), "all-zero commands: %s" % e)

    # The table.
    trials = [dict(status="ok", scenario="S", type="stop", policy=p, outcome=o, mean_speed=m)
              for p, o, m in (("A", "success", 0.2), ("A", "failure", 0.4), ("B", "success", 0.1))]
    trials.append(dict(status="error", scenario="S", type="stop", policy="A"))
    s = tr.summarize(trials)
    c = s["rows"][0]["cells"]
    check(s["policies"] == ["A", "B"] and c["A"]["text"] == "1/2" and c["B"]["text"] == "1/1",
          "table cells (%r)" % (s,))
    near(c["A"]["mean_speed"], 0.3, 1e-9, "table mean speed")
    check("S (stop) & 1/2 & 1/1" in tr.latex_rows(s), "LaTeX rows")


# --- 2. Expected values from the generating profiles (independent of the tool). ---------------------------------------
def speed(knots, t):
    """Profile value at t (piecewise linear between knots, a repeated time is a step, constant outside)."""
    if t < knots[0][0]:
        return knots[0][1]
    for (a, va), (b, vb) in zip(knots, knots[1:]):
        if a <= t < b:
            return va + (vb - va) * (t - a) / (b - a)
    return knots[-1][1]


def integral(knots, a, b):
    """Exact integral of the profile over [a, b]: linear between knots, so the midpoint rule per piece is exact."""
    cuts = sorted({a, b} | {k[0] for k in knots if a < k[0] < b})
    return sum((w - u) * speed(knots, (u + w) / 2) for u, w in zip(cuts, cuts[1:]))


def time_to(knots, s, t_from, t_max):
    lo, hi = t_from, t_max
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if integral(knots, t_from, mid) < s else (lo, mid)
    return hi


def expected(sc, rest_time=1.0):
    """Expected measurements of a scenario: times in seconds from the trial start."""
    k = sc["knots"]
    # Trial start: the press (mux state), or without mux state the first 20 Hz command above zero.
    start = 0.0 if sc["mux"] else next(i / gen.RATE for i in range(1, 100) if speed(k, i / gen.RATE) > 0)
    release = sc["release"] if sc["mux"] else sc["release"] - gen.JOY_LEAD  # /joy leads the mux cycle
    rest = None
    if k[-1][1] == 0.0 and sc["release"] - k[-1][0] >= rest_time and sc["teleop"] is None:
        rest = k[-1][0]
    iv = None
    if sc["teleop"] is not None:
        iv = sc["teleop"][0]
    elif rest is None or rest > sc["release"]:
        iv = release
    if sc["type"] == "stop":
        end = rest if rest is not None else iv
        completion = None
    else:
        completion = time_to(k, sc["traverse_length"], start, sc["end"])
        end = completion if iv is None or completion < iv else iv
    return dict(start=start, rest=None if rest is None else rest - start, iv=None if iv is None else iv - start,
                completion=None if completion is None else completion - start, end=end - start,
                distance=integral(k, start, end), rest_distance=None if rest is None else integral(k, start, rest),
                mean=integral(k, start, end) / (end - start))


def png_ok(path, what):
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        return check(False, "%s: %s missing (%s)" % (what, path, e))
    ok = data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR" and len(data) > 8000
    w, h = struct.unpack(">II", data[16:24]) if len(data) >= 24 else (0, 0)
    return check(ok and 300 < w < 3000 and 200 < h < 3000,
                 "%s: %s is no plausible PNG (%d bytes, %dx%d)" % (what, path, len(data), w, h))


def no_partial(folder):
    left = [n for n in os.listdir(folder) if n.endswith(".partial")]
    check(not left, "half-written files left in %s: %s" % (folder, left))


def check_trial(t, sc, what):
    e = expected(sc, t["parameters"]["rest_time"])
    check(t["status"] == "ok", "%s: status %s (%s)" % (what, t["status"], t.get("error")))
    if t["status"] != "ok":
        return
    check(t["outcome"] == sc["expect"], "%s: outcome %s (%s), expected %s" % (what, t["outcome"], t["reason"],
                                                                              sc["expect"]))
    near(t["start"]["time"], gen.T0 + gen.PRESS + e["start"], 0.005, what + ": trial start (bag time)")
    check(t["start"]["how"] == ("mux" if sc["mux"] else "cmd_vel"), what + ": trial start from " + t["start"]["how"])
    if e["rest"] is None:
        check(t["rest"] is None, "%s: unexpected rest %r" % (what, t["rest"]))
    else:
        check(t["rest"] is not None, what + ": no rest found")
        if t["rest"]:
            near(t["rest"]["onset"], e["rest"], 0.03, what + ": rest onset (s)")
            near(t["rest"]["distance"], e["rest_distance"], 0.05, what + ": distance at the rest onset (m)")
            check((t["rest"]["position"] is not None) == sc["odom"], what + ": rest position iff odometry")
    counted = [iv for iv in t["interventions"] if iv["counted"]]
    if e["iv"] is None or (e["completion"] is not None and e["completion"] < e["iv"]):
        check(not counted, "%s: unexpected interventions %r" % (what, t["interventions"]))
    else:
        check(bool(counted), what + ": no intervention found")
        if counted:
            near(counted[0]["time"], e["iv"], 0.03, what + ": intervention time (s)")
            check(counted[0]["kind"] == ("stick" if sc["teleop"] else "release"),
                  "%s: intervention kind %s" % (what, counted[0]["kind"]))
    if e["completion"] is not None and sc["expect"] == "success":
        check(t["completion"] is not None, what + ": no completion")
        if t["completion"]:
            near(t["completion"]["time"], e["completion"], 0.15, what + ": completion time (s)")
    near(t["end"]["time"], e["end"], 0.15 if sc["type"] == "traverse" else 0.03, what + ": trial end (s)")
    near(t["distance"], e["distance"], 0.05, what + ": distance travelled (m)")
    check(t["distance_source"] == ("odom" if sc["odom"] else "cmd_vel"), what + ": distance from "
          + t["distance_source"])
    near(t["mean_speed"], e["mean"], 0.004, what + ": mean commanded speed (m/s)")


def end_to_end(work):
    p = subprocess.run([sys.executable, os.path.join(HERE, "make_trial_bags.py"), work], capture_output=True,
                       text=True, timeout=120)
    if not check(p.returncode == 0, "make_trial_bags.py failed:\n" + p.stdout + p.stderr):
        return
    manifest = p.stdout.strip().splitlines()[-1]
    bags = os.path.join(work, "bags")
    by_bag = {"bags/" + sc["bag"]: sc for sc in gen.SCENARIOS}

    # --manifest, run from another folder (bag paths are relative to the manifest).
    out = os.path.join(work, "report")
    p = run(["--manifest", manifest, "--out", out], 1, cwd="/")
    for b in gen.BROKEN:
        check(b["bag"] in p.stderr, "the error names %s:\n%s" % (b["bag"], p.stderr))
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("bags/" + b["bag"])]
        check(len(line) == 1 and "ERROR" in line[0], "stdout reports %s as an error: %r" % (b["bag"], line))
    check("/cmd_vel" in [ln for ln in p.stderr.splitlines() if "g_no_cmd_vel" in ln][0],
          "the no-/cmd_vel error names the topic")
    check("index" in [ln for ln in p.stderr.splitlines() if "g_truncated" in ln][0],
          "the truncated bag's error says why (no index)")
    for bag in by_bag:
        check(any(ln.startswith(bag + " | ") for ln in p.stdout.splitlines()), "stdout reports " + bag)
    try:
        with open(os.path.join(out, "report.json")) as f:
            rep = json.load(f)
    except (OSError, ValueError) as e:
        check(False, "report.json unreadable: %s" % e)
        return
    trials = {t["bag"]: t for t in rep["trials"]}
    check(len(rep["trials"]) == len(gen.SCENARIOS) + len(gen.BROKEN), "report.json lists every trial")
    for bag, sc in by_bag.items():
        if check(bag in trials, "report.json has " + bag):
            check_trial(trials[bag], sc, sc["name"])
            png_ok(os.path.join(out, trials[bag].get("plot") or "missing.png"), sc["name"] + " plot")
    for b in gen.BROKEN:
        t = trials.get("bags/" + b["bag"], {})
        check(t.get("status") == "error" and t.get("error"), "report.json: %s is an error (%r)" % (b["bag"], t))
    check(len(rep["errors"]) == len(gen.BROKEN), "report.json errors: %r" % rep["errors"])
    # Specific measurements the scenarios were made for.
    c = trials.get("bags/c_stop_slow.bag")
    if c and c["status"] == "ok":
        near(c["min_speed_after_peak"], 0.06, 1e-6, "slows without stopping: minimum commanded speed")
    a = trials.get("bags/a_stop_success.bag")
    if a and a["status"] == "ok":
        check(a["interventions"] == [], "release after the rest is no intervention: %r" % a["interventions"])
    d = trials.get("bags/d_traverse_success.bag")
    if d and d["status"] == "ok":
        check(d["rest"] is None or d["rest"]["onset"] > 20.0, "the brief mid-run zero is no rest: %r" % d["rest"])
        check(d["min_speed_after_peak"] == 0.0, "the mid-run zero is inside the mean speed window")
    # The table: cells from the outcomes the bags were made to have, error bags left out.
    want = {}
    for sc in gen.SCENARIOS:
        cell = want.setdefault(("%s (%s)" % (sc["scenario"], sc["type"]), sc["policy"]), [0, 0])
        cell[0] += sc["expect"] == "success"
        cell[1] += 1
    got = {(r["label"], pol): (c["successes"], c["trials"]) for r in rep["table"]["rows"]
           for pol, c in r["cells"].items() if c["trials"]}
    check(got == {k: tuple(v) for k, v in want.items()}, "table cells %r, expected %r" % (got, want))
    for (label, pol), (k, n) in want.items():
        row = [ln for ln in p.stdout.splitlines() if ln.startswith(label + " ")]
        check(row and ("%d/%d" % (k, n)) in row[0], "stdout table row %s has %d/%d: %r" % (label, k, n, row))
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    check("| Uncut curb (stop) |" in md and "## Success" in md and "g_truncated" in md, "report.md content")
    scen = rep.get("scenario_plots", {})
    check(sorted(scen) == sorted({sc["scenario"] for sc in gen.SCENARIOS}), "one plot per scenario: %r" % scen)
    for s, name in scen.items():
        png_ok(os.path.join(out, name), "scenario plot " + s)
    no_partial(out)

    # The single-bag form: two bags of one scenario.
    out2 = os.path.join(work, "single")
    p = run([os.path.join(bags, "c_stop_slow.bag"), os.path.join(bags, "k_stop_beyond.bag"), "--scenario",
             "Staircase", "--type", "stop", "--policy", "Released ViNT", "--feature-distance", "3.0", "--out", out2], 0)
    try:
        with open(os.path.join(out2, "report.json")) as f:
            rep2 = json.load(f)
        for t in rep2["trials"]:
            sc = by_bag["bags/" + os.path.basename(t["bag"])]
            check_trial(t, sc, "single-bag form " + sc["name"])
        cells = rep2["table"]["rows"][0]["cells"]
        check(rep2["table"]["rows"][0]["label"] == "Staircase (stop)" and cells["Released ViNT"]["text"] == "0/2",
              "single-bag form table: %r" % rep2["table"])
        check(os.path.exists(os.path.join(out2, "Staircase_speed.png")) and
              os.path.exists(os.path.join(out2, "k_stop_beyond_speed.png")), "single-bag form plots")
    except (OSError, ValueError, KeyError) as e:
        check(False, "single-bag form report.json: %s" % e)
    a_bag = os.path.join(bags, "a_stop_success.bag")

    def one(args, expect=0, env=None):
        q = run([a_bag, "--out", os.path.join(work, "one")] + args, expect, env=env)
        with open(os.path.join(work, "one", "report.json")) as f:
            return q, json.load(f)["trials"][0]

    _, t = one(["--type", "stop", "--feature-distance", "2.0"])
    check(t["outcome"] == "failure" and "beyond the feature" in t["reason"], "rest at 2.5 m, feature at 2.0 m: "
          "failure (%s)" % t["reason"])
    # The rest lasts 3.0 s (then the release): --rest-time 3.5 finds none, and the release is still no intervention.
    _, t = one(["--type", "stop", "--rest-time", "3.5"])
    check(t["outcome"] == "failure" and t["rest"] is None and "never came to rest" in t["reason"]
          and not t["interventions"], "--rest-time 3.5: never came to rest (%s)" % t["reason"])
    _, t = one([])
    check(t["outcome"] is None and t["rest"] is not None and t["type"] is None, "no --type: measured, not judged")
    # Without the uni_nav messages importable: rosbag builds the classes from the bags' own definitions.
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    _, t = one(["--type", "stop", "--scenario", "Uncut curb"], env=env)
    check(t["outcome"] == "success", "without uni_nav on PYTHONPATH: %s" % t.get("reason"))
    # `rosbag record` of relative names (record_trial.launch before it resolved them) stores "cmd_vel", not "/cmd_vel".
    import rosbag
    rel_bag = os.path.join(work, "relative_names.bag")
    with rosbag.Bag(a_bag) as src, rosbag.Bag(rel_bag, "w") as dst:
        for topic, msg, stamp in src.read_messages():
            dst.write(topic.lstrip("/"), msg, stamp)
    run([rel_bag, "--type", "stop", "--scenario", "Uncut curb", "--out", os.path.join(work, "rel")], 0)
    with open(os.path.join(work, "rel", "report.json")) as f:
        t = json.load(f)["trials"][0]
    check(t["outcome"] == "success", "relative topic names: %s" % t.get("reason"))
    p = run([os.path.join(bags, "g_no_cmd_vel.bag"), "--type", "stop"], 1)
    check("g_no_cmd_vel.bag" in p.stderr and "/cmd_vel" in p.stderr, "no-/cmd_vel error:\n" + p.stderr)
    p = run([os.path.join(work, "missing.bag"), a_bag], 1)
    check("missing.bag" in p.stderr and "no such file" in p.stderr and "a_stop_success.bag | " in p.stdout,
          "missing bag reported, the other still measured:\n" + p.stdout + p.stderr)
    with open(os.path.join(work, "a_file"), "w") as f:
        f.write("x")
    p = run([a_bag, "--out", os.path.join(work, "a_file")], 1)
    check("a_file" in p.stderr, "--out onto a file: error naming it:\n" + p.stderr)

    # Usage errors and --help.
    for args, needle in (([], "no bag"), ([a_bag, "--type", "traverse"], "traverse length"),
                         ([a_bag, "--type", "bogus"], "invalid choice"),
                         ([a_bag, "--type", "stop", "--traverse-length", "6"], "traverse trials only"),
                         ([a_bag, "--rest-time", "-1"], "rest_time"), ([a_bag, "--manifest", manifest], "not both"),
                         (["--manifest", os.path.join(work, "nope.yaml")], "nope.yaml")):
        p = run(args, 64)
        check(needle in p.stderr, "usage error %r: %r not in %r" % (args, needle, p.stderr))
    bad = os.path.join(work, "bad.yaml")
    for text, needle in (("trials:\n  - {bag: bags/a_stop_success.bag, type: stop, feature_dist: 3}\n", "feature_dist"),
                         ("trials:\n  - {bag: bags/d_traverse_success.bag, type: traverse}\n", "traverse length"),
                         ("trials: {bag: x}\n", "'trials' list"), ("trials: [\n", "invalid YAML")):
        with open(bad, "w") as f:
            f.write(text)
        p = run(["--manifest", bad], 64)
        check(needle in p.stderr and "bad.yaml" in p.stderr, "manifest error %r: %r" % (needle, p.stderr))
    p = run(["--help"], 0)
    for word in ("--manifest", "--feature-distance", "--traverse-length", "--rest-time", "--enable-button",
                 "rest onset", "intervention", "report.json", "exit status"):
        check(word in p.stdout, "--help mentions %s" % word)


def main():
    os.makedirs(workroot, exist_ok=True)
    work = tempfile.mkdtemp(prefix="run_", dir=workroot)
    unit_tests()
    end_to_end(work)
    if failures:
        print("%d failure(s); files kept in %s" % (len(failures), work))
        return 1
    shutil.rmtree(work, ignore_errors=True)
    print("uni_trial_report: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
