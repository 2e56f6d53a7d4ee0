<?xml version="1.0"?>
<!-- The embedded default with the loop closed and nothing external (the README's main command runs it headless):
       uni_phone_sim (the synthetic sample recording, looped, over the phone protocol on 127.0.0.1)
       -> phone_receiver_node -> policy_node -> waypoint_controller_node -> deadman_mux_node (enable button held by
       scripted_joystick.py, blocked while camera/stale) -> sim_chair_node (kinematic chair: odom + tf)
     and chair_monitor_node printing what the chair receives and, at the end, the summary: frames, policy steps,
     commands forwarded and zeroed with their reasons, and the camera-frame-to-cmd_vel latency by stage.
     The policy is a random-initialised ViNT (the real architecture, meaningless predictions: the log, the summary and
     the rviz overlay say so) unless model_file is given; it follows a topological map of the same recording.
       roslaunch uni_nav demo.launch [rviz:=true] [duration:=30] [model_file:=/path/vint.pt] [press_at:=3]
     Needs a build (scripts/setup.sh): UNI_NAV_SAMPLE_RECORDING, UNI_NAV_SAMPLE_TOPOMAP and UNI_NAV_MODELS. -->
<launch>
  <arg name="model_file" default="$(optenv UNI_NAV_MODELS)/vint_random.pt" doc="default: the random-initialised ViNT made at build time"/>
  <arg name="topomap_dir" default="$(optenv UNI_NAV_SAMPLE_TOPOMAP)" doc="default: the sample recording's map"/>
  <arg name="goal_image" default="" doc="a goal image instead of the map (set topomap_dir:='')"/>
  <arg name="mode" default="navigate"/>
  <arg name="recording" default="$(optenv UNI_NAV_SAMPLE_RECORDING)" doc="MCAP recording streamed by uni_phone_sim"/>
  <arg name="port" default="5650" doc="receiver port on 127.0.0.1"/>
  <arg name="key_file" default="$(find uni_nav)/test/data/phone_test.key" doc="the demo's pre-shared key (test only)"/>
  <arg name="press_at" default="1.0" doc="s after the policy's first waypoints the scripted enable button is pressed"/>
  <arg name="hold" default="0.0" doc="s it is held (0: for ever)"/>
  <arg name="duration" default="0.0" doc="s of cmd_vel after which the demo ends with its summary (0: until Ctrl-C)"/>
  <arg name="rviz" default="false"/>
  <arg name="output" default="log" doc="log | screen (the nodes' own output)"/>

  <include file="$(find uni_nav)/launch/wheelchair.launch">
    <arg name="model_file" value="$(arg model_file)"/>
    <arg name="topomap_dir" value="$(arg topomap_dir)"/>
    <arg name="goal_image" value="$(arg goal_image)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="key_file" value="$(arg key_file)"/>
    <arg name="bind_address" value="127.0.0.1"/>
    <arg name="port" value="$(arg port)"/>
    <arg name="use_joystick" value="false"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="output" value="$(arg output)"/>
  </include>

  <node pkg="uni_nav" type="uni_phone_sim" name="phone_sim" output="$(arg output)"
        args="$(arg recording) --key-file $(arg key_file) --port $(arg port) --loop --quiet"/>
  <node pkg="uni_nav" type="scripted_joystick.py" name="scripted_joystick" output="$(arg output)">
    <param name="press_at" value="$(arg press_at)"/>
    <param name="hold" value="$(arg hold)"/>
    <param name="press_after_topic" value="waypoints"/>
    <!-- As an operator would: a refused press (e.g. the policy not yet delivering) is released and pressed again. -->
    <param name="retry_after" value="2.0"/>
  </node>
  <node pkg="uni_nav" type="sim_chair_node" name="sim_chair" output="$(arg output)">
    <rosparam command="load" file="$(find uni_nav)/config/sim_chair.yaml"/>
  </node>
  <node pkg="uni_nav" type="chair_monitor_node" name="chair_monitor" output="screen" required="true">
    <param name="duration" value="$(arg duration)"/>
    <remap from="mux_state" to="deadman_mux/state"/>
    <remap from="controller_state" to="waypoint_controller/state"/>
  </node>
</launch>
