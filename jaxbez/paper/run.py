"""The paper's experiment (Section V), side by side with a scipy reference: ``jaxbez paper``.

`run_paper` draws ``runs`` scenarios of a preset (default ``paper``, the
paper's Table I, 252 runs), solves them with [`jaxbez.solve`][] and with each
scipy reference ([`jaxbez.reference.solve_scipy_batch`][]; SLSQP stands in for
fmincon's SQP), checks **every** returned path with the independent verifier
([`jaxbez.verify.verify`][]: a success is what it accepts), restarts the
scenarios that some solver failed and that are not proven infeasible from
``restart_starts`` initial guesses, gives every failure a cause
([`jaxbez.analysis.failure_causes`][]), and returns a
`PaperResult`. It writes nothing:
`jaxbez.paper.write_outputs` writes the report, tables, paths and figures.

Solver names in results and files: ``jax``, ``slsqp``, ``trust-constr``, ``ipopt``.
"""

from __future__ import annotations

import time

import jax
import numpy as np

from jaxbez import analysis, feasibility, reference, scenarios, verify
from jaxbez.paper.results import PaperConfig, PaperResult, SolverRun
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, solve

__all__ = ["run_paper"]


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


def run_paper(config: PaperConfig | None = None) -> PaperResult:
    """Runs the paper's experiment: solves, verifies, restarts and explains failures.

    Args:
        config: a `PaperConfig` (default: the paper's
            252 runs, SLSQP).

    Returns:
        `PaperResult` (nothing is written; see
        `jaxbez.paper.write_outputs`).

    Examples:
        >>> from jaxbez.paper import PaperConfig, run_paper, write_outputs
        >>> result = run_paper(PaperConfig(runs=8))  # doctest: +SKIP
        >>> files = write_outputs("out/paper", result)  # doctest: +SKIP
    """
    config = PaperConfig() if config is None else config
    if not isinstance(config, PaperConfig):
        raise TypeError(f"config must be a PaperConfig; got {type(config).__name__}.")
    begin = time.perf_counter()
    scen = scenarios.generate(config.seed, config.runs, config.preset)
    _say(config, f"{config.runs} scenarios of preset {config.preset!r}, seed {config.seed}")

    _say(config, "JAX solver (the first call compiles)")
    runs = {"jax": _jax_run(scen, config)}
    for method in config.references:
        _say(config, f"reference {method}")
        run = _scipy_run(scen, method, config)
        runs[run.name] = run

    _say(config, "failure analysis: clearance and kinematic bounds")
    clearance = feasibility.clearance_bound(scen) if scen.num_vehicles >= 2 else None
    kinematic = feasibility.kinematic_bound(scen)
    bound = clearance.bound if clearance is not None else np.full(config.runs, np.inf)
    e_min = np.asarray(scen.min_separation)
    proven = feasibility.proven_infeasible(bound, e_min, kinematic)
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
            ends=analysis.ends_infeasible(scen),
        )
    wall = time.perf_counter() - begin
    return PaperResult(
        config, scen, runs, restart, restart_wall, clearance, kinematic, causes, wall
    )
