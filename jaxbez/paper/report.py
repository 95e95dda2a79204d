"""The files of the paper's experiment: ``results.csv``, ``paths_<solver>.npz``,
figures and ``report.md``, from a `PaperResult`.

`write_outputs` writes them all into a folder and times the writing:

* ``report.md``: success rates with 95 % Wilson intervals against the paper's
  87.6 %, agreement matrices, objective differences, iteration and
  function-evaluation distributions against the paper's 150-300, the failure
  causes with counts, timings;
* ``results.csv`` (and ``results.parquet`` when pyarrow is installed): one row per
  scenario and solver (columns in `CSV_COLUMNS`);
* ``paths_<solver>.npz``: ``ctrl (B, m, n+1, d)`` (m), ``success (B,)`` (verified)
  and the scenarios under the paper's names (`NPZ_FIELDS`; the limits, the
  radius and the centre once where every run shares them, e.g. ``f_min ()`` and
  ``centre (d,)``); `load_paths` reads one back;
* figures (`FIGURES`): ``iterations.png`` (the paper's Fig. 5),
  ``paths_3d.png`` (Fig. 7), ``control_points.png`` (Fig. 8),
  ``failure_causes.png``, ``success_rates.png``, ``clearance.png`` (success against
  the clearance bound).

Host-side I/O only: numpy, csv, matplotlib (imported inside
`write_figures`), pyarrow when installed.
"""

from __future__ import annotations

import itertools
import os
import pathlib
import platform
import time

import numpy as np

from jaxbez import analysis, feasibility
from jaxbez.analysis import PAPER_FAILURE_RATE, PAPER_ITERATIONS, PAPER_RUNS
from jaxbez.paper.columns import (
    CSV_COLUMNS,
    NPZ_FIELDS,
    NPZ_KEYS,
    clearance_column,
    load_paths,
    write_paths,
    write_tables,
)
from jaxbez.paper.figures import FIGURES, write_figures
from jaxbez.paper.results import PaperResult
from jaxbez.solver import Status

__all__ = [
    "CSV_COLUMNS",
    "FIGURES",
    "NPZ_FIELDS",
    "NPZ_KEYS",
    "load_paths",
    "write_figures",
    "write_outputs",
    "write_paths",
    "write_report",
    "write_tables",
]


def _pct(k, n):
    return f"{100 * k / n:.1f} %" if n else "n/a"


def _interval(k, n):
    low, high = analysis.wilson_interval(k, n)
    return f"[{100 * low:.1f}, {100 * high:.1f}] %"


def write_report(out: pathlib.Path, result: PaperResult, *, writing_s: float = 0.0) -> pathlib.Path:
    """Write ``out/report.md``: the experiment's command and machine, the success rates
    against the paper's, what reproduced, the agreement between the solvers, the counts,
    the failure causes and the figures.

    Args:
        out: the output folder (it exists).
        result: the experiment's `PaperResult`.
        writing_s: the time spent writing the other files (s), for the header.

    Returns:
        The path of the report.
    """
    cfg = result.config
    lines = [
        "# The paper's experiment, reproduced",
        "",
        f"`jaxbez paper --runs {cfg.runs} --seed {cfg.seed} --preset {cfg.preset} "
        f"--reference {','.join(m.lower() for m in cfg.references) or 'none'} "
        f"--starts {cfg.starts}`; {platform.machine()} with "
        f"{os.cpu_count()} CPU cores; {result.wall_s:.0f} s to compute, "
        f"{writing_s:.0f} s to write the files.",
        "",
        "A run is a success when the independent certified verifier (`jaxbez.verify`) "
        "accepts its paths; 'converged' is the optimiser's own exit status (what the "
        "paper's fmincon reported).",
        "",
    ]
    lines += _success_section(result)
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


def _success_section(result: PaperResult) -> list[str]:
    """Each solver's verified successes against the paper's rate, and the restart."""
    cfg, runs, total = result.config, result.runs, result.config.runs
    paper_rate = 1 - PAPER_FAILURE_RATE
    lines = [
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
    return lines


def _reproduction_section(result: PaperResult) -> list[str]:
    """What reproduced and what did not, read off the measured figures."""
    runs, total = result.runs, result.config.runs
    paper_rate = 1 - PAPER_FAILURE_RATE
    e_min = np.asarray(result.scenarios.min_separation)
    proven = feasibility.proven_infeasible(clearance_column(result), e_min, result.kinematic)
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
        f"`t, t'` (`feasibility.clearance_bound`); here that bound is below E_min = {e_min:g} m.",
        "- `infeasible-kinematics`: proven infeasible: a linear relaxation of one "
        "vehicle's speed, acceleration and airspace bounds has no solution "
        "(`feasibility.kinematic_bound` > 1).",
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
        by_kinematics = int(np.sum(feasibility.proven_infeasible(np.inf, e_min, result.kinematic)))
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


def write_outputs(out, result: PaperResult) -> list[pathlib.Path]:
    """Writes every file of the experiment into ``out`` (created if missing).

    Args:
        out: the output folder.
        result: what `jaxbez.paper.run_paper` returned.

    Returns:
        The paths written: tables, paths, figures, then ``report.md`` (which states
        the computing time and the writing time before it).
    """
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    begin = time.perf_counter()
    files = write_tables(out, result) + write_paths(out, result) + write_figures(out, result)
    files.append(write_report(out, result, writing_s=time.perf_counter() - begin))
    return files
