# A MAV's signal to its teammates for one step (beyond the paper: section VI.C), published by its
# mav_controller on /mav_N/signal when it answers the step, for a genome that signals. Teammates
# hear it at the next step, within the settings' signals.range_gu and unless the seeded loss
# drops it (docs/model.md "Signals between teammates"). The sim does not relay it.
# header.stamp: the stamp of the odometry the step's command answers; frame_id: map.
std_msgs/Header header
uint32 mav_id
# The episode and step it was sent at (the MAV's MavStatus of that step).
uint32 episode
uint64 seed
uint32 step
# Explicit protocol: where the MAV was at the start of the step (map frame, GU) and whether it was
# within signals.attack_radius_gu of the target fix it flew at.
geometry_msgs/Point position
bool attacking
# Self-organised signal outputs in [-1, 1] (0 for an architecture without them); their meaning is
# evolution's.
float64[] values
