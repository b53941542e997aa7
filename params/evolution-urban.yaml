# Evolution in the urban world (paper section VI.A, beyond the paper's own experiments): the
# perceptron-sonar-9 network (the paper's 8 inputs plus nine sonar levels), started from the shipped
# default genome (its sonar weights zero), with the success bonus and 300 teams of params/genomes/
# default.genome.json's configuration and a small penalty per crashed MAV (docs/reproduction.md, "In
# the city", has the ablation). One replication. Paths are relative to this file. Every field not given here
# has its default (docs/evolution.md, docs/model.md). Ships params/genomes/urban.genome.json
# (replication 0), re-derived byte for byte by evolver/tests/shipped.rs.
scenario:
  world: worlds/urban.yaml
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 300
  parents: 30
  replications: 1
  architecture: perceptron-sonar-9
  seed_genome: genomes/default.genome.json
