# Published by mav_sim with every state (each step, and with its re-sends): the target's truth and
# what the rules know of it. The target_tracker derives the satellite fix it broadcasts from it.
std_msgs/Header header
uint32 episode
# The episode's seed: the fix's noise and losses are drawn from streams derived from it.
uint64 seed
# Steps completed in the episode (0 = its start).
uint32 step
# static | robust | escaping | cooperative
string behaviour
# True centre, map frame, GU.
geometry_msgs/Point position
# Detonations within the success radius so far.
uint32 hits
uint32 hits_required
bool neutralised
