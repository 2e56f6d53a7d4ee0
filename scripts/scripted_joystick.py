#!/usr/bin/env python3
"""scripted_joystick.py: a joystick whose enable (deadman) button is pressed by a script, for the demo and the tests.

Publishes sensor_msgs/Joy on `joy` at ~rate (20 Hz): all axes neutral (0.0), all buttons released except
~enable_button, which is held from ~press_at s after start for ~hold s (0 = for ever), then released. With
~press_after_topic, "start" is the first message on that topic (e.g. waypoints: the operator presses once the
policy is running, as the mux refuses a press while its stop inputs block). With ~retry_after > 0 it behaves like an
operator whose press was refused: while the button is held and deadman_mux/state (~mux_state_topic) has not said
"armed" for ~retry_after s, it releases the button for ~retry_release s and presses again. The button is
seen released before the press (~press_at > 0), as deadman_mux_node requires to arm. Defaults match
config/deadman_mux.yaml (enable_button 5 = RB) and an Xbox-layout pad (8 axes, 11 buttons).
Unknown private parameters make it refuse to start (exit 1). See README.md, "ROS API".
"""
import os
import sys

import rospy
from sensor_msgs.msg import Joy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uni_nav_params import read_params as read_shared  # noqa: E402  (the scripts folder)

DEFAULTS = {"rate": 20.0, "enable_button": 5, "press_at": 1.0, "hold": 0.0, "num_axes": 8, "num_buttons": 11,
            "frame_id": "joy", "press_after_topic": "", "retry_after": 0.0, "retry_release": 0.3,
            "mux_state_topic": "deadman_mux/state"}


def read_params():
    values, problems = read_shared(DEFAULTS)
    if not problems:
        if not values["rate"] > 0:
            problems.append("~rate must be > 0 (got %g)" % values["rate"])
        if values["press_at"] < 0:
            problems.append("~press_at must be >= 0 (got %g)" % values["press_at"])
        if values["retry_after"] < 0:
            problems.append("~retry_after must be >= 0 (0 = never retry) (got %g)" % values["retry_after"])
        if not values["retry_release"] > 0:
            problems.append("~retry_release must be > 0 (got %g)" % values["retry_release"])
        if values["hold"] < 0:
            problems.append("~hold must be >= 0 (0 = for ever) (got %g)" % values["hold"])
        if values["num_axes"] < 0:
            problems.append("~num_axes must be >= 0 (got %d)" % values["num_axes"])
        if not 0 <= values["enable_button"] < values["num_buttons"]:
            problems.append("~enable_button must be in [0, ~num_buttons=%d) (got %d)" % (values["num_buttons"],
                                                                                        values["enable_button"]))
    return values, problems


def main():
    rospy.init_node("scripted_joystick")
    p, problems = read_params()
    if problems:
        for m in problems:
            rospy.logfatal("%s: %s", rospy.get_name(), m)
        rospy.logfatal("%s: refusing to start (%d parameter problem(s))", rospy.get_name(), len(problems))
        sys.exit(1)
    pub = rospy.Publisher("joy", Joy, queue_size=1)
    rate = rospy.Rate(p["rate"])
    while not rospy.is_shutdown() and rospy.Time.now().is_zero():  # sim time: wait for the first clock
        rospy.sleep(0.01)
    start = [None if p["press_after_topic"] else rospy.Time.now()]

    def first_message(_msg):
        if start[0] is None:
            start[0] = rospy.Time.now()
            rospy.loginfo("scripted_joystick: first message on %s", sub.resolved_name)

    if p["press_after_topic"]:
        sub = rospy.Subscriber(p["press_after_topic"], rospy.AnyMsg, first_message, queue_size=1)
        rospy.loginfo("scripted_joystick: the script starts at the first message on %s", sub.resolved_name)
    rospy.loginfo("scripted_joystick: button %d pressed at +%.2f s, %s", p["enable_button"], p["press_at"],
                  "held for ever" if p["hold"] == 0 else "held %.2f s" % p["hold"])
    last_armed = [None]  # ROS time the mux last said armed
    if p["retry_after"] > 0:
        try:
            from uni_nav.msg import MuxState
        except ImportError as e:
            rospy.logfatal("%s: ~retry_after needs uni_nav.msg (%s): source the devel space", rospy.get_name(), e)
            sys.exit(1)

        def on_state(msg):
            if msg.armed:
                last_armed[0] = rospy.Time.now()

        rospy.Subscriber(p["mux_state_topic"], MuxState, on_state, queue_size=10)
    was_pressed, held_since, retry_until = False, None, None
    while not rospy.is_shutdown():
        now = rospy.Time.now()
        t = (now - start[0]).to_sec() if start[0] is not None else -1.0
        pressed = t >= p["press_at"] and (p["hold"] == 0 or t < p["press_at"] + p["hold"])
        if pressed and retry_until is not None:
            if now < retry_until:
                pressed = False  # released for a moment, to press again
            else:
                retry_until = None
        if pressed and p["retry_after"] > 0 and held_since is not None:
            armed_recently = last_armed[0] is not None and (now - last_armed[0]).to_sec() < p["retry_after"]
            if (now - held_since).to_sec() >= p["retry_after"] and not armed_recently:
                rospy.loginfo("scripted_joystick: the mux did not arm for %.1f s: releasing and pressing again",
                              p["retry_after"])
                retry_until = now + rospy.Duration(p["retry_release"])
                pressed = False
        if pressed != was_pressed:
            was_pressed = pressed
            held_since = now if pressed else None
            rospy.loginfo("scripted_joystick: button %d %s", p["enable_button"], "pressed" if pressed else "released")
        msg = Joy()
        msg.header.stamp = now
        msg.header.frame_id = p["frame_id"]
        msg.axes = [0.0] * p["num_axes"]
        msg.buttons = [0] * p["num_buttons"]
        msg.buttons[p["enable_button"]] = 1 if pressed else 0
        pub.publish(msg)
        try:
            rate.sleep()
        except rospy.ROSInterruptException:
            break


if __name__ == "__main__":
    main()
