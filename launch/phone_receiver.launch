<?xml version="1.0"?>
<!-- The phone's RGB stream into ROS: phone_receiver_node (docs/phone-protocol.md).
     roslaunch uni_nav phone_receiver.launch key_file:=/path/phone.key [port:=5600] [decode_scale:=2]
     roslaunch uni_nav phone_receiver.launch key_file:=/path/phone.key web_port:=8443   (a phone's browser)
     roslaunch uni_nav phone_receiver.launch source:=opencv url:=http://phone:8080/video.mjpg
     Topics (relative): camera/image_raw/compressed, camera/image_raw, camera/camera_info, camera/stale. -->
<launch>
  <arg name="source" default="phone" doc="phone | opencv"/>
  <arg name="url" default="" doc="opencv: MJPEG over HTTP, RTSP URL or /dev/videoN"/>
  <arg name="key_file" default="" doc="pre-shared key file (source phone)"/>
  <arg name="bind_address" default="0.0.0.0"/>
  <arg name="port" default="5600"/>
  <arg name="decode_scale" default="1" doc="1, 2, 4 or 8"/>
  <arg name="calibration_file" default="" doc="camera_calibration YAML (else the phone's intrinsics)"/>
  <arg name="web_port" default="0" doc="HTTPS page + WebSocket for a phone's browser (e.g. 8443); 0 = off"/>
  <arg name="config" default="$(find uni_nav)/config/phone_receiver.yaml"/>
  <arg name="output" default="screen"/>
  <arg name="required" default="true" doc="end the launch if the receiver dies (false: see respawn)"/>
  <arg name="respawn" default="false" doc="restart the receiver if it dies (needs required:=false)"/>
  <node pkg="uni_nav" type="phone_receiver_node" name="phone_receiver" output="$(arg output)"
        required="$(arg required)" respawn="$(arg respawn)" respawn_delay="1">
    <rosparam command="load" file="$(arg config)"/>
    <param name="source" value="$(arg source)"/>
    <param name="url" value="$(arg url)"/>
    <param name="key_file" value="$(arg key_file)"/>
    <param name="bind_address" value="$(arg bind_address)"/>
    <param name="port" value="$(arg port)"/>
    <param name="decode_scale" value="$(arg decode_scale)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="web_port" value="$(arg web_port)"/>
  </node>
</launch>
