#!/usr/bin/env python3
"""rostest: every node that can move the chair refuses to start on an invalid, mistyped or unknown parameter, with
exit status 1 and a message naming the parameter."""
import signal
import subprocess
import sys
import time
import unittest

import rospy
import rostest

CASES = [
    # (node, parameter arguments, text the error must contain[, private parameters set on the server first: lists,
    # which a roscpp command line cannot give])
    ("deadman_mux_node", ["_joy_timeout:=0.0"], "~joy_timeout"),
    ("deadman_mux_node", ["_policy_timeout:=-0.5"], "~policy_timeout"),
    ("deadman_mux_node", ["_max_linear:=-0.1"], "~max_linear"),
    ("deadman_mux_node", ["_max_reverse:=-1.0"], "~max_reverse"),
    ("deadman_mux_node", ["_enable_button:=-2"], "~enable_button"),
    ("deadman_mux_node", ["_rate:=fast"], "~rate must be a number"),
    ("deadman_mux_node", ["_enable_buton:=3"], "unknown parameter ~enable_buton"),
    ("deadman_mux_node", ["_inhibit_topics:=camera/stale"], "~inhibit_topics must be a list of strings"),
    ("deadman_mux_node", [], "~inhibit_topics: an empty name", {"inhibit_topics": ["camera/stale", ""]}),
    ("deadman_mux_node", ["_inhibit_topic:=3"], "~inhibit_topic must be a string"),
    ("deadman_mux_node", ["_joy_publishers:=joystick"], "~joy_publishers must be a list of strings"),
    ("deadman_mux_node", ["_joy_device:=/dev/input/js0"], "~joy_publishers has no effect with ~joy_device",
     {"joy_publishers": ["joystick"]}),
    ("deadman_mux_node", ["_joy_deadzone:=1.5"], "~joy_deadzone"),
    ("chair_monitor_node", ["_interval:=0"], "~interval"),
    ("waypoint_controller_node", ["_mode:=pd"], "~mode"),
    ("waypoint_controller_node", ["_waypoint_timeout:=0"], "~waypoint_timeout"),
    ("waypoint_controller_node", ["_max_linear_speed:=-0.3"], "~max_linear_speed"),
    ("waypoint_controller_node", ["_actuation_threshold:=0.5"], "~actuation_threshold"),
    ("joystick_node", ["_autorepeat_rate:=0"], "~autorepeat_rate"),
    ("sim_chair_node", ["_cmd_timeout:=0"], "~cmd_timeout"),
    ("sim_chair_node", ["_max_linear_accel:=-1.0"], "~max_linear_accel"),
    ("sim_chair_node", ["_cmd_timout:=0.5"], "unknown parameter ~cmd_timout"),
    ("camera_mount.py", ["_pich:=0.1"], "unknown parameter ~pich"),
    ("camera_mount.py", ["_z:=high"], "~z must be a finite number"),
    ("scripted_joystick.py", ["_enable_button:=11"], "~enable_button"),
    ("scripted_joystick.py", ["_hold_for:=1.0"], "unknown parameter ~hold_for"),
    ("scripted_joystick.py", ["_press_after_topic:=3"], "~press_after_topic must be a string"),
    ("scripted_joystick.py", ["_retry_after:=-1.0"], "~retry_after must be >= 0"),
    ("chain_viz.py", ["_rate:=0.0"], "~rate must be > 0"),
    ("chain_viz.py", ["_frame_id:=map"], "unknown parameter ~frame_id"),
    ("sim_chair_node", ["_street_seed:=-3"], "~street_seed"),
    ("sim_chair_node", ["_street_seed:=1", "_max_step_height:=0.0"], "~max_step_height"),
    ("sim_camera_node", [], "~key_file is required"),
    ("sim_camera_node", ["_key_file:=/nonexistent.key"], "~key_file"),
    ("sim_camera_node", ["_key_file:=/nonexistent.key", "_rate:=0.0"], "~rate"),
    ("sim_camera_node", ["_key_file:=/nonexistent.key", "_render_scale:=2.0"], "render scale"),
    ("sim_camera_node", ["_seed:=-1", "_key_file:=/nonexistent.key"], "~seed"),
    ("scripted_waypoints.py", ["_track_index:=7"], "~track_index"),
    ("scripted_waypoints.py", ["_sped:=0.3"], "unknown parameter ~sped"),
    ("sim_trial_supervisor.py", ["_type:=walk"], "~type must be stop, traverse or empty"),
    ("sim_trial_supervisor.py", ["_type:=traverse"], "~traverse_length must be > 0"),
]


_RESOLVED = {}


def executable(node):
    """What `rosrun uni_nav NODE` runs (one match: rosrun_unique), looked up once per node: rosrun searches the whole
    package folder on every call."""
    if node not in _RESOLVED:
        p = subprocess.run(["rosrun", "--prefix", "echo", "uni_nav", node], capture_output=True, text=True,
                           stdin=subprocess.DEVNULL, timeout=60)
        lines = p.stdout.split()
        assert p.returncode == 0 and len(lines) == 1, "rosrun uni_nav %s: %r %s" % (node, lines, p.stderr)
        _RESOLVED[node] = lines[0]
    return _RESOLVED[node]


class BadParamsTest(unittest.TestCase):
    def test_refuse_to_start(self):
        for i, case in enumerate(CASES):
            node, args, text = case[:3]
            name = "bad_params_case_%d" % i
            for key, value in (case[3] if len(case) > 3 else {}).items():
                rospy.set_param("/%s/%s" % (name, key), value)
            try:
                p = subprocess.run([executable(node), "__name:=" + name] + args, capture_output=True,
                                   stdin=subprocess.DEVNULL, text=True, timeout=20)
            except subprocess.TimeoutExpired:
                self.fail("%s %s did not exit: it started despite the invalid parameter" % (node, args))
            out = p.stdout + p.stderr
            self.assertEqual(p.returncode, 1, "%s %s: exit %d\n%s" % (node, args, p.returncode, out))
            self.assertIn(text, out, "%s %s: message does not name the parameter\n%s" % (node, args, out))
            self.assertIn("refusing to start", out)

    def test_deprecated_inhibit_topic(self):
        """The old single ~inhibit_topic still works (one more stop input), with a deprecation warning."""
        import rosgraph
        rospy.set_param("/deprecated_key/inhibit_topics", ["waypoint_controller/stale"])
        p = subprocess.Popen([executable("deadman_mux_node"), "__name:=deprecated_key", "_inhibit_topic:=camera/stale"],
                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        master = rosgraph.Master("/check_bad_params")
        want = {"/camera/stale", "/waypoint_controller/stale"}

        def subscribed():
            _, subs, _ = master.getSystemState()
            return {t for t, nodes in subs if "/deprecated_key" in nodes} & want
        deadline = time.time() + 20
        while time.time() < deadline and p.poll() is None and subscribed() != want:
            time.sleep(0.1)
        got = subscribed()
        running = p.poll() is None
        p.send_signal(signal.SIGINT)
        try:
            _, err = p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
        self.assertTrue(running, "the mux exited on the deprecated key:\n" + err)
        self.assertEqual(got, want, "the mux's stop inputs")
        self.assertIn("~inhibit_topic is deprecated", err)

if __name__ == "__main__":
    rospy.init_node("check_bad_params")
    rostest.rosrun("uni_nav", "check_bad_params", BadParamsTest, sys.argv)
