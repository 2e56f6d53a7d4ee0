#!/usr/bin/env python3
"""rostest checker of inspect_recording.launch with model_file (inspect_policy.test): the recording replayed through
the policy; every display of rviz/inspect_recording.rviz named "(model_file)" gets data, and the waypoints are in the
camera's body frame (the recording has no robot)."""
import sys
import threading
import time
import unittest

import rospy
import rostest
import yaml
from nav_msgs.msg import Path
from sensor_msgs.msg import Image

from uni_nav.msg import Waypoints


def policy_displays(path):
    with open(path) as f:
        cfg = yaml.safe_load(f)
    return [d for d in cfg["Visualization Manager"]["Displays"] if "model_file" in d.get("Name", "")]


class InspectPolicyTest(unittest.TestCase):
    def test_policy_on_recording(self):
        rospy.init_node("check_inspect_policy")
        displays = policy_displays(rospy.get_param("~rviz_config"))
        self.assertGreaterEqual(len(displays), 3, "path, samples and overlay displays")
        topics = {d.get("Topic") or d.get("Image Topic") or d.get("Marker Topic") for d in displays}
        self.assertEqual(topics, {"/policy/path", "/policy/samples", "/policy/overlay"})
        got, lock = {"/policy/path": [], "/policy/overlay": [], "/waypoints": []}, threading.Lock()

        def on(topic):
            def cb(msg):
                with lock:
                    got[topic].append(msg)
            return cb
        rospy.Subscriber("/policy/path", Path, on("/policy/path"))
        rospy.Subscriber("/policy/overlay", Image, on("/policy/overlay"))
        rospy.Subscriber("/waypoints", Waypoints, on("/waypoints"))
        deadline = time.time() + 90
        while time.time() < deadline and not rospy.is_shutdown():
            with lock:
                if all(len(v) >= 8 for v in got.values()):
                    break
            time.sleep(0.2)
        for topic, msgs in got.items():
            self.assertGreaterEqual(len(msgs), 8, "%s: %d messages" % (topic, len(msgs)))
        self.assertEqual({m.header.frame_id for m in got["/waypoints"]}, {"camera"})
        self.assertEqual({m.header.frame_id for m in got["/policy/path"]}, {"camera"})
        self.assertEqual({m.model for m in got["/waypoints"]}, {"vint"})


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_inspect_policy", InspectPolicyTest, sys.argv)
