# Ablation: one-MAV training with the success bonus (no curriculum).
scenario:
  team_size: 1
fitness:
  success_bonus: 2000.0
