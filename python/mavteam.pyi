"""The mavteam model for Python optimisers (docs/python.md)."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class Settings:
    """A run: scenario, fitness and network architecture, from a scenario settings file or an
    evolution config (YAML, the files every mavteam binary reads); None: the paper's."""

    def __init__(self, path: str | PathLike[str] | None = None, team_size: int | None = None) -> None: ...
    @property
    def architecture(self) -> str: ...
    @property
    def genes(self) -> int: ...
    @property
    def team_size(self) -> int: ...
    def to_json(self) -> str: ...

SettingsLike = Settings | str | PathLike[str] | None

def evaluate(
    genomes: npt.NDArray[np.float64],
    seeds: npt.NDArray[np.uint64],
    settings: SettingsLike = None,
    threads: int | None = None,
) -> dict[str, npt.NDArray[Any]]:
    """Each row of `genomes` (shape (P, G), float64) flies one test per seed (uint64) as a team of
    clones, scored as the GA scores it. Keys: fitness, alpha, beta, success_rate (float64, P),
    successes, hits, mav_steps and one per end cause: detonated, exited, out_of_energy, collided,
    crashed, survived (uint64, P). The GIL is released while it runs."""

def episode(genome: npt.NDArray[np.float64], seed: int, settings: SettingsLike = None) -> dict[str, Any]:
    """One episode's trace: position (T+1, N, 3), attitude (T+1, N, 4) w, x, y, z, energy (T+1, N),
    flying (T+1, N), command (T, N, 4) yaw, pitch, roll, detonate; signal (T, N) the self-organised
    signal output, heard (T, N) the mean signal heard; target (T+1, 3) the target's true centre;
    outcome: the dict `mav-evolve episode` prints."""

def load_genome(path: str | PathLike[str]) -> tuple[npt.NDArray[np.float64], str, dict[str, Any]]:
    """(genes, architecture, provenance) of a genome file."""

def save_genome(
    path: str | PathLike[str],
    genes: npt.NDArray[np.float64],
    provenance: dict[str, Any],
    architecture: str | None = None,
    settings: SettingsLike = None,
) -> None:
    """Write a genome file; `settings` (if given) is recorded in its provenance with its hash."""
