# Fewer crashes among buildings never seen (paper section VI.A, beyond the paper): the shipped urban
# genome (params/genomes/urban.genome.json, from params/evolution-urban.yaml) trained on with a crash
# penalty of 300 per crashed MAV, every generation in four generated worlds of its own (density
# 0.15, as the held-out generated worlds; test t of every team in world t % 4); 150 teams for 700
# generations (the cost of 300 teams for 350). docs/reproduction.md, "Fewer crashes", has the rows
# tried. Sixteen replications; the overall best is the one whose MAVs crash least (then the highest
# fitness) on 1000 validation episodes in 100 generated worlds of their own, laid out as the
# held-out ones are (never those). Paths are relative to this file; every field not given here has
# its default (docs/evolution.md, docs/model.md). Ships params/genomes/urban-worlds.genome.json
# (the overall best, replication 7), re-derived byte for byte by evolver/tests/shipped.rs (that
# replication alone; ~35 min for all sixteen on 2 cores).
scenario:
  world: worlds/urban.yaml
  # The training worlds are generated as when this lineage was first evolved, without a runway
  # ahead of the starts (the default now keeps one, 172 GU: docs/model.md "Worlds"); this keeps the
  # shipped genes. The validation worlds keep the default runway (ga.validation_worlds).
  generated_start_runway_gu: 0.0
fitness:
  success_bonus: 2000.0
  crash_penalty: 300.0
ga:
  population: 150
  parents: 15
  generations: 700
  replications: 16
  validation_episodes: 1000
  validation_worlds:
    every: 1
  validation_rank: crashes
  architecture: perceptron-sonar-9
  seed_genome: genomes/urban.genome.json
  generated_worlds:
    every: 1
    per_generation: 4
