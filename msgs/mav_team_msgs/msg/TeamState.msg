# The state of many MAVs at one step in one message, on /sim/team_state: what the sim's per-MAV
# topics carry for a controller, for a controller_container, whose members would otherwise read
# three or more topics each per step (docs/topics.md, "Team topics"). Published with every step's
# per-MAV messages, and again (only the MAVs still waited for) when the sim re-sends a step.
# header.stamp: the step's stamp (that of the per-MAV messages); frame_id: map.
std_msgs/Header header
# The MavStatus fields all MAVs share at this step.
uint32 episode
uint64 seed
uint32 step
MavState[] mavs
