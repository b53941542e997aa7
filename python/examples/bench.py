"""MAV-steps per second of mavteam.evaluate: a population of evolved-looking genomes (the shipped
default genome, mutated) through `--tests` tests each, as the GA evaluates a generation. Prints one
JSON line per thread count (compare with `mav-evolve bench`, docs/performance.md).

    python python/examples/bench.py [--population 100] [--tests 8] [--repeat 5]
"""

import argparse
import json
import os
import time

import numpy as np

import mavteam

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=100)
    p.add_argument("--tests", type=int, default=8)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--settings", default=None)
    a = p.parse_args()
    genes, _, _ = mavteam.load_genome(os.path.join(REPO, "params", "genomes", "default.genome.json"))
    settings = mavteam.Settings(a.settings)
    rng = np.random.default_rng(1)
    population = genes + rng.normal(0.0, 0.3, (a.population, genes.size)) * (rng.random((a.population, genes.size)) < 0.2)
    for threads in sorted({1, os.cpu_count() or 1}):
        best = None
        for r in range(a.repeat):
            seeds = np.arange(r * a.tests, (r + 1) * a.tests, dtype=np.uint64)
            started = time.perf_counter()
            out = mavteam.evaluate(population, seeds, settings=settings, threads=threads)
            wall = time.perf_counter() - started
            rate = float(out["mav_steps"].sum()) / wall
            best = rate if best is None else max(best, rate)
        print(json.dumps({"threads": threads, "population": a.population, "tests": a.tests, "mav_steps_per_s": round(best)}))


if __name__ == "__main__":
    main()
