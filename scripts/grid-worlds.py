#!/usr/bin/env python3
"""Write the benchmark grid worlds of docs/performance.md ("In the city") and their settings.

Usage: scripts/grid-worlds.py OUT_DIR [N ...]   (default N: 20 200 2000)

For each N: OUT_DIR/worlds/grid-N.yaml, about N buildings on a regular grid over the arena's centre
(x 200-800, y 150-600 GU; nx * ny cells with nx / ny near 600 / 450, so 2000 gives 52 x 38 = 1976),
square footprints 40% of the grid step, heights 30-300 GU (a fixed pseudo-random sequence, so every
run writes the same bytes); and OUT_DIR/grid-N-sonar.yaml, params/evolution-urban.yaml on that world
(its GA, perceptron-sonar-9) with a target clearance of 1 GU (the streets of the densest grid are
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


def settings(n: int, params: str, world: str) -> str:
    """params/evolution-urban.yaml with its world replaced by `world` (and a clearance added), and
    its seed genome's path made absolute (paths in a settings file are relative to that file)."""
    out = [f"# params/evolution-urban.yaml on grid-{n}: scripts/grid-worlds.py"]
    with open(os.path.join(params, "evolution-urban.yaml")) as f:
        for line in f.read().splitlines():
            key = line.strip().split(":", 1)[0]
            indent = line[: len(line) - len(line.lstrip())]
            if key == "world" and indent:
                out += [f"{indent}world: {world}", f"{indent}target_clearance_gu: 1.0"]
            elif key == "seed_genome" and indent:
                out.append(f"{indent}seed_genome: {os.path.join(params, line.split(':', 1)[1].strip())}")
            else:
                out.append(line)
    return "\n".join(out) + "\n"


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    counts = [int(a) for a in sys.argv[2:]] or [20, 200, 2000]
    params = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "params"))
    os.makedirs(os.path.join(out, "worlds"), exist_ok=True)
    for n in counts:
        world = os.path.abspath(os.path.join(out, "worlds", f"grid-{n}.yaml"))
        with open(world, "w") as f:
            f.write(grid_world(n))
        with open(os.path.join(out, f"grid-{n}-sonar.yaml"), "w") as f:
            f.write(settings(n, params, world))


if __name__ == "__main__":
    main()
