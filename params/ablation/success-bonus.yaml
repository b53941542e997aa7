# Ablation: the paper's GA with a success bonus: f = -alpha + beta + 2000 x (share of tests that hit).
fitness:
  success_bonus: 2000.0
