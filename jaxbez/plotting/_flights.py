"""Figures of flown paths (`jaxbez.dynamics.fly`): planned against flown, and the flown
separation's distribution against the planned one."""

from __future__ import annotations

import numpy as np

from jaxbez import bezier
from jaxbez.plotting._paths import _axes


def plot_flights(planned, flown, *, ax=None, num_points=400):
    """One scenario's planned paths (dashed) and their flights (thin), seen from above.

    Args:
        planned: ``(m, n+1, d)`` control points of the plans (m).
        flown: ``(m, k, 3)`` or ``(m, D, k, 3)`` flown positions (m), e.g.
            ``flight.trajectory.position[b]`` of a `fly` with ``keep_trajectories=True``.
        ax: axes; a new one when ``None``.
        num_points: points per planned curve.

    Returns:
        The axes.
    """
    import matplotlib.pyplot as plt

    ax = _axes(ax)
    planned = np.asarray(planned, float)
    flown = np.asarray(flown, float)
    if planned.ndim != 3 or flown.ndim not in (3, 4) or flown.shape[0] != planned.shape[0]:
        raise ValueError(
            f"planned must be (m, n+1, d) and flown (m, k, 3) or (m, D, k, 3) of the same m; "
            f"got {planned.shape} and {flown.shape}."
        )
    flown = flown[:, None] if flown.ndim == 3 else flown
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    s = np.linspace(0.0, 1.0, num_points)
    for v in range(planned.shape[0]):
        color = colors[v % len(colors)]
        curve = np.asarray(bezier.evaluate(planned[v], s))
        ax.plot(curve[:, 0], curve[:, 1], "--", color=color, lw=1.5, label=f"vehicle {v} planned")
        for d, path in enumerate(flown[v]):
            ax.plot(
                path[:, 0],
                path[:, 1],
                color=color,
                lw=0.6,
                alpha=0.7,
                label=f"vehicle {v} flown" if d == 0 else None,
            )
        ax.plot(*curve[0, :2], "o", color=color, ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7)
    return ax


def plot_flown_separation(flown, planned, min_separation, *, ax=None, bins=40):
    """Histograms of the flown separation per condition against the planned one.

    Args:
        flown: label -> ``(N,)`` flown separations (m), e.g. ``flight.flown_separation``
            of the successes, one entry per wind.
        planned: ``(M,)`` the plans' separations (m).
        min_separation: ``E_min`` (m), drawn as a line.
        ax: axes; a new one when ``None``.
        bins: histogram bins over the common range.

    Returns:
        The axes.
    """
    ax = _axes(ax)
    planned = np.asarray(planned, float).ravel()
    values = {label: np.asarray(x, float).ravel() for label, x in flown.items()}
    every = np.concatenate([planned, *values.values()])
    every = every[np.isfinite(every)]
    if every.size == 0:
        raise ValueError("no finite separation to draw.")
    edges = np.linspace(every.min(), np.quantile(every, 0.98), bins + 1)
    ax.hist(planned, bins=edges, color="0.75", label="planned", density=True)
    for label, x in values.items():
        ax.hist(x[np.isfinite(x)], bins=edges, histtype="step", lw=1.5, density=True, label=label)
    ax.axvline(min_separation, color="k", lw=1)
    ax.set_xlabel("smallest distance between the paths of a scenario (m)")
    ax.set_ylabel("density")
    ax.legend(fontsize=8)
    return ax
