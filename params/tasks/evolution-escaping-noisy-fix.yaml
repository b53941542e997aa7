# The task "escaping" in the urban world trained with the satellite fix it is measured with in
# docs/reproduction.md ("What a late, noisy fix costs"): 10 GU noise on x and y, 5 steps late. Started
# from the shipped escaping genome; otherwise as params/evolution-escaping.yaml. Paths are relative to this file.
scenario:
  world: ../worlds/urban.yaml
  target:
    behaviour: escaping
  fix:
    noise_std_gu: 10.0
    latency_steps: 5
fitness:
  success_bonus: 2000.0
  crash_penalty: 30.0
ga:
  population: 100
  parents: 10
  generations: 60
  replications: 5
  architecture: perceptron-sonar-9
  seed_genome: ../genomes/escaping.genome.json
