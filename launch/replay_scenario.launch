<?xml version="1.0"?>
<!-- The main job until the full chain exists: replay a recorded scenario (Joy + policy waypoints) through the real
     waypoint controller and deadman mux, and print what the chair would have received, once per second. -->
<launch>
  <arg name="bag" default="$(find uni_nav)/test/data/demo.bag" doc="bag with /joy and /waypoints"/>
  <arg name="rate" default="1.0" doc="playback rate (rosbag play -r)"/>
  <arg name="controller_mode" default="geometric"/>
  <param name="use_sim_time" value="true"/>

  <include file="$(find uni_nav)/launch/safety_chain.launch">
    <arg name="use_joystick" value="false"/>
    <arg name="controller_mode" value="$(arg controller_mode)"/>
  </include>

  <node pkg="uni_nav" type="chair_monitor_node" name="chair_monitor" output="screen">
    <remap from="mux_state" to="deadman_mux/state"/>
    <remap from="controller_state" to="waypoint_controller/state"/>
  </node>

  <!-- -d: let the nodes subscribe before the first message; required: the job ends with the bag. -->
  <node pkg="rosbag" type="play" name="player" required="true" output="log"
        args="--clock --hz=200 -d 1.5 -r $(arg rate) $(arg bag)"/>
</launch>
