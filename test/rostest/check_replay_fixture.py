#!/usr/bin/env python3
"""rostest: mcap_replay_node on the @mcap/core protobuf fixture, started paused: nothing is published until ~step
(exactly one message per step), then ~pause false plays the rest; types, stamps, frames and /clock are right."""
import sys
import threading
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CompressedImage, Image, NavSatFix
from std_srvs.srv import SetBool, Trigger

TOPICS = {"/camera/color/image_raw/compressed": CompressedImage, "/camera/depth/image_raw": Image,
          "/arkit/pose": PoseStamped, "/gps/fix": NavSatFix}


class ReplayFixtureTest(unittest.TestCase):
    def test_pause_step_play(self):
        rospy.init_node("check_replay_fixture")
        lock = threading.Lock()
        got, clocks = [], []

        def cb(msg, topic):
            with lock:
                got.append((topic, msg))

        for t, cls in TOPICS.items():
            rospy.Subscriber(t, cls, cb, t)
        rospy.Subscriber("/clock", Clock, lambda m: clocks.append(m.clock.to_nsec()))
        rospy.wait_for_service("/mcap_replay/step", 20)
        step = rospy.ServiceProxy("/mcap_replay/step", Trigger)
        pause = rospy.ServiceProxy("/mcap_replay/pause", SetBool)
        time.sleep(2.0)  # connected, still paused
        self.assertEqual(len(got), 0, "published while paused")
        for i in range(3):
            r = step()
            self.assertTrue(r.success, r.message)
            deadline = time.time() + 3
            while len(got) < i + 1 and time.time() < deadline:
                time.sleep(0.01)
            time.sleep(0.3)
            self.assertEqual(len(got), i + 1, "one message per step")
        self.assertTrue(pause(False).success)
        # While playing (the rest of the 0.2 s fixture takes ~3 s at the launch file's ~rate 0.05), step is refused.
        # (After the end the node exits, as rosbag play does, so this is asked now.)
        self.assertFalse(step().success, "step needs pause")
        deadline = time.time() + 10
        while len(got) < 12 and time.time() < deadline:
            time.sleep(0.05)
        self.assertEqual(len(got), 12)
        self.assertEqual({t for t, _ in got}, set(TOPICS))
        stamps = [m.header.stamp.to_nsec() for _, m in got]
        # each topic has its own connection, so only the order within a topic is observable here
        for t in TOPICS:
            per_topic = [m.header.stamp.to_nsec() for tt, m in got if tt == t]
            self.assertEqual(per_topic, sorted(per_topic), "log-time order on " + t)
        self.assertEqual(len(set(stamps)), 12, "every message once")
        img = [m for t, m in got if t == "/camera/color/image_raw/compressed"][0]
        self.assertEqual(img.format, "jpeg")
        self.assertEqual(img.header.frame_id, "camera_color_optical_frame")
        self.assertTrue(bytes(img.data).startswith(b"\xff\xd8"), "original JPEG bytes")
        self.assertTrue(clocks and clocks == sorted(clocks), "/clock runs forward")
        self.assertGreaterEqual(max(clocks), max(stamps))


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_replay_fixture", ReplayFixtureTest, sys.argv)
