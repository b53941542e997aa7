# Fewer crashes among buildings never seen (paper section VI.A, beyond the paper): the shipped urban
# genome (params/genomes/urban.genome.json, from params/evolution-urban.yaml) trained on with a crash
# penalty of 300 per crashed MAV, every second generation in a generated world of its own (density
# 0.15, as the held-out generated worlds), the others in urban.yaml; 150 teams for 700 generations
# (the cost of 300 teams for 350). docs/reproduction.md, "Fewer crashes", has the rows tried. Nine
# replications; the overall best is the one of the highest fitness (crash penalty included) on
# 1000 validation episodes in 100 generated worlds of their own (never the held-out ones). Paths
# are relative to this file; every field not given here has its default (docs/evolution.md,
# docs/model.md). Ships params/genomes/urban-worlds.genome.json (the overall best, replication 0),
# re-derived byte for byte by evolver/tests/shipped.rs (that replication alone; ~20 min for all
# nine on 2 cores).
scenario:
  world: worlds/urban.yaml
  # The training worlds are generated as when this genome was first evolved, without a runway
  # ahead of the starts (the default now keeps one, 172 GU: docs/model.md "Worlds"); this keeps the
  # shipped genes. docs/reproduction.md, "Fewer crashes", compares replications with each rule.
  generated_start_runway_gu: 0.0
fitness:
  success_bonus: 2000.0
  crash_penalty: 300.0
ga:
  population: 150
  parents: 15
  generations: 700
  replications: 9
  validation_episodes: 1000
  validation_worlds:
    every: 1
  validation_rank: fitness
  architecture: perceptron-sonar-9
  seed_genome: genomes/urban.genome.json
  generated_worlds:
    every: 2
