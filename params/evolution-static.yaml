# The 2D study's task "static" (docs/reproduction.md, "The four tasks") in the urban world: the
# perceptron-sonar-9 network started from the shipped urban genome, with the success bonus and the
# crash penalty of params/evolution-urban.yaml. Five replications; the best ships as params/genomes/static.genome.json,
# re-derived byte for byte by evolver/tests/shipped.rs. `mavteam run --task static` flies it here.
# Paths are relative to this file; every field not given has its default (docs/evolution.md).
scenario:
  world: worlds/urban.yaml
  target:
    behaviour: static
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 100
  parents: 10
  generations: 60
  replications: 5
  architecture: perceptron-sonar-9
  seed_genome: genomes/urban.genome.json
