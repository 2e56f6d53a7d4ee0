# State of deadman_mux_node, published every output cycle on ~state.
Header header
# Selected source of the command sent on cmd_vel this cycle: "none", "policy" or "teleop".
string source
# True while policy commands are allowed to pass (enable button pressed with a valid press and held since).
bool armed
# Why the output is what it is, e.g. "forwarding policy", "disarmed: enable button released".
string reason
# Seconds since the last Joy / last policy command arrived (arrival time, not header stamp); NaN if none arrived yet.
float64 joy_age
float64 policy_age
# Whether the last Joy showed the enable button held.
bool enable_held
# The command sent on cmd_vel this cycle (m/s, rad/s).
float64 linear
float64 angular
