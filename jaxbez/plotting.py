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
