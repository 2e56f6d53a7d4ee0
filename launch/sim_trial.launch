<?xml version="1.0"?>
<!-- One simulated closed-loop trial: the deployed chain (wheelchair.launch) on a simulated chair in the synthetic
     street, the camera seeing what the chair drives into:
       sim_chair_node (kinematic chair on the street: follows the surface, stops at an uncut curb / staircase / obstacle)
       -> tf -> sim_camera_node (renders the street from the camera on the chair, streams JPEGs over the phone
       protocol) -> phone_receiver_node -> policy_node (or scripted_waypoints.py) -> waypoint_controller_node
       -> deadman_mux_node (enable button held by scripted_joystick.py) -> cmd_vel -> sim_chair_node
     plus chair_monitor_node (what the chair receives, latency by stage, what it did), sim_trial_supervisor.py (ends
     the launch once the trial is decided or its time is up) and, with record:=true, record_trial.launch.
     The args are a scenario's (config/scenarios/*.yaml); scripts/uni_sim_trials reads a scenario and runs this with
     them, N times per scenario and model. The defaults are the curb-cut scenario (config/scenarios/curb_cut.yaml):
       roslaunch uni_nav sim_trial.launch [rviz:=true] [model_file:=/path/vint.pt]
     Needs a build (scripts/setup.sh): UNI_NAV_MODELS and UNI_NAV_SCENARIOS (the prepared goals). Wall clock only. -->
<launch>
  <!-- The scenario (defaults: curb_cut.yaml) -->
  <arg name="street_seed" default="1" doc="the synthetic street (uni_synth --seed)"/>
  <arg name="start_x" default="22.0" doc="m, the chair's start in the street's world frame (= odom)"/>
  <arg name="start_y" default="0.0"/>
  <arg name="start_yaw" default="0.0" doc="rad"/>
  <arg name="topomap_dir" default="$(optenv UNI_NAV_SCENARIOS)/curb_cut/topomap" doc="goal: a topological map"/>
  <arg name="goal_image" default="" doc="goal: an image (given, it replaces topomap_dir)"/>
  <arg name="trial_type" default="traverse" doc="stop | traverse (how the supervisor decides the trial)"/>
  <arg name="time_limit" default="60.0" doc="s from the trial start"/>
  <arg name="feature_distance" default="0.0" doc="stop trials: m from the start to the feature (0: none)"/>
  <arg name="traverse_length" default="9.0" doc="traverse trials: m to complete"/>
  <arg name="rest_time" default="1.0" doc="s of zero command that make a rest"/>
  <!-- The chair and its camera -->
  <arg name="camera_x" default="0.45"/>
  <arg name="camera_y" default="0.0"/>
  <arg name="camera_z" default="0.80" doc="m: the wheelchair's phone holder (the rollator's: 0.40)"/>
  <arg name="camera_roll" default="0.0"/>
  <arg name="camera_pitch" default="0.0" doc="rad, positive: tilted down"/>
  <arg name="camera_yaw" default="0.0"/>
  <arg name="camera_rate" default="10.0" doc="Hz of the simulated phone camera"/>
  <arg name="camera_width" default="640"/>
  <arg name="camera_height" default="360"/>
  <arg name="render_scale" default="0.5" doc="the image is cast at this fraction of its size, resized bilinearly"/>
  <!-- The policy -->
  <arg name="waypoints" default="policy" doc="policy | scripted (scripted_waypoints.py instead of policy_node)"/>
  <arg name="model_file" default="$(optenv UNI_NAV_MODELS)/vint_random.pt" doc="default: the random-initialised ViNT"/>
  <arg name="scripted_speed" default="0.3" doc="scripted waypoints: m/s"/>
  <arg name="scripted_stop_after" default="-1.0" doc="scripted waypoints: m travelled before predicting a stand-still (&lt; 0: never)"/>
  <!-- The run -->
  <arg name="port" default="5650" doc="receiver port on 127.0.0.1"/>
  <arg name="key_file" default="$(find uni_nav)/test/data/phone_test.key" doc="the simulation's pre-shared key (test only)"/>
  <arg name="press_at" default="1.0" doc="s after the first waypoints the scripted enable button is pressed"/>
  <arg name="record" default="false" doc="record the trial bag (record_trial.launch)"/>
  <arg name="prefix" default="$(env HOME)/uni_nav_sim_trial" doc="trial bag prefix (rosbag record -o)"/>
  <arg name="supervise" default="true" doc="end the launch once the trial is decided (false: run until Ctrl-C)"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find uni_nav)/rviz/sim.rviz"/>
  <arg name="output" default="log" doc="log | screen (the nodes' own output)"/>
  <arg name="use_policy" value="$(eval waypoints == 'policy')"/>

  <include file="$(find uni_nav)/launch/wheelchair.launch">
    <arg name="model_file" value="$(arg model_file)"/>
    <arg name="use_policy" value="$(arg use_policy)"/>
    <arg name="topomap_dir" value="$(eval '' if arg('goal_image') else arg('topomap_dir'))"/>
    <arg name="goal_image" value="$(arg goal_image)"/>
    <arg name="key_file" value="$(arg key_file)"/>
    <arg name="bind_address" value="127.0.0.1"/>
    <arg name="port" value="$(arg port)"/>
    <arg name="use_joystick" value="false"/>
    <arg name="camera_x" value="$(arg camera_x)"/>
    <arg name="camera_y" value="$(arg camera_y)"/>
    <arg name="camera_z" value="$(arg camera_z)"/>
    <arg name="camera_roll" value="$(arg camera_roll)"/>
    <arg name="camera_pitch" value="$(arg camera_pitch)"/>
    <arg name="camera_yaw" value="$(arg camera_yaw)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="rviz_config" value="$(arg rviz_config)"/>
    <arg name="output" value="$(arg output)"/>
  </include>

  <node pkg="uni_nav" type="scripted_waypoints.py" name="scripted_waypoints" output="$(arg output)"
        unless="$(arg use_policy)">
    <param name="speed" value="$(arg scripted_speed)"/>
    <param name="stop_after" value="$(arg scripted_stop_after)"/>
  </node>
  <node pkg="uni_nav" type="sim_chair_node" name="sim_chair" output="$(arg output)">
    <rosparam command="load" file="$(find uni_nav)/config/sim_chair.yaml"/>
    <param name="street_seed" value="$(arg street_seed)"/>
    <param name="initial_x" value="$(arg start_x)"/>
    <param name="initial_y" value="$(arg start_y)"/>
    <param name="initial_yaw" value="$(arg start_yaw)"/>
  </node>
  <node pkg="uni_nav" type="sim_camera_node" name="sim_camera" output="$(arg output)" respawn="true" respawn_delay="1">
    <rosparam command="load" file="$(find uni_nav)/config/sim_camera.yaml"/>
    <param name="seed" value="$(arg street_seed)"/>
    <param name="rate" value="$(arg camera_rate)"/>
    <param name="width" value="$(arg camera_width)"/>
    <param name="height" value="$(arg camera_height)"/>
    <param name="render_scale" value="$(arg render_scale)"/>
    <param name="port" value="$(arg port)"/>
    <param name="key_file" value="$(arg key_file)"/>
  </node>
  <node pkg="uni_nav" type="scripted_joystick.py" name="scripted_joystick" output="$(arg output)">
    <param name="press_at" value="$(arg press_at)"/>
    <param name="press_after_topic" value="waypoints"/>
    <!-- As an operator would: a refused press (e.g. the policy not yet delivering) is released and pressed again. -->
    <param name="retry_after" value="2.0"/>
  </node>
  <node pkg="uni_nav" type="chair_monitor_node" name="chair_monitor" output="screen">
    <remap from="mux_state" to="deadman_mux/state"/>
    <remap from="controller_state" to="waypoint_controller/state"/>
  </node>
  <node pkg="uni_nav" type="sim_trial_supervisor.py" name="sim_trial_supervisor" output="screen" required="true"
        if="$(arg supervise)">
    <param name="type" value="$(arg trial_type)"/>
    <param name="time_limit" value="$(arg time_limit)"/>
    <param name="feature_distance" value="$(arg feature_distance)"/>
    <param name="traverse_length" value="$(arg traverse_length)"/>
    <param name="rest_time" value="$(arg rest_time)"/>
  </node>
  <include file="$(find uni_nav)/launch/record_trial.launch" if="$(arg record)">
    <arg name="prefix" value="$(arg prefix)"/>
    <arg name="extra_topics" value="/sim_chair/event"/>
  </include>
</launch>
