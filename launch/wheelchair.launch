<?xml version="1.0"?>
<!-- The deployed chain, split across the two computers of the wheelchair (docs/chair-side.md):
       laptop:         phone -> phone_receiver_node -> policy_node -> waypoint_controller_node  (+ robot model, rviz)
       chair computer: joystick_node -> deadman_mux_node -> the chair interface (cmd_vel)
     The mux, the last gate, runs beside the chair: if the laptop or the link to it dies, the policy's commands stop
     and the mux zeros the chair within ~policy_timeout (0.5 s). roslaunch <machine> tags say where each half runs:
       roslaunch uni_nav wheelchair.launch model_file:=/path/vint.pt topomap_dir:=/path/map key_file:=/path/phone.key
       roslaunch uni_nav wheelchair.launch model_file:=/path/nomad.pt mode:=explore key_file:=... rviz:=true
     start both halves on this machine (laptop and chair default to localhost). On the real chair, start each half on
     its own computer, so that neither depends on the other's roslaunch (a remote half started over ssh dies with it):
       chair computer: roslaunch uni_nav wheelchair.launch side:=chair
       laptop:         roslaunch uni_nav wheelchair.launch side:=laptop model_file:=... key_file:=...
     or start everything from the laptop with chair:=<address> chair_env_loader:=<env.sh on the chair> (ssh keys set
     up). Every topic is relative, so the whole chain can be pushed into a namespace; laptop_ns lets the chair half
     find the laptop's topics in another one. The chair interface: geometry_msgs/Twist on $(arg cmd_vel_topic) (the
     chair's controller, or chair_interface:=a launch file of its driver, or sim_chair:=true). See README.md, "ROS API". -->
<launch>
  <!-- The policy -->
  <arg name="model_file" default="" doc="TorchScript model from scripts/export_policy.py (GNM, ViNT or NoMaD); required
       by the laptop half"/>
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
  <!-- The two computers -->
  <arg name="side" default="all" doc="all | laptop | chair: which half this roslaunch starts"/>
  <arg name="laptop" default="localhost" doc="the laptop's address (where the receiver, policy and controller run)"/>
  <arg name="chair" default="localhost" doc="the chair computer's address (where the joystick and the mux run)"/>
  <arg name="laptop_env_loader" default="$(optenv UNI_NAV_ENV_LOADER /opt/uni_nav/env.sh)" doc="a remote laptop only:
       the env-loader there (catkin's env.sh of its uni_nav devel or install space)"/>
  <arg name="chair_env_loader" default="$(optenv UNI_NAV_ENV_LOADER /opt/uni_nav/env.sh)" doc="a remote chair only:
       the env-loader on the chair computer (catkin's env.sh of its uni_nav devel or install space)"/>
  <arg name="laptop_ns" default="" doc="chair half: the namespace of the laptop's topics (cmd_vel_policy, camera/stale,
       waypoint_controller/stale); '' = the chair half's own"/>
  <arg name="joy_direct" default="false" doc="the mux reads joy_device itself instead of joystick_node: the enable
       button never crosses the network (use_joystick is then ignored)"/>
  <arg name="sim_chair" default="false" doc="chair half: sim_chair_node as the chair (tests, benchmarks)"/>
  <arg name="chair_interface" default="" doc="chair half: a launch file to include with the chair's driver (it reads
       geometry_msgs/Twist on cmd_vel_topic); '' = none (the chair's controller subscribes itself)"/>
  <arg name="_laptop" value="$(eval side in ('all', 'laptop'))"/>
  <arg name="_chair" value="$(eval side in ('all', 'chair'))"/>
  <arg name="_lp" value="$(eval laptop_ns.rstrip('/') + '/' if laptop_ns else '')"/>

  <group if="$(arg _laptop)">
    <machine name="laptop" address="$(arg laptop)" env-loader="$(arg laptop_env_loader)" default="true"/>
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
      <arg name="use_joystick" value="false"/>
      <arg name="use_mux" value="false"/>
      <arg name="controller_mode" value="$(arg controller_mode)"/>
      <arg name="controller_config" value="$(arg controller_config)"/>
      <arg name="output" value="$(arg output)"/>
    </include>

    <group if="$(arg rviz)">
      <node pkg="uni_nav" type="chain_viz.py" name="chain_viz"/>
      <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
    </group>
  </group>

  <group if="$(arg _chair)">
    <machine name="chair" address="$(arg chair)" env-loader="$(arg chair_env_loader)" default="true"/>
    <!-- Joy: from joystick_node only (~joy_publishers), or read by the mux itself (joy_direct); from anyone when
         use_joystick:=false (Joy comes from elsewhere, e.g. a scripted joystick). -->
    <include file="$(find uni_nav)/launch/safety_chain.launch">
      <arg name="use_joystick" value="$(eval use_joystick and not joy_direct)"/>
      <arg name="use_controller" value="false"/>
      <arg name="joy_device" value="$(arg joy_device)"/>
      <arg name="mux_joy_device" value="$(eval joy_device if joy_direct else '')"/>
      <arg name="joy_publishers" value="$(eval '[joystick]' if use_joystick and not joy_direct else '[]')"/>
      <arg name="mux_config" value="$(arg mux_config)"/>
      <arg name="cmd_vel_topic" value="$(arg cmd_vel_topic)"/>
      <arg name="policy_cmd_topic" value="$(arg _lp)cmd_vel_policy"/>
      <arg name="stop_topics" value="[$(arg _lp)camera/stale, $(arg _lp)waypoint_controller/stale]"
           if="$(arg stop_on_stale_camera)"/>
      <arg name="stop_topics" value="[$(arg _lp)waypoint_controller/stale]" unless="$(arg stop_on_stale_camera)"/>
      <arg name="output" value="$(arg output)"/>
    </include>
    <node if="$(arg sim_chair)" pkg="uni_nav" type="sim_chair_node" name="sim_chair" output="$(arg output)">
      <rosparam command="load" file="$(find uni_nav)/config/sim_chair.yaml"/>
      <remap from="cmd_vel" to="$(arg cmd_vel_topic)"/>
    </node>
    <include if="$(eval chair_interface != '')" file="$(arg chair_interface)"/>
  </group>
</launch>
