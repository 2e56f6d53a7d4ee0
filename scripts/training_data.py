"""Shared logic of uni_export and uni_dataset_report (docs/training-data.md): inputs and manifests, TUM files and the
recovery output as Python reads them, the 4 Hz frame selection, near-stationary windows, visualnav-transformer's own
cutting rule (to show what it deletes), splits by outing and the stationary / random-window ablations. Pure functions
on numpy arrays, no ROS; numpy only."""
import argparse
import json
import math
import os
import random
import shutil
import sys

import numpy as np

RATE_HZ = 4.0
# The paper's rule: a window is near-stationary when its 2-D path over 5 consecutive 4 Hz steps is below 0.25 m.
WINDOW_STEPS = 5
STATIONARY_PATH_M = 0.25
# Steps at least this long (m per 4 Hz step, 0.2 m/s) count as moving for metric_waypoint_spacing.
MOVING_STEP_M = 0.05
# A stop: consecutive steps slower than this (m/s), lasting at least STOP_MIN_S.
STOP_SPEED_MPS = 0.1
STOP_MIN_S = 1.0


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the project's usage exit status (64) instead of 2 (which means bad input here)."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(64, "%s: %s\n" % (self.prog, message))


class InputError(Exception):
    """Bad input (exit status 2): names the file and the reason."""


def find_tool(name, given=None):
    """A tool of this package: `given`, else beside the running script (the install space puts the tools together;
    the devel space's relay keeps sys.argv[0] in devel/lib/uni_nav), else on PATH; None if not found."""
    if given:
        return given
    dirs = [os.path.dirname(os.path.realpath(__file__)), os.path.dirname(os.path.abspath(sys.argv[0]))]
    for c in [os.path.join(d, name) for d in dirs] + [shutil.which(name)]:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return None


# --- Inputs ---------------------------------------------------------------------------------------------------------

def trajectory_for(recording):
    """The trajectory beside a recording: the recovery PREFIX (REC without .mcap, when PREFIX.report.json exists),
    else the plain TUM REC.tum (uni_synth's ground truth); None when neither exists."""
    prefix = recording[:-5] if recording.endswith(".mcap") else recording
    if os.path.exists(prefix + ".report.json"):
        return prefix
    if os.path.exists(prefix + ".tum"):
        return prefix + ".tum"
    return None


def parse_item(text, base_dir=""):
    """One input: 'PATH', 'PATH=TRAJECTORY' (a recording and its trajectory), optionally followed by 'outing=NAME'
    (manifest lines). Returns dict(path, trajectory, outing)."""
    words = text.split()
    item = {"path": None, "trajectory": None, "outing": None, "outing_given": False}
    for w in words:
        if w.startswith("outing="):
            item["outing"] = w[len("outing="):]
            item["outing_given"] = True
        elif item["path"] is None:
            path, _, traj = w.partition("=")
            item["path"] = path
            item["trajectory"] = traj or None
        else:
            item["trajectory"] = w
    if item["path"] is None:
        raise InputError("empty input: %r" % text)
    for key in ("path", "trajectory"):
        if item[key] and base_dir and not os.path.isabs(item[key]):
            item[key] = os.path.join(base_dir, item[key])
    return item


def expand_inputs(args, kinds):
    """Command-line inputs -> items (dicts with path, trajectory, outing, kind). An argument is a file of kind in
    `kinds` ('recording' = .mcap, 'bag' = .bag, 'trajectory' = .report.json prefix or .tum), a folder (searched
    recursively, sorted), or a manifest (.txt / .list: one input per line, '#' comments, paths relative to it)."""
    items = []

    def add(text, base_dir=""):
        item = parse_item(text, base_dir)
        p = item["path"]
        if os.path.isdir(p):
            for found in sorted(_scan(p, kinds)):
                add(found)
            return
        if p.endswith((".txt", ".list")) and os.path.isfile(p):
            with open(p) as f:
                for line in f:
                    line = line.split("#", 1)[0].strip()
                    if line:
                        add(line, os.path.dirname(os.path.abspath(p)))
            return
        if p.endswith(".mcap") and "recording" in kinds:
            item["kind"] = "recording"
            if item["trajectory"] is None:
                item["trajectory"] = trajectory_for(p)
        elif p.endswith(".bag") and "bag" in kinds:
            item["kind"] = "bag"
        elif "trajectory" in kinds and (p.endswith(".tum") or os.path.exists(p + ".report.json")
                                         or p.endswith(".report.json")):
            item["kind"] = "trajectory"
            item["trajectory"] = p[:-len(".report.json")] if p.endswith(".report.json") else p
        else:
            raise InputError("%s: not a %s" % (p, " / ".join(_describe(k) for k in kinds)))
        if not os.path.exists(p) and item["kind"] != "trajectory":
            raise InputError("%s: no such file" % p)
        if item["kind"] == "recording" and item["trajectory"] is None:
            raise InputError("%s: no trajectory beside it (%s.report.json or %s.tum); give REC.mcap=TRAJECTORY"
                             % (p, p[:-5], p[:-5]))
        if item["outing"] is None:
            base = os.path.basename(item["trajectory"] if item["kind"] == "trajectory" else p)
            for ext in (".mcap", ".bag", ".tum"):
                if base.endswith(ext):
                    base = base[:-len(ext)]
            item["outing"] = base
        items.append(item)

    for a in args:
        add(a)
    return items


def _describe(kind):
    return {"recording": "recording (.mcap)", "bag": "training bag (.bag)",
            "trajectory": "trajectory (PREFIX with PREFIX.report.json, or .tum)"}[kind]


def _scan(folder, kinds):
    recordings = set()
    out = []
    for root, _dirs, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            if f.endswith(".mcap") and "recording" in kinds:
                out.append(p)
                recordings.add(p[:-5])
            elif f.endswith(".bag") and "bag" in kinds:
                out.append(p)
    if "trajectory" in kinds:  # trajectories without their recording
        for root, _dirs, files in os.walk(folder):
            for f in files:
                p = os.path.join(root, f)
                if f.endswith(".report.json") and p[:-len(".report.json")] not in recordings:
                    out.append(p[:-len(".report.json")])
                elif (f.endswith(".tum") and ".seg" not in f and p[:-4] not in recordings
                      and not os.path.exists(p[:-4] + ".report.json")):
                    out.append(p)
    return out


# --- Trajectories ---------------------------------------------------------------------------------------------------

def parse_stamp_ns(text):
    whole, _, frac = text.partition(".")
    if not whole.isdigit() or (frac and not frac.isdigit()) or len(frac) > 9:
        raise ValueError(text)
    return int(whole) * 10**9 + int((frac + "000000000")[:9])


def read_tum(path):
    """-> (stamps_ns int64 (N,), positions (N, 3), quaternions xyzw (N, 4)); InputError naming the line."""
    stamps, rows = [], []
    try:
        with open(path) as f:
            for n, line in enumerate(f, 1):
                s = line.strip()
                if not s or s.startswith("#"):
                    continue
                w = s.split()
                if len(w) != 8:
                    raise InputError("%s:%d: expected 8 fields (t tx ty tz qx qy qz qw)" % (path, n))
                try:
                    stamps.append(parse_stamp_ns(w[0]))
                    rows.append([float(v) for v in w[1:]])
                except ValueError:
                    raise InputError("%s:%d: not a number" % (path, n))
    except OSError as e:
        raise InputError("%s: %s" % (path, e.strerror))
    a = np.array(rows, dtype=np.float64).reshape(-1, 7)
    st = np.array(stamps, dtype=np.int64)
    if len(st) > 1 and np.any(np.diff(st) <= 0):
        raise InputError("%s: times not increasing" % path)
    return st, a[:, :3], a[:, 3:]


def optical_yaw(q):
    """Heading of a camera optical frame (z = viewing direction) from quaternions xyzw (N, 4): the yaw of its z axis
    projected on the horizontal plane (the base frame's yaw in training bags)."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    fx = 2.0 * (x * z + w * y)
    fy = 2.0 * (y * z - w * x)
    return np.arctan2(fy, fx)


def quat_yaw(x, y, z, w):
    """Yaw of a quaternion (ZYX Euler), as visualnav-transformer's quat_to_yaw."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def load_trajectory(source):
    """A recovery PREFIX (PREFIX.report.json + PREFIX.seg<N>.tum) or a plain TUM -> dict(report, segments, vio),
    segments: dicts(index, accepted, reason, reason_code, t_start, t_end, stamps, positions, quaternions)."""
    if source.endswith(".tum"):
        st, p, q = read_tum(source)
        if len(st) == 0:
            raise InputError("%s: no pose" % source)
        return {"report": None, "backend": "plain TUM", "vio": None,
                "segments": [{"index": 0, "accepted": True, "reason": "", "reason_code": "",
                              "t_start": st[0] * 1e-9, "t_end": st[-1] * 1e-9, "stamps": st, "positions": p,
                              "quaternions": q}]}
    path = source + ".report.json"
    try:
        with open(path) as f:
            rep = json.load(f)
    except OSError as e:
        raise InputError("%s: %s" % (path, e.strerror))
    except ValueError as e:
        raise InputError("%s: not JSON: %s" % (path, e))
    if not str(rep.get("format", "")).startswith("uni_recover report"):
        raise InputError("%s: \"format\" is %r, expected \"uni_recover report 1\"" % (path, rep.get("format")))
    segs = []
    for s in rep.get("segments", []):
        seg = {"index": int(s["index"]), "accepted": bool(s["accepted"]), "reason": s.get("reason", "") or "",
               "t_start": s.get("t_start"), "t_end": s.get("t_end")}
        seg["reason_code"] = seg["reason"].split(":", 1)[0].strip() if not seg["accepted"] else ""
        if seg["accepted"]:
            given = s.get("file") or ""
            candidates = [os.path.join(os.path.dirname(path), os.path.basename(given))] if given else []
            candidates += [given] if given else []
            candidates.append("%s.seg%d.tum" % (source, seg["index"]))
            f = next((c for c in candidates if c and os.path.exists(c)), candidates[0])
            seg["stamps"], seg["positions"], seg["quaternions"] = read_tum(f)
        segs.append(seg)
    return {"report": path, "backend": rep.get("backend", ""), "vio": rep.get("vio"),
            "recording": rep.get("recording"), "segments": sorted(segs, key=lambda s: s["index"])}


# --- 4 Hz selection -------------------------------------------------------------------------------------------------

class TickSelector:
    """Streams (stamp_ns, payload) in time order and keeps, for each tick t0 + k / rate (t0 = the first stamp), the
    stamp nearest to it within half a period (ties: the earlier). A tick without one is a gap: the next kept frame
    starts a new run. Each stamp belongs to at most one tick, so no frame is kept twice."""

    def __init__(self, rate_hz=RATE_HZ):
        self.period = int(round(1e9 / rate_hz))
        self.half = self.period // 2
        self.tick = None
        self.best = None  # (distance, stamp, payload)
        self.gap = False
        self.out = []  # (stamp, payload, new_run)

    def add(self, stamp, payload):
        if self.tick is None:
            self.tick = stamp
            self.gap = True  # the first kept frame starts a run
        while stamp > self.tick + self.half:
            self._close_tick()
        d = abs(stamp - self.tick)
        if self.best is None or d < self.best[0]:
            self.best = (d, stamp, payload)
        return self._drain()

    def _close_tick(self):
        if self.best is None:
            self.gap = True
        else:
            self.out.append((self.best[1], self.best[2], self.gap))
            self.gap = False
        self.best = None
        self.tick += self.period

    def finish(self):
        if self.tick is not None and self.best is not None:
            self._close_tick()
        return self._drain()

    def _drain(self):
        out, self.out = self.out, []
        return out


def select_runs(stamps, rate_hz=RATE_HZ):
    """Indices of the 4 Hz selection of sorted stamps, as runs between gaps (list of int arrays)."""
    sel = TickSelector(rate_hz)
    runs = []
    for i, s in enumerate(stamps):
        for _st, idx, new in sel.add(int(s), i):
            if new or not runs:
                runs.append([])
            runs[-1].append(idx)
    for _st, idx, new in sel.finish():
        if new or not runs:
            runs.append([])
        runs[-1].append(idx)
    return [np.array(r, dtype=np.int64) for r in runs]


# --- Windows, stops, cutting rules ----------------------------------------------------------------------------------

def steps(positions):
    """2-D step lengths between consecutive frames (N-1,)."""
    p = np.asarray(positions, dtype=np.float64)[:, :2]
    return np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])) if len(p) > 1 else np.zeros(0)


def stationary_windows(positions, window_steps=WINDOW_STEPS, threshold=STATIONARY_PATH_M):
    """Window i = frame i and the next `window_steps` frames (i + window_steps < N): True when its 2-D path is below
    `threshold` m. (N - window_steps,) bool, empty for shorter trajectories."""
    s = steps(positions)
    n = len(s) - window_steps + 1
    if n <= 0:
        return np.zeros(0, dtype=bool)
    c = np.concatenate([[0.0], np.cumsum(s)])
    path = c[window_steps:window_steps + n] - c[:n]
    return path < threshold


def visualnav_cut(positions, yaws, eps=1e-5):
    """What visualnav-transformer's process_bags.py keeps (its filter_backwards, as documented in
    shared/docs/training-data-format.md and reimplemented here from that description): a frame j is kept when the
    step to the next frame moves forward, dx cos(yaw_j) + dy sin(yaw_j) >= eps; runs of kept frames become
    trajectories; the loop stops one step before the end (the last two frames are never kept). -> list of index
    arrays."""
    p = np.asarray(positions, dtype=np.float64)[:, :2]
    n = len(p)
    if n < 3:
        return []
    d = np.diff(p, axis=0)
    fwd = d[:, 0] * np.cos(yaws[:-1]) + d[:, 1] * np.sin(yaws[:-1]) >= eps  # step j -> j+1
    keep = np.zeros(n, dtype=bool)
    keep[:n - 2] = fwd[:n - 2]
    keep[n - 2:] = False
    return runs_of(keep)


def runs_of(mask):
    """Maximal runs of True in a bool array -> list of index arrays."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    return np.split(idx, breaks)


def speeds(positions, stamps_ns):
    """2-D speed of each step (m/s), from the steps and the stamps' differences (N-1,)."""
    dt = np.diff(np.asarray(stamps_ns, dtype=np.int64)) * 1e-9
    return steps(positions) / np.maximum(dt, 1e-9)


def stops(positions, stamps_ns, speed=STOP_SPEED_MPS, min_s=STOP_MIN_S):
    """Stops: runs of consecutive steps slower than `speed` (m/s), lasting at least `min_s` -> list of (duration s,
    index of the frame where it starts)."""
    v = speeds(positions, stamps_ns)
    dt = np.diff(np.asarray(stamps_ns, dtype=np.int64)) * 1e-9
    out = []
    for r in runs_of(v < speed):
        dur = float(dt[r].sum())
        if dur >= min_s - 1e-9:
            out.append((dur, int(r[0])))
    return out


def cut_frames(n, drop):
    """A trajectory of n frames without the frames in `drop` (indices) -> list of index arrays (the pieces)."""
    keep = np.ones(n, dtype=bool)
    keep[np.asarray(sorted(drop), dtype=np.int64)] = False
    return runs_of(keep)


def random_runs_like(run_lengths, window_counts, rng):
    """As many windows as the runs in `run_lengths` hold, at random: one run of each length, placed uniformly over
    the windows of all trajectories (trajectory t has window_counts[t]), not overlapping. -> dict t -> set of window
    indices. Runs that find no place after 200 tries are left out (reported by the caller)."""
    taken = {t: set() for t in range(len(window_counts))}
    total = sum(window_counts)
    placed = 0
    for L in run_lengths:
        for _ in range(200):
            if total <= 0:
                break
            k = rng.randrange(total)
            t = 0
            while k >= window_counts[t]:
                k -= window_counts[t]
                t += 1
            if window_counts[t] < L:
                continue
            start = rng.randrange(window_counts[t] - L + 1)
            span = set(range(start, start + L))
            if span & taken[t]:
                continue
            taken[t] |= span
            placed += 1
            break
    return taken, placed


def split_outings(outings, test_outings=None, test_fraction=0.2, seed=0):
    """Whole outings to train or test. test_outings: the held-out list (each must exist); else round(fraction * n)
    outings drawn with random.Random(seed) from the sorted names (at least one each way when there are two or more
    and 0 < fraction < 1). -> (train, test) sorted lists."""
    names = sorted(set(outings))
    if test_outings is not None:
        missing = [o for o in test_outings if o not in names]
        if missing:
            raise InputError("--test-outings: no outing named %s (outings: %s)" % (", ".join(missing), ", ".join(names)))
        test = sorted(set(test_outings))
    else:
        k = int(round(test_fraction * len(names)))
        if len(names) >= 2 and 0 < test_fraction < 1:
            k = min(max(k, 1), len(names) - 1)
        test = sorted(random.Random(seed).sample(names, k))
    train = [o for o in names if o not in test]
    return train, test


def crop_box(w, h, aspect=4.0 / 3.0):
    """The centre crop to `aspect` (width / height) as visualnav's process_scand_img makes it for wide images:
    width int(h * aspect), left round((w - width) / 2); taller images lose rows instead (upstream would pad)."""
    cw = int(h * aspect)
    if cw <= w:
        left = int(round((w - cw) / 2.0))
        return (left, 0, left + cw, h)
    ch = int(w / aspect)
    top = int(round((h - ch) / 2.0))
    return (0, top, w, top + ch)
