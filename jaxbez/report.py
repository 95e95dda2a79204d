"""The files of the paper's experiment: ``results.csv``, ``paths_<solver>.npz``,
figures and ``report.md`` (see :mod:`jaxbez.experiment`).

Host-side I/O only: numpy, csv, matplotlib (imported inside
:func:`write_figures`), pyarrow when installed.
"""

from __future__ import annotations

import csv
import itertools
import os
import pathlib
import platform
from typing import TYPE_CHECKING

import numpy as np

from jaxbez import analysis, problem, verify
from jaxbez.analysis import PAPER_FAILURE_RATE, PAPER_ITERATIONS, PAPER_RUNS
from jaxbez.solver import Status

if TYPE_CHECKING:
    from jaxbez.experiment import PaperResult

__all__ = [
    "CSV_COLUMNS",
    "FIGURES",
    "NPZ_KEYS",
    "load_paths",
    "write_figures",
    "write_paths",
    "write_report",
    "write_tables",
]

CSV_COLUMNS = (
    "scenario",
    "solver",
    "status",
    "success",
    "verified",
    "cost",
    "energy",
    "length",
    "iterations",
    "outer_iterations",
    "function_evaluations",
    "time_s",
    "min_separation",
    "margin_speed_min",
    "margin_speed_max",
    "margin_accel",
    "margin_airspace",
    "margin_separation",
    "worst_constraint",
    "worst_margin",
    "clearance_bound",
    "kinematic_bound",
    "cause",
)
"""Columns of ``results.csv``: ``success`` is the solver's own certified check,
``verified`` the independent one (what counts); ``iterations`` are inner iterations
for ``jax`` and scipy's ``nit`` otherwise; ``time_s`` is per scenario (for ``jax``
the batch's wall time divided by ``B``, compilation included); margins are
dimensionless (``>= 0`` holds); ``cause`` is empty for successes."""

NPZ_KEYS = (
    "ctrl",
    "success",
    "p0",
    "v0",
    "pf",
    "vf",
    "T",
    "f_min",
    "f_max",
    "s_max",
    "e_min",
    "radius",
    "centre",
)

FIGURES = (
    "iterations.png",
    "paths_3d.png",
    "control_points.png",
    "failure_causes.png",
    "success_rates.png",
    "clearance.png",
)


# ------------------------------------------------------------------ files


def _rows(result: PaperResult):
    names = verify.MARGINS
    bound = _clearance(result)
    for name, run in result.runs.items():
        worst_index, worst = (np.asarray(x) for x in run.check.worst())
        for k in range(result.config.runs):
            yield dict(
                scenario=k,
                solver=name,
                status=Status(int(run.status[k])).name.lower(),
                success=bool(run.success[k]),
                verified=bool(run.verified[k]),
                cost=float(run.cost[k]),
                energy=float(run.energy[k]),
                length=float(run.length[k]),
                iterations=int(run.iterations[k]),
                outer_iterations=int(run.outer_iterations[k]),
                function_evaluations=int(run.function_evaluations[k]),
                time_s=float(run.time_s[k]),
                min_separation=float(run.check.min_separation[k]),
                **{f"margin_{m}": float(getattr(run.check, m)[k]) for m in names},
                worst_constraint=names[int(worst_index[k])],
                worst_margin=float(worst[k]),
                clearance_bound=float(bound[k]),
                kinematic_bound=float(result.kinematic[k]),
                cause=str(result.causes[name][k]),
            )


def write_tables(out: pathlib.Path, result: PaperResult) -> list[pathlib.Path]:
    rows = list(_rows(result))
    path = out / "results.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    files = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return files
    table = pa.Table.from_pydict({c: [r[c] for r in rows] for c in CSV_COLUMNS})
    pq.write_table(table, out / "results.parquet")
    return [*files, out / "results.parquet"]


def write_paths(out: pathlib.Path, result: PaperResult) -> list[pathlib.Path]:
    s = {k: np.asarray(v) for k, v in result.scenarios.as_numpy().items()}
    common = dict(
        p0=s["start"],
        v0=s["start_velocity"],
        pf=s["final"],
        vf=s["final_velocity"],
        T=s["duration"],
        f_min=float(s["min_speed"][0]),
        f_max=float(s["max_speed"][0]),
        s_max=float(s["max_accel"][0]),
        e_min=float(s["min_separation"][0]),
        radius=float(s["radius"][0]),
        centre=s["centre"][0],
    )
    files = []
    for name, run in result.runs.items():
        path = out / f"paths_{name}.npz"
        np.savez(path, ctrl=run.ctrl, success=run.verified, **common)
        files.append(path)
    return files


def load_paths(path):
    """Reads a ``paths_<solver>.npz`` back: ``(scenarios, ctrl, success)``.

    Args:
        path: the file written by :func:`write_paths`.

    Returns:
        The ``B`` scenarios rebuilt from the file alone, ``ctrl (B, m, n+1, d)`` (m)
        and ``success (B,)`` (verified when written).
    """
    from jaxbez.scenarios import Scenario

    with np.load(path) as data:
        runs = data["T"].shape[0]

        def each(key):
            return np.broadcast_to(data[key], (runs, *data[key].shape))

        scenarios = Scenario(
            start=data["p0"], start_velocity=data["v0"], final=data["pf"],
            final_velocity=data["vf"], duration=data["T"], min_speed=each("f_min"),
            max_speed=each("f_max"), max_accel=each("s_max"), min_separation=each("e_min"),
            centre=each("centre"), radius=each("radius"), degree=data["ctrl"].shape[-2] - 1,
        )  # fmt: skip
        return scenarios, data["ctrl"], data["success"]


def _typical(result: PaperResult) -> int:
    """A verified JAX run whose iteration count is closest to the median."""
    run = result.runs["jax"]
    solved = np.flatnonzero(run.verified)
    if not len(solved):
        return 0
    its = run.iterations[solved]
    return int(solved[np.argmin(np.abs(its - np.median(its)))])


def write_figures(out: pathlib.Path, result: PaperResult) -> list[pathlib.Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxbez import plotting

    files = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(out / name)

    runs = result.runs
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    plotting.plot_iterations(
        {n: (r.iterations, r.function_evaluations, r.verified) for n, r in runs.items()},
        axes=axes,
        paper_range=PAPER_ITERATIONS,
    )
    save(fig, "iterations.png")

    k = _typical(result)
    one = result.scenarios[k]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    plotting.plot_paths_3d(
        runs["jax"].ctrl[k], centre=np.asarray(one.centre), radius=float(one.radius), ax=ax
    )
    ax.set_title(f"run {k}: JAX solver's paths in the {float(one.radius) / 1000:g} km airspace")
    save(fig, "paths_3d.png")

    initial = np.asarray(problem.control_points(problem.initial_guess(one, "45deg"), one))
    fig, ax = plt.subplots(figsize=(7, 6))
    plotting.plot_control_points(initial, runs["jax"].ctrl[k], ax=ax)
    ax.set_title(f"run {k}: initial (45-degree) and final control points")
    save(fig, "control_points.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    plotting.plot_causes(result.causes, analysis.CAUSES, ax=ax)
    save(fig, "failure_causes.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    rates = {n: (int(r.verified.sum()), len(r.verified)) for n, r in runs.items()}
    converged = {
        n: (int(np.sum(r.status == Status.CONVERGED)), len(r.status)) for n, r in runs.items()
    }
    plotting.plot_success_rates(
        rates, converged, paper_rate=1 - PAPER_FAILURE_RATE, paper_runs=PAPER_RUNS, ax=ax
    )
    save(fig, "success_rates.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    if result.clearance is not None:
        plotting.plot_clearance(
            result.clearance.bound,
            {n: r.verified for n, r in runs.items()},
            float(np.asarray(result.scenarios.min_separation)[0]),
            ax=ax,
        )
    save(fig, "clearance.png")
    return files


# ----------------------------------------------------------------- report


def _pct(k, n):
    return f"{100 * k / n:.1f} %" if n else "n/a"


def _interval(k, n):
    low, high = analysis.wilson_interval(k, n)
    return f"[{100 * low:.1f}, {100 * high:.1f}] %"


def write_report(out: pathlib.Path, result: PaperResult) -> pathlib.Path:
    cfg, runs, total = result.config, result.runs, result.config.runs
    paper_rate = 1 - PAPER_FAILURE_RATE
    lines = [
        "# The paper's experiment, reproduced",
        "",
        f"`jaxbez paper --runs {cfg.runs} --seed {cfg.seed} --preset {cfg.preset} "
        f"--reference {','.join(m.lower() for m in cfg.references) or 'none'} "
        f"--starts {cfg.starts}`; {platform.machine()} with "
        f"{os.cpu_count()} CPU cores; total {result.wall_s:.0f} s.",
        "",
        "A run is a success when the independent certified verifier (`jaxbez.verify`) "
        "accepts its paths; 'converged' is the optimiser's own exit status (what the "
        "paper's fmincon reported).",
        "",
        "## Success rates",
        "",
        "| solver | verified successes | rate | 95 % Wilson interval | paper's 87.6 % inside? "
        "| converged (own status) | wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, run in runs.items():
        k = int(run.verified.sum())
        low, high = analysis.wilson_interval(k, total)
        conv = int(np.sum(run.status == Status.CONVERGED))
        lines.append(
            f"| {name} | {k}/{total} | {_pct(k, total)} | {_interval(k, total)} | "
            f"{'yes' if low <= paper_rate <= high else 'no'} | {_pct(conv, total)} | "
            f"{run.wall_s:.1f} s |"
        )
    lo, hi = analysis.wilson_interval(round(paper_rate * PAPER_RUNS), PAPER_RUNS)
    lines += [
        "",
        f"The paper: 221/252 = 87.6 % converged, 95 % interval [{100 * lo:.1f}, "
        f"{100 * hi:.1f}] %. Restart of failed scenarios "
        f"({cfg.restart_starts} initial guesses): {int(result.restart.sum())} solved, "
        f"{result.restart_wall_s:.1f} s.",
        "",
        "Every success counted here, and every `success = True` in `paths_*.npz`, passed "
        "the independent check. Solver-reported successes that the verifier rejected: "
        + ", ".join(f"{n} {int(np.sum(r.success & ~r.verified))}" for n, r in runs.items())
        + ".",
        "",
    ]
    lines += _reproduction_section(result)
    lines += _agreement_section(result)
    lines += _counts_section(result)
    lines += _causes_section(result)
    lines += [
        "## Figures",
        "",
        "![iterations](iterations.png)",
        "![success rates](success_rates.png)",
        "![failure causes](failure_causes.png)",
        "![clearance](clearance.png)",
        "![paths](paths_3d.png)",
        "![control points](control_points.png)",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def _clearance(result: PaperResult) -> np.ndarray:
    """``(B,)`` the clearance bound (m); ``inf`` with one vehicle."""
    if result.clearance is None:
        return np.full(result.config.runs, np.inf)
    return np.asarray(result.clearance.bound)


def _reproduction_section(result: PaperResult) -> list[str]:
    """What reproduced and what did not, read off the measured figures."""
    runs, total = result.runs, result.config.runs
    paper_rate = 1 - PAPER_FAILURE_RATE
    e_min = np.asarray(result.scenarios.min_separation)
    proven = analysis.proven_infeasible(_clearance(result), e_min, result.kinematic)
    paper_failures = round(PAPER_FAILURE_RATE * PAPER_RUNS)
    lines = ["## What reproduced and what did not", ""]
    for name, run in runs.items():
        k = int(run.verified.sum())
        low, high = analysis.wilson_interval(k, total)
        verdict = "reproduced" if low <= paper_rate <= high else "not reproduced"
        lines.append(
            f"- Success rate, {name}: {_pct(k, total)} {_interval(k, total)} against "
            f"the paper's 87.6 %: {verdict} (the interval "
            f"{'contains' if verdict == 'reproduced' else 'excludes'} 87.6 %)."
        )
    n_proven = int(proven.sum())
    lines.append(
        f"- Infeasible by construction: {n_proven}/{total} = {_pct(n_proven, total)} "
        f"{_interval(n_proven, total)} of these scenarios are proven infeasible; the paper "
        f"reports {paper_failures}/{PAPER_RUNS} = 12.4 % "
        f"{_interval(paper_failures, PAPER_RUNS)} failures. A solver that reports success on "
        "every feasible scenario and on no infeasible one fails exactly the proven share or more."
    )
    feasible = ~proven
    if feasible.any():
        cells = [
            f"{name} {_pct(int(r.verified[feasible].sum()), int(feasible.sum()))}"
            for name, r in runs.items()
        ]
        anyone = np.any([r.verified for r in runs.values()] + [result.restart], axis=0)
        cells.append(
            f"any solver or the restart {_pct(int(anyone[feasible].sum()), int(feasible.sum()))}"
        )
        lines.append(
            f"- On the {int(feasible.sum())} scenarios not proven infeasible: "
            + ", ".join(cells)
            + "."
        )
    for name, run in runs.items():
        d = analysis.distribution(
            run.iterations[run.verified], low=PAPER_ITERATIONS[0], high=PAPER_ITERATIONS[1]
        )
        lines.append(
            f"- Iterations, {name}: median {d.median:.0f}, {100 * d.in_range:.0f} % of "
            "the successes in the paper's 150-300: "
            f"{'reproduced' if d.in_range >= 0.5 else 'not reproduced'} (not the same "
            "quantity: fmincon counted its SQP iterations, these are this solver's own)."
        )
    return [*lines, ""]


def _agreement_section(result: PaperResult) -> list[str]:
    runs = result.runs
    if len(runs) < 2:
        return []
    lines = [
        "## Agreement and objective differences",
        "",
        "| pair | both | only first | only second | neither | median rel. objective "
        "difference (first - second) | median abs. | max abs. |",
        "|---|---|---|---|---|---|---|---|",
    ]
    names = list(runs)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            first, second = runs[names[a]], runs[names[b]]
            counts = analysis.agreement(first.verified, second.verified)
            both = first.verified & second.verified
            rel = analysis.objective_differences(first.cost, second.cost, both)
            stats = (
                (f"{np.median(rel):.2e} | {np.median(np.abs(rel)):.2e} | {np.max(np.abs(rel)):.2e}")
                if rel.size
                else "n/a | n/a | n/a"
            )
            lines.append(
                f"| {names[a]} vs {names[b]} | {counts.both} | {counts.only_first} | "
                f"{counts.only_second} | {counts.neither} | {stats} |"
            )
    return [*lines, ""]


def _counts_section(result: PaperResult) -> list[str]:
    lines = [
        "## Iterations and function evaluations (verified successes)",
        "",
        "The paper: 150-300 iterations for converged runs. `jax` counts inner "
        "(damped Gauss-Newton) iterations, scipy its `nit`.",
        "",
        "| solver | quantity | median | quartiles | range | share in 150-300 |",
        "|---|---|---|---|---|---|",
    ]
    for name, run in result.runs.items():
        for label, values in (
            ("iterations", run.iterations),
            ("function evaluations", run.function_evaluations),
        ):
            d = analysis.distribution(
                values[run.verified], low=PAPER_ITERATIONS[0], high=PAPER_ITERATIONS[1]
            )
            lines.append(
                f"| {name} | {label} | {d.median:.0f} | {d.q1:.0f}-{d.q3:.0f} | "
                f"{d.minimum:.0f}-{d.maximum:.0f} | {100 * d.in_range:.0f} % |"
            )
        if name == "jax":
            d = analysis.distribution(run.outer_iterations[run.verified])
            lines.append(
                f"| jax | outer (multiplier) updates | {d.median:.0f} | "
                f"{d.q1:.0f}-{d.q3:.0f} | {d.minimum:.0f}-{d.maximum:.0f} | |"
            )
    return [*lines, ""]


def _causes_section(result: PaperResult) -> list[str]:
    e_min = float(np.asarray(result.scenarios.min_separation)[0])
    lines = [
        "## Failure causes",
        "",
        "- `infeasible-clearance`: proven infeasible. Near an end every path stays "
        "within `s_max t^2 / 2` of its end tangent, so the separation of two paths is "
        "at most `|tangent_i(t) - tangent_j(t')| + s_max (t^2 + t'^2) / 2` for any "
        f"`t, t'` (`analysis.clearance_bound`); here that bound is below E_min = {e_min:g} m.",
        "- `infeasible-kinematics`: proven infeasible: a linear relaxation of one "
        "vehicle's speed, acceleration and airspace bounds has no solution "
        "(`analysis.kinematic_bound` > 1).",
        "- `solver`: another solver or the restart found verified paths.",
        "- `nearly-infeasible`: nobody solved it and the clearance bound is below "
        f"{1.25 * e_min:g} m (1.25 E_min).",
        "- `unexplained`: none of these.",
        "",
        "| solver | failures | " + " | ".join(analysis.CAUSES) + " |",
        "|---|---|" + "---|" * len(analysis.CAUSES),
    ]
    for name, causes in result.causes.items():
        counts = [int(np.sum(causes == c)) for c in analysis.CAUSES]
        lines.append(
            f"| {name} | {int(np.sum(causes != ''))} | " + " | ".join(map(str, counts)) + " |"
        )
    if result.clearance is not None:
        bound = result.clearance.bound
        proven = int(np.sum(bound < e_min))
        total = result.config.runs
        by_kinematics = int(np.sum(analysis.proven_infeasible(np.inf, e_min, result.kinematic)))
        lines += [
            "",
            f"Proven infeasible by the clearance bound: {proven}/{total} = "
            f"{_pct(proven, total)} {_interval(proven, total)}; by the kinematic "
            f"relaxation: {by_kinematics} (largest "
            f"bound {np.max(result.kinematic):.2f} of s_max).",
            "",
            "Verified success rate by clearance bound:",
            "",
            "| clearance bound (m) | runs | " + " | ".join(result.runs) + " |",
            "|---|---|" + "---|" * len(result.runs),
        ]
        edges = [0.0, e_min, 1.25 * e_min, 1.5 * e_min, 2 * e_min, np.inf]
        for lo, hi in itertools.pairwise(edges):
            inside = (bound >= lo) & (bound < hi)
            n = int(inside.sum())
            cells = [_pct(int(r.verified[inside].sum()), n) for r in result.runs.values()]
            lines.append(f"| {lo:g}-{hi:g} | {n} | " + " | ".join(cells) + " |")
    return [*lines, ""]
