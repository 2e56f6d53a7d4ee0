#!/usr/bin/env python3
"""camera_mount.py: publishes where the phone camera sits on the robot as static tf, so that another mount needs a
parameter change, not a new robot model.

  ~parent (base_link) -> ~child (camera: body frame, x forward, y left, z up), from ~x ~y ~z (m) ~roll ~pitch ~yaw (rad)
  ~child -> ~optical_child (camera_optical: REP-103 optical frame, z forward, x right, y down)

Defaults: the wheelchair's phone mount (x 0.45 m, z 0.80 m, level, looking forward). The rollator's phone: z 0.40.
Unknown private parameters make it refuse to start (exit 1), like the C++ nodes. See README.md, "ROS API".
"""
import math
import os
import sys

import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uni_nav_params import read_params  # noqa: E402  (the scripts folder, also under the devel wrapper)

DEFAULTS = {"parent": "base_link", "child": "camera", "optical_child": "", "x": 0.45, "y": 0.0, "z": 0.80,
            "roll": 0.0, "pitch": 0.0, "yaw": 0.0}
# camera -> camera_optical: rotation by rpy (-pi/2, 0, -pi/2), quaternion (x, y, z, w).
OPTICAL_ROTATION = (-0.5, 0.5, -0.5, 0.5)


def quaternion_from_rpy(roll, pitch, yaw):
    """(x, y, z, w) of the fixed-axis roll-pitch-yaw rotation (URDF / tf convention: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def transform(parent, child, xyz, q, stamp):
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) = q
    return t


def main():
    rospy.init_node("camera_mount")
    p, problems = read_params(DEFAULTS)
    if not problems:
        if not p["optical_child"]:
            p["optical_child"] = p["child"] + "_optical"
        names = [p["parent"], p["child"], p["optical_child"]]
        if any(not n for n in names) or len(set(names)) != 3:
            problems.append("~parent, ~child and ~optical_child must be non-empty and distinct (got %s)" % names)
    if problems:
        for m in problems:
            rospy.logfatal("%s: %s", rospy.get_name(), m)
        rospy.logfatal("%s: refusing to start (%d parameter problem(s))", rospy.get_name(), len(problems))
        sys.exit(1)
    stamp = rospy.Time.now()
    broadcaster = tf2_ros.StaticTransformBroadcaster()
    broadcaster.sendTransform([
        transform(p["parent"], p["child"], (p["x"], p["y"], p["z"]),
                  quaternion_from_rpy(p["roll"], p["pitch"], p["yaw"]), stamp),
        transform(p["child"], p["optical_child"], (0.0, 0.0, 0.0), OPTICAL_ROTATION, stamp),
    ])
    rospy.loginfo("camera_mount: %s -> %s at (%.3f, %.3f, %.3f) m, rpy (%.3f, %.3f, %.3f) rad; %s -> %s (optical)",
                  p["parent"], p["child"], p["x"], p["y"], p["z"], p["roll"], p["pitch"], p["yaw"], p["child"],
                  p["optical_child"])
    rospy.spin()


if __name__ == "__main__":
    main()
