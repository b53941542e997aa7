"""The Python package (python/, installed into the venv by scripts/setup-python.sh) against the
real `mav-evolve`: the same genome, settings and seeds give the same numbers, bit for bit."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import mavteam
from conftest import BIN, DEFAULT_GENOME, REPO

URBAN_GENOME = REPO / "params" / "genomes" / "urban.genome.json"
URBAN_CONFIG = REPO / "params" / "evolution-urban.yaml"


def mav_evolve(*args):
    out = subprocess.run([str(BIN / "mav-evolve"), *map(str, args)], cwd=REPO, capture_output=True, text=True, check=True)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def held_out(genome, first_seed, episodes, settings=None):
    extra = ["--settings", settings] if settings else []
    return mav_evolve("evaluate", "--genome", genome, "--episodes", episodes, "--seed", first_seed, *extra)[0]


@pytest.mark.parametrize("genome,settings,episodes", [(DEFAULT_GENOME, None, 60), (URBAN_GENOME, URBAN_CONFIG, 12)])
def test_evaluate_equals_mav_evolve_evaluate(genome, settings, episodes):
    genes, architecture, _ = mavteam.load_genome(genome)
    s = mavteam.Settings(settings)
    assert s.architecture == architecture and s.genes == genes.size
    seeds = np.arange(5000, 5000 + episodes, dtype=np.uint64)
    ours = mavteam.evaluate(genes[None, :], seeds, settings=s)
    theirs = held_out(genome, 5000, episodes, settings)
    # Floats compared exactly: mav-evolve prints the shortest text that reads back to the same f64.
    assert ours["fitness"][0] == theirs["fitness"]
    assert ours["alpha"][0] == theirs["alpha_gu"]
    assert ours["beta"][0] == theirs["beta_fu"]
    assert ours["successes"][0] == theirs["successes"]
    assert ours["success_rate"][0] == theirs["success_rate"]
    for cause, n in theirs["causes"].items():
        assert ours[cause][0] == n, cause
    assert ours["hits"][0] == round(theirs["mean_hits"] * episodes)


def test_a_population_evaluates_as_its_members_do_on_any_thread_count():
    genes, _, _ = mavteam.load_genome(DEFAULT_GENOME)
    rng = np.random.default_rng(3)
    population = np.vstack([genes, genes + rng.normal(0, 0.5, genes.size), rng.uniform(-5, 5, (3, genes.size))])
    seeds = np.arange(10, 26, dtype=np.uint64)
    together = mavteam.evaluate(population, seeds, threads=2)
    alone = [mavteam.evaluate(row[None, :], seeds, threads=1) for row in population]
    for key, column in together.items():
        assert column.shape == (5,), key
        assert column.tolist() == [a[key][0] for a in alone], key
    assert together["fitness"][0] > together["fitness"][4], "the evolved genome beats a random one"


def test_episode_traces_what_mav_evolve_episode_traces(tmp_path):
    genes, _, _ = mavteam.load_genome(DEFAULT_GENOME)
    trace = tmp_path / "trace.csv"
    outcome = mav_evolve("episode", "--genome", DEFAULT_GENOME, "--seed", 7, "--trace", trace)[0]
    ours = mavteam.episode(genes, 7)
    assert ours["outcome"] == outcome
    steps = outcome["steps"]
    assert ours["position"].shape == (steps + 1, 4, 3) and ours["attitude"].shape == (steps + 1, 4, 4)
    assert ours["command"].shape == (steps, 4, 4) and ours["energy"].shape == (steps + 1, 4)
    with open(trace) as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "flying"]
    assert rows, "the trace has flying rows"
    for r in rows:
        k, i = int(r["step"]), int(r["mav"])
        assert ours["flying"][k, i]
        assert ours["position"][k, i].tolist() == [float(r["x"]), float(r["y"]), float(r["z"])]
        assert ours["attitude"][k, i].tolist() == [float(r[q]) for q in ("qw", "qx", "qy", "qz")]
        assert ours["energy"][k, i] == int(r["energy"])
        assert ours["command"][k, i].tolist() == [float(r["yaw"]), float(r["pitch"]), float(r["roll"]), float(r["detonate"])]
    for i, m in enumerate(outcome["mavs"]):
        assert ours["position"][-1, i].tolist() == m["position"]


def test_a_saved_genome_loads_in_mav_evolve_with_its_provenance(tmp_path):
    rng = np.random.default_rng(11)
    genes = rng.uniform(-5, 5, mavteam.Settings(URBAN_CONFIG).genes)
    path = tmp_path / "cma.genome.json"
    mavteam.save_genome(path, genes, {"tool": "pycma 4.6.0", "seed": 11, "note": "a test"}, settings=URBAN_CONFIG)
    loaded, architecture, provenance = mavteam.load_genome(path)
    assert loaded.tolist() == genes.tolist() and architecture == "perceptron-sonar-9"
    assert provenance["tool"] == "pycma 4.6.0" and provenance["settings_hash"].startswith("sha256:")
    assert provenance["settings"]["ga"]["architecture"] == "perceptron-sonar-9"
    theirs = held_out(path, 1, 4, URBAN_CONFIG)
    ours = mavteam.evaluate(genes[None, :], np.arange(1, 5, dtype=np.uint64), settings=URBAN_CONFIG)
    assert ours["fitness"][0] == theirs["fitness"]


def test_bad_input_is_refused_with_what_was_expected(tmp_path):
    genes, _, _ = mavteam.load_genome(DEFAULT_GENOME)
    seeds = np.arange(3, dtype=np.uint64)
    with pytest.raises(TypeError):
        mavteam.evaluate(genes[None, :].astype(np.float32), seeds)
    with pytest.raises(TypeError):
        mavteam.evaluate(genes[None, :], seeds.astype(np.int64))
    with pytest.raises(ValueError, match=r"expected shape \(P, 29\)"):
        mavteam.evaluate(np.zeros((2, 30)), seeds)
    with pytest.raises(ValueError, match=r"genomes\[0, 2\]: expected a finite number"):
        bad = genes.copy()
        bad[2] = np.nan
        mavteam.evaluate(bad[None, :], seeds)
    with pytest.raises(ValueError, match="at least one seed"):
        mavteam.evaluate(genes[None, :], np.zeros(0, dtype=np.uint64))
    settings = tmp_path / "s.yaml"
    settings.write_text("team_size: 4\narena_sise: 3\n")
    # The misspelt key is the input's words, so it is not quoted; its position and the schema's names are.
    with pytest.raises(ValueError, match=r"s\.yaml: \(document\): a field that is not in the schema at line 2 column 1, expected one of `arena_x_gu`") as refused:
        mavteam.Settings(settings)
    assert "arena_sise" not in str(refused.value)
    with pytest.raises(TypeError, match="settings: expected a mavteam.Settings, a path or None"):
        mavteam.evaluate(genes[None, :], seeds, settings=42)
    broken = tmp_path / "g.genome.json"
    broken.write_text('{"format": "mavteam-genome"}')
    with pytest.raises(ValueError, match="g.genome.json"):
        mavteam.load_genome(broken)
    with pytest.raises(ValueError, match="architecture: expected one of"):
        mavteam.save_genome(tmp_path / "x.json", genes, {"tool": "t"}, architecture="mlp")


@pytest.mark.parametrize("optimiser", ["cma", "nevergrad"])
def test_the_optimiser_examples_evolve_genomes_mav_evolve_scores_alike(optimiser, tmp_path):
    out = tmp_path / f"{optimiser}.genome.json"
    run = subprocess.run(
        [sys.executable, "-W", "ignore", str(REPO / "python" / "examples" / "optimise.py"), "--optimiser", optimiser,
         "--budget", "200", "--popsize", "20", "--held-out", "40", "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, check=True, timeout=300)
    result = json.loads(run.stdout.splitlines()[-1])
    assert result["evaluations"] == 200 and result["optimiser"].startswith({"cma": "cma ", "nevergrad": "nevergrad "}[optimiser])
    _, architecture, provenance = mavteam.load_genome(out)
    assert architecture == "paper3d-8in-4out" and provenance["tool"] == result["optimiser"]
    theirs = held_out(out, 1_000_000, 40)
    assert theirs["success_rate"] == result["held_out_success_rate"]
    assert theirs["fitness"] == result["held_out_fitness"]


def test_the_type_stubs_ship_and_name_what_the_module_has():
    import ast
    from pathlib import Path

    package = Path(mavteam.__file__).parent
    assert (package / "py.typed").exists()
    stub = ast.parse((package / "__init__.pyi").read_text())
    named = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert named == {"Settings", "evaluate", "episode", "load_genome", "save_genome"}
    public = {n for n in dir(mavteam) if not n.startswith("_") and n != "mavteam"}
    assert public == named, public ^ named


def test_the_benchmark_prints_its_figures():
    run = subprocess.run([sys.executable, str(REPO / "python" / "examples" / "bench.py"), "--population", "10", "--tests", "2", "--repeat", "1"],
                         cwd=REPO, capture_output=True, text=True, check=True, timeout=120)
    figures = [json.loads(line) for line in run.stdout.splitlines()]
    assert figures and figures[0]["threads"] == 1 and all(f["mav_steps_per_s"] > 0 for f in figures), run.stdout
