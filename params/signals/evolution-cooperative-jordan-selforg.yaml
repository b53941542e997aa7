# The memory-and-signals ablation (docs/reproduction.md, "Memory and signals"): the task "cooperative" in the urban
# world, flown by jordan-selforg-sonar-9 (docs/model.md "The controller"), started from the shipped
# cooperative.genome.json (weights of the new inputs and outputs 0, so generation 0 flies as it does).
# Teammates hear each other within 400 GU and lose 10% of the messages (docs/model.md "Signals
# between teammates"); every architecture of the ablation runs in these same settings.
# Paths are relative to this file.
scenario:
  world: ../worlds/urban.yaml
  target:
    behaviour: cooperative
  signals:
    range_gu: 400.0
    loss_probability: 0.1
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 100
  parents: 10
  generations: 30
  replications: 5
  architecture: jordan-selforg-sonar-9
  seed_genome: ../genomes/cooperative.genome.json
