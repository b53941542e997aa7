"""What an evolved self-organised signal means (docs/reproduction.md, "Memory and signals").

Flies a signalling genome (`selforg-sonar-9` or `jordan-selforg-sonar-9`) on held-out episodes with
`mavteam.episode` and relates each flying MAV's signal output at each step to where it is (its
distance to the target, which it senses only through the paper's inputs) and to what its teammates
are doing (the mean signal it heard, the number of teammates still flying). Prints the figures and,
with --plot, draws them (needs matplotlib: `pip install matplotlib`).

    python python/examples/signal_analysis.py --genome G --settings S [--episodes 200] [--plot out.png]
"""

import argparse
import json

import numpy as np

import mavteam


def samples(genome, settings, first_seed, episodes):
    genes, architecture, _ = mavteam.load_genome(genome)
    if architecture not in ("selforg-sonar-9", "jordan-selforg-sonar-9"):
        raise SystemExit(f"{genome}: architecture {architecture} has no self-organised signal")
    s = mavteam.Settings(settings)
    rows = []
    for seed in range(first_seed, first_seed + episodes):
        t = mavteam.episode(genes, seed, s)
        flying = t["flying"][:-1]
        distance = np.linalg.norm(t["position"][:-1] - t["target"][:-1, None, :], axis=2)
        teammates_flying = flying.sum(axis=1, keepdims=True) - flying
        for arrays in zip(t["signal"][flying], distance[flying], t["heard"][flying], np.broadcast_to(teammates_flying, flying.shape)[flying]):
            rows.append(arrays)
    return np.array(rows).reshape(-1, 4)


def binned(x, y, edges):
    which = np.digitize(x, edges) - 1
    out = []
    for k in range(len(edges) - 1):
        sel = which == k
        if sel.sum() >= 20:
            out.append(((edges[k] + edges[k + 1]) / 2, float(y[sel].mean()), float(y[sel].std()), int(sel.sum())))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--genome", required=True)
    ap.add_argument("--settings", required=True)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--plot")
    a = ap.parse_args()
    data = samples(a.genome, a.settings, a.seed, a.episodes)
    signal, distance, heard, mates = data.T
    by_distance = binned(distance, signal, np.array([0, 25, 50, 100, 150, 200, 300, 400, 600, 800, 1400]))
    by_heard = binned(heard, signal, np.linspace(-1, 1, 11))
    by_mates = binned(mates, signal, np.arange(-0.5, mates.max() + 1))
    report = {
        "mav_steps": int(len(signal)),
        "signal_mean": float(signal.mean()),
        "signal_std": float(signal.std()),
        "corr_signal_distance": float(np.corrcoef(signal, distance)[0, 1]) if signal.std() > 0 else 0.0,
        "corr_signal_heard": float(np.corrcoef(signal, heard)[0, 1]) if signal.std() > 0 and heard.std() > 0 else 0.0,
        "by_distance_gu": by_distance,
        "by_heard": by_heard,
        "by_teammates_flying": by_mates,
    }
    print(json.dumps(report, indent=1))
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharey=True)
        for ax, rows, label in [(axes[0], by_distance, "distance to the target, GU"), (axes[1], by_heard, "mean signal heard (from the step before)"),
                                (axes[2], by_mates, "teammates still flying")]:
            x, m, sd, n = (np.array(v) for v in zip(*rows))
            ax.errorbar(x, m, yerr=sd, fmt="o-", capsize=3)
            ax.set_xlabel(label)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("own signal output (mean +- sd)")
        axes[0].set_xscale("symlog", linthresh=50)
        axes[0].set_ylim(-1.05, 1.05)
        fig.suptitle(f"{a.genome.split('/')[-1]}: {len(signal)} MAV-steps of {a.episodes} held-out episodes")
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)


if __name__ == "__main__":
    main()
