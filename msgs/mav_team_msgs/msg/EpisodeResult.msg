# Published by mav_sim at the end of every episode; same content as `mav-evolve episode`.
std_msgs/Header header
uint32 episode
uint64 seed
# The target was neutralised (the paper's target: a detonation within 15 GU of its centre).
bool success
uint32 steps
# False when nothing detonated; closest_detonation_gu and energy_retained_fu are then 0.
bool has_detonation
# Distance from the target centre of the detonation closest to it, GU.
float64 closest_detonation_gu
# Energy of that MAV when it detonated, FU.
uint32 energy_retained_fu
MavResult[] mavs
# Lockstep: steps at which a flying MAV flew the default command because its controller did not
# answer in time (summed over MAVs). 0 means the episode is the model's, equal to offline; more
# means it is not, and the launcher exits non-zero. Real time: always 0 (not the model's anyway).
uint32 substituted_commands
# Lockstep: commands flown that their controller computed on stale inputs (MavCommand.inputs_stale:
# the target broadcast or a sonar reading did not come in time). 0 means the model's; more means
# not, and the launcher exits non-zero, as for substituted commands. Real time: always 0.
uint32 stale_commands
# Detonations within the success radius of the target (a robust or cooperative target needs several).
uint32 hits
# The target's true centre at the end, map frame, GU (an escaping target moves).
geometry_msgs/Point target
