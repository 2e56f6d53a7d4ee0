#!/usr/bin/env python3
"""rostest (joy_publishers.test): a foreign Joy publisher cannot arm the deadman mux.

1. ~joy_publishers: [joystick]. This checker (node /check_joy_publishers, not in the list) publishes Joy with the
   enable button pressed and released again and again while a fresh policy command flows: the mux never arms, every
   cmd_vel is zero, and its diagnostics name the foreign publisher. The listed joystick's press then arms it (the
   test can see arming), and the foreign publisher's "released" does not disarm it.
2. ~joy_device: a second mux (namespace /direct, started here) reads a FIFO as its joystick. Foreign Joy on
   /direct/joy (pressed, released, pressed) does not arm it; a press on the device does; a release on the device gives
   a zero at once; losing the device gives a zero at once, naming the loss."""
import os
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Joy
from std_msgs.msg import Empty

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chain_recorder import CYCLE, record_measurement  # noqa: E402
from check_joystick_fifo import JS_AXIS, JS_BUTTON, JS_INIT, Fifo, event  # noqa: E402
from uni_nav.msg import MuxState  # noqa: E402

ENABLE = 5


class Stream:
    """Everything received on a topic, with the monotonic receive time."""

    def __init__(self, topic, cls):
        self.lock = threading.Lock()
        self.items = []
        self.sub = rospy.Subscriber(topic, cls, self._cb, queue_size=200, tcp_nodelay=True)

    def _cb(self, msg):
        with self.lock:
            self.items.append((time.monotonic(), msg))

    def since(self, t):
        with self.lock:
            return [(w, m) for w, m in self.items if w >= t]


def wait_for(pred, timeout, poll=0.005):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not rospy.is_shutdown():
        if pred():
            return True
        time.sleep(poll)
    return False


def moving(tw):
    return tw.linear.x != 0.0 or tw.angular.z != 0.0


class Periodic:
    """Publishes make() every 50 ms until stopped."""

    def __init__(self, pub, make):
        self.pub, self.make, self.stop = pub, make, False
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        while not self.stop and not rospy.is_shutdown():
            self.pub.publish(self.make())
            time.sleep(0.05)


def joy(held):
    m = Joy(axes=[0.0] * 8, buttons=[0] * 11)
    m.header.stamp = rospy.Time.now()
    m.buttons[ENABLE] = 1 if held else 0
    return m


class JoyPublishersTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_joy_publishers")
        cls.held = {"/joy": False, "/direct/joy": False}
        cls.pubs = []
        for ns in ("", "/direct"):
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = 0.2, 0.05
            cls.pubs.append(Periodic(rospy.Publisher(ns + "/cmd_vel_policy", Twist, queue_size=1), lambda c=cmd: c))
            topic = ns + "/joy"
            cls.pubs.append(Periodic(rospy.Publisher(topic, Joy, queue_size=1), lambda t=topic: joy(cls.held[t])))
        cls.diag = Stream("/diagnostics", DiagnosticArray)

    @classmethod
    def tearDownClass(cls):
        for p in cls.pubs:
            p.stop = True

    def foreign_presses(self, topic, state, cmd, n=4):
        """Foreign Joy: n times released 0.4 s then held 0.8 s; nothing may arm."""
        t0 = time.monotonic()
        for _ in range(n):
            self.held[topic] = False
            time.sleep(0.4)
            self.held[topic] = True
            time.sleep(0.8)
        self.held[topic] = False
        states, cmds = state.since(t0), cmd.since(t0)
        self.assertGreater(len(states), 20, "no %s state" % topic)
        self.assertGreater(len(cmds), 20, "no cmd_vel")
        armed = [m.reason for _, m in states if m.armed or m.source != "none"]
        self.assertEqual(armed, [], "a foreign Joy publisher armed the mux")
        self.assertFalse(any(moving(m) for _, m in cmds), "the chair moved on a foreign Joy")
        self.assertFalse(any(m.enable_held for _, m in states), "the mux took the foreign enable button")

    def test_1_allow_list(self):
        state, cmd = Stream("/deadman_mux/state", MuxState), Stream("/cmd_vel", Twist)
        self.assertTrue(wait_for(lambda: len(state.since(0)) > 5, 20.0), "no deadman_mux/state")
        self.foreign_presses("/joy", state, cmd)

        def names_foreigner():  # any report naming it after more than 10 rejections (the first may come sooner)
            for _, d in self.diag.since(0):
                for st in d.status:
                    vals = {kv.key: kv.value for kv in st.values}
                    if ("deadman mux" in st.name and vals.get("last foreign joy publisher") == rospy.get_name() and
                            int(vals.get("joy rejected (foreign publishers)", "0")) > 10):
                        return True
            return False
        def last_mux_diag():
            for _, d in reversed(self.diag.since(0)):
                for st in d.status:
                    if "deadman mux" in st.name:
                        return st.name, st.message, {kv.key: kv.value for kv in st.values}
            return None
        self.assertTrue(wait_for(names_foreigner, 10.0, poll=0.1),
                        "diagnostics do not name the foreign publisher %s: %r" % (rospy.get_name(), last_mux_diag()))

        # The listed joystick's press arms: the test sees arming when it happens.
        t = time.monotonic()
        press = rospy.Publisher("/press_now", Empty, queue_size=1, latch=True)
        press.publish(Empty())
        self.assertTrue(wait_for(lambda: any(moving(m) for _, m in cmd.since(t)), 5.0),
                        "the listed joystick's press did not arm the mux (reasons %r)" % [
                            m.reason for _, m in state.since(t)][-3:])
        # The foreign publisher's release does not stop it (it is not listened to at all).
        t = time.monotonic()
        self.held["/joy"] = False
        time.sleep(1.0)
        self.assertTrue(all(m.armed for _, m in state.since(t + 0.1)), "a foreign release disarmed the mux")

    def test_2_joy_device(self):
        tmp = tempfile.mkdtemp(prefix="uni_nav_mux_js_")
        path = os.path.join(tmp, "js0")
        os.mkfifo(path)
        node = subprocess.Popen(["rosrun", "uni_nav", "deadman_mux_node", "__name:=deadman_mux", "__ns:=/direct",
                                 "_joy_device:=" + path])
        try:
            self.run_device(path)
        finally:
            node.send_signal(signal.SIGINT)
            try:
                node.wait(5)
            except subprocess.TimeoutExpired:
                node.kill()

    def run_device(self, path):
        state, cmd = Stream("/direct/deadman_mux/state", MuxState), Stream("/direct/cmd_vel", Twist)
        fifo = Fifo(path)
        self.assertTrue(fifo.open(), "the mux never opened its joystick device")
        init = b"".join(event(0, JS_BUTTON | JS_INIT, b) for b in range(11))
        init += b"".join(event(0, JS_AXIS | JS_INIT, a) for a in range(8))
        fifo.write(init)
        self.assertTrue(wait_for(lambda: len(state.since(0)) > 5, 20.0), "no /direct/deadman_mux/state")
        self.foreign_presses("/direct/joy", state, cmd, n=3)
        # A press on the device arms it.
        t = time.monotonic()
        fifo.write(event(1, JS_BUTTON, ENABLE))
        self.assertTrue(wait_for(lambda: any(moving(m) for _, m in cmd.since(t)), 3.0),
                        "a press on the device did not arm (reasons %r)" % [m.reason for _, m in state.since(t)][-3:])
        time.sleep(0.5)
        # A release on the device: a zero at once, from the device thread.
        t = time.monotonic()
        fifo.write(event(0, JS_BUTTON, ENABLE))
        self.assertTrue(wait_for(lambda: any(not moving(m) for _, m in cmd.since(t)), 2.0))
        z = next(w for w, m in cmd.since(t) if not moving(m))
        record_measurement("mux_device_release_to_zero", latency_ms=round((z - t) * 1e3, 2))
        self.assertLess(z - t, 2 * CYCLE)
        # Pressed again, then the device is lost: a zero at once, naming the loss.
        time.sleep(0.3)
        t = time.monotonic()
        fifo.write(event(1, JS_BUTTON, ENABLE))
        self.assertTrue(wait_for(lambda: any(moving(m) for _, m in cmd.since(t)), 3.0), "no re-arm")
        time.sleep(0.3)
        t = time.monotonic()
        fifo.close()
        self.assertTrue(wait_for(lambda: any(not moving(m) for _, m in cmd.since(t)), 2.0))
        z = next(w for w, m in cmd.since(t) if not moving(m))
        record_measurement("mux_device_loss_to_zero", latency_ms=round((z - t) * 1e3, 2))
        self.assertLess(z - t, 2 * CYCLE, "zero %.3f s after the device went" % (z - t))
        self.assertTrue(wait_for(lambda: any("joystick lost" in m.reason for _, m in state.since(t)), 2.0),
                        "the mux does not name the lost joystick: %r" % [m.reason for _, m in state.since(t)][-3:])
        time.sleep(0.5)
        self.assertFalse(any(moving(m) for _, m in cmd.since(z + 0.01)), "moved after the device was lost")


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_joy_publishers", JoyPublishersTest, sys.argv)
