# The 2D study's task "static" in the paper's empty arena (docs/reproduction.md, "The four tasks"): the
# paper's network started from the shipped default genome, with the success bonus. Five replications,
# the row of the empty arena in the table. Paths are relative to this file; every field not given has
# its default (docs/evolution.md).
scenario:
  target:
    behaviour: static
fitness:
  success_bonus: 2000.0
ga:
  population: 100
  parents: 10
  generations: 60
  replications: 5
  seed_genome: ../genomes/default.genome.json
