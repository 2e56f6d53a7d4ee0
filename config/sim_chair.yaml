# sim_chair_node parameters (private, ~name). Every value here is the default; copy and edit for another chair.
# Invalid values make the node refuse to start, naming the parameter. Unknown keys are refused too (misspellings).
# The model: a kinematic unicycle driven by the chair's own controller (caps, ramps, dead band, command timeout).
rate: 50.0                 # Hz, odometry and tf output rate (and integration checkpoints; see max_step)
odom_frame: odom           # header.frame_id of odom and the parent of the tf
base_frame: base_link      # child_frame_id of odom and the child of the tf (REP-105: on the ground, x forward)
publish_tf: true           # publish tf odom -> base_link
initial_x: 0.0             # m, start pose in odom_frame
initial_y: 0.0             # m
initial_yaw: 0.0           # rad
max_linear_speed: 1.5      # m/s, the chair's forward cap (a power chair's top speed, ~5.4 km/h), > 0
max_reverse_speed: 0.6     # m/s, reverse cap (magnitude), >= 0 (0: never reverses)
max_angular_speed: 1.5     # rad/s, turn cap (both directions), > 0
max_linear_accel: 0.8      # m/s^2, ramp up of |linear|, > 0
max_linear_decel: 1.2      # m/s^2, ramp down of |linear| (also the stop after a timeout), > 0
max_angular_accel: 2.5     # rad/s^2, > 0
max_angular_decel: 3.0     # rad/s^2, > 0
cmd_timeout: 0.5           # s without cmd_vel after which the chair decelerates to rest, as the chair's controller does
linear_dead_band: 0.0      # m/s; |cmd_vel linear.x| below it is taken as zero (0: none), in [0, max_linear_speed)
angular_dead_band: 0.0     # rad/s; |cmd_vel angular.z| below it is taken as zero (0: none), in [0, max_angular_speed)
max_step: 0.01             # s, longest integration step (each output period is subdivided), > 0
# The synthetic street (docs/closed-loop-simulation.md); without it (street_seed -1) the ground is flat, nothing stops
# the chair, and odom's z, roll and pitch stay 0:
street_seed: -1            # the street to drive on (uni_synth --seed, >= 0; its world frame is odom_frame); -1: none
street_length: 500.0       # m of street laid out along x from the origin (as sim_camera_node's ~street_length)
max_step_height: 0.04      # m: a wheel whose contact height changes more than this within one step went over an edge
                           # (an uncut curb: 0.12-0.15 m; a curb cut's slope changes it by < 1 mm per step), > 0
street_markers: true       # publish the street as rviz markers on ~street_markers (latched)
street_markers_radius: 80.0  # m (in x) around initial_x, (0, 260]
