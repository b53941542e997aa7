# A MAV's state, published by mav_sim after every step (and at each episode start).
uint8 STATE_FLYING=0
uint8 STATE_DETONATED=1
uint8 STATE_EXITED=2
uint8 STATE_OUT_OF_ENERGY=3
uint8 STATE_COLLIDED=4
uint8 STATE_SURVIVED=5
# Flew into a building.
uint8 STATE_CRASHED=6
std_msgs/Header header
uint32 mav_id
uint32 episode
# Seed of the episode (fully determines target placement and start noise).
uint64 seed
# Steps completed in this episode.
uint32 step
uint8 state
# Remaining energy, FU.
uint32 energy_fu
