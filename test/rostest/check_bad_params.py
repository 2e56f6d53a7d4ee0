#!/usr/bin/env python3
"""rostest: every node that can move the chair refuses to start on an invalid, mistyped or unknown parameter, with
exit status 1 and a message naming the parameter."""
import os
import subprocess
import sys
import unittest

import rospkg
import rospy
import rostest

CASES = [
    # (node, parameter arguments, text the error must contain)
    ("deadman_mux_node", ["_joy_timeout:=0.0"], "~joy_timeout"),
    ("deadman_mux_node", ["_policy_timeout:=-0.5"], "~policy_timeout"),
    ("deadman_mux_node", ["_max_linear:=-0.1"], "~max_linear"),
    ("deadman_mux_node", ["_max_reverse:=-1.0"], "~max_reverse"),
    ("deadman_mux_node", ["_enable_button:=-2"], "~enable_button"),
    ("deadman_mux_node", ["_rate:=fast"], "~rate must be a number"),
    ("deadman_mux_node", ["_enable_buton:=3"], "unknown parameter ~enable_buton"),
    ("deadman_mux_node", ["_inhibit_topics:=camera/stale"], "~inhibit_topics must be a list of strings"),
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


class BadParamsTest(unittest.TestCase):
    def test_refuse_to_start(self):
        for i, (node, args, text) in enumerate(CASES):
            name = "bad_params_case_%d" % i
            try:
                # The Python nodes directly: rosrun finds several copies of them (source, devel, build tree).
                cmd = ["/usr/bin/python3", os.path.join(rospkg.RosPack().get_path("uni_nav"), "scripts", node)] \
                    if node.endswith(".py") else ["rosrun", "uni_nav", node]
                p = subprocess.run(cmd + ["__name:=" + name] + args, capture_output=True,
                                   text=True, timeout=20)
            except subprocess.TimeoutExpired:
                self.fail("%s %s did not exit: it started despite the invalid parameter" % (node, args))
            out = p.stdout + p.stderr
            self.assertEqual(p.returncode, 1, "%s %s: exit %d\n%s" % (node, args, p.returncode, out))
            self.assertIn(text, out, "%s %s: message does not name the parameter\n%s" % (node, args, out))
            self.assertIn("refusing to start", out)


if __name__ == "__main__":
    rospy.init_node("check_bad_params")
    rostest.rosrun("uni_nav", "check_bad_params", BadParamsTest, sys.argv)
