# A simulated chair met something it cannot drive over (sim_chair_node's ~event, latched; include/uni_nav/terrain.h):
# the trial has failed and the chair stopped there. At most one per run of the chair. A chair on a street first
# publishes one with an empty kind: no event (yet).
Header header                 # stamp: when; frame_id: the odometry frame of the positions below
string kind                   # "uncut_curb" (a wheel over a step higher than ~max_step_height), "staircase", "obstacle"; "": none
string contact                # the wheel ("front_left_caster", ...)
geometry_msgs/Point position  # the wheel's contact point (z: the surface height there)
float64 step_height           # m, signed (negative: down), for uncut_curb; 0 otherwise
geometry_msgs/Pose2D chair    # the chair's base pose (x, y, theta = yaw) there
string detail                 # the whole story in words
