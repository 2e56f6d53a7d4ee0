#!/usr/bin/env python3
"""rostest checker of the full deployed chain (full_chain.test: wheelchair.launch + a simulated chair) on a recorded
camera stream: uni_phone_sim streams the sample recording over the phone protocol -> phone_receiver_node ->
policy_node (random-initialised ViNT on the recording's topological map) -> waypoint_controller_node ->
deadman_mux_node -> sim_chair_node. This checker is the operator: it publishes the Joy (enable button 5) itself and
runs uni_phone_sim itself, so that it can inject failures:

  1. press -> the mux forwards the policy;
  2. release -> zero on the next cycle, zero until the next press;
  3. joystick unplugged (Joy stops) -> zero after joy_timeout;
  4. stale camera (uni_phone_sim killed) -> zero (camera/stale), and after the stream is back the button still held
     does not re-arm: only a new press does;
  5. the policy node killed (SIGKILL) -> zero within the controller's waypoint_timeout (waypoint_controller/stale);
     roslaunch restarts it; with the button still held nothing moves; a new press arms again.
Throughout: cmd_vel at 20 Hz, never silent, caps and actuation threshold held. Also: every topic the rviz config
shows is published, and tf connects odom -> base_link -> camera_optical.
"""
import os
import signal
import subprocess
import sys
import threading
import time
import unittest
import xmlrpc.client

import rosgraph
import rosnode
import roslib.packages
import rospy
import rostest
import yaml
from sensor_msgs.msg import Joy
from std_msgs.msg import Bool

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chain_recorder import CYCLE, ChainRecorder, record_measurement  # noqa: E402

ENABLE_BUTTON = 5
JOY_TIMEOUT = 0.25         # config/deadman_mux.yaml
WAYPOINT_TIMEOUT = 1.0     # config/waypoint_controller.yaml
STALE_TIMEOUT = 0.5        # config/phone_receiver.yaml
STALE_PERIOD = 0.1         # 1 / stale_rate
MAX_LINEAR, MAX_ANGULAR, THRESHOLD = 0.30, 0.6, 0.05
SLACK = 0.25               # s of scheduling slack on a loaded 2-core machine (torch runs beside the chain)


def tool(name):
    found = roslib.packages.find_node("uni_nav", name)
    if not found:
        raise RuntimeError("uni_nav/%s not found" % name)
    return found[0]


class Operator:
    """The joystick in the operator's hand: Joy at 20 Hz with the enable button as set; set(plugged=False) stops it."""

    def __init__(self):
        self.pub = rospy.Publisher("joy", Joy, queue_size=1, tcp_nodelay=True)
        self.held = False
        self.plugged = True
        self.lock = threading.Lock()
        self.last_sent = None  # wall time of the last Joy
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        while not rospy.is_shutdown():
            with self.lock:
                self._publish()
            time.sleep(0.05)

    def _publish(self):
        """One Joy with the button as held now, if plugged in (the lock is held)."""
        if not self.plugged:
            return
        m = Joy(axes=[0.0] * 8, buttons=[0] * 11)
        m.header.stamp = rospy.Time.now()
        m.buttons[ENABLE_BUTTON] = 1 if self.held else 0
        self.pub.publish(m)
        self.last_sent = time.monotonic()

    def set(self, held=None, plugged=None):
        """Applies a change and publishes it at once (a joystick driver publishes on every button event)."""
        with self.lock:
            if held is not None:
                self.held = held
            if plugged is not None:
                self.plugged = plugged
            self._publish()
            return time.monotonic()


class FullChainTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_full_chain", anonymous=True)
        cls.port = int(rospy.get_param("~port"))
        cls.key_file = rospy.get_param("~key_file")
        cls.recording = rospy.get_param("~recording")
        cls.rviz_config = rospy.get_param("~rviz_config")
        cls.rec = ChainRecorder(t0=0.0)
        cls.stale = {"camera": [], "controller": []}
        rospy.Subscriber("camera/stale", Bool, lambda m: cls.stale["camera"].append((time.monotonic(), m.data)))
        rospy.Subscriber("waypoint_controller/stale", Bool,
                         lambda m: cls.stale["controller"].append((time.monotonic(), m.data)))
        cls.op = Operator()
        cls.sim = None
        cls.log = []
        cls.start_sim()

    @classmethod
    def tearDownClass(cls):
        cls.stop_sim()

    # --- the phone -----------------------------------------------------------------------------------------------
    @classmethod
    def start_sim(cls):
        cls.sim = subprocess.Popen([tool("uni_phone_sim"), cls.recording, "--key-file", cls.key_file, "--port",
                                    str(cls.port), "--loop", "--quiet"], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)

    @classmethod
    def stop_sim(cls):
        if cls.sim and cls.sim.poll() is None:
            cls.sim.send_signal(signal.SIGKILL)  # the phone vanishes: no goodbye on the connection
            cls.sim.wait(10)
        cls.sim = None

    # --- queries -------------------------------------------------------------------------------------------------
    def last_stale(self, which):
        s = self.stale[which]
        return s[-1] if s else (None, None)

    def mux_since(self, wall):
        with self.rec.lock:
            return [s for s in self.rec.mux if s.wall >= wall]

    def cmds_since(self, a, b=float("inf")):
        with self.rec.lock:
            return [s for s in self.rec.cmd if a <= s.wall <= b]

    def wait_armed(self, timeout, why):
        t0 = time.monotonic()
        ok = self.rec.wait_for(lambda: any(s.msg.armed and s.msg.source == "policy" for s in self.mux_since(t0)),
                               timeout)
        reasons = [s.msg.reason for s in self.mux_since(t0)][-3:]
        self.assertTrue(ok, "%s: the mux did not arm within %.1f s (last reasons %r)" % (why, timeout, reasons))

    def wait_clear(self, timeout, why):
        ok = self.rec.wait_for(lambda: self.last_stale("camera")[1] is False and
                               self.last_stale("controller")[1] is False, timeout, poll=0.05)
        self.assertTrue(ok, "%s: the stop inputs did not clear within %.0f s (camera %r, controller %r)" % (
            why, timeout, self.last_stale("camera")[1], self.last_stale("controller")[1]))

    def press(self, why):
        """A fresh press: released (a few Joy), then held; waits for the mux to arm."""
        self.op.set(held=False, plugged=True)
        time.sleep(0.3)
        self.op.set(held=True)
        self.wait_armed(3.0, why)

    def assert_zero_from(self, start, end, why):
        cmds = self.cmds_since(start, end)
        self.assertGreater(len(cmds), 0, "%s: no cmd_vel" % why)
        moving = [s for s in cmds if not self.rec.is_zero(s.msg)]
        self.assertEqual(moving, [], "%s: %d of %d commands move (first v=%.3f w=%.3f)" % (
            why, len(moving), len(cmds), moving[0].msg.linear.x if moving else 0, moving[0].msg.angular.z
            if moving else 0))
        armed = [s for s in self.mux_since(start) if s.wall <= end and s.msg.armed]
        self.assertEqual(armed, [], "%s: the mux armed (%s)" % (why, armed[0].msg.reason if armed else ""))

    def disarm_after(self, wall, timeout=5.0):
        """The first deadman_mux/state after a wall time that is not armed, and the first zero cmd_vel received after
        the cycle before it (the command of the same cycle). Returns (state sample, cmd sample, cycles), cycles
        counting the cmd_vel messages from the event to that zero."""
        ok = self.rec.wait_for(lambda: any(not s.msg.armed for s in self.mux_since(wall)), timeout)
        self.assertTrue(ok, "the mux did not disarm within %.1f s" % timeout)
        st = next(s for s in self.mux_since(wall) if not s.msg.armed)
        z, _ = self.first_zero_after(st.wall - CYCLE / 2)
        cycles = len(self.cmds_since(wall, z.wall))
        return st, z, cycles

    def first_zero_after(self, wall, timeout=5.0):
        """(sample, cycles) of the first zero cmd_vel received after a wall time, waiting for it up to timeout."""
        self.rec.wait_for(lambda: self.rec.first_zero_after(wall)[0] is not None, timeout)
        z, cycles = self.rec.first_zero_after(wall)
        self.assertIsNotNone(z, "no zero cmd_vel within %.1f s" % timeout)
        return z, cycles

    # --- the scenario (one test: the steps depend on each other) -------------------------------------------------
    def test_full_chain(self):
        # Start-up: the policy loads, the context fills, waypoints flow; until then a press must not arm.
        self.wait_clear(120.0, "start-up")
        t_ready = time.monotonic()
        first = self.mux_since(0.0)
        self.assertTrue(first, "no deadman_mux/state")

        # 1. press -> forwarding the policy
        self.press("first press")
        time.sleep(2.0)

        # 2. release -> zero on the next cycle, zero until the next press
        t_rel = self.op.set(held=False)
        st, z, cycles = self.disarm_after(t_rel)
        self.assertIn("released", st.msg.reason)
        record_measurement("chain_release_to_zero", latency_ms=round((z.wall - t_rel) * 1e3, 2), cycles=cycles)
        self.assertLessEqual(cycles, 2, "release: zero only after %d cycles" % cycles)
        time.sleep(1.0)
        self.assert_zero_from(z.wall, time.monotonic(), "after the release")

        # 3. joystick unplugged -> zero after the Joy timeout
        self.press("press before the unplug")
        time.sleep(1.0)
        self.op.set(plugged=False)
        t_last_joy = self.op.last_sent
        st, z, cycles = self.disarm_after(t_last_joy)
        lat = z.wall - t_last_joy
        record_measurement("chain_unplug_to_zero", latency_ms=round(lat * 1e3, 2), cycles=cycles)
        self.assertGreater(lat, JOY_TIMEOUT - CYCLE, "stopped before the Joy timeout: not the timeout?")
        self.assertLess(lat, JOY_TIMEOUT + 2 * CYCLE + SLACK)
        time.sleep(1.0)
        self.assert_zero_from(z.wall, time.monotonic(), "joystick unplugged")
        reasons = {s.msg.reason.split(" (")[0] for s in self.mux_since(z.wall)}
        self.assertIn("disarmed: joystick timeout", reasons)

        # 4. stale camera: the phone vanishes
        self.press("press after re-plugging")
        time.sleep(1.0)
        t_kill = time.monotonic()
        self.stop_sim()
        st, z, cycles = self.disarm_after(t_kill)
        lat = z.wall - t_kill
        record_measurement("chain_camera_loss_to_zero", latency_ms=round(lat * 1e3, 2), cycles=cycles,
                           reason=st.msg.reason)
        self.assertLess(lat, STALE_TIMEOUT + STALE_PERIOD + 2 * CYCLE + SLACK, "zero %.3f s after the phone went" % lat)
        self.assertTrue(self.rec.wait_for(lambda: any("/camera/stale true" in s.msg.reason
                                                      for s in self.mux_since(t_kill)), 2.0),
                        "the mux does not name the stale camera: %r" % [s.msg.reason for s in
                                                                        self.mux_since(t_kill)][-3:])
        time.sleep(1.0)
        self.assert_zero_from(z.wall, time.monotonic(), "camera stale")
        # The phone comes back while the operator still holds the button: no motion until a new press.
        self.start_sim()
        self.wait_clear(60.0, "phone back")
        t_clear = time.monotonic()
        time.sleep(2.0)
        self.assert_zero_from(z.wall, time.monotonic(), "stream back, button still held")
        self.assertTrue(self.op.held)
        self.press("new press after the camera came back")
        record_measurement("chain_camera_back_to_ready", latency_ms=round((t_clear - t_kill) * 1e3, 1))

        # 5. the policy node crashes
        time.sleep(1.0)
        pid = self.policy_pid()
        t_kill = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        st, z, cycles = self.disarm_after(t_kill)
        lat = z.wall - t_kill
        record_measurement("chain_policy_kill_to_zero", latency_ms=round(lat * 1e3, 2), cycles=cycles,
                           reason=st.msg.reason)
        self.assertLess(lat, WAYPOINT_TIMEOUT + 2 * CYCLE + SLACK, "zero %.3f s after the policy died" % lat)
        self.assertTrue(self.rec.wait_for(lambda: any("waypoint_controller/stale true" in s.msg.reason
                                                      for s in self.mux_since(t_kill)), 2.0),
                        "the mux does not name the controller's stale waypoints: %r" % [
                            s.msg.reason for s in self.mux_since(t_kill)][-3:])
        # roslaunch restarts it (respawn); waypoints flow again; the held button does not re-arm.
        self.rec.wait_for(lambda: self.last_stale("controller")[1] is True, 3.0)
        self.wait_clear(120.0, "policy restarted")
        new_pid = self.policy_pid()
        self.assertNotEqual(new_pid, pid, "the policy was not restarted")
        t_clear = time.monotonic()
        time.sleep(2.0)
        self.assert_zero_from(z.wall, time.monotonic(), "policy restarted, button still held")
        self.press("new press after the policy restart")
        record_measurement("chain_policy_restart_to_ready", latency_ms=round((t_clear - t_kill) * 1e3, 1))
        time.sleep(1.0)

        # Throughout: 20 Hz, never silent, caps and threshold.
        cmds = self.cmds_since(t_ready)
        span = cmds[-1].wall - cmds[0].wall
        self.assertGreater(len(cmds), 15 * span, "cmd_vel below 15 Hz")
        gap = max(b.wall - a.wall for a, b in zip(cmds, cmds[1:]))
        self.assertLess(gap, 0.25, "cmd_vel silent for %.3f s" % gap)
        for s in cmds:
            v, w = s.msg.linear.x, s.msg.angular.z
            self.assertTrue(0.0 <= v <= MAX_LINEAR + 1e-9 and abs(w) <= MAX_ANGULAR + 1e-9, "cap: v=%g w=%g" % (v, w))
            self.assertTrue(v == 0.0 or v >= THRESHOLD - 1e-9, "below the actuation threshold: %g" % v)

        self.check_rviz_topics()
        self.check_tf()

    def policy_pid(self):
        api = rosnode.get_api_uri(rosgraph.Master("/check_full_chain"), "/policy", skip_cache=True)
        self.assertTrue(api, "policy node not registered")
        code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/check_full_chain")
        self.assertEqual(code, 1)
        return pid

    def check_rviz_topics(self):
        with open(self.rviz_config) as f:
            cfg = yaml.safe_load(f)
        topics = []
        for d in cfg["Visualization Manager"]["Displays"]:
            for key in ("Topic", "Image Topic", "Marker Topic"):
                if key in d:
                    topics.append(d[key])
        self.assertGreaterEqual(len(topics), 5)
        published = {t for t, _ in rosgraph.Master("/check_full_chain").getPublishedTopics("")}
        missing = [t for t in topics if t not in published]
        self.assertEqual(missing, [], "rviz config shows topics nobody publishes: %s" % missing)
        self.assertTrue(rospy.has_param("/robot_description"), "no robot_description for the RobotModel display")

    def check_tf(self):
        import tf2_ros
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        for parent, child in [("odom", "base_link"), ("base_link", "camera_optical"), ("base_link", "phone_holder")]:
            ok = self.rec.wait_for(lambda: buf.can_transform(parent, child, rospy.Time(0)), 5.0, poll=0.05)
            self.assertTrue(ok, "no tf %s -> %s" % (parent, child))
        t = buf.lookup_transform("base_link", "camera_optical", rospy.Time(0)).transform.translation
        self.assertAlmostEqual(t.z, 0.80, places=3)  # the wheelchair's phone mount


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "full_chain", FullChainTest, sys.argv)
