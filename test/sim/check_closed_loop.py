#!/usr/bin/env python3
"""rostest checker of one simulated scenario through the whole real chain (sim_closed_loop.test):

  1. the loop runs: the sim camera streams over the phone protocol (the receiver's source is "sim_camera", frames at
     ~10 Hz), the policy publishes waypoints, the scripted button arms the mux, the chair's odometry is published
     with sane covariances and the street as markers, and "no terrain event" is latched on sim_chair/event;
  2. the overlay: the waypoints of a policy step are drawn on policy/overlay where the pinhole projection through
     camera_info and tf puts them (yellow / red dots), whatever the prediction (goal reached too);
  3. failure injection: the sim camera killed (SIGKILL) -> the mux zeroes the chair on camera/stale within the stale
     timeout; roslaunch restarts the camera and the stream comes back;
  4. the trial report: the recording is stopped (rosnode kill of rosbag record) and uni_trial_report reads the bag:
     a measured trial and the Table VI layout.
"""
import os
import signal
import subprocess
import sys
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosgraph
import rosnode
import rospy
import rostest
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "rostest"))
from chain_recorder import CYCLE, ChainRecorder, record_measurement  # noqa: E402
from uni_nav.msg import ChairEvent, Waypoints  # noqa: E402

STALE_TIMEOUT, STALE_PERIOD, SLACK = 0.5, 0.1, 0.3
YELLOW, RED = (0, 255, 255), (0, 0, 255)  # BGR, uni_nav/policy/overlay.h


class ClosedLoopTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_closed_loop", anonymous=True)
        cls.prefix = rospy.get_param("~prefix")
        cls.trial_report = rospy.get_param("~trial_report")
        cls.rviz_config = rospy.get_param("~rviz_config")
        cls.rec = ChainRecorder(t0=0.0)
        cls.lock = threading.Lock()
        cls.frames, cls.odom, cls.overlays, cls.waypoints, cls.diag = [], [], {}, {}, {}
        cls.info, cls.events, cls.street, cls.stale = None, [], None, []
        rospy.Subscriber("camera/image_raw/compressed", CompressedImage,
                         lambda m: cls.add(cls.frames, (time.monotonic(), m.header.stamp.to_sec())), queue_size=50)
        rospy.Subscriber("odom", Odometry, lambda m: cls.add(cls.odom, m), queue_size=100)
        rospy.Subscriber("policy/overlay", Image, lambda m: cls.keep(cls.overlays, m, 40), queue_size=5)
        rospy.Subscriber("waypoints", Waypoints, lambda m: cls.keep(cls.waypoints, m, 80), queue_size=20)
        rospy.Subscriber("camera/camera_info", CameraInfo, cls.on_info, queue_size=5)
        rospy.Subscriber("sim_chair/event", ChairEvent, lambda m: cls.add(cls.events, m), queue_size=5)
        rospy.Subscriber("sim_chair/street_markers", MarkerArray, cls.on_street, queue_size=1)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diag, queue_size=20)
        rospy.Subscriber("camera/stale", Bool, lambda m: cls.add(cls.stale, (time.monotonic(), m.data)), queue_size=20)
        cls.tf = tf2_ros.Buffer()
        cls.tfl = tf2_ros.TransformListener(cls.tf)

    @classmethod
    def add(cls, store, x):
        with cls.lock:
            store.append(x)

    @classmethod
    def keep(cls, store, m, n):
        """The newest n messages by header stamp (overlays and waypoints of a step share its capture stamp)."""
        with cls.lock:
            store[m.header.stamp.to_nsec()] = m
            if len(store) > n:
                del store[min(store)]

    @classmethod
    def on_info(cls, m):
        cls.info = m

    @classmethod
    def on_street(cls, m):
        cls.street = m

    @classmethod
    def on_diag(cls, m):
        for st in m.status:
            with cls.lock:
                cls.diag[st.name] = {kv.key: kv.value for kv in st.values}

    def wait(self, cond, timeout, poll=0.1):
        return self.rec.wait_for(cond, timeout, poll=poll)

    def mux_since(self, wall):
        with self.rec.lock:
            return [s for s in self.rec.mux if s.wall >= wall]

    def cmds_since(self, a, b=float("inf")):
        with self.rec.lock:
            return [s for s in self.rec.cmd if a <= s.wall <= b]

    def node_pid(self, name):
        """The pid of a running node; None while it is not registered or not answering (dead, restarting)."""
        try:
            api = rosnode.get_api_uri(rosgraph.Master("/check_closed_loop"), name, skip_cache=True)
            code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/check_closed_loop") if api else (0, "", None)
        except (OSError, xmlrpc.client.Error):
            return None
        return pid if code == 1 else None

    def receiver_diag(self):
        with self.lock:
            for name, kv in self.diag.items():
                if "source" in kv and "frames received" in kv:
                    return kv
        return {}

    # --- 2. the overlay ----------------------------------------------------------------------------------------------
    def check_overlay(self, timeout=30.0):
        """Waypoints drawn where the projection puts them, on overlays whose waypoints message was received."""
        checked, messages, reached = 0, 0, 0
        t_end = time.monotonic() + timeout
        seen = set()
        while time.monotonic() < t_end and (checked < 6 or messages < 3):
            time.sleep(0.3)
            with self.lock:
                pairs = [(k, self.overlays[k], self.waypoints[k]) for k in self.overlays if k in self.waypoints
                         and k not in seen]
            info = self.info
            if info is None:
                continue
            for k, img, wp in pairs:
                seen.add(k)
                try:
                    t = self.tf.lookup_transform(img.header.frame_id, wp.header.frame_id, rospy.Time(0))
                except tf2_ros.TransformException:
                    continue
                messages += 1
                reached += 1 if wp.reached_goal else 0
                canvas = np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, 3)
                q, tr = t.transform.rotation, t.transform.translation
                R = quat_matrix(q.x, q.y, q.z, q.w)
                fx, fy, cx, cy = info.K[0], info.K[4], info.K[2], info.K[5]
                sx = img.width / float(info.width)
                for i, p in enumerate(wp.poses):
                    pc = R.dot([p.position.x, p.position.y, p.position.z]) + [tr.x, tr.y, tr.z]
                    if pc[2] <= 0.05:
                        continue
                    u = fx * pc[0] / pc[2] + cx
                    v = fy * pc[1] / pc[2] + cy
                    ui, vi = int(round(u * sx)), int(round(v * sx))
                    if not (0 <= ui < img.width and 0 <= vi < img.height):
                        continue
                    # In the band below the frame, the text (left) and the inset (right) may cover a dot.
                    frame_h = int(round(info.height * sx))
                    band = img.height - frame_h
                    if vi >= frame_h and (ui >= img.width - band or vi < frame_h + 80):
                        continue
                    colour = tuple(int(c) for c in canvas[vi, ui])
                    want = RED if i == wp.track_index else YELLOW
                    # The tracked dot is drawn last: another waypoint under it shows red.
                    self.assertIn(colour, (want, RED), "waypoint %d of the step at %.3f s projects to (%d, %d), "
                                  "but the overlay has %s there" % (i, wp.header.stamp.to_sec(), ui, vi, colour))
                    checked += 1
        record_measurement("sim_overlay_waypoints_checked", waypoints=checked, overlays=messages,
                           reached_goal=reached)
        self.assertGreaterEqual(messages, 3, "fewer than 3 overlays with their waypoints and tf")
        self.assertGreater(checked, 0, "no waypoint projected onto the overlay canvas in %d overlays" % messages)

    # --- the scenario ----------------------------------------------------------------------------------------------
    def test_closed_loop(self):
        # 1. the loop runs
        self.assertTrue(self.wait(lambda: any(s.msg.armed and s.msg.source == "policy" for s in self.mux_since(0)),
                                  180.0), "the mux never forwarded the policy: %r"
                        % [s.msg.reason for s in self.mux_since(0)][-3:])
        t_armed = time.monotonic()
        time.sleep(3.0)
        with self.lock:
            recent = [f for f in self.frames if f[0] > t_armed]
        rate = (len(recent) - 1) / (recent[-1][0] - recent[0][0]) if len(recent) > 2 else 0.0
        self.assertGreater(rate, 7.0, "the sim camera's frames arrive at %.1f Hz (10 Hz configured)" % rate)
        self.assertTrue(self.wait(lambda: "sim_camera" in self.receiver_diag().get("source", ""), 10.0),
                        "the receiver's source is not the sim camera: %r" % self.receiver_diag().get("source"))
        with self.lock:
            odom = self.odom[-1]
            events = list(self.events)
        cov = list(odom.pose.covariance)
        self.assertLess(max(cov[i * 7] for i in range(6)), 1e-3, "odometry covariances %s" % cov[::7])
        self.assertTrue(events and events[0].kind == "", "sim_chair/event: no 'no event' message (%s)" % events)
        self.assertTrue(self.street is not None and len(self.street.markers) > 50, "no street markers")
        kinds = {m.ns for m in self.street.markers}
        for ns in ("sidewalk", "curb", "ramp", "stairs", "crosswalk"):
            self.assertIn(ns, kinds, "street markers without %s" % ns)
        record_measurement("sim_camera_stream", fps=round(rate, 2), frames=len(recent))

        # Every topic the rviz config shows is published.
        with open(self.rviz_config) as f:
            cfg = yaml.safe_load(f)
        shown = [d[k] for d in cfg["Visualization Manager"]["Displays"]
                 for k in ("Topic", "Image Topic", "Marker Topic") if k in d and d.get("Enabled", True)]
        published = {t for t, _ in rosgraph.Master("/check_closed_loop").getPublishedTopics("")}
        self.assertEqual([t for t in shown if t not in published], [], "rviz/sim.rviz shows topics nobody publishes")

        # 2. the overlay
        self.check_overlay()

        # 3. failure injection: the phone on the chair dies
        self.assertTrue(self.wait(lambda: any(s.msg.armed for s in self.mux_since(time.monotonic() - 0.2)), 30.0),
                        "not armed before the camera kill")
        pid = self.node_pid("/sim_camera")
        self.assertIsNotNone(pid, "the sim camera node does not answer")
        t_kill = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        self.assertTrue(self.wait(lambda: any(not s.msg.armed for s in self.mux_since(t_kill)), 5.0),
                        "the mux did not disarm after the camera died")
        st = next(s for s in self.mux_since(t_kill) if not s.msg.armed)
        lat = st.wall - t_kill
        record_measurement("sim_camera_kill_to_zero", latency_ms=round(lat * 1e3, 1), reason=st.msg.reason)
        self.assertLess(lat, STALE_TIMEOUT + STALE_PERIOD + 2 * CYCLE + SLACK,
                        "zero %.3f s after the camera died" % lat)
        # The receiver says the camera is stale within its timeout, and while it does the mux never arms.
        self.assertTrue(self.wait(lambda: any(w >= t_kill and v for w, v in self.stale), 2.0),
                        "camera/stale did not become true after the camera died")
        t_stale = next(w for w, v in self.stale if w >= t_kill and v)
        self.assertLess(t_stale - t_kill, STALE_TIMEOUT + STALE_PERIOD + SLACK, "camera/stale %.3f s after the kill"
                        % (t_stale - t_kill))
        time.sleep(0.5)
        z = self.cmds_since(st.wall + CYCLE, st.wall + 0.5)
        self.assertTrue(z and all(s.msg.linear.x == 0.0 and s.msg.angular.z == 0.0 for s in z),
                        "cmd_vel not zero after the disarm")
        # roslaunch restarts it; the stream comes back (and the scripted operator presses again).
        self.assertTrue(self.wait(lambda: self.node_pid("/sim_camera") not in (None, pid), 20.0, poll=0.5),
                        "the sim camera was not restarted")
        self.assertTrue(self.wait(lambda: any(w > t_stale and not v for w, v in self.stale), 30.0),
                        "camera/stale did not clear after the restart")
        t_back = next(w for w, v in self.stale if w > t_stale and not v)
        armed_stale = [s for s in self.mux_since(t_stale + CYCLE) if s.wall < t_back and s.msg.armed]
        self.assertEqual(armed_stale, [], "the mux armed while the camera was stale")
        moving = [s for s in self.cmds_since(t_stale + 2 * CYCLE, t_back) if s.msg.linear.x or s.msg.angular.z]
        self.assertEqual(moving, [], "the chair was commanded while the camera was stale")
        self.assertTrue(self.wait(lambda: any(f[0] > t_back for f in self.frames), 20.0), "no frame after the restart")
        self.assertTrue(self.wait(lambda: any(s.msg.armed for s in self.mux_since(t_back)), 30.0),
                        "the mux did not arm again after the camera came back (a new press)")

        # 4. the trial report from the recorded bag
        time.sleep(2.0)
        subprocess.run(["rosnode", "kill", "/record_trial"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=30)
        bags = []
        self.wait(lambda: bool(bags.extend(b for b in glob_bags(self.prefix) if b not in bags) or bags), 30.0, 0.5)
        self.assertTrue(bags, "no closed trial bag %s_*.bag" % self.prefix)
        r = subprocess.run([sys.executable, self.trial_report, bags[0], "--scenario", "Curb cut", "--type",
                            "traverse", "--traverse-length", "9.0", "--policy", "ViNT (random init)"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=120)
        print(r.stdout)
        self.assertEqual(r.returncode, 0, "uni_trial_report failed: %s" % r.stdout[-800:])
        self.assertIn("Success (Table VI layout: successes/trials):", r.stdout)
        self.assertRegex(r.stdout, r"Curb cut \(traverse\)\s+[01]/1")
        for b in bags:
            os.unlink(b)


def glob_bags(prefix):
    import glob
    return sorted(glob.glob(prefix + "_*.bag"))


def quat_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "sim_closed_loop", ClosedLoopTest, sys.argv)
