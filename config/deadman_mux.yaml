# deadman_mux_node parameters (private, ~name). Every value here is the default; copy and edit for your chair/joystick.
# Invalid values make the node refuse to start, naming the parameter. Unknown keys are refused too (misspellings).
rate: 20.0                 # Hz, output rate of cmd_vel (the chair expects >= 10 Hz)
joy_timeout: 0.25          # s since the last Joy arrived (arrival time; Joy stamps are not trusted); > 1/rate
policy_timeout: 0.5        # s since the last cmd_vel_policy arrived; > 1/rate
enable_button: 5           # Joy.buttons index of the deadman button for the policy (5 = RB on Xbox/F710 pads)
teleop_enable_button: 4    # Joy.buttons index of the deadman button for manual driving (4 = LB); -1 disables teleop
teleop_axis_linear: 1      # Joy.axes index: forward (+1 = stick up)
teleop_axis_angular: 0     # Joy.axes index: turn (+1 = stick left)
teleop_scale_linear: 0.3   # m/s at full stick
teleop_scale_angular: 0.6  # rad/s at full stick
teleop_deadzone: 0.15      # |axis| <= this is neutral; beyond it the stick pre-empts the policy
max_linear: 0.30           # m/s, forward cap on cmd_vel, whatever the source
max_reverse: 0.0           # m/s, reverse cap (0: never reverse)
max_angular: 0.6           # rad/s, turn cap
max_linear_accel: 0.5      # m/s^2 while a source is active
max_linear_decel: 1.0      # m/s^2 while a source is active (a disarm is an immediate zero)
max_angular_accel: 2.0     # rad/s^2
max_angular_decel: 3.0     # rad/s^2
actuation_threshold: 0.05  # m/s; a linear command below it would not move the chair: sent as an explicit zero
policy_stamped: false      # true: cmd_vel_policy is geometry_msgs/TwistStamped
# Stop inputs (std_msgs/Bool topics): [] = none. With topics (e.g. [camera/stale, waypoint_controller/stale]), the policy
# is blocked while any is true, silent for longer than inhibit_timeout, or never heard; re-arming needs a new press once
# clear. (The single ~inhibit_topic of earlier versions is still accepted, with a deprecation warning.)
inhibit_topics: []
inhibit_timeout: 1.0      # s, > 0
# Who may send Joy. ROS 1 has no authentication: anything on the network can publish joy with the enable button held.
joy_publishers: []         # node names whose Joy is accepted (relative: in the mux's namespace), e.g. [joystick]; [] = any
joy_device: ""             # "": Joy from the joy topic; a js_event device (/dev/input/js0): the mux reads it itself, the
                           # joy topic is not read (the mux publishes what it reads on it), joy_publishers must be []
joy_deadzone: 0.05         # joy_device only: axis dead zone, as joystick_node's deadzone
