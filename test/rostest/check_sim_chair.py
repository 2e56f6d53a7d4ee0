#!/usr/bin/env python3
"""rostest: sim_chair_node integrates cmd_vel within its acceleration limits, publishes odometry and a matching tf
odom -> base_link, stops after ~cmd_timeout without commands; camera_mount.py publishes base_link -> camera ->
camera_optical (wheelchair defaults: x 0.45, z 0.80, REP-103 optical rotation)."""
import math
import threading
import time
import unittest

import rospy
import rostest
import tf2_ros
import yaml
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Joy


class SimChairTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_sim_chair")
        with open(rospy.get_param("~config")) as f:
            cls.cfg = yaml.safe_load(f)
        cls.lock = threading.Lock()
        cls.odoms = []  # (monotonic arrival, msg)
        rospy.Subscriber("odom", Odometry, cls.on_odom)
        cls.joys = []  # (monotonic arrival, msg)
        rospy.Subscriber("joy", Joy, lambda m: cls.joys.append((time.monotonic(), m)))
        cls.pub = rospy.Publisher("cmd_vel", Twist, queue_size=1)
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        deadline = time.monotonic() + 15
        while (cls.pub.get_num_connections() == 0 or not cls.odoms) and time.monotonic() < deadline:
            time.sleep(0.05)

    @classmethod
    def on_odom(cls, msg):
        with cls.lock:
            cls.odoms.append((time.monotonic(), msg))

    def last_odom(self):
        with self.lock:
            return self.odoms[-1][1] if self.odoms else None

    def test_1_drive_then_timeout(self):
        self.assertIsNotNone(self.last_odom(), "no odom from sim_chair_node")
        start = self.last_odom()
        self.assertEqual(start.header.frame_id, "odom")
        self.assertEqual(start.child_frame_id, "base_link")
        self.assertAlmostEqual(start.twist.twist.linear.x, 0.0)
        # 0.3 m/s for 2 s at 20 Hz.
        cmd = Twist()
        cmd.linear.x = 0.3
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:
            self.pub.publish(cmd)
            time.sleep(0.05)
        last_cmd = time.monotonic() - 0.05
        at_stop = self.last_odom()
        driven = at_stop.pose.pose.position.x - start.pose.pose.position.x
        ramp = 0.3 / self.cfg["max_linear_accel"]
        expected = 0.6 - 0.5 * 0.3 * ramp  # the ramp's loss
        # Tolerance: message latency and the 20 ms output period at both ends.
        self.assertAlmostEqual(driven, expected, delta=0.05, msg="driven %.3f m, expected %.3f m" % (driven, expected))
        self.assertAlmostEqual(at_stop.twist.twist.linear.x, 0.3, delta=1e-6)
        self.assertAlmostEqual(at_stop.pose.pose.position.y, 0.0, delta=1e-6)

        # tf odom -> base_link equals the odometry pose (same stamp).
        odom = self.last_odom()
        tf = self.tf_buffer.lookup_transform("odom", "base_link", odom.header.stamp, rospy.Duration(1.0))
        self.assertAlmostEqual(tf.transform.translation.x, odom.pose.pose.position.x, delta=1e-9)
        self.assertAlmostEqual(tf.transform.translation.y, odom.pose.pose.position.y, delta=1e-9)
        self.assertAlmostEqual(tf.transform.rotation.z, odom.pose.pose.orientation.z, delta=1e-9)
        self.assertAlmostEqual(tf.transform.rotation.w, odom.pose.pose.orientation.w, delta=1e-9)

        # No more commands: the command holds until cmd_timeout, then the chair decelerates to rest.
        timeout = self.cfg["cmd_timeout"]
        stop_time = 0.3 / self.cfg["max_linear_decel"]
        time.sleep(3.0 * timeout + stop_time)
        with self.lock:
            after = [(w - last_cmd, m) for w, m in self.odoms if w > last_cmd]
        moving_early = [m.twist.twist.linear.x for dt, m in after if dt < 0.6 * timeout]
        self.assertTrue(moving_early and all(v > 0.29 for v in moving_early),
                        "the command should hold until cmd_timeout: %s" % moving_early[:5])
        rest = [dt for dt, m in after if m.twist.twist.linear.x == 0.0]
        self.assertTrue(rest, "never came to rest")
        first_rest = rest[0]
        self.assertGreater(first_rest, timeout + 0.5 * stop_time)
        self.assertLess(first_rest, timeout + stop_time + 0.3)
        self.assertTrue(all(m.twist.twist.linear.x == 0.0 for dt, m in after if dt > first_rest))
        final = after[-1][1].pose.pose.position.x - start.pose.pose.position.x
        coast = 0.3 * timeout + 0.5 * 0.3 * stop_time
        self.assertAlmostEqual(final, expected + coast, delta=0.08)

    def test_2_camera_mount(self):
        tf = self.tf_buffer.lookup_transform("base_link", "camera", rospy.Time(0), rospy.Duration(5.0))
        t, q = tf.transform.translation, tf.transform.rotation
        self.assertAlmostEqual(t.x, 0.45)
        self.assertAlmostEqual(t.y, 0.0)
        self.assertAlmostEqual(t.z, 0.80)
        self.assertAlmostEqual(q.w, 1.0)
        tf = self.tf_buffer.lookup_transform("base_link", "camera_optical", rospy.Time(0), rospy.Duration(5.0))
        t, q = tf.transform.translation, tf.transform.rotation
        self.assertAlmostEqual(t.z, 0.80)
        self.assertAlmostEqual(t.x, 0.45)
        for got, want in zip((q.x, q.y, q.z, q.w), (-0.5, 0.5, -0.5, 0.5)):
            self.assertAlmostEqual(got, want)
        # The optical z axis (forward in the image) is base_link's x axis: rotate (0, 0, 1) by q.
        x, y, z, w = q.x, q.y, q.z, q.w
        fwd = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
        for got, want in zip(fwd, (1.0, 0.0, 0.0)):
            self.assertAlmostEqual(got, want)
        # Optical x (image right) is base_link -y.
        right = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
        for got, want in zip(right, (0.0, -1.0, 0.0)):
            self.assertAlmostEqual(got, want)

    def test_3_scripted_joystick(self):
        # ~press_at 1.0, ~hold 1.0 (sim_chair.test): released, pressed for about a second, released again.
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            states = [m.buttons[5] for w, m in list(self.joys)]
            if states and states[0] == 0 and 1 in states and states[-1] == 0 and states.index(1) < len(states) - 5:
                break
            time.sleep(0.1)
        joys = list(self.joys)
        self.assertTrue(joys, "no Joy from scripted_joystick.py")
        for w, m in joys:
            self.assertEqual(len(m.axes), 8)
            self.assertEqual(len(m.buttons), 11)
            self.assertTrue(all(a == 0.0 for a in m.axes))
            self.assertTrue(all(b == 0 for i, b in enumerate(m.buttons) if i != 5))
        states = [m.buttons[5] for w, m in joys]
        self.assertEqual(states[0], 0, "the button must be seen released before the press")
        pressed = [w for w, m in joys if m.buttons[5] == 1]
        self.assertTrue(pressed, "never pressed")
        self.assertEqual(states[-1], 0, "not released after ~hold")
        self.assertAlmostEqual(pressed[-1] - pressed[0], 1.0, delta=0.2)
        # One contiguous press, at about 20 Hz.
        first, last = states.index(1), len(states) - 1 - states[::-1].index(1)
        self.assertTrue(all(s == 1 for s in states[first:last + 1]))
        rate = (len(joys) - 1) / (joys[-1][0] - joys[0][0])
        self.assertAlmostEqual(rate, 20.0, delta=3.0)


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "sim_chair", SimChairTest)
