#!/usr/bin/env python3
"""scripted_waypoints.py: a waypoint source with a known behaviour, in place of policy_node, for the simulated trials'
tests (a policy that stops before the curb, one that drives over it, one that traverses the curb cut).

Publishes uni_nav/Waypoints on `waypoints` at ~rate (4 Hz, as policy_node): ~count poses in ~frame (base_link), 0.25 s
(~period) apart along an arc of curvature ~curvature (1/m) at ~speed (m/s), stamped now, tracked index ~track_index,
model "scripted". Once the chair has travelled ~stop_after m (its odometry path length, `odom`; < 0: never), every
pose is at the origin: a stand-still prediction, on which waypoint_controller_node commands zero, as it does for a
policy predicting no motion. Unknown private parameters make it refuse to start (exit 1).
"""
import math
import os
import sys
import threading

import rospy
from geometry_msgs.msg import Pose
from nav_msgs.msg import Odometry

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uni_nav_params import read_params, refuse_on_problems  # noqa: E402  (the scripts folder)

try:
    from uni_nav.msg import Waypoints
except ImportError as e:
    sys.stderr.write("scripted_waypoints: cannot import uni_nav.msg (%s); source scripts/env.sh\n" % e)
    raise

DEFAULTS = {"rate": 4.0, "speed": 0.3, "curvature": 0.0, "stop_after": -1.0, "count": 5, "period": 0.25,
            "track_index": 2, "frame": "base_link"}


def arc(speed, curvature, period, count):
    """(x, y, yaw) of `count` poses along an arc from the origin, period s apart at speed."""
    out = []
    for i in range(1, count + 1):
        s = speed * period * i
        if abs(curvature) < 1e-9:
            out.append((s, 0.0, 0.0))
        else:
            th = s * curvature
            out.append((math.sin(th) / curvature, (1.0 - math.cos(th)) / curvature, th))
    return out


class ScriptedWaypoints:
    def __init__(self, p):
        self.p = p
        self.lock = threading.Lock()
        self.travelled, self.last = 0.0, None
        self.stopped = False
        self.pub = rospy.Publisher("waypoints", Waypoints, queue_size=1)
        rospy.Subscriber("odom", Odometry, self.on_odom, queue_size=10)
        rospy.Timer(rospy.Duration(1.0 / p["rate"]), self.publish)

    def on_odom(self, msg):
        pos = msg.pose.pose.position
        with self.lock:
            if self.last is not None:
                self.travelled += math.hypot(pos.x - self.last[0], pos.y - self.last[1])
            self.last = (pos.x, pos.y)

    def publish(self, _event):
        with self.lock:
            travelled = self.travelled
        stop = self.p["stop_after"] >= 0 and travelled >= self.p["stop_after"]
        if stop and not self.stopped:
            rospy.loginfo("scripted_waypoints: travelled %.2f m (>= %.2f): predicting a stand-still from now on",
                          travelled, self.p["stop_after"])
            self.stopped = True
        msg = Waypoints()
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = self.p["frame"]
        poses = [(0.0, 0.0, 0.0)] * self.p["count"] if stop else \
            arc(self.p["speed"], self.p["curvature"], self.p["period"], self.p["count"])
        for x, y, yaw in poses:
            q = Pose()
            q.position.x, q.position.y = x, y
            q.orientation.z, q.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
            msg.poses.append(q)
        msg.track_index = self.p["track_index"]
        msg.distance = float("nan")
        msg.model = "scripted"
        msg.reached_goal = False
        try:
            self.pub.publish(msg)
        except rospy.ROSException:  # shutting down
            pass


def main():
    rospy.init_node("scripted_waypoints")
    p, problems = read_params(DEFAULTS)
    if not problems:
        if not p["rate"] > 0:
            problems.append("~rate must be > 0 (got %g)" % p["rate"])
        if not p["speed"] >= 0:
            problems.append("~speed must be >= 0 (got %g)" % p["speed"])
        if not p["period"] > 0:
            problems.append("~period must be > 0 (got %g)" % p["period"])
        if not 1 <= p["count"] <= 32:
            problems.append("~count must be in [1, 32] (got %d)" % p["count"])
        if not 0 <= p["track_index"] < p["count"]:
            problems.append("~track_index must be in [0, ~count) (got %d)" % p["track_index"])
        if not p["frame"]:
            problems.append("~frame must not be empty")
    refuse_on_problems(problems)
    ScriptedWaypoints(p)
    rospy.spin()


if __name__ == "__main__":
    main()
