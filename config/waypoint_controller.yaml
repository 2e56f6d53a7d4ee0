# waypoint_controller_node parameters (private, ~name). Every value here is the default.
# Invalid values make the node refuse to start, naming the parameter. Unknown keys are refused too.
rate: 20.0                       # Hz, control rate (decoupled from the ~4 Hz policy)
mode: geometric                  # geometric | reference (the visualnav pd_controller law, for A/B comparisons)
base_frame: base_link            # waypoints in another frame are transformed into it with tf2
waypoint_period: 0.25            # s between consecutive predicted waypoints (the models' 4 Hz training rate)
max_linear_speed: 0.30           # m/s cap (UNI wheelchair trials: 0.30)
actuation_threshold: 0.05        # m/s; below it the chair does not move, so the command becomes an explicit zero
max_angular_speed: 0.6           # rad/s cap
rotate_in_place_threshold: 0.785 # rad; heading error above it: turn on the spot (geometric mode)
rotate_gain: 1.5                 # rad/s per rad of heading error when turning on the spot
max_linear_accel: 0.5            # m/s^2
max_linear_decel: 1.0            # m/s^2 (faults are an immediate zero)
max_angular_accel: 2.0           # rad/s^2
max_angular_decel: 3.0           # rad/s^2
allow_reverse: false             # drive backwards toward waypoints behind (geometric mode)
waypoint_timeout: 1.0            # s; waypoints older than this by arrival time or by header stamp give zero
reference_dt: 0.25               # s; DT of the reference law (v = dx/DT, w = atan(dy/dx)/DT)
stamped: false                   # true: publish geometry_msgs/TwistStamped on cmd_vel_policy
