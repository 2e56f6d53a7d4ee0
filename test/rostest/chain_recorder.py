"""Shared helpers of the safety-chain rostests: record the chain's topics with wall and ROS receive times, query
them by bag-relative time, and store measured latencies."""
import json
import math
import os
import statistics
import threading
import time

import rospy
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Joy

try:
    from uni_nav.msg import ControllerState, MuxState
except ImportError:  # say why: which paths were searched
    import sys as _sys
    _sys.stderr.write("chain_recorder: cannot import uni_nav.msg; PYTHONPATH=%s sys.path=%s\n" % (
        os.environ.get("PYTHONPATH"), _sys.path))
    raise

T0 = 1700000000.0  # start of every scenario bag (scripts/make_scenario_bags.py)
CYCLE = 0.05       # deadman_mux / waypoint_controller default rate: 20 Hz
ENABLE_BUTTON = 5


class Sample:
    __slots__ = ("wall", "rel", "msg")

    def __init__(self, wall, rel, msg):
        self.wall, self.rel, self.msg = wall, rel, msg


class ChainRecorder:
    """Records joy, cmd_vel, deadman_mux/state, waypoint_controller/state and waypoints."""

    def __init__(self, t0=T0):
        self.t0 = t0
        self.lock = threading.Lock()
        self.joy, self.cmd, self.mux, self.ctl, self.wp = [], [], [], [], []
        self.subs = [
            rospy.Subscriber("joy", Joy, self._cb, self.joy, queue_size=100, tcp_nodelay=True),
            rospy.Subscriber("cmd_vel", Twist, self._cb, self.cmd, queue_size=100, tcp_nodelay=True),
            rospy.Subscriber("deadman_mux/state", MuxState, self._cb, self.mux, queue_size=100),
            rospy.Subscriber("waypoint_controller/state", ControllerState, self._cb, self.ctl, queue_size=100),
        ]
        try:
            from uni_nav.msg import Waypoints
            self.subs.append(rospy.Subscriber("waypoints", Waypoints, self._cb, self.wp, queue_size=100))
        except ImportError:
            pass

    def _cb(self, msg, store):
        wall = time.monotonic()
        rel = rospy.get_time() - self.t0
        with self.lock:
            store.append(Sample(wall, rel, msg))

    def now_rel(self):
        return rospy.get_time() - self.t0

    def wait_until_rel(self, rel, wall_timeout):
        """Waits until ROS time reaches t0 + rel (sim time from the bag), or wall_timeout seconds."""
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            if self.now_rel() >= rel:
                return True
            time.sleep(0.02)
        return False

    def wait_for(self, predicate, wall_timeout, poll=0.005):
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            if predicate():
                return True
            time.sleep(poll)
        return False

    # --- queries on cmd_vel ---------------------------------------------------------------------------------------
    def cmds(self, a, b):
        with self.lock:
            return [s for s in self.cmd if a <= s.rel <= b]

    @staticmethod
    def is_zero(tw):
        return tw.linear.x == 0.0 and tw.angular.z == 0.0 and tw.linear.y == 0.0 and tw.linear.z == 0.0 \
            and tw.angular.x == 0.0 and tw.angular.y == 0.0

    def enable_transitions(self):
        """(press_samples, release_samples) in the Joy stream as received."""
        presses, releases, prev = [], [], None
        with self.lock:
            joys = list(self.joy)
        for s in joys:
            held = len(s.msg.buttons) > ENABLE_BUTTON and s.msg.buttons[ENABLE_BUTTON] != 0
            if prev is not None and held != prev:
                (presses if held else releases).append(s)
            prev = held
        return presses, releases

    def first_zero_after(self, wall):
        """(sample, cycles) of the first zero cmd_vel received after a wall time; cycles counts the cmd_vel messages
        received after it up to and including that one."""
        with self.lock:
            after = [s for s in self.cmd if s.wall > wall]
        for i, s in enumerate(after):
            if self.is_zero(s.msg):
                return s, i + 1
        return None, None

    def max_gap(self, a, b):
        c = self.cmds(a, b)
        return max((y.wall - x.wall for x, y in zip(c, c[1:])), default=float("inf"))


def wait_for(pred, timeout, step=0.02):
    """Polls pred() until it returns something true or timeout (s) passes; returns its last value."""
    deadline = time.time() + timeout
    while time.time() < deadline and not rospy.is_shutdown():
        v = pred()
        if v:
            return v
        time.sleep(step)
    return pred()


def record_measurement(kind, **values):
    """Appends one measurement to $UNI_NAV_MEASUREMENTS (JSON lines) if set, and logs it."""
    values["kind"] = kind
    rospy.loginfo("measurement: %s", json.dumps(values))
    path = os.environ.get("UNI_NAV_MEASUREMENTS")
    if path:
        with open(path, "a") as f:
            f.write(json.dumps(values) + "\n")


def summarize(values):
    return "median %.1f, max %.1f (n=%d)" % (statistics.median(values), max(values), len(values)) if values else "-"


def finite(x):
    return x is not None and not math.isnan(x) and not math.isinf(x)
