<?xml version="1.0"?>
<!-- rosbag record of everything a closed-loop trial's report needs (uni_trial_report; docs/trial-report.md), next to a
     running wheelchair.launch or demo.launch:
       roslaunch uni_nav record_trial.launch prefix:=/data/trials/curb_uni_1 [images:=true]
     Writes PREFIX_<date-time>.bag (rosbag's .active file while recording, renamed when it is stopped). Recorded:
     cmd_vel (what the chair received), cmd_vel_policy, joy, deadman_mux/state, waypoint_controller/state and /stale,
     waypoints, policy/path, odom, tf, tf_static, camera/camera_info, camera/stale, diagnostics, and with images:=true
     the camera's JPEG stream (about 3 MB/s). Topics are resolved in `ns` (default /, the chain's namespace) and stored
     under their full names. -->
<launch>
  <arg name="ns" default="/" doc="the chain's namespace, with a trailing slash (e.g. /chair/)"/>
  <arg name="prefix" default="$(env HOME)/uni_nav_trial" doc="bag path prefix (rosbag record -o)"/>
  <arg name="images" default="false" doc="also record camera/image_raw/compressed"/>
  <arg name="cmd_vel_topic" default="cmd_vel" doc="the chair's command topic (in ns), as in wheelchair.launch"/>
  <arg name="extra_topics" default="" doc="more topics, space-separated"/>
  <arg name="image_topic" value="$(arg ns)camera/image_raw/compressed" if="$(arg images)"/>
  <arg name="image_topic" value="" unless="$(arg images)"/>
  <node pkg="rosbag" type="record" name="record_trial" output="screen"
        args="-o $(arg prefix) --lz4 $(arg ns)$(arg cmd_vel_topic) $(arg ns)cmd_vel_policy $(arg ns)joy
              $(arg ns)deadman_mux/state $(arg ns)waypoint_controller/state $(arg ns)waypoint_controller/stale
              $(arg ns)waypoints $(arg ns)policy/path $(arg ns)odom /tf /tf_static $(arg ns)camera/camera_info
              $(arg ns)camera/stale /diagnostics $(arg image_topic) $(arg extra_topics)"/>
</launch>
