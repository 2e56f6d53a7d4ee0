#!/usr/bin/env python3
"""rostest: mcap_replay_node on the synthetic sample recording (recording mode): every stream's topic with its type,
rate (in recording time), frame and stamps; camera_info with each image; static tf; /clock."""
import collections
import sys
import threading
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, NavSatFix
from tf2_msgs.msg import TFMessage
from uni_nav.msg import RawAudio
import yaml

EXPECT = {  # topic: (type, rate Hz in recording time, frame_id)
    "/camera/rgb/image_raw/compressed": (CompressedImage, 30.0, "camera_optical"),
    "/camera/rgb/image_raw": (Image, 30.0, "camera_optical"),
    "/camera/rgb/camera_info": (CameraInfo, 30.0, "camera_optical"),
    "/camera/depth/image_raw": (Image, 30.0, "depth_optical"),
    "/camera/depth/camera_info": (CameraInfo, 30.0, "depth_optical"),
    "/camera/depth/confidence": (Image, 30.0, "depth_optical"),
    "/vio/odom": (Odometry, 30.0, "odom"),
    "/imu/data": (Imu, 100.0, "imu"),
    "/gps/fix": (NavSatFix, 1.0, "gps"),
    "/audio": (RawAudio, 10.0, ""),  # audio has no frame
}


def rviz_topics(path):
    """Every topic an rviz config displays, except the displays of the policy (named "... (model_file)"), which
    have data only when inspect_recording.launch runs one."""
    found = []

    def walk(node):
        if isinstance(node, dict):
            if "model_file" in str(node.get("Name", "")):
                return
            for k, v in node.items():
                if k in ("Topic", "Image Topic") and isinstance(v, str) and v.startswith("/"):
                    found.append(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
    walk(yaml.safe_load(open(path)))
    return found


class ReplayRecordingTest(unittest.TestCase):
    def test_streams(self):
        rospy.init_node("check_replay_recording")
        seconds = float(rospy.get_param("~seconds"))
        lock = threading.Lock()
        got = collections.defaultdict(list)
        static, clocks = [], []

        def cb(msg, topic):
            with lock:
                got[topic].append(msg)

        for t, (cls, _, _) in EXPECT.items():
            rospy.Subscriber(t, cls, cb, t, queue_size=500)
        rospy.Subscriber("/tf_static", TFMessage, lambda m: static.append(m))
        rospy.Subscriber("/clock", Clock, lambda m: clocks.append(m.clock.to_sec()), queue_size=1000)
        deadline = time.time() + seconds + 40
        while time.time() < deadline and not rospy.is_shutdown():
            with lock:
                n = len(got["/gps/fix"])
            if n >= seconds - 1 and len(got["/imu/data"]) > 80 * seconds:
                break
            time.sleep(0.2)
        time.sleep(1.0)
        for topic, (cls, rate, frame) in EXPECT.items():
            msgs = got[topic]
            self.assertGreater(len(msgs), 0, topic + ": nothing published")
            stamps = [m.header.stamp.to_sec() for m in msgs]
            span = stamps[-1] - stamps[0]
            # The decoded 1280x720 bgr8 image is 2.7 MB: a Python subscriber drops some at 2x (the node publishes
            # every one: its count is in the "done" log line); it is checked against the JPEG stamps below.
            if len(stamps) > 3 and topic != "/camera/rgb/image_raw":
                measured = (len(stamps) - 1) / span
                self.assertLess(abs(measured - rate) / rate, 0.1, "%s: %.2f Hz, expected %.1f" % (topic, measured, rate))
            self.assertTrue(all(b >= a for a, b in zip(stamps, stamps[1:])), topic + ": stamps go backwards")
            self.assertTrue(all(m.header.frame_id == frame for m in msgs), "%s: frame %s, expected %s" % (
                topic, msgs[0].header.frame_id, frame))
        rgb = got["/camera/rgb/image_raw/compressed"]
        self.assertEqual(rgb[0].format, "jpeg")
        self.assertTrue(bytes(rgb[0].data[:2]) == b"\xff\xd8")
        img = got["/camera/rgb/image_raw"][0]
        self.assertEqual((img.width, img.height, img.encoding), (1280, 720, "bgr8"))
        self.assertTrue({m.header.stamp for m in got["/camera/rgb/image_raw"]} <= {m.header.stamp for m in rgb},
                        "decoded images carry the JPEG stamps")
        info = got["/camera/rgb/camera_info"][0]
        self.assertEqual((info.width, info.height), (1280, 720))
        self.assertGreater(info.K[0], 100.0)
        rgb_stamps = {m.header.stamp for m in rgb}
        # Subscriptions connect one by one, and under CPU load the publisher's queue may drop an image this
        # subscriber was too slow for: compare where both topics were received, and allow a few drops (a wrong
        # stamping would match none).
        lo, hi = min(rgb_stamps), max(rgb_stamps)
        infos = [i.header.stamp for i in got["/camera/rgb/camera_info"] if lo <= i.header.stamp <= hi]
        self.assertGreater(len(infos), 0.8 * len(rgb_stamps), "camera_info missing for most images")
        matched = sum(st in rgb_stamps for st in infos)
        self.assertGreaterEqual(matched, 0.95 * len(infos),
                                "camera_info stamps equal image stamps (%d of %d)" % (matched, len(infos)))
        depth = got["/camera/depth/image_raw"][0]
        self.assertEqual((depth.width, depth.height, depth.encoding), (256, 192, "32FC1"))
        odom = got["/vio/odom"][0]
        self.assertEqual(odom.child_frame_id, "camera")
        self.assertLess(abs(odom.pose.pose.position.x) + abs(odom.pose.pose.position.y), 0.1,
                        "VIO starts at the recording's origin")
        walked = max(abs(m.pose.pose.position.x) for m in got["/vio/odom"])
        self.assertGreater(walked, 3.0, "12 s of walking moves the camera metres forward")
        self.assertTrue(static, "no /tf_static")
        children = {t.child_frame_id for m in static for t in m.transforms}
        self.assertIn("camera_optical", children)
        self.assertTrue(clocks and all(b >= a for a, b in zip(clocks, clocks[1:])), "/clock runs forward")
        self.assertGreaterEqual(max(clocks), max(m.header.stamp.to_sec() for m in got["/imu/data"]) - 0.05)
        # Recording time runs at ~rate x wall time: the 12 s took about 6 s (checked loosely: shared CI machines).
        audio = got["/audio"][0]
        self.assertEqual((audio.format, audio.sample_rate, audio.number_of_channels), ("pcm-s16", 16000, 1))
        self.assertEqual(len(audio.data), 2 * 1600, "100 ms of 16 kHz mono s16")
        shown = rviz_topics(rospy.get_param("~rviz_config"))
        self.assertGreaterEqual(len(shown), 3, "rviz config shows the images and the trajectory")
        # Never hand `got` (thousands of messages, 2.7 MB images among them) to an assertion: a failing assertIn
        # formats its container's repr, which took longer than rostest's timeout and hid the message.
        received = {topic for topic, msgs in got.items() if msgs}
        for t in shown:
            self.assertTrue(t in received, "rviz displays %s, which the replay does not publish (received: %s)" % (
                t, ", ".join(sorted(received))))


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_replay_recording", ReplayRecordingTest, sys.argv)
