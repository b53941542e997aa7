# Ablation (docs/reproduction.md, "A runway ahead of every start, replications, and a hidden
# layer"): a third stage from the urban-worlds genome with a hidden layer of four tanh units
# (`hidden4-sonar-9`, docs/model.md "The controller"). The seed flies as before (its hidden units
# start silent); the settings are those of the urban-worlds config of the time (one generated world
# every second generation), in the default generated worlds (with a runway ahead of each start). Two
# replications, about 3 minutes each on 2 cores. The control row is the same file with
# `architecture: perceptron-sonar-9`. The rows were run with the urban-worlds genome shipped until
# 2026-12-20 (`git show 8102272:params/genomes/urban-worlds.genome.json`); the seed below is the one
# shipped now, so the same command seeds another lineage.
scenario:
  world: ../worlds/urban.yaml
fitness:
  success_bonus: 2000.0
  crash_penalty: 300.0
ga:
  population: 150
  parents: 15
  generations: 700
  replications: 2
  architecture: hidden4-sonar-9
  seed_genome: ../genomes/urban-worlds.genome.json
  generated_worlds:
    every: 2
