# Ablation: the success bonus with a three times larger population (300 teams, 30 parents x 10).
fitness:
  success_bonus: 2000.0
ga:
  population: 300
  parents: 30
