<?xml version="1.0"?>
<!-- Replay a phone recording (MCAP) or a bag with rviz: the camera image, depth, confidence, the VIO trajectory and tf;
     with model_file, also through the policy (predicted path, samples and the waypoint overlay).
     roslaunch uni_nav inspect_recording.launch [file:=/path/to/recording.mcap] [rviz:=false] [rate:=2.0]
     roslaunch uni_nav inspect_recording.launch model_file:=$UNI_NAV_MODELS/vint_random.pt topomap_dir:=/path/map
     roslaunch uni_nav inspect_recording.launch bag:=/path/trial.bag model_file:=... image_topic:=/camera/image_raw/compressed
     The default file is the synthetic sample recording made at build time ($UNI_NAV_SAMPLE_RECORDING). A recording
     has no robot: the policy's waypoints are given in the camera's body frame (policy_base_frame, x forward, z up:
     parallel to the ground, at the phone's height) unless the input's tf has a base_link. -->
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
  <arg name="bag" default="" doc="a ROS bag to play instead of the MCAP file (rosbag play --clock)"/>
  <arg name="model_file" default="" doc="TorchScript policy (scripts/export_policy.py): run the policy on the images"/>
  <arg name="topomap_dir" default="$(optenv UNI_NAV_SAMPLE_TOPOMAP)" doc="the policy's topological map (default: the sample's)"/>
  <arg name="goal_image" default="" doc="a goal image instead of the map (set topomap_dir:='')"/>
  <arg name="mode" default="navigate" doc="navigate | explore (NoMaD)"/>
  <arg name="image_topic" default="/camera/rgb/image_raw/compressed" doc="the policy's input (sensor_msgs/CompressedImage)"/>
  <arg name="camera_info_topic" default="/camera/rgb/camera_info"/>
  <arg name="policy_base_frame" default="camera" doc="frame of the waypoints (the camera body frame; base_link on a robot bag)"/>
  <param name="use_sim_time" value="true"/>

  <node if="$(eval bag != '')" pkg="rosbag" type="play" name="player" output="screen" required="$(arg required)"
        args="--clock -d 1 -r $(arg rate) -s $(arg start) $(arg bag)"/>
  <node if="$(eval bag == '')" pkg="uni_nav" type="mcap_replay_node" name="mcap_replay" output="screen" required="$(arg required)">
    <param name="file" value="$(arg file)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="start" value="$(arg start)"/>
    <param name="duration" value="$(arg duration)"/>
    <param name="loop" value="$(arg loop)"/>
    <param name="profile" value="$(arg profile)"/>
    <param name="decode_rgb" value="$(arg decode_rgb)"/>
    <param name="publish_clock" value="true"/>
  </node>

  <node if="$(eval model_file != '')" pkg="uni_nav" type="policy_node" name="policy" output="screen">
    <rosparam command="load" file="$(find uni_nav)/config/policy.yaml"/>
    <param name="model_file" value="$(arg model_file)"/>
    <param name="topomap_dir" value="$(arg topomap_dir)"/>
    <param name="goal_image" value="$(arg goal_image)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="base_frame" value="$(arg policy_base_frame)"/>
    <remap from="camera/image_raw/compressed" to="$(arg image_topic)"/>
    <remap from="camera/camera_info" to="$(arg camera_info_topic)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find uni_nav)/rviz/inspect_recording.rviz"/>
</launch>
