# Ablation: evolve with one-MAV teams (as Fig. 10), fly with four: no teammate's detonation can
# score for a MAV, so only getting close pays. Same budget as the paper: 5 x 350 generations.
scenario:
  team_size: 1
