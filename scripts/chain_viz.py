#!/usr/bin/env python3
"""chain_viz.py: what the motion chain does, as rviz markers (rviz has no display for a Twist or for MuxState).

Subscribes cmd_vel (geometry_msgs/Twist, what the chair receives) and deadman_mux/state (uni_nav/MuxState); publishes
~markers (visualization_msgs/MarkerArray) in ~frame (base_link) at ~rate:
  - "cmd_vel": an arrow from the chair's origin, ~arrow_scale s of travel at the commanded linear speed, turned by
    the commanded angular speed over that time (green while the policy drives, orange under teleop, none at zero);
  - "cmd_vel_arc": the arc the chair would follow for ~arrow_scale s at the commanded (v, w);
  - "mux": a text above the chair: source, armed or not, the commanded v and w, and the mux's reason (red when
    disarmed, green when armed).
Unknown private parameters make it refuse to start (exit 1). See README.md, "ROS API".
"""
import math
import os
import sys
import threading

import rospy
from geometry_msgs.msg import Point, Twist
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uni_nav_params import read_params  # noqa: E402  (the scripts folder)

try:
    from uni_nav.msg import MuxState
except ImportError as e:  # say what is missing: the package's messages (source the devel space)
    sys.stderr.write("chain_viz: cannot import uni_nav.msg (%s); source scripts/env.sh or devel/setup.bash\n" % e)
    raise

DEFAULTS = {"frame": "base_link", "rate": 10.0, "arrow_scale": 2.0, "text_height": 0.08, "text_z": 1.6}


def colour(r, g, b, a=1.0):
    return ColorRGBA(r, g, b, a)


def arc_points(v, w, horizon, steps=20):
    """Points of the unicycle path (x, y) from the origin at (v, w) for `horizon` s."""
    pts = []
    for i in range(steps + 1):
        t = horizon * i / steps
        if abs(w) < 1e-6:
            x, y = v * t, 0.0
        else:
            x, y = v / w * math.sin(w * t), v / w * (1.0 - math.cos(w * t))
        pts.append(Point(x, y, 0.02))
    return pts


class ChainViz:
    def __init__(self, p):
        self.p = p
        self.lock = threading.Lock()
        self.cmd = Twist()
        self.state = None
        self.pub = rospy.Publisher("~markers", MarkerArray, queue_size=1)
        rospy.Subscriber("cmd_vel", Twist, self.on_cmd, queue_size=1)
        rospy.Subscriber("deadman_mux/state", MuxState, self.on_state, queue_size=1)
        rospy.Timer(rospy.Duration(1.0 / p["rate"]), self.publish)

    def on_cmd(self, msg):
        with self.lock:
            self.cmd = msg

    def on_state(self, msg):
        with self.lock:
            self.state = msg

    def marker(self, ns, kind, stamp):
        m = Marker()
        m.header.frame_id = self.p["frame"]
        m.header.stamp = stamp
        m.ns, m.id, m.type = ns, 0, kind
        m.pose.orientation.w = 1.0
        m.lifetime = rospy.Duration(1.0)  # a dead visualiser's markers vanish instead of showing a stale command
        return m

    def publish(self, _event):
        with self.lock:
            cmd, st = self.cmd, self.state
        stamp = rospy.Time.now()
        v, w = cmd.linear.x, cmd.angular.z
        source = st.source if st else "?"
        drive = colour(0.1, 0.8, 0.2) if source == "policy" else colour(1.0, 0.6, 0.0)
        out = MarkerArray()

        arrow = self.marker("cmd_vel", Marker.ARROW, stamp)
        arc = self.marker("cmd_vel_arc", Marker.LINE_STRIP, stamp)
        if v == 0.0 and w == 0.0:
            arrow.action = arc.action = Marker.DELETE
        else:
            h = self.p["arrow_scale"]
            pts = arc_points(v, w, h)
            arrow.points = [Point(0, 0, 0.02), pts[-1]] if abs(v) > 1e-6 else \
                [Point(0, 0, 0.02), Point(0.3 * math.cos(w * h), 0.3 * math.sin(w * h), 0.02)]
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.04, 0.09, 0.12
            arrow.color = drive
            arc.points = pts
            arc.scale.x = 0.02
            arc.color = colour(drive.r, drive.g, drive.b, 0.6)
        out.markers += [arrow, arc]

        text = self.marker("mux", Marker.TEXT_VIEW_FACING, stamp)
        text.pose.position.z = self.p["text_z"]
        text.scale.z = self.p["text_height"]
        if st is None:
            text.text, text.color = "deadman_mux: no state (not running?)", colour(1.0, 0.2, 0.2)
        else:
            text.text = "%s %s  v %.2f m/s  w %.2f rad/s\n%s" % (
                st.source, "ARMED" if st.armed else "disarmed", v, w, st.reason)
            text.color = colour(0.2, 1.0, 0.3) if st.armed else colour(1.0, 0.3, 0.3)
        out.markers.append(text)
        self.pub.publish(out)


def main():
    rospy.init_node("chain_viz")
    p, problems = read_params(DEFAULTS)
    for k in ("rate", "arrow_scale", "text_height"):
        if k in p and not p[k] > 0:
            problems.append("~%s must be > 0 (got %g)" % (k, p[k]))
    if problems:
        for pr in problems:
            rospy.logfatal("%s: %s", rospy.get_name(), pr)
        rospy.logfatal("%s: refusing to start (%d parameter problem(s))", rospy.get_name(), len(problems))
        sys.exit(1)
    ChainViz(p)
    rospy.spin()


if __name__ == "__main__":
    main()
