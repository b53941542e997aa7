#!/usr/bin/env python3
"""Write the benchmark grid worlds of docs/performance.md ("In the city") and their settings.

Usage: scripts/grid-worlds.py OUT_DIR [N ...]   (default N: 20 200 2000)

For each N: OUT_DIR/worlds/grid-N.yaml, about N buildings on a regular grid over the arena's centre
(x 200-800, y 150-600 GU; nx * ny cells with nx / ny near 600 / 450, so 2000 gives 52 x 38 = 1976),
square footprints 40% of the grid step, heights 30-300 GU (a fixed pseudo-random sequence, so every
run writes the same bytes); and OUT_DIR/grid-N-sonar.yaml, params/evolution-urban.yaml's GA on that
world (perceptron-sonar-9) with a target clearance of 1 GU (the streets of the densest grid are
narrower than the default 30). Measure with
`mav-evolve bench --config OUT_DIR/grid-N-sonar.yaml --generations 5 --path batched`.
"""
import math
import os
import random
import sys

ARENA_X, ARENA_Y = (200.0, 800.0), (150.0, 600.0)


def grid_world(n: int) -> str:
    width, depth = ARENA_X[1] - ARENA_X[0], ARENA_Y[1] - ARENA_Y[0]
    nx = max(1, round(math.sqrt(n * width / depth)))
    ny = max(1, round(n / nx))
    step_x, step_y = width / nx, depth / ny
    side = 0.4 * min(step_x, step_y)
    heights = random.Random(n)
    lines = [f"# {nx * ny} buildings on a {nx} x {ny} grid: scripts/grid-worlds.py", f"name: grid-{n}", "buildings:"]
    for j in range(ny):
        for i in range(nx):
            x = ARENA_X[0] + (i + 0.5) * step_x
            y = ARENA_Y[0] + (j + 0.5) * step_y
            h = round(heights.uniform(30.0, 300.0), 1)
            lines.append(f"  - {{centre: [{x:.3f}, {y:.3f}], size: [{side:.3f}, {side:.3f}, {h}]}}")
    return "\n".join(lines) + "\n"


def settings(n: int, params: str) -> str:
    return (
        f"# params/evolution-urban.yaml's GA on grid-{n}: scripts/grid-worlds.py\n"
        "scenario:\n"
        f"  world: worlds/grid-{n}.yaml\n"
        "  target_clearance_gu: 1.0\n"
        "fitness:\n"
        "  success_bonus: 2000.0\n"
        "  crash_penalty: 30.0\n"
        "ga:\n"
        "  population: 300\n"
        "  parents: 30\n"
        "  replications: 1\n"
        "  architecture: perceptron-sonar-9\n"
        f"  seed_genome: {params}/genomes/default.genome.json\n"
    )


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    counts = [int(a) for a in sys.argv[2:]] or [20, 200, 2000]
    params = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "params"))
    os.makedirs(os.path.join(out, "worlds"), exist_ok=True)
    for n in counts:
        with open(os.path.join(out, "worlds", f"grid-{n}.yaml"), "w") as f:
            f.write(grid_world(n))
        with open(os.path.join(out, f"grid-{n}-sonar.yaml"), "w") as f:
            f.write(settings(n, params))


if __name__ == "__main__":
    main()
