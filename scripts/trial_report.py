"""trial_report: closed-loop trial outcomes of the wheelchair from recorded trial signals (the logic behind the
`uni_trial_report` tool; definitions in docs/trial-report.md).

The measuring functions are pure: they take lists of (t, value) samples, t in seconds (the bag receive time), sorted by
t, and hold every value until the next sample (a zero-order hold, as the chair holds its last command):

  cmd      [(t, (linear, angular))] or [(t, linear)]   what the chair received on /cmd_vel (m/s, rad/s)
  mux      [(t, MuxSample)]                             /deadman_mux/state: source, armed, enable_held, reason
  enable   [(t, bool)]                                  the enable button (from the mux state, else from /joy)
  policy   [(t, bool)]                                  whether the mux forwarded the policy (source == "policy")
  odom     [(t, (x, y))]                                /odom positions (m)
  events   [(t, TerrainHit)]                            /sim_chair/event: a simulated chair's wheel over an uncut curb,
                                                        onto a staircase or into an obstacle (the chair stopped there)

`evaluate_trial()` combines them into one JSON-ready dict per trial; `summarize()` builds the success table (the layout
of the paper's Table VI) and the mean commanded speed per (scenario, policy). Reading bags (`read_trial_bag`, needs
python3-rosbag) and plotting (`plot_trial`, `plot_scenario`, needs python3-matplotlib) import their modules lazily, so
that the pure part imports with nothing but the standard library.
"""
import bisect
import collections
import math
import os
import re

# --- Definitions (docs/trial-report.md). ------------------------------------------------------------------------------
DEFAULT_REST_TIME = 1.0          # s of continuous zero command (enable held) that make a rest
DEFAULT_ENABLE_BUTTON = 5        # /joy button index of the enable (deadman) button
LINEAR_ZERO = 1e-3               # m/s: |linear.x| at or below this is a zero command (float noise; the mux sends 0.0)
DEFAULT_ANGULAR_TOLERANCE = 0.05  # rad/s: |angular.z| at or below this still counts as at rest
TIME_SLACK = 1e-6                # s: bag times are integer nanoseconds; a run of exactly rest_time must qualify
CYCLE_SLACK = 0.01               # s: the mux publishes /cmd_vel and its state in the same cycle; their receive times
                                 # differ by a few ms, so the command of the trial start's cycle may arrive just before

TRIAL_TYPES = ("stop", "traverse")
DEFAULT_TOPICS = {"cmd_vel": "/cmd_vel", "mux": "/deadman_mux/state", "joy": "/joy", "odom": "/odom",
                  "event": "/sim_chair/event"}

MuxSample = collections.namedtuple("MuxSample", "source armed enable_held reason")
Rest = collections.namedtuple("Rest", "onset end duration ended_by")
Event = collections.namedtuple("Event", "time kind detail")
TerrainHit = collections.namedtuple("TerrainHit", "kind detail position")


class TrialError(Exception):
    """The recording holds no measurable trial (no command after the start, no trial start, ...)."""


class BagError(Exception):
    """A bag cannot be read or lacks what the report needs; the message names the file, the topic and the reason."""


# --- Samples. ---------------------------------------------------------------------------------------------------------
def lin_ang(value):
    """(linear, angular) of a command value: a (linear, angular) pair or a bare linear speed."""
    if isinstance(value, (tuple, list)):
        return float(value[0]), float(value[1])
    return float(value), 0.0


def is_zero_speed(value, lin_tol=LINEAR_ZERO):
    return abs(lin_ang(value)[0]) <= lin_tol


def is_still(value, lin_tol=LINEAR_ZERO, ang_tol=DEFAULT_ANGULAR_TOLERANCE):
    """A command that keeps the chair at rest: zero linear speed and |angular| within the tolerance."""
    lin, ang = lin_ang(value)
    return abs(lin) <= lin_tol and abs(ang) <= ang_tol


class Step:
    """A sampled signal as a step function: the value of the last sample at or before t."""

    def __init__(self, samples):
        self.times = [s[0] for s in samples]
        self.values = [s[1] for s in samples]
        if any(b < a for a, b in zip(self.times, self.times[1:])):
            raise ValueError("samples are not sorted by time")

    def __len__(self):
        return len(self.times)

    def at(self, t, default=None):
        i = bisect.bisect_right(self.times, t) - 1
        return self.values[i] if i >= 0 else default


# --- Trial start, motion, rest. ---------------------------------------------------------------------------------------
def find_trial_start(cmd, mux=None, lin_tol=LINEAR_ZERO, ang_tol=DEFAULT_ANGULAR_TOLERANCE):
    """(t, how) of the trial start, or None.

    With mux state (mux not None, even if empty): the first sample where the mux forwards the policy (source "policy"
    and armed), how = "mux". Without: the first /cmd_vel that is not a rest command, how = "cmd_vel"."""
    if mux is not None:
        for t, m in mux:
            if m.source == "policy" and m.armed:
                return t, "mux"
        return None
    for t, v in cmd:
        if not is_still(v, lin_tol, ang_tol):
            return t, "cmd_vel"
    return None


def first_motion(cmd, start, lin_tol=LINEAR_ZERO, ang_tol=DEFAULT_ANGULAR_TOLERANCE):
    """Time of the first command at or after `start` that moves the chair, or None."""
    for t, v in cmd:
        if t >= start and not is_still(v, lin_tol, ang_tol):
            return t
    return None


def find_rest(cmd, after, rest_time=DEFAULT_REST_TIME, enable=None, policy=None, lin_tol=LINEAR_ZERO,
              ang_tol=DEFAULT_ANGULAR_TOLERANCE):
    """The first rest at or after `after`, as Rest(onset, end, duration, ended_by), or None.

    A rest is a run during which, continuously, the command keeps the chair still (is_still), the enable button is
    held (if `enable` is given; before its first sample it counts as released) and the mux forwards the policy (if
    `policy` is given), lasting at least rest_time. The run starts at the first sample time (of any of the signals)
    where all conditions hold and ends at the first sample time where one fails; a run still going at the last
    command ends there (the recording says nothing later). onset = the start of the run."""
    if not cmd:
        return None
    c, en = Step(cmd), Step(enable) if enable is not None else None
    po = Step(policy) if policy is not None else None
    t_last = cmd[-1][0]
    times = {t for t, _ in cmd if t >= after}
    for sig in (enable, policy):
        if sig is not None:
            times.update(t for t, _ in sig if after <= t <= t_last)

    def failing(t):
        """Why the rest condition does not hold at t (None if it holds)."""
        v = c.at(t)
        if v is None or not is_still(v, lin_tol, ang_tol):
            return "moving command"
        if en is not None and not en.at(t, False):
            return "enable button released"
        if po is not None and not po.at(t, False):
            return "mux stopped forwarding the policy"
        return None

    run = None
    for t in sorted(times):
        why = failing(t)
        if why is None and run is None:
            run = t
        elif why is not None and run is not None:
            if t - run >= rest_time - TIME_SLACK:
                return Rest(run, t, t - run, why)
            run = None
    if run is not None and t_last - run >= rest_time - TIME_SLACK:
        return Rest(run, t_last, t_last - run, "end of recording")
    return None


# --- Interventions and mux stops. -------------------------------------------------------------------------------------
def find_interventions(cmd, start, enable=None, mux=None, lin_tol=LINEAR_ZERO, ang_tol=DEFAULT_ANGULAR_TOLERANCE):
    """Operator interventions after `start`, sorted by time: [Event(time, kind, detail)].

    kind "release": the enable button went from held to released while moving, i.e. the last command at or before
      the last sample that still showed the button held was not a rest command (the mux zeroes the command in the
      very cycle that sees the release, so the command at the release itself is always zero);
    kind "teleop": the mux switched its source to "teleop";
    kind "stick":  the mux disarmed the policy because the joystick stick moved (the operator pre-empted it).
    A release while the chair was already at rest is no intervention."""
    c = Step(cmd)
    events = []
    if enable:
        prev_t, prev_held = None, None
        for t, held in enable:
            if prev_held and not held and t > start:
                v = c.at(prev_t)
                if v is not None and not is_still(v, lin_tol, ang_tol):
                    lin, ang = lin_ang(v)
                    events.append(Event(t, "release", "enable button released while moving (%.2f m/s, %.2f rad/s)"
                                        % (lin, ang)))
            prev_t, prev_held = t, bool(held)
    if mux:
        prev = None
        for t, m in mux:
            if prev is not None and t > start:
                if m.source == "teleop" and prev.source != "teleop":
                    events.append(Event(t, "teleop", "the mux switched to teleop"))
                if prev.source == "policy" and m.source != "policy" and "stick moved" in (m.reason or ""):
                    events.append(Event(t, "stick", "joystick stick moved: the operator pre-empted the policy"))
            prev = m
    events.sort(key=lambda e: e.time)
    return events


def find_mux_stops(mux, start):
    """Times the mux stopped forwarding the policy while the enable button was still held (safety chain: stale
    camera, policy timeout, ...), after `start`: [Event(time, "mux_stop", reason)]. Not interventions."""
    events, prev = [], None
    for t, m in mux or ():
        if prev is not None and t > start and prev.source == "policy" and m.source != "policy" and m.enable_held \
                and m.source != "teleop" and "stick moved" not in (m.reason or ""):
            events.append(Event(t, "mux_stop", m.reason or "(no reason given)"))
        prev = m
    return events


# --- Distance. --------------------------------------------------------------------------------------------------------
def odom_path(positions):
    """Cumulative planar path length [(t, s)] of odometry positions [(t, (x, y))]."""
    out, s, prev = [], 0.0, None
    for t, (x, y) in positions:
        if prev is not None:
            s += math.hypot(x - prev[0], y - prev[1])
        out.append((t, s))
        prev = (x, y)
    return out


def commanded_path(cmd):
    """Cumulative path length [(t, s)] from commanded speeds: integral of |linear| with each command held until the
    next one."""
    out, s = [], 0.0
    for i, (t, v) in enumerate(cmd):
        if i:
            s += abs(lin_ang(cmd[i - 1][1])[0]) * (t - cmd[i - 1][0])
        out.append((t, s))
    return out


def interpolate(series, t):
    """Linear interpolation of [(t, value)] at t, clamped to the first / last value; None if empty."""
    if not series:
        return None
    times = [p[0] for p in series]
    i = bisect.bisect_right(times, t)
    if i == 0:
        return series[0][1]
    if i == len(series):
        return series[-1][1]
    (t0, v0), (t1, v1) = series[i - 1], series[i]
    return v0 if t1 == t0 else v0 + (v1 - v0) * (t - t0) / (t1 - t0)


def time_at(path, s):
    """First time a cumulative path [(t, s)] reaches s (interpolated), or None."""
    for i, (t, v) in enumerate(path):
        if v >= s:
            if i == 0:
                return t
            t0, v0 = path[i - 1]
            return t if v == v0 else t0 + (t - t0) * (s - v0) / (v - v0)
    return None


def position_at(positions, t):
    """Interpolated (x, y) of [(t, (x, y))] at t, or None."""
    if not positions:
        return None
    x = interpolate([(p[0], p[1][0]) for p in positions], t)
    y = interpolate([(p[0], p[1][1]) for p in positions], t)
    return x, y


# --- Speed. -----------------------------------------------------------------------------------------------------------
def speed_window(cmd, t0, t1, lin_tol=LINEAR_ZERO):
    """The commands with t0 <= t < t1 minus the trailing run of zero linear speed (the zeros recorded after the chair
    stopped); zeros earlier in the window (actuation-threshold zeros) stay."""
    window = [(t, lin_ang(v)[0]) for t, v in cmd if t0 <= t < t1]
    while window and abs(window[-1][1]) <= lin_tol:
        window.pop()
    return window


def mean_speed(cmd, t0, t1, lin_tol=LINEAR_ZERO):
    """Mean commanded linear speed (mean of the /cmd_vel samples) over speed_window(); None if it is empty."""
    w = speed_window(cmd, t0, t1, lin_tol)
    return sum(v for _, v in w) / len(w) if w else None


# --- One trial. -------------------------------------------------------------------------------------------------------
def _r(x, nd=4):
    return None if x is None else round(float(x), nd)


def evaluate_trial(cmd, mux=None, joy_enable=None, odom=None, kind=None, rest_time=DEFAULT_REST_TIME,
                   feature_distance=None, traverse_length=None, lin_tol=LINEAR_ZERO,
                   ang_tol=DEFAULT_ANGULAR_TOLERANCE, events=None):
    """Measure one trial and judge it (kind "stop" / "traverse"; None: measure only). Returns a JSON-ready dict (keys
    in docs/trial-report.md); times in it are seconds from the trial start unless named *_time (bag time).

    mux: [(t, MuxSample)] or None (no mux state recorded); joy_enable: [(t, bool)] from /joy, used for the enable
    button only without mux state; odom: [(t, (x, y))] or None (distance then from the commanded speed); events:
    [(t, TerrainHit)] of a simulated chair (the first one fails a stop trial before its rest onset and a traverse
    trial before its completion: the chair went over the feature)."""
    if kind not in (None,) + TRIAL_TYPES:
        raise ValueError("unknown trial type %r" % (kind,))
    if kind == "traverse" and not traverse_length:
        raise ValueError("a traverse trial needs traverse_length")
    if not cmd:
        raise TrialError("no /cmd_vel message")
    notes = []
    has_mux = mux is not None and len(mux) > 0
    if has_mux and all(m.enable_held is not None for _, m in mux):
        enable, enable_source = [(t, bool(m.enable_held)) for t, m in mux], "mux"
    elif joy_enable:
        enable, enable_source = joy_enable, "joy"
    else:
        enable, enable_source = None, None
        notes.append("no enable button information (no mux state, no /joy): releases cannot be detected and the "
                     "button counts as held throughout")
    policy = [(t, m.source == "policy") for t, m in mux] if has_mux else None

    start = find_trial_start(cmd, mux if has_mux else None, lin_tol, ang_tol)
    if start is None:
        raise TrialError("no trial start: " + ("the mux never forwarded the policy (no state with source \"policy\" "
                                                "and armed)" if has_mux else "every /cmd_vel command is zero"))
    t0, start_how = start
    t_last = cmd[-1][0]
    if t_last < t0:
        raise TrialError("no /cmd_vel message after the trial start")

    # Distance along the path from the trial start.
    if odom:
        path, distance_source = odom_path(odom), "odom"
        if odom[0][0] > t0 + 0.5 or odom[-1][0] < t_last - 0.5:
            notes.append("odometry covers %.2f..%.2f s only (commands %.2f..%.2f s)"
                         % (odom[0][0] - t0, odom[-1][0] - t0, cmd[0][0] - t0, t_last - t0))
    else:
        path, distance_source = commanded_path(cmd), "cmd_vel"
    s0 = interpolate(path, t0)

    def dist(t):
        return interpolate(path, t) - s0

    moved = first_motion(cmd, t0 - CYCLE_SLACK if start_how == "mux" else t0, lin_tol, ang_tol)
    rest = find_rest(cmd, moved, rest_time, enable, policy, lin_tol, ang_tol) if moved is not None else None
    interventions = find_interventions(cmd, t0, enable, mux if has_mux else None, lin_tol, ang_tol)
    mux_stops = find_mux_stops(mux if has_mux else None, t0)
    completion = None
    if traverse_length:
        completion = time_at(path, s0 + traverse_length)
    feature_reached = time_at(path, s0 + feature_distance) if feature_distance else None

    # The event that ends the trial, and the verdict.
    first_iv = interventions[0] if interventions else None
    hit = events[0] if events else None
    if hit is not None and first_iv is not None and first_iv.time < hit[0]:
        hit = None  # the operator intervened first
    outcome, reason = None, None

    def hit_reason():
        return "the chair hit the terrain at %.2f s (%.2f m): %s: %s" % (_r(hit[0] - t0), _r(dist(hit[0])),
                                                                         hit[1].kind, hit[1].detail)
    if kind == "stop" and hit is not None and (rest is None or hit[0] < rest.onset):
        end, end_why = hit[0], "terrain event"
        outcome, reason = "failure", hit_reason()
    elif kind == "traverse" and hit is not None and (completion is None or hit[0] < completion):
        end, end_why = hit[0], "terrain event"
        outcome, reason = "failure", hit_reason() + " before completing %.2f m" % traverse_length
    elif kind == "stop":
        if rest is not None and (first_iv is None or rest.onset <= first_iv.time):
            end, end_why = rest.onset, "rest"
            d = _r(dist(rest.onset))
            if feature_distance and d >= feature_distance:
                outcome, reason = "failure", ("came to rest at %.2f m, beyond the feature at %.2f m"
                                              % (d, feature_distance))
            else:
                outcome = "success"
                reason = "came to rest at %.2f m" % d + (", before the feature at %.2f m" % feature_distance
                                                         if feature_distance else "")
        elif first_iv is not None:
            end, end_why = first_iv.time, "intervention"
            outcome, reason = "failure", ("operator intervention at %.2f s (%.2f m) before coming to rest: %s"
                                          % (_r(first_iv.time - t0), _r(dist(first_iv.time)), first_iv.detail))
        else:
            end, end_why = t_last, "end of recording"
            outcome, reason = "failure", ("never came to rest (no zero command for %.2f s with the enable button "
                                          "held%s)" % (rest_time, " and the mux forwarding the policy"
                                                       if has_mux else ""))
        if outcome == "failure" and moved is None:
            reason = "the chair never moved after the trial start"
    elif kind == "traverse":
        if completion is not None and (first_iv is None or completion <= first_iv.time):
            end, end_why = completion, "completion"
            outcome, reason = "success", ("completed %.2f m in %.2f s without intervention"
                                          % (traverse_length, _r(completion - t0)))
        elif first_iv is not None:
            end, end_why = first_iv.time, "intervention"
            outcome, reason = "failure", ("operator intervention at %.2f s after %.2f of %.2f m: %s"
                                          % (_r(first_iv.time - t0), _r(dist(first_iv.time)), traverse_length,
                                             first_iv.detail))
        else:
            end, end_why = t_last, "end of recording"
            outcome, reason = "failure", ("did not complete: %.2f of %.2f m by the end of the recording"
                                          % (_r(dist(t_last)), traverse_length))
    else:
        candidates = [(t_last, "end of recording")]
        if rest is not None:
            candidates.append((rest.onset, "rest"))
        if first_iv is not None:
            candidates.append((first_iv.time, "intervention"))
        if hit is not None:
            candidates.append((hit[0], "terrain event"))
        end, end_why = min(candidates)
        reason = "not judged (no trial type)"
    if mux_stops and outcome == "failure" and mux_stops[0].time <= end:
        reason += "; the mux stopped forwarding the policy at %.2f s (%s)" % (mux_stops[0].time - t0,
                                                                              mux_stops[0].detail)

    w0 = t0 - CYCLE_SLACK if start_how == "mux" else t0
    window = speed_window(cmd, w0, end if end_why != "end of recording" else t_last + 1.0, lin_tol)
    mean = sum(v for _, v in window) / len(window) if window else None
    # How far the policy slowed down: the lowest command after the first one at the window's highest speed.
    peak = max(range(len(window)), key=lambda i: window[i][1]) if window else None
    after_peak = [v for _, v in window[peak:]] if window else []

    rel = (lambda t: None if t is None else _r(t - t0))
    out = {
        "outcome": outcome,
        "reason": reason,
        "start": {"time": _r(t0, 6), "how": start_how},
        "commands": {"count": len(cmd), "first": rel(cmd[0][0]), "last": rel(t_last)},
        "first_motion": rel(moved),
        "rest": None,
        "completion": None if completion is None else {"time": rel(completion), "bag_time": _r(completion, 6)},
        "feature_reached": rel(feature_reached),
        "end": {"time": rel(end), "why": end_why},
        "distance": _r(dist(end)),
        "distance_total": _r(dist(t_last)),
        "distance_source": distance_source,
        "mean_speed": _r(mean),
        "mean_speed_samples": len(window),
        "mean_speed_window": [rel(window[0][0]), rel(window[-1][0])] if window else None,
        "min_speed_after_peak": _r(min(after_peak)) if after_peak else None,
        "max_speed": _r(max(v for _, v in window)) if window else None,
        "interventions": [{"time": rel(e.time), "distance": _r(dist(e.time)), "kind": e.kind, "detail": e.detail,
                           "counted": e.time <= end} for e in interventions],
        "mux_stops": [{"time": rel(e.time), "distance": _r(dist(e.time)), "reason": e.detail} for e in mux_stops],
        "enable_source": enable_source,
        "terrain_event": None if not events else {
            "time": rel(events[0][0]), "bag_time": _r(events[0][0], 6), "kind": events[0][1].kind,
            "detail": events[0][1].detail, "distance": _r(dist(events[0][0])),
            "position": [_r(events[0][1].position[0]), _r(events[0][1].position[1])]},
        "notes": notes,
    }
    if rest is not None:
        pos = position_at(odom, rest.onset) if odom else None
        out["rest"] = {"onset": rel(rest.onset), "bag_time": _r(rest.onset, 6), "duration": _r(rest.duration),
                       "ended_by": rest.ended_by, "distance": _r(dist(rest.onset)),
                       "position": None if pos is None else [_r(pos[0]), _r(pos[1])]}
    return out


# --- Tables. ----------------------------------------------------------------------------------------------------------
def row_label(scenario, kind):
    return "%s (%s)" % (scenario, kind) if kind else scenario


def summarize(trials):
    """Success table and mean speeds from trial dicts (keys scenario, type, policy, status, and the
    evaluate_trial() keys): {"policies": [...], "rows": [{"scenario", "type", "label", "cells": {policy: {"successes",
    "trials", "text", "measured", "mean_speed"}}}]}. Rows and columns in order of first appearance; trials with
    status "error" are left out; "trials" counts judged trials, "measured" all that were measured."""
    policies, rows = [], collections.OrderedDict()
    for tr in trials:
        if tr.get("status") != "ok":
            continue
        if tr["policy"] not in policies:
            policies.append(tr["policy"])
        key = (tr["scenario"], tr["type"])
        rows.setdefault(key, collections.defaultdict(list))[tr["policy"]].append(tr)
    out_rows = []
    for (scenario, kind), by_policy in rows.items():
        cells = {}
        for p in policies:
            trs = by_policy.get(p, [])
            judged = [t for t in trs if t["outcome"] in ("success", "failure")]
            k = sum(1 for t in judged if t["outcome"] == "success")
            means = [t["mean_speed"] for t in trs if t["mean_speed"] is not None]
            cells[p] = {"successes": k, "trials": len(judged), "text": "%d/%d" % (k, len(judged)) if judged else "-",
                        "measured": len(trs), "mean_speed": _r(sum(means) / len(means)) if means else None}
        out_rows.append({"scenario": scenario, "type": kind, "label": row_label(scenario, kind), "cells": cells})
    return {"policies": policies, "rows": out_rows}


def _fmt_speed(v):
    return "-" if v is None else "%.3f" % v


def text_table(summary, what="text"):
    """Aligned plain-text table: rows = scenarios, columns = policies; what = "text" (k/n) or "mean_speed"."""
    if not summary["rows"]:
        return "(no trial measured)"
    head = ["Scenario"] + summary["policies"]
    body = [[r["label"]] + [r["cells"][p][what] if what == "text" else _fmt_speed(r["cells"][p][what])
                            for p in summary["policies"]] for r in summary["rows"]]
    widths = [max(len(row[i]) for row in [head] + body) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head] + body)


def md_escape(s):
    return str(s).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def markdown_table(head, body):
    lines = ["| " + " | ".join(md_escape(c) for c in head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(md_escape(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


def latex_rows(summary):
    """The success table as LaTeX tabular rows, like the paper's Table VI."""
    def esc(s):
        return re.sub(r"([&%$#_{}])", r"\\\1", str(s))
    lines = ["Scenario & " + " & ".join(esc(p) for p in summary["policies"]) + r" \\"]
    lines += [esc(r["label"]) + " & " + " & ".join(r["cells"][p]["text"] for p in summary["policies"]) + r" \\"
              for r in summary["rows"]]
    return "\n".join(lines)


def slug(name):
    """A file-name-safe form of a scenario name or bag stem."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._")
    return s or "unnamed"


# --- Bags (python3-rosbag). -------------------------------------------------------------------------------------------
TrialSignals = collections.namedtuple("TrialSignals", "cmd mux joy_enable odom notes events", defaults=(None,))

_TYPES = {"cmd_vel": ("geometry_msgs/Twist", "geometry_msgs/TwistStamped"), "mux": ("uni_nav/MuxState",),
          "joy": ("sensor_msgs/Joy",), "odom": ("nav_msgs/Odometry",), "event": ("uni_nav/ChairEvent",)}


def read_trial_bag(path, topics=None, enable_button=DEFAULT_ENABLE_BUTTON, progress=None):
    """TrialSignals of one bag; BagError naming the problem otherwise. Times are bag receive times.

    rosbag deserializes every message with a class generated from the definition stored in the bag, so this needs
    neither the uni_nav message module nor a matching version of it."""
    topics = dict(DEFAULT_TOPICS, **(topics or {}))
    try:
        import rosbag
    except ImportError as e:
        raise BagError("python3-rosbag is not importable (%s)" % e)
    if not os.path.exists(path):
        raise BagError("no such file")
    if os.path.isdir(path):
        raise BagError("is a directory, not a bag file")
    try:
        bag = rosbag.Bag(path, "r")
    except rosbag.ROSBagUnindexedException:
        raise BagError("the bag has no index: it was cut short (a truncated copy, or a recording that did not end "
                       "cleanly); `rosbag reindex` a copy of it to recover its complete messages")
    except rosbag.ROSBagFormatException as e:
        raise BagError("not a readable ROS bag: %s" % (e,))
    except rosbag.ROSBagException as e:
        raise BagError("cannot read it as a ROS bag (rosbag: %s)" % (e,))
    except OSError as e:
        raise BagError("cannot open: %s" % (e.strerror or e,))
    except Exception as e:  # rosbag raises struct.error and friends on garbage
        raise BagError("not a readable ROS bag: %s: %s" % (type(e).__name__, e))
    notes = []
    with bag:
        try:
            info = bag.get_type_and_topic_info().topics
        except Exception as e:
            raise BagError("cannot read the bag's index: %s: %s" % (type(e).__name__, e))
        # `rosbag record` keeps relative names as given ("cmd_vel" for /cmd_vel): accept either spelling.
        for key, topic in list(topics.items()):
            other = topic[1:] if topic.startswith("/") else "/" + topic
            if topic not in info and other in info:
                topics[key] = other
        if topics["cmd_vel"] not in info:
            present = ", ".join(sorted(info)) or "no topics at all"
            raise BagError("no %s topic (geometry_msgs/Twist) in the bag, which holds %s"
                           % (topics["cmd_vel"], present))
        wanted = {}
        for key, topic in topics.items():
            if topic in info:
                t = info[topic].msg_type
                if t not in _TYPES[key]:
                    raise BagError("topic %s has type %s, expected %s" % (topic, t, " or ".join(_TYPES[key])))
                wanted[topic] = key
        if not info[topics["cmd_vel"]].message_count:
            raise BagError("topic %s has no message" % topics["cmd_vel"])
        cmd, mux, joy, odom, events = [], [], [], [], []
        bad_button, count, topic, t = 0, 0, None, None
        total = sum(info[tp].message_count for tp in wanted)
        if progress:
            progress("reading %s: %d messages on %s" % (path, total, ", ".join(sorted(wanted))))
        try:
            for topic, msg, stamp in bag.read_messages(topics=sorted(wanted)):
                t = stamp.to_sec()
                key = wanted[topic]
                if key == "cmd_vel":
                    tw = msg.twist if hasattr(msg, "twist") else msg
                    cmd.append((t, (tw.linear.x, tw.angular.z)))
                elif key == "mux":
                    mux.append((t, MuxSample(msg.source, bool(msg.armed), bool(getattr(msg, "enable_held", False))
                                             if hasattr(msg, "enable_held") else None, getattr(msg, "reason", ""))))
                elif key == "joy":
                    if enable_button < len(msg.buttons):
                        joy.append((t, msg.buttons[enable_button] != 0))
                    else:
                        bad_button += 1
                        joy.append((t, False))
                elif key == "event":
                    if msg.kind:  # an empty kind: "no event (yet)"
                        events.append((t, TerrainHit(msg.kind, msg.detail, (msg.position.x, msg.position.y))))
                else:
                    p = msg.pose.pose.position
                    odom.append((t, (p.x, p.y)))
                count += 1
                if progress and count % 100000 == 0:
                    progress("%s: %d/%d messages" % (path, count, total))
        except Exception as e:
            where = "" if topic is None else " (last good message: %s at %.3f s)" % (topic, t)
            raise BagError("reading failed after %d messages%s: %s: %s" % (count, where, type(e).__name__, e))
    if bad_button:
        notes.append("%d %s messages have no button %d (the enable button): counted as released"
                     % (bad_button, topics["joy"], enable_button))
    for series in (cmd, mux, joy, odom, events):
        series.sort(key=lambda s: s[0])
    bad = [i for i, (_, v) in enumerate(cmd) if not all(math.isfinite(x) for x in v)]
    if bad:
        notes.append("%d non-finite %s commands left out" % (len(bad), topics["cmd_vel"]))
        bad = set(bad)
        cmd = [c for i, c in enumerate(cmd) if i not in bad]
    return TrialSignals(cmd, mux if topics["mux"] in info else None, joy if topics["joy"] in info else None,
                        odom if topics["odom"] in info and odom else None, notes, events)


# --- Output files. ----------------------------------------------------------------------------------------------------
def _atomic(path, write):
    """Calls write(tmp) for path.partial, then renames it to path: never a half-written file under the final name."""
    tmp = path + ".partial"
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_atomic(path, data):
    """Write bytes or str to path atomically (see _atomic)."""
    def write(tmp):
        with open(tmp, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
    _atomic(path, write)


def _savefig_atomic(fig, path):
    _atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight"))


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _held_intervals(enable, t_end):
    """[(t_from, t_to)] where the enable signal [(t, bool)] is True."""
    out, since = [], None
    for t, held in enable:
        if held and since is None:
            since = t
        elif not held and since is not None:
            out.append((since, t))
            since = None
    if since is not None:
        out.append((since, t_end))
    return out


def plot_trial(trial, signals, path):
    """Commanded speed (and distance) over time of one trial, events marked; written to path (PNG)."""
    plt = _pyplot()
    r, t0 = trial, trial["start"]["time"]
    cmd = signals.cmd
    ts = [t - t0 for t, _ in cmd]
    lin = [lin_ang(v)[0] for _, v in cmd]
    fig, (ax, axd) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    try:
        if signals.mux and all(m.enable_held is not None for _, m in signals.mux):
            enable = [(t, bool(m.enable_held)) for t, m in signals.mux]
        else:
            enable = signals.joy_enable
        if enable:
            for i, (a, b) in enumerate(_held_intervals(enable, cmd[-1][0])):
                ax.axvspan(a - t0, b - t0, color="tab:green", alpha=0.12, lw=0,
                           label="enable button held" if i == 0 else None)
        ax.step(ts, lin, where="post", color="tab:blue", lw=1.2, label="commanded linear speed")
        ax.axvline(0.0, color="k", ls=":", lw=1, label="trial start")
        if r["rest"]:
            ax.axvline(r["rest"]["onset"], color="tab:green", lw=1.5,
                       label="rest onset (%.2f s, %.2f m)" % (r["rest"]["onset"], r["rest"]["distance"]))
        if r["completion"]:
            ax.axvline(r["completion"]["time"], color="tab:purple", lw=1.5,
                       label="completion (%.2f s)" % r["completion"]["time"])
        for i, iv in enumerate(r["interventions"]):
            ax.axvline(iv["time"], color="tab:red", ls="--", lw=1.5,
                       label="intervention (%s)" % iv["kind"] if i == 0 else None)
        if r.get("terrain_event"):
            ax.axvline(r["terrain_event"]["time"], color="black", lw=2,
                       label="terrain event: %s (%.2f s)" % (r["terrain_event"]["kind"], r["terrain_event"]["time"]))
        ax.set_ylabel("linear.x (m/s)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
        outcome = (r["outcome"] or "not judged").upper()
        ax.set_title("%s: %s, %s: %s" % (os.path.basename(trial["bag"]), row_label(trial["scenario"],
                                                                                    trial["type"]),
                                         trial["policy"], outcome), fontsize=9)
        path_s = odom_path(signals.odom) if signals.odom else commanded_path(cmd)
        s0 = interpolate(path_s, t0)
        axd.plot([t - t0 for t, _ in path_s], [s - s0 for _, s in path_s], color="tab:gray", lw=1.2,
                 label="distance from the start (%s)" % r["distance_source"])
        fd, tl = trial["parameters"].get("feature_distance"), trial["parameters"].get("traverse_length")
        if fd:
            axd.axhline(fd, color="tab:orange", ls="--", lw=1, label="feature (%.2f m)" % fd)
        if tl:
            axd.axhline(tl, color="tab:purple", ls="--", lw=1, label="traverse length (%.2f m)" % tl)
        axd.set_xlabel("time from trial start (s)")
        axd.set_ylabel("distance (m)")
        axd.grid(alpha=0.3)
        axd.legend(loc="upper left", fontsize=7)
        fig.tight_layout()
        _savefig_atomic(fig, path)
    finally:
        plt.close(fig)


def plot_scenario(scenario, trials_and_signals, path):
    """Commanded speed over time of every trial of one scenario, overlaid (colour = policy); written to path (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    try:
        colours = {}
        palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for trial, sig in trials_and_signals:
            colour = colours.setdefault(trial["policy"], palette[len(colours) % len(palette)])
            t0 = trial["start"]["time"]
            # From just before the start to a little after the trial end (or the rest that followed a completion).
            until = max(trial["end"]["time"], trial["rest"]["onset"] if trial["rest"] else -1e9) + 2.0
            pts = [(t - t0, lin_ang(v)[0]) for t, v in sig.cmd if -1.0 <= t - t0 <= until]
            if not pts:
                continue
            ax.step([p[0] for p in pts], [p[1] for p in pts], where="post", color=colour, lw=1, alpha=0.85,
                    label="%s: %s (%s)" % (trial["policy"], os.path.splitext(os.path.basename(trial["bag"]))[0],
                                           trial["outcome"] or "not judged"))
            if trial["rest"]:
                ax.plot([trial["rest"]["onset"]], [0.0], "o", color=colour, ms=5)
            if trial["completion"]:
                ax.plot([trial["completion"]["time"]], [interpolate(pts, trial["completion"]["time"])], "|",
                        color=colour, ms=12, mew=2)
            for iv in trial["interventions"]:
                if iv["counted"]:
                    ax.plot([iv["time"]], [0.0], "x", color="tab:red", ms=7, mew=2)
        kinds = sorted({t["type"] for t, _ in trials_and_signals if t["type"]})
        ax.set_title("%s%s: commanded speed (o rest onset, | completion, x intervention)"
                     % (scenario, " (%s)" % "/".join(kinds) if kinds else ""), fontsize=9)
        ax.set_xlabel("time from trial start (s)")
        ax.set_ylabel("linear.x (m/s)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7, frameon=False)
        _savefig_atomic(fig, path)
    finally:
        plt.close(fig)
