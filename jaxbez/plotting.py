"""Figures. matplotlib is imported inside each function, never at package import.

Every function draws into a given ``matplotlib.axes.Axes`` (or makes one) and
returns it, so figures compose; none of them shows a window.
"""

from __future__ import annotations

import numpy as np

from jaxbez import bezier


def _axes(ax, projection=None):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 5))
    return fig.add_subplot(projection=projection)


def plot_curve(ctrl, *, ax=None, num_points=200, control_polygon=True, label=None, color=None):
    """Draws one 2D curve and, optionally, its control polygon.

    Args:
        ctrl: ``(n+1, 2)`` control points (metres).
        ax: axes to draw into; a new figure's axes when ``None``.
        num_points: samples along the curve.
        control_polygon: also draw the control points joined by dashed lines.
        label: legend label of the curve.
        color: matplotlib colour of curve and polygon.

    Returns:
        The axes.
    """
    ctrl = np.asarray(ctrl)
    if ctrl.ndim != 2 or ctrl.shape[1] != 2:
        raise ValueError(f"plot_curve draws one 2D curve (n+1, 2); got shape {ctrl.shape}.")
    ax = _axes(ax)
    points = np.asarray(bezier.evaluate(ctrl, np.linspace(0.0, 1.0, num_points)))
    (line,) = ax.plot(points[:, 0], points[:, 1], color=color, label=label, lw=2)
    if control_polygon:
        ax.plot(ctrl[:, 0], ctrl[:, 1], "o--", color=line.get_color(), alpha=0.5, ms=4, lw=1)
    ax.set_aspect("equal", adjustable="datalim")
    return ax


def plot_speed_bounds(ctrl, duration, *, depth=3, ax=None, num_points=400):
    """Speed ``|P'(tau)|`` along one curve with its certified per-piece enclosures.

    The squared speed is a Bernstein polynomial (``bezier.product``); each of the
    ``2**depth`` pieces gets the enclosure of ``bezier.bounds``, drawn as a band.

    Args:
        ctrl: ``(n+1, d)`` control points in metres.
        duration: ``T`` in seconds.
        depth: subdivision depth of the enclosure.
        ax: axes to draw into; a new figure's axes when ``None``.
        num_points: samples of the true speed.

    Returns:
        The axes.
    """
    ax = _axes(ax)
    velocity = bezier.derivative(ctrl, 1, duration)
    s = np.linspace(0.0, 1.0, num_points)
    speed = np.linalg.norm(np.asarray(bezier.evaluate(velocity, s)), axis=-1)
    squared = bezier.product(velocity, velocity)
    pieces = np.asarray(bezier.subdivide(squared[:, None], depth))[:, :, 0]
    lower, upper = bezier.bounds(pieces, 0)
    edges = np.linspace(0.0, duration, 2**depth + 1)
    for k in range(2**depth):
        ax.fill_between(
            edges[k : k + 2],
            np.sqrt(max(float(lower[k]), 0.0)),
            np.sqrt(float(upper[k])),
            color="tab:orange",
            alpha=0.3,
            lw=0,
            label="certified enclosure" if k == 0 else None,
        )
    ax.plot(s * duration, speed, color="tab:blue", lw=2, label="speed")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.legend(loc="best")
    return ax


# ------------------------------------------------- the paper's experiment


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


def _sphere(ax, centre, radius):
    u, v = np.mgrid[0 : 2 * np.pi : 25j, 0 : np.pi : 13j]
    ax.plot_wireframe(
        centre[0] + radius * np.cos(u) * np.sin(v),
        centre[1] + radius * np.sin(u) * np.sin(v),
        centre[2] + radius * np.cos(v),
        color="0.8",
        lw=0.4,
    )


def plot_paths_3d(ctrl, *, centre=None, radius=None, ax=None, num_points=200):
    """Paths of one scenario in 3D, with the airspace sphere (the paper's Fig. 7).

    Args:
        ctrl: ``(m, n+1, 3)`` control points (m).
        centre, radius: the airspace sphere (m); not drawn when ``None``.
        ax: a 3D axes; a new one when ``None``.
        num_points: samples per path.

    Returns:
        The axes. Start points are circles, end points triangles.
    """
    ctrl = np.asarray(ctrl)
    if ctrl.ndim != 3 or ctrl.shape[-1] != 3:
        raise ValueError(f"plot_paths_3d draws (m, n+1, 3) control points; got {ctrl.shape}.")
    ax = _axes(ax, projection="3d")
    if radius is not None:
        _sphere(ax, np.zeros(3) if centre is None else np.asarray(centre), float(radius))
    points = np.asarray(bezier.evaluate(ctrl, np.linspace(0.0, 1.0, num_points)))
    for k, path in enumerate(points):
        ax.plot(path[:, 0], path[:, 1], path[:, 2], color=f"C{k}", lw=2, label=f"UAV {k + 1}")
        ax.plot(*path[0], "o", color=f"C{k}")
        ax.plot(*path[-1], "^", color=f"C{k}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    return ax


def plot_control_points(initial, final, *, ax=None, num_points=200):
    """Initial and final control points and paths of one scenario, in x-y (Fig. 8).

    Args:
        initial, final: ``(m, n+1, d)`` control points (m), ``d >= 2``.
        ax: axes; a new one when ``None``.
        num_points: samples per path.

    Returns:
        The axes: initial polygons dashed with open markers, final ones solid.
    """
    initial, final = np.asarray(initial), np.asarray(final)
    if initial.shape != final.shape or initial.ndim != 3 or initial.shape[-1] < 2:
        raise ValueError(f"need two (m, n+1, d) arrays; got {initial.shape}, {final.shape}.")
    ax = _axes(ax)
    s = np.linspace(0.0, 1.0, num_points)
    for k in range(len(final)):
        color = f"C{k}"
        for ctrl, style, label in ((initial[k], "--", "initial"), (final[k], "-", "final")):
            path = np.asarray(bezier.evaluate(ctrl, s))
            ax.plot(
                path[:, 0],
                path[:, 1],
                style,
                color=color,
                lw=1.5 if style == "-" else 1,
                label=f"UAV {k + 1} {label}",
            )
            ax.plot(
                ctrl[:, 0],
                ctrl[:, 1],
                "o" if style == "-" else "s",
                color=color,
                mfc=color if style == "-" else "none",
                ms=5,
                ls=":",
                lw=0.8,
            )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, ncol=2)
    return ax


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
        paper_rate, paper_runs: the paper's rate and its number of runs, drawn as a
            band of its interval; optional.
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
        bound: ``(B,)`` :func:`jaxbez.analysis.clearance_bound` (m).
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
