"""Figures of the paper's experiment: iterations, failure causes, success rates, clearance."""

from __future__ import annotations

import numpy as np

from jaxbez.plotting._paths import _axes


def plot_iterations(runs, *, axes=None, paper_range=(150, 300)):
    """Iterations and function evaluations per run (the paper's Fig. 5).

    Args:
        runs: solver name -> ``(iterations (B,), function_evaluations (B,),
            success (B,) bool)``.
        axes: two axes (iterations, function evaluations); new ones when ``None``.
        paper_range: the paper's iteration range of converged runs, shaded.

    Returns:
        The two axes. Failures are drawn as crosses.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    top, bottom = axes
    for k, (name, (its, fevals, success)) in enumerate(runs.items()):
        color = f"C{k}"
        index = np.arange(len(its))
        success = np.asarray(success, bool)
        for ax, values in ((top, its), (bottom, fevals)):
            values = np.asarray(values)
            ax.plot(
                index[success], values[success], ".", color=color, ms=4, label=f"{name}: success"
            )
            ax.plot(
                index[~success], values[~success], "x", color=color, ms=5, label=f"{name}: failure"
            )
    top.axhspan(*paper_range, color="0.85", zorder=0, label="paper: 150-300 iterations")
    top.set_ylabel("iterations")
    bottom.set_ylabel("function evaluations")
    bottom.set_xlabel("run")
    for ax in axes:
        ax.set_yscale("log")
    top.legend(fontsize=7, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    return axes


def plot_causes(causes, names, *, ax=None):
    """Counts of failure causes per solver, as grouped bars.

    Args:
        causes: solver name -> ``(B,)`` strings (``""`` for successes).
        names: the cause names, in order.
        ax: axes; a new one when ``None``.

    Returns:
        The axes.
    """
    ax = _axes(ax)
    width = 0.8 / max(len(causes), 1)
    x = np.arange(len(names))
    for k, (solver, values) in enumerate(causes.items()):
        counts = [int(np.sum(np.asarray(values) == c)) for c in names]
        bars = ax.bar(x + (k - (len(causes) - 1) / 2) * width, counts, width, label=solver)
        ax.bar_label(bars, fontsize=7)
    ax.set_xticks(x, names, rotation=15, fontsize=8)
    ax.set_ylabel("failed runs")
    ax.legend()
    return ax


def plot_success_rates(rates, converged=None, *, paper_rate=None, paper_runs=None, ax=None):
    """Success rate per solver with 95 % Wilson intervals.

    Args:
        rates: solver name -> ``(successes, runs)`` (verified).
        converged: solver name -> ``(converged, runs)`` (the optimiser's own exit
            status), drawn as open markers; optional.
        paper_rate: the paper's rate, drawn as a band of its interval; optional.
        paper_runs: the paper's number of runs (the interval's width).
        ax: axes; a new one when ``None``.

    Returns:
        The axes.
    """
    from jaxbez.analysis import wilson_interval

    ax = _axes(ax)
    names = list(rates)
    for k, name in enumerate(names):
        hit, total = rates[name]
        low, high = wilson_interval(hit, total)
        p = hit / total
        ax.errorbar(
            [k],
            [100 * p],
            yerr=[[100 * (p - low)], [100 * (high - p)]],
            fmt="o",
            color=f"C{k}",
            capsize=5,
            label="verified" if k == 0 else None,
        )
        if converged is not None:
            ax.plot(
                [k + 0.15],
                [100 * converged[name][0] / converged[name][1]],
                "D",
                mfc="none",
                color=f"C{k}",
                label="converged (own)" if k == 0 else None,
            )
    if paper_rate is not None:
        ax.axhline(100 * paper_rate, color="k", lw=1, label="paper: 87.6 %")
        if paper_runs:
            low, high = wilson_interval(round(paper_rate * paper_runs), paper_runs)
            ax.axhspan(100 * low, 100 * high, color="0.9", zorder=0)
    ax.set_xticks(range(len(names)), names)
    ax.set_xlim(-0.5, len(names) - 0.5)
    ax.set_ylabel("success rate (%)")
    ax.legend(fontsize=8)
    return ax


def plot_clearance(bound, successes, min_separation, *, ax=None):
    """Verified success against the clearance bound, one row of markers per solver.

    Args:
        bound: ``(B,)`` [`jaxbez.feasibility.clearance_bound`][] (m).
        successes: solver name -> ``(B,)`` bool.
        min_separation: ``E_min`` (m), drawn as a line: left of it, infeasible.
        ax: axes; a new one when ``None``.

    Returns:
        The axes.
    """
    ax = _axes(ax)
    bound = np.asarray(bound)
    for k, ok in enumerate(successes.values()):
        ok = np.asarray(ok, bool)
        ax.plot(bound[ok], np.full(ok.sum(), k), "|", color="tab:green", ms=12)
        ax.plot(bound[~ok], np.full((~ok).sum(), k), "x", color="tab:red", ms=6)
    ax.axvline(min_separation, color="k", lw=1)
    ax.text(min_separation, len(successes) - 0.4, "  E_min: infeasible to the left", fontsize=8)
    ax.set_yticks(range(len(successes)), list(successes))
    ax.set_ylim(-0.7, len(successes) - 0.2)
    ax.set_xscale("log")
    ax.set_xlabel("clearance bound (m): largest separation any feasible paths could have")
    ax.set_title("verified success (|) and failure (x) per run")
    return ax
