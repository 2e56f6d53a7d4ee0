<?xml version="1.0"?>
<!-- Replay a phone recording (MCAP) with rviz: the camera image, depth, confidence, the VIO trajectory and tf.
     roslaunch uni_nav inspect_recording.launch [file:=/path/to/recording.mcap] [rviz:=false] [rate:=2.0]
     The default file is the synthetic sample recording made at build time ($UNI_NAV_SAMPLE_RECORDING). -->
<launch>
  <arg name="file" default="$(optenv UNI_NAV_SAMPLE_RECORDING)" doc="MCAP recording (default: the synthetic sample made at build time)"/>
  <arg name="rate" default="1.0" doc="playback speed (recorded seconds per second)"/>
  <arg name="start" default="0.0" doc="seconds into the recording to begin at"/>
  <arg name="duration" default="0.0" doc="seconds to play (0: to the end)"/>
  <arg name="loop" default="true" doc="start again at the end"/>
  <arg name="profile" default="auto" doc="auto | default | none | a recording profile YAML"/>
  <arg name="decode_rgb" default="true" doc="also publish the decoded camera image (sensor_msgs/Image bgr8)"/>
  <arg name="rviz" default="true" doc="start rviz (Debian package rviz)"/>
  <arg name="required" default="true" doc="end the launch when the replay ends (or fails to open the file)"/>
  <param name="use_sim_time" value="true"/>

  <node pkg="uni_nav" type="mcap_replay_node" name="mcap_replay" output="screen" required="$(arg required)">
    <param name="file" value="$(arg file)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="start" value="$(arg start)"/>
    <param name="duration" value="$(arg duration)"/>
    <param name="loop" value="$(arg loop)"/>
    <param name="profile" value="$(arg profile)"/>
    <param name="decode_rgb" value="$(arg decode_rgb)"/>
    <param name="publish_clock" value="true"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find uni_nav)/rviz/inspect_recording.rviz"/>
</launch>
