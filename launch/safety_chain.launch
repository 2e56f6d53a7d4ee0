<?xml version="1.0"?>
<!-- The motion-safety chain: [joystick_node] -> deadman_mux_node <- waypoint_controller_node <- waypoints.
     Topics (relative, so the chain can be pushed into a namespace): joy, waypoints, cmd_vel_policy, cmd_vel.
     wheelchair.launch includes it twice: the controller on the laptop, the joystick and the mux on the chair. -->
<launch>
  <arg name="use_joystick" default="true" doc="start joystick_node (false: Joy comes from elsewhere, e.g. a bag)"/>
  <arg name="joy_device" default="/dev/input/js0" doc="js_event device (or FIFO) read by joystick_node"/>
  <arg name="use_controller" default="true" doc="start waypoint_controller_node (false: cmd_vel_policy comes from elsewhere)"/>
  <arg name="mux_config" default="$(find uni_nav)/config/deadman_mux.yaml"/>
  <arg name="controller_config" default="$(find uni_nav)/config/waypoint_controller.yaml"/>
  <arg name="joystick_config" default="$(find uni_nav)/config/joystick.yaml"/>
  <arg name="controller_mode" default="geometric" doc="geometric | reference"/>
  <arg name="waypoints_topic" default="waypoints" doc="uni_nav/Waypoints from the policy"/>
  <arg name="cmd_vel_topic" default="cmd_vel" doc="geometry_msgs/Twist to the chair's controller"/>
  <arg name="stop_topics" default="[]" doc="the mux's stop inputs (std_msgs/Bool), a YAML list (e.g. [camera/stale, waypoint_controller/stale])"/>
  <arg name="use_mux" default="true" doc="start deadman_mux_node (false: the laptop's half of wheelchair.launch)"/>
  <arg name="policy_cmd_topic" default="cmd_vel_policy" doc="the mux's policy input (the controller's output)"/>
  <arg name="joy_publishers" default="[]" doc="node names whose Joy the mux accepts, a YAML list ([]: any; e.g. [joystick])"/>
  <arg name="mux_joy_device" default="" doc="the mux reads this js_event device itself (then use_joystick:=false); '' = Joy from the joy topic"/>
  <arg name="output" default="log" doc="screen | log"/>

  <node if="$(arg use_joystick)" pkg="uni_nav" type="joystick_node" name="joystick" output="$(arg output)">
    <rosparam command="load" file="$(arg joystick_config)"/>
    <param name="device" value="$(arg joy_device)"/>
  </node>

  <node if="$(arg use_controller)" pkg="uni_nav" type="waypoint_controller_node" name="waypoint_controller"
        output="$(arg output)">
    <rosparam command="load" file="$(arg controller_config)"/>
    <param name="mode" value="$(arg controller_mode)"/>
    <remap from="waypoints" to="$(arg waypoints_topic)"/>
  </node>

  <node if="$(arg use_mux)" pkg="uni_nav" type="deadman_mux_node" name="deadman_mux" output="$(arg output)"
        required="true">
    <rosparam command="load" file="$(arg mux_config)"/>
    <rosparam param="inhibit_topics" subst_value="true">$(arg stop_topics)</rosparam>
    <rosparam param="joy_publishers" subst_value="true">$(arg joy_publishers)</rosparam>
    <param name="joy_device" value="$(arg mux_joy_device)"/>
    <remap from="cmd_vel" to="$(arg cmd_vel_topic)"/>
    <remap from="cmd_vel_policy" to="$(arg policy_cmd_topic)"/>
  </node>
</launch>
