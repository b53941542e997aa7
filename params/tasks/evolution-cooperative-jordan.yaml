# The task "cooperative" in the urban world with memory: the jordan-sonar-9 network (perceptron-sonar-9 plus
# three context units, the previous step's outputs; docs/model.md "The controller"), started from the
# shipped cooperative genome (context weights 0, so generation 0 flies as it does); otherwise as
# params/evolution-cooperative.yaml. Paths are relative to this file.
scenario:
  world: ../worlds/urban.yaml
  target:
    behaviour: cooperative
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 100
  parents: 10
  generations: 60
  replications: 5
  architecture: jordan-sonar-9
  seed_genome: ../genomes/cooperative.genome.json
