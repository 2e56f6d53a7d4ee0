#!/usr/bin/env python3
"""rostest: the real joystick_node reading js_event records from a FIFO, feeding the real deadman_mux_node, with a
policy publishing at 20 Hz. Checks the driver (axes invalid until their first event, autorepeat rate, publish on
event, partial records, device loss, reopen) and the chain (press -> motion, joystick unplugged -> zero within the
Joy timeout, no motion after reconnect until release + new press)."""
import errno
import math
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chain_recorder import CYCLE, ChainRecorder, record_measurement  # noqa: E402

JS_BUTTON, JS_AXIS, JS_INIT = 0x01, 0x02, 0x80
JOY_TIMEOUT = 0.25


def event(value, etype, number, t_ms=0):
    return struct.pack("<IhBB", t_ms & 0xFFFFFFFF, value, etype, number)


class Fifo:
    def __init__(self, path):
        self.path, self.fd = path, None

    def open(self, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                self.fd = os.open(self.path, os.O_WRONLY | os.O_NONBLOCK)
                return True
            except OSError as e:
                if e.errno != errno.ENXIO:  # ENXIO: no reader yet
                    raise
                time.sleep(0.02)
        return False

    def write(self, data):
        os.write(self.fd, data)

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class JoystickFifoTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_joystick_fifo")
        cls.rec = ChainRecorder(t0=0.0)
        cls.diag = []
        rospy.Subscriber("/diagnostics", DiagnosticArray, lambda m: cls.diag.append((time.monotonic(), m)))
        cls.tmp = tempfile.mkdtemp(prefix="uni_nav_js_")
        cls.path = os.path.join(cls.tmp, "js0")
        os.mkfifo(cls.path)
        cls.node = subprocess.Popen(["rosrun", "uni_nav", "joystick_node", "__name:=joystick", "_device:=" + cls.path,
                                     "_autorepeat_rate:=20.0", "_reopen_backoff_max:=0.5"])
        cls.fifo = Fifo(cls.path)
        cls.policy_pub = rospy.Publisher("cmd_vel_policy", Twist, queue_size=1)
        cls.stop = False
        cls.policy_thread = threading.Thread(target=cls.publish_policy, daemon=True)
        cls.policy_thread.start()

    @classmethod
    def publish_policy(cls):
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = 0.2, 0.05
        while not cls.stop and not rospy.is_shutdown():
            cls.policy_pub.publish(cmd)
            time.sleep(0.05)

    @classmethod
    def tearDownClass(cls):
        cls.stop = True
        cls.fifo.close()
        cls.node.send_signal(signal.SIGINT)
        try:
            cls.node.wait(5)
        except subprocess.TimeoutExpired:
            cls.node.kill()

    def joys_after(self, wall):
        with self.rec.lock:
            return [s for s in self.rec.joy if s.wall > wall]

    def wait_joy(self, pred, after, timeout=2.0):
        ok = self.rec.wait_for(lambda: any(pred(s.msg) for s in self.joys_after(after)), timeout)
        return ok

    def init_state(self, enable):
        # What the kernel sends on open: every button, then axes 0..3 only (4..7 stay uninitialised for now).
        data = b"".join(event(0, JS_BUTTON | JS_INIT, b) for b in range(11))
        data += b"".join(event(0, JS_AXIS | JS_INIT, a) for a in range(4))
        data += event(1 if enable else 0, JS_BUTTON, 5)
        self.fifo.write(data)

    def moving(self, after):
        with self.rec.lock:
            return any(s.wall > after and s.msg.linear.x > 0.0 for s in self.rec.cmd)

    def test_driver_and_chain(self):
        self.assertTrue(self.fifo.open(), "joystick_node never opened the FIFO")
        t = time.monotonic()
        self.init_state(enable=False)
        self.assertTrue(self.wait_joy(lambda m: len(m.buttons) == 11, t), "no Joy after the init events")
        # Axis 7 before 4..6: those read NaN (invalid until their first event).
        t = time.monotonic()
        self.fifo.write(event(-32767, JS_AXIS, 7))
        self.assertTrue(self.wait_joy(lambda m: len(m.axes) == 8, t))
        m = [s.msg for s in self.joys_after(t) if len(s.msg.axes) == 8][0]
        self.assertTrue(all(math.isnan(a) for a in m.axes[4:7]), m.axes)
        self.assertTrue(all(a == 0.0 for a in m.axes[0:4]), m.axes)
        self.assertAlmostEqual(m.axes[7], 1.0, places=5)  # kernel -32767 = up = +1 in ROS

        # Autorepeat: no events for 2 s, Joy keeps coming at ~20 Hz.
        t = time.monotonic()
        time.sleep(2.0)
        n = len(self.joys_after(t))
        record_measurement("joystick_autorepeat", joy_per_2s=n)
        self.assertGreaterEqual(n, 34)
        self.assertLessEqual(n, 46)

        # Publish on event: a press arrives well before the next autorepeat tick would have.
        t = time.monotonic()
        self.fifo.write(event(1, JS_BUTTON, 5))
        self.assertTrue(self.wait_joy(lambda m: m.buttons[5] == 1, t))
        first = [s for s in self.joys_after(t) if s.msg.buttons[5] == 1][0]
        record_measurement("joystick_event_to_joy", latency_ms=round((first.wall - t) * 1000, 2))
        self.assertLess(first.wall - t, 0.045)
        # The chain: pressed (after the init release), stick neutral, policy fresh -> motion.
        self.assertTrue(self.rec.wait_for(lambda: self.moving(t), 2.0), "no motion after the press")

        # A record split across two writes is decoded once complete.
        t = time.monotonic()
        rec = event(12000, JS_AXIS, 3)
        self.fifo.write(rec[:3])
        time.sleep(0.1)
        self.fifo.write(rec[3:])
        self.assertTrue(self.wait_joy(lambda m: m.axes[3] < -0.3, t))

        # Unplug (the writer goes away) with the button held: Joy stops, the mux zeroes within the Joy timeout.
        time.sleep(0.5)
        self.assertTrue(self.moving(time.monotonic() - 0.2))
        t_loss = time.monotonic()
        self.fifo.close()
        z = None
        self.assertTrue(self.rec.wait_for(lambda: self.rec.first_zero_after(t_loss)[0] is not None, 2.0))
        z, cycles = self.rec.first_zero_after(t_loss)
        latency = z.wall - t_loss
        record_measurement("joystick_unplug_to_zero", latency_ms=round(latency * 1000, 2), cycles=cycles)
        self.assertLess(latency, JOY_TIMEOUT + 2 * CYCLE + 0.1)
        time.sleep(0.3)
        self.assertEqual(len(self.joys_after(t_loss + 0.1)), 0, "Joy published after the device was lost")
        def lost_reported():
            return any(w > t_loss and any(st.name.startswith("joystick") and ord(st.level) == 2 if isinstance(
                st.level, bytes) else st.level == 2 for st in d.status) for w, d in list(self.diag))
        self.assertTrue(self.rec.wait_for(lost_reported, 3.0), "no ERROR diagnostics for the lost joystick: %s" % [
            (st.name, st.level, st.message) for _, d in self.diag[-3:] for st in d.status])

        # Reconnect with the button still held: Joy resumes, but no motion until release and a new press.
        self.assertTrue(self.fifo.open(), "joystick_node did not reopen the FIFO")
        t = time.monotonic()
        self.init_state(enable=True)
        self.assertTrue(self.wait_joy(lambda m: m.buttons[5] == 1, t, timeout=3.0))
        time.sleep(1.0)
        self.assertFalse(self.moving(t), "moved after reconnect without a new press")
        t = time.monotonic()
        self.fifo.write(event(0, JS_BUTTON, 5))
        time.sleep(0.2)
        self.fifo.write(event(1, JS_BUTTON, 5))
        self.assertTrue(self.rec.wait_for(lambda: self.moving(t), 2.0), "no motion after release and new press")


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_joystick_fifo", JoystickFifoTest, sys.argv)
