# One controller's answer to one simulation step.
# header.stamp: the stamp of the odometry this command answers (sim time, unique per step across
# episodes: mav_sim matches commands to steps by it); frame_id: mav_N/base_link.
std_msgs/Header header
# Rotations for this step in [-1, 1], degrees at the default scale, in the paper's signs:
# + yaw = nose right, + pitch = nose up, + roll = right wing down.
float64 yaw
float64 pitch
float64 roll
# True: detonate where the MAV is, instead of moving.
bool detonate
# True when the controller answered with inputs older than this step (the target broadcast or a
# sonar reading did not come within its target_timeout_ms, or the tracker is silent): the command
# flies on the last fix.
bool inputs_stale
