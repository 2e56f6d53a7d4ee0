#!/usr/bin/env python3
"""rostest (policy_replay.test): policy_node live on a bag played on sim time, and uni_predict offline on the same bag
and goal, give identical waypoints: every message policy_node publishes has a twin in uni_predict's bag with the same
capture stamp and the same poses (to 1e-9 m / rad), track index, distance and goal flag, and live misses at most the
first steps of the offline run (while it started). uni_predict told to ignore the camera's yaw (--camera-yaw 0)
disagrees: the yaw from tf is part of what both apply."""
import os
import subprocess
import sys
import threading
import time
import unittest

import roslib.packages
import rosbag
import rospy
import rostest
from uni_nav.msg import Waypoints

LAST_STEP = 109.0  # the bag's final message (the clock runs to it)


def tool(name):
    found = roslib.packages.find_node("uni_nav", name)
    if not found:
        raise RuntimeError("uni_nav/%s not found" % name)
    return found[0]


def key(m):
    return m.header.stamp.to_nsec()


def same(a, b, tol=1e-9):
    if len(a.poses) != len(b.poses) or a.track_index != b.track_index or a.reached_goal != b.reached_goal:
        return False
    if abs(a.distance - b.distance) > 1e-6 or a.header.frame_id != b.header.frame_id:
        return False
    for p, q in zip(a.poses, b.poses):
        for u, v in ((p.position.x, q.position.x), (p.position.y, q.position.y), (p.orientation.z, q.orientation.z),
                     (p.orientation.w, q.orientation.w)):
            if abs(u - v) > tol:
                return False
    return True


def offline(directory, models, prefix, extra=()):
    out = os.path.join(directory, prefix)
    p = subprocess.run([tool("uni_predict"), os.path.join(directory, "replay.bag"), "--model",
                        os.path.join(models, "gnm_random.pt"), "--goal-image", os.path.join(directory, "goal.png"),
                        "--out", out, "--quiet"] + list(extra), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       universal_newlines=True, timeout=300)
    if p.returncode != 0:
        raise AssertionError("uni_predict exit %d:\n%s" % (p.returncode, p.stdout))
    return [m for _, m, _ in rosbag.Bag(out + ".bag").read_messages(topics=["/waypoints"])], p.stdout


class PolicyReplayTest(unittest.TestCase):
    def test_live_equals_offline(self):
        rospy.init_node("check_policy_replay")
        directory, models = rospy.get_param("~dir"), rospy.get_param("~models")
        live, lock = [], threading.Lock()

        def on_waypoints(m):
            with lock:
                live.append(m)

        rospy.Subscriber("/waypoints", Waypoints, on_waypoints, queue_size=100)
        deadline = time.time() + 200
        while time.time() < deadline and rospy.get_rostime().to_sec() < LAST_STEP - 0.01:
            time.sleep(0.2)
        self.assertGreaterEqual(rospy.get_rostime().to_sec(), LAST_STEP - 0.01, "the bag did not play to its end")
        time.sleep(2.0)
        with lock:
            live_msgs = list(live)
        offline_msgs, summary = offline(directory, models, "offline")
        print(summary)
        self.assertGreater(len(offline_msgs), 20, "uni_predict made too few predictions")
        self.assertGreater(len(live_msgs), 15, "policy_node published too few waypoints")
        twins = {key(m): m for m in offline_msgs}
        for m in live_msgs:
            self.assertIn(key(m), twins, "a live prediction at %.3f s (capture) has no offline twin" %
                          m.header.stamp.to_sec())
            self.assertTrue(same(m, twins[key(m)]), "live and offline differ at %.3f s:\n%s\n---\n%s" %
                            (m.header.stamp.to_sec(), m, twins[key(m)]))
        # Live may start late (model loading), never stop early or skip steps in between.
        live_keys = sorted(key(m) for m in live_msgs)
        later = [k for k in sorted(twins) if k >= live_keys[0]]
        self.assertEqual(later, live_keys, "live skipped steps the offline run made")
        self.assertLessEqual(len(offline_msgs) - len(live_msgs), 8, "live started more than 2 s late")
        self.assertEqual(live_msgs[0].header.frame_id, "base_link")
        # Negative control: the same camera told to look straight ahead gives other waypoints.
        ahead, _ = offline(directory, models, "ahead", ["--camera-x", "0.3", "--camera-y", "0.1", "--camera-yaw", "0"])
        ahead_by_key = {key(m): m for m in ahead}
        self.assertFalse(any(same(m, ahead_by_key[key(m)]) for m in live_msgs if key(m) in ahead_by_key),
                         "ignoring the camera's yaw changes nothing: the test would not see a missing mount")


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_policy_replay", PolicyReplayTest, sys.argv)
