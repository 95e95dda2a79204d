"""The figures of the paper's experiment (`FIGURES`), drawn with
[`jaxbez.plotting`][] (matplotlib is imported inside
`write_figures`)."""

from __future__ import annotations

import pathlib

import numpy as np

from jaxbez import analysis, problem
from jaxbez.analysis import PAPER_FAILURE_RATE, PAPER_ITERATIONS, PAPER_RUNS
from jaxbez.paper.results import PaperResult
from jaxbez.solver import Status

__all__ = ["FIGURES", "write_figures"]


FIGURES = (
    "iterations.png",
    "paths_3d.png",
    "control_points.png",
    "failure_causes.png",
    "success_rates.png",
    "clearance.png",
)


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
