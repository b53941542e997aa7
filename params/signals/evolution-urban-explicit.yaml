# The memory-and-signals ablation (docs/reproduction.md, "Memory and signals"): the static target in the urban
# world, flown by explicit-sonar-9 (docs/model.md "The controller"), started from the shipped
# urban.genome.json (weights of the new inputs and outputs 0, so generation 0 flies as it does).
# Teammates hear each other within 400 GU and lose 10% of the messages (docs/model.md "Signals
# between teammates"); every architecture of the ablation runs in these same settings.
# Paths are relative to this file.
scenario:
  world: ../worlds/urban.yaml
  signals:
    range_gu: 400.0
    loss_probability: 0.1
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 100
  parents: 10
  generations: 15
  replications: 5
  architecture: explicit-sonar-9
  seed_genome: ../genomes/urban.genome.json
