# Commands of many MAVs in one message, on /sim/team_cmd: what a controller_container's members
# would otherwise publish on their /mav_N/cmd, one message each (docs/topics.md, "Team topics").
# The sim takes commands[i] as mav_ids[i]'s, as if it had come on /mav_N/cmd; both lists have the
# same length (a message where they differ is dropped).
uint32[] mav_ids
MavCommand[] commands
