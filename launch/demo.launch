<?xml version="1.0"?>
<!-- The embedded default with the loop closed and nothing external (the README's main command, scripts/main.sh, runs
     the same scenario headless through scripts/uni_sim_trials): the curb-cut scenario of sim_trial.launch
     (config/scenarios/curb_cut.yaml), the chair's camera rendering the synthetic street it drives in:
       sim_chair_node -> sim_camera_node (phone protocol on 127.0.0.1) -> phone_receiver_node -> policy_node
       -> waypoint_controller_node -> deadman_mux_node (enable button held by scripted_joystick.py) -> sim_chair_node
     and chair_monitor_node printing what the chair receives and, at the end, the summary: frames, policy steps,
     cycles that moved the chair and zeros with their reasons, the latency by stage up to the chair's pose, what the
     chair did. The policy is a random-initialised ViNT (the real architecture, meaningless predictions: the log, the
     summary and the rviz overlay say so) unless model_file is given; it follows a topological map the rollator
     (camera at 0.40 m) recorded along the same route. The launch ends when the trial is decided or after time_limit.
       roslaunch uni_nav demo.launch [rviz:=true] [model_file:=/path/vint.pt] [time_limit:=60] [supervise:=false]
     Needs a build (scripts/setup.sh): UNI_NAV_MODELS and UNI_NAV_SCENARIOS. -->
<launch>
  <arg name="model_file" default="$(optenv UNI_NAV_MODELS)/vint_random.pt" doc="default: the random-initialised ViNT made at build time"/>
  <arg name="time_limit" default="60.0" doc="s from the trial start"/>
  <arg name="supervise" default="true" doc="end once the trial is decided (false: run until Ctrl-C)"/>
  <arg name="port" default="5650" doc="receiver port on 127.0.0.1"/>
  <arg name="press_at" default="1.0" doc="s after the policy's first waypoints the scripted enable button is pressed"/>
  <arg name="record" default="false" doc="record the trial bag (record_trial.launch)"/>
  <arg name="prefix" default="$(env HOME)/uni_nav_demo_trial" doc="trial bag prefix"/>
  <arg name="rviz" default="false"/>
  <arg name="output" default="log" doc="log | screen (the nodes' own output)"/>

  <include file="$(find uni_nav)/launch/sim_trial.launch">
    <arg name="model_file" value="$(arg model_file)"/>
    <arg name="time_limit" value="$(arg time_limit)"/>
    <arg name="supervise" value="$(arg supervise)"/>
    <arg name="port" value="$(arg port)"/>
    <arg name="press_at" value="$(arg press_at)"/>
    <arg name="record" value="$(arg record)"/>
    <arg name="prefix" value="$(arg prefix)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="output" value="$(arg output)"/>
  </include>
</launch>
