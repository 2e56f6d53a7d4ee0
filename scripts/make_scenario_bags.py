#!/usr/bin/env python3
"""Write the recorded scenarios of the motion-safety chain as ROS bags (rosbag API), deterministically.

Each bag holds what the chain's inputs look like on the wheelchair laptop:
  /joy        sensor_msgs/Joy       joystick_node at 20 Hz autorepeat plus one message per button event,
                                    8 axes / 11 buttons (Xbox layout), enable = button 5, header stamp = arrival
  /waypoints  uni_nav/Waypoints     a policy at 4 Hz: 5 poses in base_link, track_index 2, stamp = camera capture
                                    time (80-120 ms before arrival), model "vint", distance head decreasing
Timelines are scripted per scenario (press, drive, release, joystick unplugged, policy node dies, stale waypoints,
waypoint behind, waiting at a crossing) and documented in test/data/README.md.

Usage: make_scenario_bags.py [--out DIR] [--only NAME ...] [--list]
Needs the package's generated messages on PYTHONPATH (source build/devel/setup.bash, or run scripts/env.sh first).
"""
import argparse
import math
import os
import random
import sys

import rosbag
import rospy
from geometry_msgs.msg import Pose
from sensor_msgs.msg import Joy

try:
    from uni_nav.msg import Waypoints
except ImportError:  # pragma: no cover - explained to the user
    sys.exit("make_scenario_bags.py: uni_nav messages not found; source build/devel/setup.bash first")

T0 = 1700000000.0  # bag start (s since epoch); fixed so that the bags are byte-for-byte reproducible
ENABLE_BUTTON = 5
N_AXES, N_BUTTONS = 8, 11
STEP = 0.25  # s between predicted waypoints (4 Hz)


class Timeline:
    """Piecewise description of one scenario: button intervals, Joy gaps, and the policy's prediction over time."""

    def __init__(self, duration, presses, joy_gaps=(), policy_end=None, motion=None, stamp_lag=None):
        self.duration = duration
        self.presses = presses            # [(t_press, t_release)], t_release None = held to the end
        self.joy_gaps = joy_gaps          # [(t_from, t_to)] no Joy at all (joystick unplugged / out of range)
        self.policy_end = policy_end      # waypoints stop at this time (policy node dies); None = never
        self.motion = motion or (lambda t: (0.28, 0.0))  # t -> (speed m/s, yaw rate rad/s) or ('behind', x, y)
        self.stamp_lag = stamp_lag or (lambda t: 0.0)    # t -> extra capture-to-arrival lag (stalled pipeline)

    def enable(self, t):
        return any(p <= t and (r is None or t < r) for p, r in self.presses)

    def joy_alive(self, t):
        return not any(a <= t < b for a, b in self.joy_gaps)


SCENARIOS = {
    # Press, drive (0.28 m/s, gentle curves), release; three times, with different hold lengths.
    "press_drive_release": Timeline(
        20.0, [(2.0, 9.0), (11.0, 15.0), (16.5, 18.0)],
        motion=lambda t: (0.28, 0.15 * math.sin(t / 3.0))),
    # The joystick is unplugged while the enable button is held; it comes back still held (a wireless dongle back in
    # range), is released and pressed again.
    "joystick_unplugged": Timeline(
        16.0, [(2.0, 12.0), (13.0, None)], joy_gaps=[(7.0, 10.0)]),
    # The policy node dies: waypoints stop while the operator keeps holding the button.
    "policy_dies": Timeline(14.0, [(2.0, None)], policy_end=7.0),
    # The policy keeps publishing but its input stalls: stamps lag 1.5 s behind arrival for 4 s, then recover.
    "stale_waypoints": Timeline(
        14.0, [(2.0, None)], stamp_lag=lambda t: 1.5 if 6.0 <= t < 10.0 else 0.0),
    # The policy asks to go to a waypoint behind-left (a U-turn), then forward again.
    "waypoint_behind": Timeline(
        12.0, [(2.0, None)], motion=lambda t: ("behind", -0.5, 0.15) if 5.0 <= t < 9.0 else (0.28, 0.0)),
    # Waiting at a crossing: the policy predicts standing still for 6 s while the button stays held.
    "crossing_wait": Timeline(
        14.0, [(2.0, None)], motion=lambda t: (0.01, 0.0) if 5.0 <= t < 11.0 else (0.28, 0.0)),
}


def demo_motion(t):
    if 13.0 <= t < 19.0:
        return (0.0, 0.0)  # waiting at a crossing
    if 22.0 <= t < 25.0:
        return ("behind", -0.4, 0.2)
    if 8.0 <= t < 13.0:
        return (0.25, 0.25)  # curve to the left
    return (0.30, 0.0)


# The main job's embedded default: one walk through every case.
SCENARIOS["demo"] = Timeline(
    48.0, [(2.0, 28.0), (30.0, 36.0), (39.0, None)], joy_gaps=[(34.0, 36.5)], policy_end=44.0, motion=demo_motion)


def predicted_poses(motion, rng):
    """Five future poses (base_link) for a motion (speed, yaw rate), or a waypoint behind."""
    poses = []
    if motion[0] == "behind":
        _, x, y = motion
        for k in range(1, 6):
            p = Pose()
            p.position.x = x * k / 3.0
            p.position.y = y * k / 3.0
            yaw = math.atan2(y, x)
            p.orientation.z, p.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            poses.append(p)
        return poses
    v, w = motion
    x = y = yaw = 0.0
    for _ in range(5):
        # Integrate the unicycle over one 0.25 s step, plus the model's jitter (~1 cm).
        for _ in range(10):
            x += v * STEP / 10 * math.cos(yaw)
            y += v * STEP / 10 * math.sin(yaw)
            yaw += w * STEP / 10
        p = Pose()
        p.position.x = x + rng.gauss(0.0, 0.004)
        p.position.y = y + rng.gauss(0.0, 0.004)
        p.orientation.z, p.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        poses.append(p)
    return poses


def joy_msg(t, enable, seq):
    m = Joy()
    m.header.seq = seq
    m.header.stamp = rospy.Time.from_sec(T0 + t)
    m.header.frame_id = "joy"
    m.axes = [0.0] * N_AXES
    m.axes[2] = m.axes[5] = 1.0  # triggers at rest read +1 on Xbox pads
    m.buttons = [0] * N_BUTTONS
    m.buttons[ENABLE_BUTTON] = 1 if enable else 0
    return m


def write(name, tl, out_dir):
    rng = random.Random(name)  # deterministic per scenario
    events = []  # (t, topic, msg)
    # Joy: 20 Hz autorepeat with 1-3 ms jitter, plus a message at every button change (joystick_node publishes on
    # every event batch).
    changes = sorted({p for p, _ in tl.presses} | {r for _, r in tl.presses if r is not None})
    t, seq = 0.0, 0
    joy_times = []
    while t < tl.duration:
        joy_times.append(t + rng.uniform(0.001, 0.003))
        t += 0.05
    joy_times += [c + 0.0005 for c in changes]
    for jt in sorted(joy_times):
        if jt >= tl.duration or not tl.joy_alive(jt):
            continue
        events.append((jt, "/joy", joy_msg(jt, tl.enable(jt), seq)))
        seq += 1
    # Waypoints: 4 Hz, arrival = capture + inference latency.
    t, seq = 0.1, 0
    distance = 40.0
    while t < tl.duration and (tl.policy_end is None or t < tl.policy_end):
        latency = rng.uniform(0.08, 0.12)
        arrival = t + latency
        m = Waypoints()
        m.header.seq = seq
        m.header.stamp = rospy.Time.from_sec(T0 + t - tl.stamp_lag(t))
        m.header.frame_id = "base_link"
        m.poses = predicted_poses(tl.motion(t), rng)
        m.track_index = 2
        m.distance = distance
        m.model = "vint"
        m.reached_goal = False
        distance = max(0.0, distance - 0.25)
        events.append((arrival, "/waypoints", m))
        seq += 1
        t += 0.25
    events.sort(key=lambda e: e[0])
    path = os.path.join(out_dir, name + ".bag")
    tmp = path + ".tmp"
    with rosbag.Bag(tmp, "w") as bag:
        for et, topic, msg in events:
            bag.write(topic, msg, rospy.Time.from_sec(T0 + et))
    os.replace(tmp, path)  # never leave a half-written bag under the final name
    return path, len(events)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "test", "data"),
                    help="output folder (default: test/data of the package)")
    ap.add_argument("--only", nargs="*", help="scenario names to write (default: all)")
    ap.add_argument("--list", action="store_true", help="list the scenarios and exit")
    args = ap.parse_args()
    if args.list:
        for n, tl in SCENARIOS.items():
            print("%-22s %5.1f s  presses %s  joy gaps %s  policy end %s" % (n, tl.duration, tl.presses,
                                                                         list(tl.joy_gaps), tl.policy_end))
        return 0
    names = args.only or list(SCENARIOS)
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        ap.error("unknown scenario(s): %s (see --list)" % ", ".join(unknown))
    os.makedirs(args.out, exist_ok=True)
    for n in names:
        path, count = write(n, SCENARIOS[n], args.out)
        print("wrote %s (%d messages, %.1f s)" % (os.path.normpath(path), count, SCENARIOS[n].duration))
    return 0


if __name__ == "__main__":
    sys.exit(main())
