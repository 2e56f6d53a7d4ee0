#!/usr/bin/env python3
"""sim_trial_supervisor.py: ends a simulated trial (sim_trial.launch makes it `required`, so its exit ends the
launch and rosbag closes the trial bag) once its outcome is decided or its time is up.

It judges the trial live with the same functions uni_trial_report uses on the bag (scripts/trial_report.py:
evaluate_trial on what it received of cmd_vel, deadman_mux/state, odom and sim_chair/event): the trial is decided
at a rest (stop trials), a completion (traverse trials), an operator intervention or a terrain event; then it waits
~settle s (the recording shows the chair standing) and exits. It also ends ~time_limit s after the trial start (the
mux first forwarding the policy), or ~start_timeout s after its own start without a trial start. The verdict that
counts is uni_trial_report's on the bag; this node prints its own view on the way out ("[trial] ..."). Unknown private
parameters make it refuse to start (exit 1).
"""
import os
import sys
import threading

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trial_report as tr  # noqa: E402  (the scripts folder)
from uni_nav_params import read_params, refuse_on_problems  # noqa: E402

try:
    from uni_nav.msg import ChairEvent, MuxState
except ImportError as e:
    sys.stderr.write("sim_trial_supervisor: cannot import uni_nav.msg (%s); source scripts/env.sh\n" % e)
    raise

DEFAULTS = {"type": "", "time_limit": 60.0, "feature_distance": 0.0, "traverse_length": 0.0, "rest_time": 1.0,
            "settle": 1.5, "start_timeout": 90.0, "check_period": 0.5}
DECIDED = ("rest", "completion", "intervention", "terrain event")


class Supervisor:
    def __init__(self, p):
        self.p = p
        self.lock = threading.Lock()
        self.cmd, self.mux, self.odom, self.events = [], [], [], []
        self.t_launch = rospy.get_time()
        self.decided_at, self.decision = None, None
        self.done = threading.Event()
        rospy.Subscriber("cmd_vel", Twist, self.on_cmd, queue_size=100)
        rospy.Subscriber("deadman_mux/state", MuxState, self.on_mux, queue_size=100)
        rospy.Subscriber("odom", Odometry, self.on_odom, queue_size=200)
        rospy.Subscriber("sim_chair/event", ChairEvent, self.on_event, queue_size=10)
        rospy.Timer(rospy.Duration(p["check_period"]), self.check)

    def on_cmd(self, m):
        with self.lock:
            self.cmd.append((rospy.get_time(), (m.linear.x, m.angular.z)))

    def on_mux(self, m):
        with self.lock:
            self.mux.append((rospy.get_time(), tr.MuxSample(m.source, bool(m.armed), bool(m.enable_held), m.reason)))

    def on_odom(self, m):
        with self.lock:
            self.odom.append((rospy.get_time(), (m.pose.pose.position.x, m.pose.pose.position.y)))

    def on_event(self, m):
        if m.kind:
            with self.lock:
                self.events.append((rospy.get_time(), tr.TerrainHit(m.kind, m.detail, (m.position.x, m.position.y))))

    def finish(self, why):
        if not self.done.is_set():
            print("[trial] %s" % why, flush=True)
            self.done.set()

    def check(self, _event):
        if self.done.is_set():
            return
        now = rospy.get_time()
        if self.decided_at is not None:
            if now - self.decided_at >= self.p["settle"]:
                self.finish(self.decision)
            return
        with self.lock:
            cmd, mux, odom, events = list(self.cmd), list(self.mux), list(self.odom), list(self.events)
        start = tr.find_trial_start(cmd, mux) if cmd else None
        if start is None:
            if now - self.t_launch > self.p["start_timeout"]:
                self.finish("no trial start within %.0f s (the mux never forwarded the policy)"
                            % self.p["start_timeout"])
            return
        kind = self.p["type"] or None
        try:
            r = tr.evaluate_trial(cmd, mux, None, odom or None, kind, self.p["rest_time"],
                                  self.p["feature_distance"] or None, self.p["traverse_length"] or None,
                                  events=events)
        except tr.TrialError:
            r = None
        if r is not None and r["end"]["why"] in DECIDED:
            self.decided_at = now
            self.decision = "decided at %.1f s after the start (%s): %s" % (r["end"]["time"], r["end"]["why"],
                                                                           r["reason"])
        elif now - start[0] >= self.p["time_limit"]:
            self.decided_at = now - self.p["settle"]
            self.decision = "time limit of %.0f s reached: %s" % (self.p["time_limit"],
                                                                  r["reason"] if r else "no command yet")


def main():
    rospy.init_node("sim_trial_supervisor")
    p, problems = read_params(DEFAULTS)
    if not problems:
        if p["type"] not in ("",) + tr.TRIAL_TYPES:
            problems.append("~type must be stop, traverse or empty (got %r)" % p["type"])
        for k in ("time_limit", "rest_time", "start_timeout", "check_period"):
            if not p[k] > 0:
                problems.append("~%s must be > 0 (got %g)" % (k, p[k]))
        for k in ("feature_distance", "traverse_length", "settle"):
            if not p[k] >= 0:
                problems.append("~%s must be >= 0 (got %g)" % (k, p[k]))
        if p["type"] == "traverse" and not p["traverse_length"] > 0:
            problems.append("~traverse_length must be > 0 for a traverse trial")
    refuse_on_problems(problems)
    s = Supervisor(p)
    while not rospy.is_shutdown() and not s.done.wait(0.1):
        pass


if __name__ == "__main__":
    main()
