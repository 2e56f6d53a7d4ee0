<?xml version="1.0"?>
<!-- The deployed chain on the wheelchair's laptop:
       phone -> phone_receiver_node -> policy_node -> waypoint_controller_node -> deadman_mux_node -> the chair
     with the joystick driver (deadman button), the robot model (robot_state_publisher + camera_mount.py) and rviz on
     request. Every topic is relative, so the whole chain can be pushed into a namespace.
       roslaunch uni_nav wheelchair.launch model_file:=/path/vint.pt topomap_dir:=/path/map key_file:=/path/phone.key
       roslaunch uni_nav wheelchair.launch model_file:=/path/nomad.pt mode:=explore key_file:=... rviz:=true
     The chair interface: geometry_msgs/Twist on $(arg cmd_vel_topic) (the chair's onboard computer), sensor_msgs/Joy
     on joy from joystick_node (or from elsewhere with use_joystick:=false). See README.md, "ROS API". -->
<launch>
  <!-- The policy -->
  <arg name="model_file" doc="TorchScript model from scripts/export_policy.py (GNM, ViNT or NoMaD); required"/>
  <arg name="use_policy" default="true" doc="start policy_node (false: waypoints come from elsewhere, e.g. a scripted
       source in the simulated trials' tests)"/>
  <arg name="goal_image" default="" doc="goal image file (navigate mode; or call policy/set_goal)"/>
  <arg name="topomap_dir" default="" doc="topological map directory from uni_topomap (exclusive with goal_image)"/>
  <arg name="goal_node" default="-1" doc="topological map goal node (-1: the last)"/>
  <arg name="mode" default="navigate" doc="navigate | explore (NoMaD only)"/>
  <arg name="policy_config" default="$(find uni_nav)/config/policy.yaml"/>
  <!-- The phone -->
  <arg name="key_file" default="" doc="pre-shared key of the phone (required for source phone)"/>
  <arg name="source" default="phone" doc="phone | opencv"/>
  <arg name="url" default="" doc="opencv source: MJPEG over HTTP, RTSP URL or /dev/videoN"/>
  <arg name="bind_address" default="0.0.0.0" doc="address the receiver listens on (the laptop's Wi-Fi address)"/>
  <arg name="port" default="5600"/>
  <arg name="receiver_config" default="$(find uni_nav)/config/phone_receiver.yaml"/>
  <!-- The robot and its camera mount (defaults: the wheelchair's phone holder, 0.80 m; the rollator's is 0.40 m) -->
  <arg name="robot_model" default="$(find uni_nav)/urdf/wheelchair.urdf" doc="plain URDF (wheelchair.urdf | rollator.urdf)"/>
  <arg name="camera_x" default="0.45"/>
  <arg name="camera_y" default="0.0"/>
  <arg name="camera_z" default="0.80"/>
  <arg name="camera_roll" default="0.0"/>
  <arg name="camera_pitch" default="0.0"/>
  <arg name="camera_yaw" default="0.0"/>
  <!-- The safety chain and the chair interface -->
  <arg name="cmd_vel_topic" default="cmd_vel" doc="geometry_msgs/Twist to the chair's controller"/>
  <arg name="use_joystick" default="true" doc="start joystick_node (false: Joy comes from elsewhere)"/>
  <arg name="joy_device" default="/dev/input/js0"/>
  <arg name="controller_mode" default="geometric" doc="geometric | reference"/>
  <arg name="mux_config" default="$(find uni_nav)/config/deadman_mux.yaml"/>
  <arg name="controller_config" default="$(find uni_nav)/config/waypoint_controller.yaml"/>
  <arg name="stop_on_stale_camera" default="true" doc="the mux blocks the policy while camera/stale is true (and,
       always, while waypoint_controller/stale is: no valid waypoints); re-arming needs a new press once clear"/>
  <arg name="rviz" default="false" doc="start rviz with rviz_config"/>
  <arg name="rviz_config" default="$(find uni_nav)/rviz/wheelchair.rviz" doc="rviz/sim.rviz for the simulation"/>
  <arg name="output" default="screen"/>

  <param name="robot_description" textfile="$(arg robot_model)"/>
  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"/>
  <node pkg="uni_nav" type="camera_mount.py" name="camera_mount" output="$(arg output)">
    <param name="x" value="$(arg camera_x)"/>
    <param name="y" value="$(arg camera_y)"/>
    <param name="z" value="$(arg camera_z)"/>
    <param name="roll" value="$(arg camera_roll)"/>
    <param name="pitch" value="$(arg camera_pitch)"/>
    <param name="yaw" value="$(arg camera_yaw)"/>
  </node>

  <include file="$(find uni_nav)/launch/phone_receiver.launch">
    <arg name="source" value="$(arg source)"/>
    <arg name="url" value="$(arg url)"/>
    <arg name="key_file" value="$(arg key_file)"/>
    <arg name="bind_address" value="$(arg bind_address)"/>
    <arg name="port" value="$(arg port)"/>
    <arg name="config" value="$(arg receiver_config)"/>
    <arg name="output" value="$(arg output)"/>
    <!-- A crashed receiver is restarted; meanwhile camera/stale is silent, which blocks the policy in the mux. -->
    <arg name="required" value="false"/>
    <arg name="respawn" value="true"/>
  </include>

  <!-- Not required: a crashed policy must not take the mux down (it commands zero and keeps the joystick's teleop);
       it is restarted, and the chair moves again only after a new press of the enable button. -->
  <node pkg="uni_nav" type="policy_node" name="policy" output="$(arg output)" respawn="true" respawn_delay="2"
        if="$(arg use_policy)">
    <rosparam command="load" file="$(arg policy_config)"/>
    <param name="model_file" value="$(arg model_file)"/>
    <param name="goal_image" value="$(arg goal_image)"/>
    <param name="topomap_dir" value="$(arg topomap_dir)"/>
    <param name="goal_node" value="$(arg goal_node)"/>
    <param name="mode" value="$(arg mode)"/>
  </node>

  <include file="$(find uni_nav)/launch/safety_chain.launch">
    <arg name="use_joystick" value="$(arg use_joystick)"/>
    <arg name="joy_device" value="$(arg joy_device)"/>
    <arg name="controller_mode" value="$(arg controller_mode)"/>
    <arg name="mux_config" value="$(arg mux_config)"/>
    <arg name="controller_config" value="$(arg controller_config)"/>
    <arg name="cmd_vel_topic" value="$(arg cmd_vel_topic)"/>
    <arg name="stop_topics" value="[camera/stale, waypoint_controller/stale]" if="$(arg stop_on_stale_camera)"/>
    <arg name="stop_topics" value="[waypoint_controller/stale]" unless="$(arg stop_on_stale_camera)"/>
    <arg name="output" value="$(arg output)"/>
  </include>

  <group if="$(arg rviz)">
    <node pkg="uni_nav" type="chain_viz.py" name="chain_viz"/>
    <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
  </group>
</launch>
