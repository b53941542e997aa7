# Ablation: every ingredient together: one-MAV training, success bonus, curriculum.
scenario:
  team_size: 1
fitness:
  success_bonus: 2000.0
ga:
  curriculum:
    generations: 150
    start_inset_gu: 300.0
