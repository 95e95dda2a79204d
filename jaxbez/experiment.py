"""The paper's experiment (Section V), side by side with a scipy reference: ``jaxbez paper``.

:func:`run_paper` draws ``runs`` scenarios of a preset (default ``paper``, the
paper's Table I, 252 runs), solves them with :func:`jaxbez.solve` and with each
scipy reference (:func:`jaxbez.reference.solve_scipy_batch`; SLSQP stands in for
fmincon's SQP), checks **every** returned path with the independent verifier
(:func:`jaxbez.verify.verify`: a success is what it accepts), restarts the
scenarios that some solver failed and that are not proven infeasible from
``restart_starts`` initial guesses, gives every failure a cause
(:func:`jaxbez.analysis.failure_causes`), and writes into the output folder:

* ``report.md``: success rates with 95 % Wilson intervals against the paper's
  87.6 %, agreement matrices, objective differences, iteration and
  function-evaluation distributions against the paper's 150-300, the failure
  causes with counts, timings;
* ``results.csv`` (and ``results.parquet`` when pyarrow is installed): one row per
  scenario and solver (columns in :data:`CSV_COLUMNS`);
* ``paths_<solver>.npz``: ``ctrl (B, m, n+1, d)`` (m), ``success (B,)`` (verified),
  ``p0, v0, pf, vf (B, m, d)``, ``T (B,)``, and the scalars ``f_min, f_max,
  s_max, e_min, radius`` and ``centre (d,)``;
* figures: ``iterations.png`` (the paper's Fig. 5), ``paths_3d.png`` (Fig. 7),
  ``control_points.png`` (Fig. 8), ``failure_causes.png``, ``success_rates.png``,
  ``clearance.png`` (success against the clearance bound).

Solver names in files: ``jax``, ``slsqp``, ``trust-constr``. This module runs the
experiment; :mod:`jaxbez.report` writes the files.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from typing import NamedTuple

import jax
import numpy as np

from jaxbez import analysis, reference, report, scenarios, verify
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, solve

__all__ = ["PaperConfig", "PaperResult", "SolverRun", "run_paper"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class PaperConfig:
    """What :func:`run_paper` runs (keyword-only; the defaults are the paper's).

    Attributes:
        runs: number of random scenarios (the paper: 252).
        seed: seed of :func:`jaxbez.scenarios.generate`.
        preset: scenario preset (``paper`` is the paper's Table I).
        references: scipy methods to compare with, from
            :data:`jaxbez.reference.METHODS` (``()`` for none).
        starts: initial guesses per scenario of the JAX solve.
        restart_starts: initial guesses of the restart of scenarios that some
            solver failed (0: no restart).
        processes: scipy worker processes (default: all cores).
        batch_size: lanes of the JAX solve (:class:`jaxbez.SolverConfig`).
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
        if self.processes is not None and (
            isinstance(self.processes, bool) or not isinstance(self.processes, int)
            or self.processes < 1
        ):  # fmt: skip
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
        name: ``jax``, ``slsqp`` or ``trust-constr``.
        ctrl: ``(B, m, n+1, d)`` returned paths (m).
        cost, energy, length: objective, energy (m^2/s), arc length (m).
        status: :class:`jaxbez.Status` codes (why the optimiser stopped).
        success: the solver's own certified check.
        check: the independent :class:`jaxbez.verify.Verification`.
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
    """What :func:`run_paper` computed (and wrote).

    Attributes:
        config: the :class:`PaperConfig`.
        scenarios: the ``B`` scenarios.
        runs: solver name -> :class:`SolverRun`, ``jax`` first.
        restart: ``(B,)`` bool, a verified success of the restart (False where
            not restarted).
        restart_wall_s: seconds of the restart.
        clearance: :class:`jaxbez.analysis.Clearance`.
        kinematic: ``(B,)`` :func:`jaxbez.analysis.kinematic_bound`.
        causes: solver name -> ``(B,)`` failure causes (``""`` for successes).
        wall_s: seconds of the whole experiment, files included.
        files: the paths written.
    """

    config: PaperConfig
    scenarios: Scenario
    runs: dict
    restart: np.ndarray
    restart_wall_s: float
    clearance: analysis.Clearance
    kinematic: np.ndarray
    causes: dict
    wall_s: float
    files: list


def _say(config: PaperConfig, message: str) -> None:
    if config.progress:
        print(f"[jaxbez paper] {message}", flush=True)


def _jax_run(scen: Scenario, config: PaperConfig) -> SolverRun:
    cfg = SolverConfig(
        num_starts=config.starts, batch_size=config.batch_size, progress=config.progress
    )
    start = time.perf_counter()
    sol = solve(scen, config=cfg)
    jax.block_until_ready(sol.ctrl)
    wall = time.perf_counter() - start
    runs = scen.batch_shape[0]
    return SolverRun(
        name="jax",
        ctrl=np.asarray(sol.ctrl),
        cost=np.asarray(sol.cost),
        energy=np.asarray(sol.energy),
        length=np.asarray(sol.length),
        status=np.asarray(sol.status),
        success=np.asarray(sol.success),
        check=_verify(scen, sol.ctrl),
        iterations=np.asarray(sol.inner_iterations),
        outer_iterations=np.asarray(sol.outer_iterations),
        function_evaluations=np.asarray(sol.function_evaluations),
        time_s=np.full(runs, wall / runs),
        wall_s=wall,
    )


def _scipy_run(scen: Scenario, method: str, config: PaperConfig) -> SolverRun:
    start = time.perf_counter()
    results = reference.solve_scipy_batch(
        scen, method=method, processes=config.processes, progress=config.progress
    )
    wall = time.perf_counter() - start

    def field(name, dtype=float):
        return np.array([getattr(r, name) for r in results], dtype)

    ctrl = np.stack([r.ctrl for r in results])
    return SolverRun(
        name=method.lower(),
        ctrl=ctrl,
        cost=field("cost"),
        energy=field("energy"),
        length=field("length"),
        status=field("status", int),
        success=field("success", bool),
        check=_verify(scen, ctrl),
        iterations=field("iterations", int),
        outer_iterations=np.zeros(len(results), int),
        function_evaluations=field("function_evaluations", int),
        time_s=field("time_s"),
        wall_s=wall,
    )


def _verify(scen: Scenario, ctrl) -> verify.Verification:
    check = verify.verify(scen, ctrl)
    return verify.Verification(*(np.asarray(x) for x in check))


def run_paper(out, config: PaperConfig | None = None) -> PaperResult:
    """Runs the paper's experiment and writes its report, tables, paths and figures.

    Args:
        out: output folder (created if missing).
        config: a :class:`PaperConfig` (default: the paper's 252 runs, SLSQP).

    Returns:
        :class:`PaperResult`.

    Examples:
        >>> from jaxbez.experiment import PaperConfig, run_paper
        >>> result = run_paper("out/paper", PaperConfig(runs=8))  # doctest: +SKIP
    """
    config = PaperConfig() if config is None else config
    if not isinstance(config, PaperConfig):
        raise TypeError(f"config must be a PaperConfig; got {type(config).__name__}.")
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    begin = time.perf_counter()
    scen = scenarios.generate(config.seed, config.runs, config.preset)
    _say(config, f"{config.runs} scenarios of preset {config.preset!r}, seed {config.seed}")

    _say(config, "JAX solver (the first call compiles)")
    runs = {"jax": _jax_run(scen, config)}
    for method in config.references:
        _say(config, f"scipy {method}")
        run = _scipy_run(scen, method, config)
        runs[run.name] = run

    _say(config, "failure analysis: clearance and kinematic bounds")
    clearance = analysis.clearance_bound(scen) if scen.num_vehicles >= 2 else None
    kinematic = analysis.kinematic_bound(scen)
    bound = clearance.bound if clearance is not None else np.full(config.runs, np.inf)
    e_min = np.asarray(scen.min_separation)
    proven = analysis.proven_infeasible(bound, e_min, kinematic)
    failed_somewhere = ~np.all([r.verified for r in runs.values()], axis=0)
    restart = np.zeros(config.runs, bool)
    restart_wall = 0.0
    candidates = np.flatnonzero(failed_somewhere & ~proven)
    if config.restart_starts and len(candidates):
        _say(
            config,
            f"restart of {len(candidates)} scenarios from "
            f"{config.restart_starts} initial guesses each",
        )
        subset = jax.tree.map(lambda x: x[candidates], scen)
        cfg = SolverConfig(
            num_starts=config.restart_starts, batch_size=config.batch_size, progress=config.progress
        )
        start = time.perf_counter()
        sol = solve(subset, config=cfg)
        restart[candidates] = np.asarray(verify.verify(subset, sol.ctrl).passed)
        restart_wall = time.perf_counter() - start

    causes = {}
    for name, run in runs.items():
        others = [r.verified for other, r in runs.items() if other != name]
        found = np.any([restart, *others], axis=0)
        causes[name] = analysis.failure_causes(
            run.verified,
            clearance=bound,
            min_separation=e_min,
            kinematic=kinematic,
            found_elsewhere=found,
        )
    result = PaperResult(
        config, scen, runs, restart, restart_wall, clearance, kinematic, causes, 0.0, []
    )
    _say(config, f"writing {out}")
    files = report.write_tables(out, result) + report.write_paths(out, result)
    files += report.write_figures(out, result)
    wall = time.perf_counter() - begin
    result = result._replace(wall_s=wall)
    files.append(report.write_report(out, result))
    _say(config, f"done in {wall:.0f} s; report: {out / 'report.md'}")
    return result._replace(files=files)
