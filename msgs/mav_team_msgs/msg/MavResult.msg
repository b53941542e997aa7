# One MAV's line of an episode result.
uint32 id
# detonated | exited | out_of_energy | collided | crashed | survived
string cause
# Steps this MAV took part in, its ending step included.
uint32 steps
# Energy left, FU.
uint32 energy_fu
# Final centre, map frame, GU.
geometry_msgs/Point position
