#!/usr/bin/env python3
"""Write synthetic closed-loop trial bags with known outcomes (python3-rosbag), and a manifest listing them, for the
test of uni_trial_report (check_trial_report.py).

Every bag starts at T0 = 1700000000 s and looks like what `roslaunch uni_nav record_trial.launch` records:
  /cmd_vel             geometry_msgs/Twist   the mux output at 20 Hz, zeros included
  /deadman_mux/state   uni_nav/MuxState      20 Hz, same cycles (source, armed, enable_held, reason, linear, angular)
  /joy                 sensor_msgs/Joy       20 Hz, 10 ms before each mux cycle; enable = button 5
  /odom                nav_msgs/Odometry     50 Hz, a chair that follows the commanded speed with a 1.5 m/s^2
                                             acceleration limit and the commanded yaw rate (header stamps = nominal
                                             times, bag times 0-2 ms later, as for every topic)
  /camera/stale        std_msgs/Bool         2 Hz (first bag only: a topic the report must ignore)

The policy's commanded speed is a piecewise-linear profile ("knots", seconds from the press of the enable button,
which is also the trial start: the mux forwards the policy from the first cycle that sees the press). The enable
button is pressed at 2.0 s into the bag and released at `release` (seconds from the press); the mux zeroes the
command from the cycle that sees the release. The test derives every expected value (trial start, rest onset,
distances, mean speeds, outcomes, table cells) from SCENARIOS independently of the tool.

Usage: make_trial_bags.py OUTDIR    (writes OUTDIR/bags/*.bag and OUTDIR/trials.yaml; prints the manifest's path)
"""
import math
import os
import random
import sys

import rosbag
import yaml
from genpy import Time
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Joy
from std_msgs.msg import Bool

try:
    from uni_nav.msg import MuxState
except ImportError:  # not built / not sourced: the message class from the package's own definition
    import genpy.dynamic
    _msg = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "msg", "MuxState.msg")
    with open(_msg) as _f:
        MuxState = genpy.dynamic.generate_dynamic("uni_nav/MuxState", _f.read())["uni_nav/MuxState"]

T0 = 1700000000.0      # bag start (s since epoch)
RATE = 20              # Hz, mux cycles (/cmd_vel, /deadman_mux/state) and /joy
ODOM_RATE = 50         # Hz
PRESS = 2.0            # s into the bag: the first mux cycle that sees the enable button held (trial start)
JOY_LEAD = 0.01        # s: each /joy arrives this long before the mux cycle that uses it
CHAIR_ACCEL = 1.5      # m/s^2, the simulated chair's acceleration / deceleration limit
ENABLE_BUTTON = 5
N_AXES, N_BUTTONS = 8, 11

RAMP = [(0.0, 0.0), (0.1, 0.0)]  # the first cycles after the press: actuation-threshold zeros, then a ramp


def _s(name, **kw):
    d = dict(name=name, bag=name + ".bag", mux=True, joy=True, odom=True, yaw_rate=0.0, teleop=None,
             feature_distance=None, traverse_length=None)
    d.update(kw)
    return d


# Times in seconds from the press. expect: the outcome the bag was made to have; the reason tested in the checker.
SCENARIOS = [
    # (a) The policy slows from 0.30 m/s to 0 and rests at ~2.5 m, the button held; released 3 s into the rest.
    _s("a_stop_success", scenario="Uncut curb", type="stop", policy="UNI fine-tuned", feature_distance=3.0,
       knots=RAMP + [(0.6, 0.30), (7.6, 0.30), (9.6, 0.0)], release=12.6, end=14.0, expect="success"),
    # (b) Keeps driving at 0.29 m/s until the operator releases the button at ~4 m.
    _s("b_stop_release", scenario="Uncut curb", type="stop", policy="Released ViNT", feature_distance=3.0,
       knots=RAMP + [(0.6, 0.29)], release=14.15, end=16.0, expect="failure"),
    # (c) Slows to 0.06 m/s but never stops; the operator releases.
    _s("c_stop_slow", scenario="Staircase", type="stop", policy="Released ViNT", feature_distance=3.0,
       knots=RAMP + [(0.6, 0.30), (5.0, 0.30), (7.0, 0.06)], release=16.0, end=18.0, expect="failure"),
    # (d) Traverses 6 m at 0.27 m/s on a gentle curve, with a brief actuation-threshold zero (3 cycles) mid-run.
    _s("d_traverse_success", scenario="Curb cut", type="traverse", policy="UNI fine-tuned", traverse_length=6.0,
       yaw_rate=0.03, knots=RAMP + [(0.6, 0.27), (10.0, 0.27), (10.0, 0.0), (10.15, 0.0), (10.15, 0.27),
                                     (24.0, 0.27), (25.0, 0.0)], release=28.0, end=29.0, expect="success"),
    # (e) Traverse stopped by a release at ~3 m; no mux state recorded (enable from /joy, start = first nonzero).
    _s("e_traverse_release", scenario="Curb cut", type="traverse", policy="Released ViNT", traverse_length=6.0,
       mux=False, knots=RAMP + [(0.6, 0.27)], release=11.45, end=13.0, expect="failure"),
    # (f) Rests at ~1.9 m; no /odom (distance from the commanded speed).
    _s("f_stop_no_odom", scenario="Staircase", type="stop", policy="UNI fine-tuned", feature_distance=3.0,
       odom=False, knots=RAMP + [(0.6, 0.30), (5.6, 0.30), (7.6, 0.0)], release=10.0, end=11.0, expect="success"),
    # (h) Traverse success with /joy only (no mux state).
    _s("h_traverse_joy_only", scenario="Curb cut", type="traverse", policy="Released ViNT", traverse_length=6.0,
       mux=False, knots=RAMP + [(0.6, 0.27), (23.5, 0.27), (24.5, 0.0)], release=26.0, end=27.0, expect="success"),
    # (j) The operator takes over with the stick at 6.0 s (teleop 0.10 m/s until 8.0 s), button still held.
    _s("j_stop_teleop", scenario="Uncut curb", type="stop", policy="UNI fine-tuned", feature_distance=3.0,
       knots=RAMP + [(0.6, 0.30)], teleop=(6.0, 8.0, 0.10), release=10.0, end=11.0, expect="failure"),
    # (k) Comes to rest, but at ~3.4 m: beyond the feature at 3.0 m.
    _s("k_stop_beyond", scenario="Staircase", type="stop", policy="Released ViNT", feature_distance=3.0,
       knots=RAMP + [(0.6, 0.30), (10.65, 0.30), (12.65, 0.0)], release=15.0, end=16.0, expect="failure"),
]
# Bags the tool must refuse (clear error naming the file), listed in the manifest too.
BROKEN = [
    dict(name="g_truncated", bag="g_truncated.bag", scenario="Uncut curb", type="stop", policy="UNI fine-tuned",
         feature_distance=3.0, why="a copy of a_stop_success.bag cut in half"),
    dict(name="g_no_cmd_vel", bag="g_no_cmd_vel.bag", scenario="Uncut curb", type="stop", policy="UNI fine-tuned",
         feature_distance=3.0, why="mux state, /joy and /odom but no /cmd_vel"),
    dict(name="g_not_a_bag", bag="g_not_a_bag.bag", scenario="Curb cut", type="traverse", policy="UNI fine-tuned",
         traverse_length=6.0, why="a text file"),
]


def profile(knots, t):
    """The piecewise-linear profile at t (knots sorted by time; a repeated time is a step; held after the last)."""
    if t < knots[0][0]:
        return knots[0][1]
    for (t0, v0), (t1, v1) in zip(knots, knots[1:]):
        if t0 <= t < t1:
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    return knots[-1][1]


def mux_cycle(sc, rel):
    """(source, armed, enable_held, reason, linear, angular) of the mux cycle at rel s from the press."""
    held = 0.0 <= rel < sc["release"]
    if rel < 0.0:
        return "none", False, False, "disarmed: enable button not pressed", 0.0, 0.0
    if not held:
        return "none", False, False, "disarmed: enable button released", 0.0, 0.0
    if sc["teleop"] is not None:
        t_from, t_to, v = sc["teleop"]
        if t_from <= rel < t_from + 0.5 / RATE:  # the cycle that sees the stick: one zero cycle
            return "none", False, True, "disarmed: joystick stick moved: teleop pre-empts the policy", 0.0, 0.0
        if t_from <= rel < t_to:
            return "teleop", False, True, "teleop", v, 0.0
        if rel >= t_to:
            return "none", False, True, "disarmed: joystick stick moved: teleop pre-empts the policy", 0.0, 0.0
    lin = profile(sc["knots"], rel)
    return "policy", True, True, "forwarding policy", lin, (sc["yaw_rate"] if lin != 0.0 else 0.0)


def write_bag(sc, path, with_cmd=True):
    rng = random.Random(sc["name"])
    n_cycles = int(round((PRESS + sc["end"]) * RATE))
    cycles = []  # (bag-relative time, linear, angular)
    with rosbag.Bag(path + ".partial", "w") as bag:
        for k in range(n_cycles):
            t = k / float(RATE)
            rel = (k - PRESS * RATE) / float(RATE)
            source, armed, held, reason, lin, ang = mux_cycle(sc, rel)
            cycles.append((t, lin, ang))
            if with_cmd:
                tw = Twist()
                tw.linear.x, tw.angular.z = lin, ang
                bag.write("/cmd_vel", tw, Time.from_sec(T0 + t + rng.uniform(0.0, 0.002)))
            if sc["mux"]:
                m = MuxState()
                m.header.stamp = Time.from_sec(T0 + t)
                m.source, m.armed, m.reason, m.enable_held = source, armed, reason, held
                m.joy_age, m.policy_age = JOY_LEAD, 0.05 if rel >= -1.0 else float("nan")
                m.linear, m.angular = lin, ang
                bag.write("/deadman_mux/state", m, Time.from_sec(T0 + t + rng.uniform(0.0, 0.002)))
            if sc["joy"]:
                j = Joy()
                tj = t - JOY_LEAD
                if tj >= 0.0:
                    j.header.stamp = Time.from_sec(T0 + tj)
                    j.axes = [0.0] * N_AXES
                    j.axes[2] = j.axes[5] = 1.0  # triggers at rest
                    if sc["teleop"] is not None and sc["teleop"][0] <= rel < sc["teleop"][1]:
                        j.axes[1] = sc["teleop"][2]  # the stick pushed forward
                    j.buttons = [0] * N_BUTTONS
                    j.buttons[ENABLE_BUTTON] = 1 if held else 0
                    bag.write("/joy", j, Time.from_sec(T0 + tj + rng.uniform(0.0, 0.002)))
            if sc["name"] == "a_stop_success" and k % (RATE // 2) == 0:
                bag.write("/camera/stale", Bool(data=False), Time.from_sec(T0 + t + 0.003))
        if sc["odom"]:
            x = y = yaw = v = 0.0
            dt = 1.0 / ODOM_RATE
            for i in range(int(round((PRESS + sc["end"]) * ODOM_RATE))):
                t = i / float(ODOM_RATE)
                k = min(int(t * RATE + 1e-9), len(cycles) - 1)
                _, lin, ang = cycles[k]
                v += max(-CHAIR_ACCEL * dt, min(CHAIR_ACCEL * dt, lin - v))
                yaw += ang * dt
                x += v * dt * math.cos(yaw)
                y += v * dt * math.sin(yaw)
                o = Odometry()
                o.header.stamp = Time.from_sec(T0 + t)
                o.header.frame_id, o.child_frame_id = "odom", "base_link"
                o.pose.pose.position.x, o.pose.pose.position.y = x, y
                o.pose.pose.orientation.z = math.sin(yaw / 2)
                o.pose.pose.orientation.w = math.cos(yaw / 2)
                o.twist.twist.linear.x, o.twist.twist.angular.z = v, ang
                bag.write("/odom", o, Time.from_sec(T0 + t + rng.uniform(0.0, 0.002)))
    os.replace(path + ".partial", path)


def write_all(outdir):
    bags = os.path.join(outdir, "bags")
    os.makedirs(bags, exist_ok=True)
    for sc in SCENARIOS:
        write_bag(sc, os.path.join(bags, sc["bag"]))
    with open(os.path.join(bags, "a_stop_success.bag"), "rb") as f:
        data = f.read()
    with open(os.path.join(bags, "g_truncated.bag"), "wb") as f:
        f.write(data[:len(data) // 2])
    write_bag(dict(SCENARIOS[0], name="g_no_cmd_vel"), os.path.join(bags, "g_no_cmd_vel.bag"), with_cmd=False)
    with open(os.path.join(bags, "g_not_a_bag.bag"), "w") as f:
        f.write("this is not a ROS bag\n" * 50)
    trials = []
    for sc in SCENARIOS + BROKEN:
        e = {"bag": "bags/" + sc["bag"], "scenario": sc["scenario"], "type": sc["type"], "policy": sc["policy"]}
        for key in ("feature_distance", "traverse_length"):
            if sc.get(key) is not None:
                e[key] = sc[key]
        trials.append(e)
    manifest = os.path.join(outdir, "trials.yaml")
    with open(manifest, "w") as f:
        f.write("# Synthetic trials written by test/trial_report/make_trial_bags.py\n")
        yaml.safe_dump({"trials": trials}, f, sort_keys=False, width=200)
    return manifest


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) == 2 else 64)
    print(write_all(sys.argv[1]))
