# Ablation (docs/reproduction.md, "A runway ahead of every start, replications, and a hidden
# layer"): a third stage from the shipped urban-worlds genome with a hidden layer of four tanh units
# (`hidden4-sonar-9`, docs/model.md "The controller"). The seed flies as before (its hidden units
# start silent); the settings are params/evolution-urban-worlds.yaml's, in the default generated
# worlds (with a runway ahead of each start). Two replications, about 3 minutes each on 2 cores.
# The control row is the same file with `architecture: perceptron-sonar-9`.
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
