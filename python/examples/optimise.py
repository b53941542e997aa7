"""Evolve a MAV team's controller with an optimiser of your own through the mavteam package, then
score it on held-out episodes as `mav-evolve evaluate` does.

    python python/examples/optimise.py --optimiser cma --budget 35000 --out /tmp/cma.genome.json
    python python/examples/optimise.py --optimiser nevergrad --budget 35000 --out /tmp/ng.genome.json

--budget counts team evaluations (each one flies --tests episodes), as the GA's population x
generations does: the paper's run (params/evolution.yaml) is 100 x 350 = 35000 of 8 tests. Every
batch of candidates flies the same --tests fresh seeds (common random numbers), drawn from --seed;
held-out episodes use the seeds `mav-evolve evaluate --seed 1000000` uses. Prints one JSON line.
"""

import argparse
import json
import time

import numpy as np

import mavteam

HELD_OUT_FIRST_SEED = 1_000_000


class Problem:
    """Fitness to maximise (equation 1 of the paper, as the GA scores it) of a batch of genomes."""

    def __init__(self, settings, tests, seed, threads):
        self.settings, self.tests, self.threads = settings, tests, threads
        self.rng = np.random.default_rng(seed)
        self.evaluations = 0

    def fitness(self, genomes):
        seeds = self.rng.integers(0, 2**63, size=self.tests, dtype=np.uint64)
        self.evaluations += len(genomes)
        return mavteam.evaluate(np.asarray(genomes, dtype=np.float64), seeds, settings=self.settings, threads=self.threads)["fitness"]


def with_cma(problem, genes, budget, popsize, seed):
    import cma

    # Started where the GA starts (genes uniform in +-5, ga.init_range); a flat start (no team
    # detonates, every fitness -1386.54) must not stop it.
    x0 = np.random.default_rng(seed).uniform(-5.0, 5.0, genes)
    options = {"popsize": popsize, "seed": seed + 1, "verbose": -9, "maxfevals": budget, "tolflatfitness": budget}
    es = cma.CMAEvolutionStrategy(x0, 2.5, options)
    while problem.evaluations + popsize <= budget and not es.stop():
        candidates = es.ask()
        es.tell(candidates, (-problem.fitness(candidates)).tolist())  # cma minimises
    return np.asarray(es.result.xfavorite), f"cma {cma.__version__}"


def with_nevergrad(problem, genes, budget, popsize, seed):
    import nevergrad as ng

    parametrization = ng.p.Array(shape=(genes,)).set_bounds(-10.0, 10.0)
    parametrization.random_state = np.random.RandomState(seed)
    opt = ng.optimizers.NGOpt(parametrization=parametrization, budget=budget, num_workers=popsize)
    while problem.evaluations + popsize <= budget:
        candidates = [opt.ask() for _ in range(popsize)]
        scores = problem.fitness([c.value for c in candidates])
        for c, f in zip(candidates, scores):
            opt.tell(c, -float(f))  # nevergrad minimises
    return np.asarray(opt.provide_recommendation().value), f"nevergrad {ng.__version__} NGOpt"


OPTIMISERS = {"cma": with_cma, "nevergrad": with_nevergrad}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--optimiser", choices=sorted(OPTIMISERS), required=True)
    p.add_argument("--settings", default=None, help="scenario settings or evolution config (default: the paper's)")
    p.add_argument("--budget", type=int, default=35000, help="team evaluations")
    p.add_argument("--popsize", type=int, default=100)
    p.add_argument("--tests", type=int, default=8, help="episodes per team evaluation")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--held-out", type=int, default=1000, help="held-out episodes of the result")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--out", required=True, help="genome file to write")
    a = p.parse_args(argv)
    settings = mavteam.Settings(a.settings)
    problem = Problem(settings, a.tests, a.seed, a.threads)
    started = time.perf_counter()
    best, tool = OPTIMISERS[a.optimiser](problem, settings.genes, a.budget, a.popsize, a.seed)
    wall_s = time.perf_counter() - started
    held = mavteam.evaluate(best[None, :], np.arange(HELD_OUT_FIRST_SEED, HELD_OUT_FIRST_SEED + a.held_out, dtype=np.uint64), settings=settings, threads=a.threads)
    mavteam.save_genome(a.out, best, {"tool": tool, "seed": a.seed, "note": f"python/examples/optimise.py, budget {problem.evaluations} x {a.tests} tests"}, settings=settings)
    print(json.dumps({
        "optimiser": tool,
        "evaluations": problem.evaluations,
        "wall_s": round(wall_s, 2),
        "held_out_episodes": a.held_out,
        "held_out_success_rate": float(held["success_rate"][0]),
        "held_out_fitness": float(held["fitness"][0]),
        "genome": a.out,
    }))


if __name__ == "__main__":
    main()
