"""What the paper's experiment ran and found: `PaperConfig`, `PaperResult`.

The types shared by `jaxbez.paper.run_paper` (which computes a
`PaperResult`) and `jaxbez.paper.report` (which writes it to files).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from jaxbez import feasibility, reference, scenarios, verify
from jaxbez.scenarios import Scenario

__all__ = ["PaperConfig", "PaperResult", "SolverRun"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class PaperConfig:
    """What `jaxbez.paper.run_paper` runs (keyword-only; the defaults are the paper's).

    Attributes:
        runs: number of random scenarios (the paper: 252).
        seed: seed of [`jaxbez.scenarios.generate`][].
        preset: scenario preset (``paper`` is the paper's Table I).
        references: reference solvers to compare with, from
            `jaxbez.reference.METHODS` (``()`` for none).
        starts: initial guesses per scenario of the JAX solve.
        restart_starts: initial guesses of the restart of scenarios that some
            solver failed (0: no restart).
        processes: scipy worker processes (default: all cores).
        batch_size: lanes of the JAX solve ([`jaxbez.SolverConfig`][]).
        progress: progress bars and stage messages.
    """

    runs: int = 252
    seed: int = 0
    preset: str = "paper"
    references: tuple[str, ...] = ("SLSQP",)
    starts: int = 1
    restart_starts: int = 8
    processes: int | None = None
    batch_size: int = 1024
    progress: bool = True

    def __post_init__(self):
        for name, least in dict(runs=1, starts=1, restart_starts=0, batch_size=1).items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"{name} must be an int >= {least}; got {value!r}.")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int)
            or not 0 <= self.seed < 2**63
        ):
            raise ValueError(f"seed must be an int in [0, 2**63); got {self.seed!r}.")
        if self.starts > 1024 or self.restart_starts > 1024:
            raise ValueError(
                f"starts and restart_starts must be at most 1024 (SolverConfig.num_starts); "
                f"got {self.starts} and {self.restart_starts}."
            )
        if self.processes is not None and (
            isinstance(self.processes, bool)
            or not isinstance(self.processes, int)
            or self.processes < 1
        ):
            raise ValueError(f"processes must be None or an int >= 1; got {self.processes!r}.")
        if self.preset not in scenarios.PRESETS:
            raise ValueError(
                f"unknown preset {self.preset!r}; choose from {sorted(scenarios.PRESETS)}."
            )
        unknown = [m for m in self.references if m not in reference.METHODS]
        if unknown or len(set(self.references)) != len(self.references):
            raise ValueError(
                f"references must be distinct names from {reference.METHODS}; "
                f"got {self.references}."
            )


class SolverRun(NamedTuple):
    """One solver's results on the ``B`` scenarios (arrays ``(B,)`` unless noted).

    Attributes:
        name: ``jax``, ``slsqp``, ``trust-constr`` or ``ipopt``.
        ctrl: ``(B, m, n+1, d)`` returned paths (m).
        cost, energy, length: objective, energy (m^2/s), arc length (m).
        status: [`jaxbez.Status`][] codes (why the optimiser stopped).
        success: the solver's own certified check.
        check: the independent [`jaxbez.verify.Verification`][].
        iterations, outer_iterations, function_evaluations: counts
            (``outer_iterations`` is 0 for scipy).
        time_s: seconds per scenario.
        wall_s: seconds for the whole batch (compilation included).
    """

    name: str
    ctrl: np.ndarray
    cost: np.ndarray
    energy: np.ndarray
    length: np.ndarray
    status: np.ndarray
    success: np.ndarray
    check: verify.Verification
    iterations: np.ndarray
    outer_iterations: np.ndarray
    function_evaluations: np.ndarray
    time_s: np.ndarray
    wall_s: float

    @property
    def verified(self) -> np.ndarray:
        """``(B,)`` bool: the independent check passed (what counts as a success)."""
        return np.asarray(self.check.passed)


class PaperResult(NamedTuple):
    """What `jaxbez.paper.run_paper` computed.

    Attributes:
        config: the `PaperConfig`.
        scenarios: the ``B`` scenarios.
        runs: solver name -> `SolverRun`, ``jax`` first.
        restart: ``(B,)`` bool, a verified success of the restart (False where
            not restarted).
        restart_wall_s: seconds of the restart.
        clearance: [`jaxbez.feasibility.Clearance`][].
        kinematic: ``(B,)`` [`jaxbez.feasibility.kinematic_bound`][].
        causes: solver name -> ``(B,)`` failure causes (``""`` for successes).
        wall_s: seconds of the whole experiment (solves, checks and analysis; the
            files are written afterwards, by `jaxbez.paper.write_outputs`).
    """

    config: PaperConfig
    scenarios: Scenario
    runs: dict
    restart: np.ndarray
    restart_wall_s: float
    clearance: feasibility.Clearance
    kinematic: np.ndarray
    causes: dict
    wall_s: float
