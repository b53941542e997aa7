# Ablation: start the MAVs near the central area (300 GU from the side walls) and move them out to
# the paper's corners (50 GU) over the first 150 generations.
ga:
  curriculum:
    generations: 150
    start_inset_gu: 300.0
