# Ablation baseline: the paper's settings (params/evolution.yaml), 4 MAVs, 5 x 350 generations.
ga:
  seed: 1
