#!/usr/bin/env python3
"""rostest: waypoint_controller_node transforms waypoints given in another frame with tf2, and commands zero (with
the reason) for waypoints in a frame it cannot transform or without a frame."""
import math
import os
import sys
import time
import unittest

import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import Pose, TransformStamped, Twist

try:
    from uni_nav.msg import ControllerState, Waypoints
except ImportError:  # say why: which paths were searched
    sys.stderr.write("check_controller_frames: cannot import uni_nav.msg; PYTHONPATH=%s sys.path=%s\n" % (
        os.environ.get("PYTHONPATH"), sys.path))
    raise


class ControllerFramesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_controller_frames")
        cls.cmds, cls.states = [], []
        rospy.Subscriber("cmd_vel_policy", Twist, lambda m: cls.cmds.append((time.monotonic(), m)))
        rospy.Subscriber("waypoint_controller/state", ControllerState, lambda m: cls.states.append(m))
        cls.pub = rospy.Publisher("waypoints", Waypoints, queue_size=1)
        # The camera looks to the left of the base: camera x = base y (yaw +90 deg), mounted 0.8 m up.
        cls.tf = tf2_ros.StaticTransformBroadcaster()
        t = TransformStamped()
        t.header.stamp = rospy.Time.now()
        t.header.frame_id = "base_link"
        t.child_frame_id = "camera_left"
        t.transform.translation.z = 0.8
        t.transform.rotation.z, t.transform.rotation.w = math.sin(math.pi / 4), math.cos(math.pi / 4)
        cls.tf.sendTransform(t)
        deadline = time.monotonic() + 10
        while cls.pub.get_num_connections() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)

    def drive(self, frame, seconds=1.5):
        """Publishes waypoints 'straight ahead' at 0.3 m/s in `frame` at 4 Hz; returns the commands of the last
        half second and the last controller state."""
        start = time.monotonic()
        seq = 0
        while time.monotonic() - start < seconds:
            m = Waypoints()
            m.header.stamp = rospy.Time.now()
            m.header.frame_id = frame
            m.header.seq = seq
            for k in range(1, 6):
                p = Pose()
                p.position.x = 0.3 * 0.25 * k
                p.orientation.w = 1.0
                m.poses.append(p)
            m.track_index = 2
            m.distance = float("nan")
            m.model = "test"
            self.pub.publish(m)
            seq += 1
            time.sleep(0.25)
        end = time.monotonic()
        return [c for w, c in self.cmds if w > end - 0.5], self.states[-1]

    def test_base_frame_drives_forward(self):
        cmds, state = self.drive("base_link")
        self.assertTrue(cmds and all(c.linear.x > 0.2 and abs(c.angular.z) < 0.05 for c in cmds), state.reason)

    def test_other_frame_is_transformed(self):
        # Ahead of the camera = to the left of the base: turn left on the spot, no forward motion.
        cmds, state = self.drive("camera_left")
        self.assertTrue(cmds and all(c.linear.x == 0.0 and c.angular.z > 0.3 for c in cmds),
                        "%s / %s" % (state.reason, [(c.linear.x, c.angular.z) for c in cmds[:3]]))
        self.assertAlmostEqual(state.target_x, 0.0, places=3)
        self.assertAlmostEqual(state.target_y, 0.3 * 0.75, places=3)

    def test_unknown_frame_gives_zero_with_reason(self):
        cmds, state = self.drive("nowhere")
        self.assertTrue(cmds and all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in cmds))
        self.assertIn("no transform from 'nowhere'", state.reason)

    def test_empty_frame_gives_zero_with_reason(self):
        cmds, state = self.drive("")
        self.assertTrue(cmds and all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in cmds))
        self.assertIn("empty header.frame_id", state.reason)


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_controller_frames", ControllerFramesTest, sys.argv)
