# A swarm of 256 MAVs in the paper's arena (the swarm issue's lockstep benchmark; beyond the paper).
# The paper's start layout stacks the MAVs of a corner 30 GU apart (start_layer_spacing_gu), so 256
# MAVs (64 per corner) would start up to ~2000 GU high in a 600 GU arena, and the settings refuse
# that. Here a corner's 64 MAVs start in layers 8 GU apart from 40 GU up (the top one at 544 GU),
# with +-1 GU of height noise so that layers stay more than the 5 GU collision distance apart.
# Every other field is the paper's (docs/model.md). Flown by `mavteam run --settings
# params/evolution-swarm-256.yaml` (256 MAVs unless --team-size), measured by `mavteam bench
# --settings params/evolution-swarm-256.yaml --sizes 256`, offline by `mav-evolve episode --settings`.
scenario:
  team_size: 256
  start_height_gu: 40.0         # lowest layer's height, GU
  start_layer_spacing_gu: 8.0   # extra height per layer of four, GU
  start_noise_z_gu: 1.0         # uniform +- start noise in Z, GU
