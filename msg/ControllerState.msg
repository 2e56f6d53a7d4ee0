# State of waypoint_controller_node, published every control cycle on ~state.
Header header
# "geometric" or "reference".
string mode
# Why the command is what it is, e.g. "tracking", "stale waypoints (arrival 1.20 s > 1.00 s)", "goal reached".
string reason
# Tracked waypoint in the base frame (m); NaN when none.
float64 target_x
float64 target_y
# Heading error atan2(y, x) of the tracked waypoint (rad); NaN when none.
float64 heading_error
# Speed the prediction asks for: tracked waypoint distance over its time horizon (m/s); NaN when none.
float64 speed_demand
# Age of the waypoints by arrival time and by header stamp (s); NaN when none arrived.
float64 arrival_age
float64 stamp_age
# The command published on cmd_vel_policy this cycle (m/s, rad/s).
float64 linear
float64 angular
