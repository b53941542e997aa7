# A financial district after the 2D study's Canary Wharf (Ruini & Cangelosi's predecessor, paper
# section II): towers on a loose grid, mid-rise blocks between them, low-rise below the MAVs' start
# height (100 GU), and open ground (plazas, the dock) in the central area where targets are placed.
# Arena: the paper's 1000 x 750 x 600 GU. Buildings stand on the ground: centre [x, y], size
# [x, y, height], GU. Tallest: 400 GU (two thirds of the arena height). Towers stand >= 250 GU apart
# (centre to centre), room for a fixed-wing turn at 1 degree per step (radius 172 GU; about 120 GU
# when yaw and pitch both turn a banked MAV). The corners where the team starts are kept clear.
# docs/model.md, "Worlds", has the picture and every field.
name: urban
buildings:
  # Towers (220-400 GU)
  - {centre: [330, 260], size: [60, 60, 400]}
  - {centre: [600, 210], size: [50, 70, 320]}
  - {centre: [780, 360], size: [70, 50, 280]}
  - {centre: [470, 500], size: [60, 50, 360]}
  - {centre: [720, 590], size: [50, 60, 300]}
  - {centre: [230, 530], size: [60, 60, 260]}
  - {centre: [860, 170], size: [40, 60, 220]}
  - {centre: [140, 300], size: [50, 50, 240]}
  # Mid-rise (110-190 GU)
  - {centre: [440, 130], size: [90, 40, 150]}
  - {centre: [640, 400], size: [40, 80, 180]}
  - {centre: [880, 480], size: [60, 60, 140]}
  - {centre: [360, 660], size: [100, 40, 120]}
  - {centre: [570, 650], size: [60, 50, 160]}
  - {centre: [110, 470], size: [40, 90, 130]}
  - {centre: [250, 120], size: [60, 40, 110]}
  - {centre: [750, 110], size: [50, 40, 190]}
  # Low-rise (30-80 GU, below the start height)
  - {centre: [480, 320], size: [60, 30, 40]}
  - {centre: [360, 400], size: [30, 60, 60]}
  - {centre: [680, 280], size: [40, 40, 50]}
  - {centre: [210, 200], size: [70, 40, 70]}
  - {centre: [590, 520], size: [50, 30, 45]}
  - {centre: [920, 320], size: [40, 80, 60]}
  - {centre: [290, 430], size: [40, 40, 80]}
  - {centre: [830, 650], size: [40, 30, 55]}
  - {centre: [520, 720], size: [80, 30, 35]}
  - {centre: [60, 380], size: [40, 60, 50]}
