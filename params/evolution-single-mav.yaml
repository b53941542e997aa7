# Fig. 10 of the paper: teams of one MAV, 500 generations; otherwise params/evolution.yaml.
# Every field is optional; docs/evolution.md explains each.
scenario:
  arena_x_gu: 1000.0            # arena extent X, GU (paper)
  arena_y_gu: 750.0             # arena extent Y, GU (paper)
  arena_z_gu: 600.0             # arena extent Z (height), GU (paper)
  target_radius_gu: 15.0        # target sphere radius, GU (paper)
  target_height_gu: 15.0        # target centre above ground, GU (paper)
  target_area_fraction: 0.5     # central placement area, fraction of X and Y extents (our choice)
  success_radius_gu: 15.0       # detonation within this of the target centre = success, GU (paper)
  team_size: 1                  # one-MAV teams (Fig. 10)
  collision_distance_gu: 5.0    # centres closer than this during a step = collision, GU (body length)
  speed_gu_per_step: 3.0        # GU flown per step (paper)
  energy_fu: 1000               # energy at start, FU (paper)
  move_cost_fu: 1               # FU per step (paper)
  max_turn_deg: 1.0             # degrees of rotation per unit controller output (paper)
  max_steps: 1000               # cap on steps per test (= energy / cost)
  start_inset_gu: 50.0          # start corners this far from the side walls, GU (our choice)
  start_height_gu: 100.0        # start height, GU (our choice)
  start_noise_xy_gu: 25.0       # uniform +- start noise in X and Y, GU (our choice)
  start_noise_z_gu: 10.0        # uniform +- start noise in Z, GU (our choice)
  start_layer_spacing_gu: 30.0  # teams > 4: extra height per layer of four, GU
  gray_code: paper_table        # Table II reading: paper_table | gray16
fitness:
  no_detonation: per_test       # equation (1) penalty: per_test | whole_set
  no_detonation_distance_gu: 1386.54  # alpha without a detonation, GU (paper)
ga:
  seed: 1                       # root seed of the run
  population: 100               # teams per generation (paper)
  tests_per_team: 8             # tests (epochs) per team (paper)
  parents: 10                   # best teams that reproduce (paper)
  offspring_per_parent: 10      # paper says 9 (90 of 100); 10 keeps the population at 100
  keep_parents: false           # true with offspring_per_parent 9: parents carried over unchanged
  elitism: true                 # first offspring of the best team is an exact copy (paper)
  mutation_probability: 0.2     # per gene (paper)
  mutation_range: 1.0           # mutation adds uniform +- this (paper)
  init_range: 5.0               # generation-0 genes uniform +- this (paper)
  generations: 500              # Fig. 10
  replications: 5               # (paper)
  checkpoint_every: 25          # generations between checkpoints (0 = none)
  validation_episodes: 200      # episodes to pick the overall best of the replications
