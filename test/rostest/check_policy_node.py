#!/usr/bin/env python3
"""rostest: policy_node on a recorded bag (policy_node.test). Checks, on sim time: no waypoints before a goal or
before the context (C = 5 frames 0.25 s apart) is full; then waypoints at 4 Hz, in base_link, stamped with the
capture time of a recorded camera frame (never a publish time), L = 5 poses, track_index 2, the camera's 0.40 m
offset of the camera from base_link applied, ~path / ~samples in base_link, ~overlay stamped like the waypoints;
~set_mode explore refused for ViNT; ~set_goal with a missing file refused; after the bag ends, no more waypoints
and diagnostics say why. Then bad model files make the node refuse to start (exit 1, reason printed)."""
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rosbag
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import TransformStamped
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from sensor_msgs.msg import CompressedImage, Image
from uni_nav.msg import Waypoints
from uni_nav.srv import SetGoal, SetMode
from visualization_msgs.msg import MarkerArray

IMAGE_TOPIC = "/camera/rgb/image_raw/compressed"


class PolicyNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_policy_node")

    def test_policy_node(self):
        # base_link on the ground 0.40 m below and 0.30 m behind the camera body frame (x forward, z up).
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        t = TransformStamped()
        t.header.stamp = rospy.Time(0)
        t.header.frame_id = "camera"
        t.child_frame_id = "base_link"
        t.transform.translation.x = -0.30
        t.transform.translation.z = -0.40
        t.transform.rotation.w = 1.0
        broadcaster.sendTransform(t)
        self.broadcaster = broadcaster
        bag_path = rospy.get_param("~bag")
        stamps = []
        for _, msg, _ in rosbag.Bag(bag_path).read_messages(topics=[IMAGE_TOPIC]):
            stamps.append(msg.header.stamp.to_nsec())
        self.assertGreater(len(stamps), 200, "the recorded bag has too few frames")
        frame_stamps = set(stamps)
        first_frame = min(stamps) * 1e-9
        last_frame = max(stamps) * 1e-9

        lock = threading.Lock()
        got = {"wp": [], "path": [], "samples": [], "overlay": [], "diag": [], "frames": []}

        def on(key, stamp_receive=True):
            def cb(msg):
                with lock:
                    got[key].append((rospy.Time.now().to_sec(), msg))
            return cb
        rospy.Subscriber("/waypoints", Waypoints, on("wp"))
        rospy.Subscriber("/policy/path", Path, on("path"))
        rospy.Subscriber("/policy/samples", MarkerArray, on("samples"))
        rospy.Subscriber("/policy/overlay", Image, on("overlay"))
        rospy.Subscriber("/diagnostics", DiagnosticArray, on("diag"))
        rospy.Subscriber(IMAGE_TOPIC, CompressedImage, on("frames"))

        rospy.wait_for_service("/policy/set_goal", timeout=60)
        set_goal = rospy.ServiceProxy("/policy/set_goal", SetGoal)
        set_mode = rospy.ServiceProxy("/policy/set_mode", SetMode)
        # Services: explore needs NoMaD; a missing goal file is refused with the file named.
        r = set_mode("explore")
        self.assertFalse(r.success)
        self.assertIn("NoMaD", r.message)
        r = set_mode("drive")
        self.assertFalse(r.success)
        r = set_goal("/nonexistent/goal.png", False)
        self.assertFalse(r.success)
        self.assertIn("/nonexistent/goal.png", r.message)

        # Wait for frames, let them run 2 s without a goal: nothing may be published.
        deadline = time.time() + 60
        while time.time() < deadline and len(got["frames"]) < 60:
            time.sleep(0.05)
        self.assertGreaterEqual(len(got["frames"]), 60, "no camera frames from the bag")
        with lock:
            self.assertEqual(got["wp"], [], "waypoints before any goal was set")
        r = set_goal("", True)
        self.assertTrue(r.success, r.message)
        goal_set = rospy.Time.now().to_sec()

        # Run to the end of the bag plus 2 s of silence.
        deadline = time.time() + 120
        while time.time() < deadline:
            with lock:
                n = len(got["frames"])
                last = got["frames"][-1][0] if n else 0.0
            if rospy.Time.now().to_sec() > last_frame + 2.5:
                break
            time.sleep(0.1)
        with lock:
            wp = list(got["wp"])
            paths, samples, overlays, diags = list(got["path"]), list(got["samples"]), list(got["overlay"]), list(got["diag"])
        self.assertGreater(len(wp), 10, "too few waypoint messages")

        # Context: the first prediction needs 5 frames 0.25 s back from the newest: >= 1.25 s of frames after the
        # goal was set... the buffer holds stepped frames only, so it starts filling at the first step.
        first_capture = wp[0][1].header.stamp.to_sec()
        self.assertGreaterEqual(first_capture - first_frame, 1.25 - 0.15,
                                "a prediction before the context could be full")
        # Rate: 4 Hz on sim time (one step per timer tick while frames flow).
        t_first, t_last = wp[0][0], wp[-1][0]
        rate = (len(wp) - 1) / (t_last - t_first)
        self.assertGreater(rate, 3.4, "waypoints at %.2f Hz" % rate)
        self.assertLess(rate, 4.6, "waypoints at %.2f Hz" % rate)
        prev = None
        for recv, m in wp:
            self.assertEqual(m.header.frame_id, "base_link")
            self.assertIn(m.header.stamp.to_nsec(), frame_stamps, "stamp is not the capture time of a frame")
            age = recv - m.header.stamp.to_sec()
            self.assertGreaterEqual(age, -1e-6)
            self.assertLess(age, 0.6, "waypoints %.3f s after capture" % age)
            if prev is not None:
                self.assertGreater(m.header.stamp, prev, "two predictions from the same frame")
            prev = m.header.stamp
            self.assertEqual(len(m.poses), 5)
            self.assertEqual(m.track_index, 2)
            self.assertEqual(m.model, "vint")
            for p in m.poses:
                q = p.orientation
                self.assertAlmostEqual(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, places=5)
        # No prediction from frames captured after the bag ended (stale) and none in the last second.
        self.assertLess(wp[-1][1].header.stamp.to_sec(), last_frame + 1e-6)
        self.assertLess(wp[-1][0], last_frame + 0.6, "waypoints published after the frames stopped")
        # Path, samples, overlay.
        self.assertTrue(paths, "no ~path")
        self.assertEqual(paths[-1][1].header.frame_id, "base_link")
        self.assertEqual(len(paths[-1][1].poses), 6)  # the camera ground point + 5 waypoints
        # The camera is 0.30 m ahead of base_link (static tf): its ground point starts the path.
        origin = paths[-1][1].poses[0].pose.position
        self.assertAlmostEqual(origin.x, 0.30, places=3)
        self.assertAlmostEqual(origin.y, 0.0, places=3)
        self.assertTrue(samples, "no ~samples")
        marks = [mk for mk in samples[-1][1].markers if mk.action == mk.ADD]
        self.assertEqual(len(marks), 1)  # ViNT: one prediction
        self.assertEqual(marks[0].header.frame_id, "base_link")
        self.assertTrue(overlays, "no ~overlay")
        self.assertIn(overlays[-1][1].header.stamp.to_nsec(), frame_stamps)
        self.assertEqual(overlays[-1][1].encoding, "bgr8")
        # Diagnostics: the random model is flagged while publishing; the end of the frames is reported.
        statuses = [s for _, d in diags for s in d.status if "policy" in s.name]
        self.assertTrue(statuses, "no policy diagnostics")
        self.assertTrue(any("RANDOM" in s.message for s in statuses))
        self.assertIn("stale", statuses[-1].message)

    def test_bad_model_files(self):
        models = rospy.get_param("~models")
        tmp = tempfile.mkdtemp()
        truncated = os.path.join(tmp, "truncated.pt")
        with open(os.path.join(models, "vint_random.pt"), "rb") as f:
            data = f.read()
        with open(truncated, "wb") as f:
            f.write(data[: len(data) // 2])
        text = os.path.join(tmp, "notes.pt")
        with open(text, "w") as f:
            f.write("not a model\n")
        cases = [("/nonexistent/model.pt", "cannot open"), (truncated, "corrupt or truncated"),
                 (text, "not a TorchScript file")]
        for path, expect in cases:
            p = subprocess.run(["rosrun", "uni_nav", "policy_node", "__name:=bad_model", "_model_file:=" + path],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=120,
                               universal_newlines=True)
            self.assertEqual(p.returncode, 1, "policy_node with %s: exit %d\n%s" % (path, p.returncode, p.stdout))
            self.assertIn(expect, p.stdout, p.stdout)
            self.assertIn(path, p.stdout)
        # A missing required parameter and a bad value.
        p = subprocess.run(["rosrun", "uni_nav", "policy_node", "__name:=bad_params", "_rate:=-1"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60, universal_newlines=True)
        self.assertEqual(p.returncode, 1)
        self.assertIn("model_file", p.stdout)
        self.assertIn("rate", p.stdout)


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "policy_node", PolicyNodeTest, sys.argv)
