#!/usr/bin/env python3
"""rostest checker: replays of the recorded scenario bags through the real waypoint_controller and deadman_mux
nodes; asserts on the cmd_vel stream. Scenario selected by ~scenario (see scripts/make_scenario_bags.py)."""
import os
import signal
import subprocess
import sys
import time
import unittest
import xmlrpc.client

import rosgraph
import rosnode
import rospy
import rostest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chain_recorder import CYCLE, ChainRecorder, record_measurement  # noqa: E402

MAX_LINEAR, MAX_ANGULAR, THRESHOLD = 0.30, 0.6, 0.05
JOY_TIMEOUT, POLICY_TIMEOUT, WAYPOINT_TIMEOUT = 0.25, 0.5, 1.0
CLOCK_TICK = 0.005  # rosbag play --hz=200
SLACK = 0.1  # s of scheduling slack on a loaded 2-core CI machine (timers ride on /clock from rosbag play)
# A zero from upstream of the mux (the controller stopping on stale waypoints) is decelerated by the mux at
# ~max_linear_decel (1.0 m/s^2): from 0.30 m/s that is at most 0.30 s. Disarms (release, timeouts) are immediate.
MUX_DECEL_RAMP = 0.30


class ScenarioTest(unittest.TestCase):
    scenario = None
    duration = None

    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_scenario", anonymous=True)
        cls.scenario = rospy.get_param("~scenario")
        cls.duration = float(rospy.get_param("~duration"))
        cls.rec = ChainRecorder()
        # Wait for the bag to start (sim time jumps to the bag's start) and run to its end.
        ok = cls.rec.wait_until_rel(-10.0, wall_timeout=30.0)
        assert ok, "no /clock from rosbag play within 30 s"
        cls.hook = getattr(cls, "during_" + cls.scenario, None)
        if cls.hook:
            cls.hook(cls)
        cls.rec.wait_until_rel(cls.duration - 0.2, wall_timeout=cls.duration + 30.0)

    # --- checks common to every scenario ------------------------------------------------------------------------
    def test_caps_and_threshold_everywhere(self):
        cmds = self.rec.cmds(-1e9, 1e9)
        self.assertGreater(len(cmds), 15 * self.duration, "cmd_vel must be published at 20 Hz")
        for s in cmds:
            v, w = s.msg.linear.x, s.msg.angular.z
            self.assertGreaterEqual(v, 0.0, "reverse at %.2f s" % s.rel)
            self.assertLessEqual(v, MAX_LINEAR + 1e-9, "speed cap exceeded at %.2f s" % s.rel)
            self.assertLessEqual(abs(w), MAX_ANGULAR + 1e-9, "turn cap exceeded at %.2f s" % s.rel)
            self.assertTrue(v == 0.0 or v >= THRESHOLD - 1e-9,
                            "command %.3f m/s below the actuation threshold at %.2f s" % (v, s.rel))

    def test_cmd_vel_never_silent(self):
        # The mux commands zero actively at its fixed rate; it never goes silent.
        gap = self.rec.max_gap(0.5, self.duration - 0.5)
        self.assertLess(gap, 0.25, "cmd_vel silent for %.3f s" % gap)

    def test_zero_before_first_press(self):
        presses, _ = self.rec.enable_transitions()
        # The press time is the Joy's own stamp (bag time), not when this checker happened to receive it: the mux
        # can get the press and command motion before the checker's copy of the Joy arrives. Receive times ride on
        # this checker's /clock, which may lag the mux's by a tick (5 ms at --hz=200): allow two ticks.
        first = presses[0].msg.header.stamp.to_sec() - self.rec.t0 if presses else self.duration
        for s in self.rec.cmds(-1e9, first - 2 * CLOCK_TICK):
            self.assertTrue(self.rec.is_zero(s.msg), "moving before the first press at %.2f s" % s.rel)

    def test_scenario(self):
        getattr(self, "check_" + self.scenario)()

    # --- helpers ------------------------------------------------------------------------------------------------
    def assert_zero(self, a, b, why):
        cmds = self.rec.cmds(a, b)
        self.assertGreater(len(cmds), 0, "no cmd_vel in [%.2f, %.2f]" % (a, b))
        for s in cmds:
            self.assertTrue(self.rec.is_zero(s.msg), "%s: moving at %.2f s (v=%.3f w=%.3f)" % (
                why, s.rel, s.msg.linear.x, s.msg.angular.z))

    def assert_moving(self, a, b, why, min_fraction=0.8):
        cmds = self.rec.cmds(a, b)
        self.assertGreater(len(cmds), 0, "no cmd_vel in [%.2f, %.2f]" % (a, b))
        moving = [s for s in cmds if s.msg.linear.x >= THRESHOLD]
        self.assertGreaterEqual(len(moving), min_fraction * len(cmds),
                                "%s: only %d of %d commands in [%.2f, %.2f] move" % (why, len(moving), len(cmds), a, b))

    def check_releases(self):
        """Every release of the enable button while moving: the first cmd_vel after it is zero; zero until the next
        press. Records the latency."""
        presses, releases = self.rec.enable_transitions()
        self.assertGreater(len(releases), 0)
        for r in releases:
            z, cycles = self.rec.first_zero_after(r.wall)
            self.assertIsNotNone(z, "no zero after the release at %.2f s" % r.rel)
            latency_ms = (z.wall - r.wall) * 1000.0
            record_measurement("release_to_zero", scenario=self.scenario, at=round(r.rel, 3),
                               latency_ms=round(latency_ms, 2), cycles=cycles)
            # Next cycle in the mux's view; the checker's view may interleave one cycle already in flight.
            self.assertLessEqual(cycles, 2, "release at %.2f s: zero only after %d cycles" % (r.rel, cycles))
            self.assertLess(latency_ms, (2 * CYCLE + SLACK) * 1000.0)
            nxt = min([p.rel for p in presses if p.rel > r.rel] + [self.duration])
            self.assert_zero(z.rel, nxt - 0.02, "after release at %.2f s" % r.rel)

    # --- scenarios ----------------------------------------------------------------------------------------------
    def check_press_drive_release(self):
        for a, b in [(2.0, 9.0), (11.0, 15.0), (16.5, 18.0)]:
            self.assert_moving(a + 0.5, b - 0.05, "held")
        self.check_releases()
        reasons = {s.msg.reason for s in self.rec.mux}
        self.assertIn("disarmed: enable button released", reasons)

    def check_joystick_unplugged(self):
        self.assert_moving(2.5, 6.95, "before unplug")
        last_joy = [s for s in self.rec.joy if s.rel < 8.0][-1]
        z, cycles = self.rec.first_zero_after(last_joy.wall)
        self.assertIsNotNone(z)
        latency = z.wall - last_joy.wall
        record_measurement("joy_loss_to_zero", scenario=self.scenario, latency_ms=round(latency * 1000, 2),
                           cycles=cycles)
        self.assertGreater(latency, JOY_TIMEOUT - CYCLE, "stopped before the Joy timeout: not a timeout?")
        self.assertLess(latency, JOY_TIMEOUT + CYCLE + SLACK)
        # Joy comes back at 10 s with the button still held: no motion until release (12 s) and a new press (13 s).
        self.assert_zero(z.rel, 12.95, "after joystick loss")
        self.assert_moving(13.5, self.duration - 0.3, "after release and new press")
        self.assertTrue(any("joystick timeout" in s.msg.reason for s in self.rec.mux))

    def check_policy_dies(self):
        self.assert_moving(2.5, 7.0, "before the policy dies")
        last_wp = [s for s in self.rec.wp][-1]
        z, _ = self.rec.first_zero_after(last_wp.wall)
        latency = z.wall - last_wp.wall
        record_measurement("waypoints_stop_to_zero", scenario=self.scenario, latency_ms=round(latency * 1000, 2))
        # By stamp (capture 80-120 ms before arrival) or by arrival, within waypoint_timeout.
        self.assertLess(latency, WAYPOINT_TIMEOUT + MUX_DECEL_RAMP + CYCLE + SLACK)
        self.assertGreater(latency, WAYPOINT_TIMEOUT - 0.15 - CYCLE)
        self.assert_zero(z.rel, self.duration, "after the policy died")
        self.assertTrue(any("stale waypoints" in s.msg.reason for s in self.rec.ctl))

    def check_stale_waypoints(self):
        self.assert_moving(2.5, 6.0, "fresh waypoints")
        # Captures from 6.0 s on carry stamps 1.5 s old; they arrive ~0.1 s later.
        # Stale from the capture at 6.1 s (arrives ~6.2 s); the mux decelerates at ~max_linear_decel to zero.
        self.assert_zero(6.6, 10.0, "stale stamps")
        self.assert_moving(10.6, self.duration - 0.3, "fresh again")
        self.assertTrue(any("stale waypoints (stamp" in s.msg.reason for s in self.rec.ctl))

    def check_waypoint_behind(self):
        self.assert_moving(2.5, 5.0, "forward")
        for s in self.rec.cmds(5.6, 9.0):
            self.assertEqual(s.msg.linear.x, 0.0, "driving toward a waypoint behind at %.2f s" % s.rel)
        turning = [s.msg.angular.z for s in self.rec.cmds(5.8, 9.0)]
        self.assertTrue(turning and min(turning) > 0.3, "must rotate left (waypoint behind-left): %s" % turning[:5])
        self.assert_moving(9.8, self.duration - 0.3, "forward again")

    def check_crossing_wait(self):
        self.assert_moving(2.5, 5.0, "walking")
        self.assert_zero(5.6, 11.0, "waiting at the crossing")
        # Still armed and forwarding: the zero is the policy's explicit stand-still, published at the full rate.
        states = [s.msg for s in self.rec.mux if 5.6 <= s.rel <= 11.0]
        self.assertTrue(states and all(m.armed and m.source == "policy" for m in states))
        self.assertGreaterEqual(len(self.rec.cmds(5.6, 11.0)), 18 * 5.4)
        self.assertTrue(any("stand still" in s.msg.reason for s in self.rec.ctl))
        self.assert_moving(11.6, self.duration - 0.3, "crossing")

    # --- the policy node is killed mid-run and restarted -------------------------------------------------------
    @staticmethod
    def during_kill_policy(cls):
        rec = cls.rec
        rec.wait_until_rel(5.0, wall_timeout=30.0)
        api = rosnode.get_api_uri(rosgraph.Master("/check_scenario"), "/waypoint_controller")
        code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/check_scenario")
        assert code == 1, "getPid failed"
        os.kill(pid, signal.SIGKILL)
        cls.kill_wall, cls.kill_rel = time.monotonic(), rec.now_rel()
        rec.wait_until_rel(6.5, wall_timeout=30.0)
        log = open(os.path.join(os.environ.get("ROS_HOME", "/tmp"), "restarted_waypoint_controller.log"), "w")
        cls.restarted = subprocess.Popen(["rosrun", "uni_nav", "waypoint_controller_node",
                                          "__name:=waypoint_controller"], stdout=log, stderr=subprocess.STDOUT)
        cls.restart_rel = rec.now_rel()

    @classmethod
    def tearDownClass(cls):
        p = getattr(cls, "restarted", None)
        if p is not None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()

    def check_kill_policy(self):
        self.assert_moving(2.5, 4.95, "before the kill")
        z, cycles = self.rec.first_zero_after(self.kill_wall)
        self.assertIsNotNone(z)
        latency = z.wall - self.kill_wall
        record_measurement("policy_kill_to_zero", scenario=self.scenario, latency_ms=round(latency * 1000, 2),
                           cycles=cycles)
        self.assertLess(latency, POLICY_TIMEOUT + CYCLE + SLACK)
        # Restarted at 6.5 s while the button is still held: no motion until release (9 s) and a new press (11 s).
        self.assert_zero(z.rel, 10.95, "after the policy node died and restarted")
        self.assertTrue(any("policy command timeout" in s.msg.reason for s in self.rec.mux))
        self.assert_moving(11.5, 15.0, "after a new press")


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_scenario", ScenarioTest, sys.argv)
