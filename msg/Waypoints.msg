# Waypoints predicted by a navigation policy.
#
# header.frame_id: the robot base frame (REP-105 base_link) the poses are expressed in. Another frame is accepted by the
#                  controller and transformed with tf2.
# header.stamp:    capture time of the camera observation the prediction was made from (not the publish time).
Header header
# Future poses, in metres, oldest (nearest in time) first. Consecutive poses are one policy step apart (0.25 s at 4 Hz).
# orientation may be all zero when the model predicts no heading (NoMaD).
geometry_msgs/Pose[] poses
# Which pose the controller should track.
uint8 track_index
# Distance-to-goal head of the model, in policy steps; NaN when there is none.
float32 distance
# Model that made the prediction, e.g. "gnm", "vint", "nomad".
string model
# True when the policy considers the goal reached: the controller commands zero.
bool reached_goal
