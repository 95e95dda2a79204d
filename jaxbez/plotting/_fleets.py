"""Figures of one scenario's fleet, readable for a hundred vehicles.

A top view with one colour per vehicle from a colormap, the certified closest approach
of every pair as a matrix, and the speed and acceleration of all vehicles as bands.
matplotlib is imported inside each function.
"""

from __future__ import annotations

import numpy as np

from jaxbez import bezier, distance
from jaxbez.plotting._paths import _axes, _paths


def _scenario_of(scenario, name: str):
    if np.ndim(scenario.duration) != 0:
        raise ValueError(
            f"{name} takes one scenario; got batch shape {np.shape(scenario.duration)}: "
            "index it first (scenarios[k])."
        )
    return scenario


def _vehicle_colours(count: int, cmap: str):
    import matplotlib

    colormap = matplotlib.colormaps[cmap]
    return colormap, colormap(np.linspace(0.0, 1.0, count))


def plot_fleet(ctrl, *, ax=None, cmap="viridis", num_points=200):
    """The paths of one scenario from above, one colour per vehicle from a colormap.

    Starts are circles, ends triangles; a colour bar numbers the vehicles (no legend:
    it would not fit a hundred entries).

    Args:
        ctrl: ``(m, n+1, d)`` control points of one scenario's paths (m), e.g.
            ``solution.ctrl[k]``; d = 2 or 3 (x-y drawn).
        ax: the axes; a new one when ``None``.
        cmap: a matplotlib colormap name.
        num_points: samples per path.

    Returns:
        The axes.
    """
    import matplotlib

    paths, _ = _paths(ctrl, "plot_fleet")
    ax = _axes(ax)
    colormap, colours = _vehicle_colours(len(paths), cmap)
    points = np.asarray(bezier.evaluate(paths, np.linspace(0.0, 1.0, num_points)))
    for path, colour in zip(points, colours, strict=True):
        ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.2)
    ax.scatter(points[:, 0, 0], points[:, 0, 1], c=colours, marker="o", s=14, zorder=3)
    ax.scatter(points[:, -1, 0], points[:, -1, 1], c=colours, marker="^", s=18, zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{len(paths)} vehicles (o start, ^ end)")
    norm = matplotlib.colors.Normalize(1, max(len(paths), 2))
    bar = ax.figure.colorbar(matplotlib.cm.ScalarMappable(norm, colormap), ax=ax)
    bar.set_label("vehicle")
    return ax


def _pair_distances(ctrl, separation: str) -> np.ndarray:
    """``(m, m)`` certified lower bounds of every pair's distance (m), ``inf`` on the
    diagonal: at one instant (``"temporal"``, `jaxbez.distance.pairwise_closest_approach`)
    or between the paths (``"spatial"``, `jaxbez.distance.pairwise_min_distance`)."""
    paths, _ = _paths(ctrl, "plot_pair_distances")
    if separation == "temporal":
        lower = np.asarray(distance.pairwise_closest_approach(paths).lower)
    elif separation == "spatial":
        lower = np.asarray(distance.pairwise_min_distance(paths).lower)
    else:
        raise ValueError(f"separation must be 'spatial' or 'temporal'; got {separation!r}.")
    i, j = distance.pair_indices(len(paths))
    matrix = np.full((len(paths), len(paths)), np.inf)
    matrix[i, j] = matrix[j, i] = lower
    return matrix


def plot_pair_distances(ctrl, min_separation, *, separation="temporal", ax=None, cmap="magma"):
    """Every pair's certified closest approach as an ``m x m`` matrix, with ``E_min``.

    The colour scale runs from 0 to a few ``E_min``; pairs closer than ``E_min`` are
    outlined in red (none in a certified solution), and the title gives the closest
    pair.

    Args:
        ctrl: ``(m, n+1, d)`` control points of one scenario's paths (m).
        min_separation: ``E_min`` (m).
        separation: ``"temporal"`` (at one instant) or ``"spatial"`` (the paths).
        ax: the axes; a new one when ``None``.
        cmap: a matplotlib colormap name.

    Returns:
        The axes.
    """
    matrix = _pair_distances(ctrl, separation)
    e_min = float(min_separation)
    ax = _axes(ax)
    shown = np.where(np.isfinite(matrix), matrix, np.nan)
    image = ax.imshow(shown, cmap=cmap, vmin=0.0, vmax=4.0 * e_min, origin="lower")
    close = np.argwhere(matrix < e_min)
    if len(close):
        ax.scatter(close[:, 1], close[:, 0], marker="s", facecolors="none", edgecolors="red")
    bar = ax.figure.colorbar(image, ax=ax, extend="max")
    bar.set_label(f"closest approach, {separation} (m)")
    bar.ax.axhline(e_min, color="cyan", lw=2)
    first, second = np.unravel_index(np.argmin(matrix), matrix.shape)
    ax.set_title(
        f"closest pair {first + 1}-{second + 1}: {matrix[first, second]:.1f} m (E_min {e_min:g} m)"
    )
    ax.set_xlabel("vehicle")
    ax.set_ylabel("vehicle")
    ticks = np.arange(0, len(matrix), max(1, len(matrix) // 10))
    ax.set_xticks(ticks, [str(t + 1) for t in ticks])
    ax.set_yticks(ticks, [str(t + 1) for t in ticks])
    return ax


def plot_profile_bands(ctrl, scenario, *, axes=None, num_points=400, color="C0"):
    """Speed and acceleration of all vehicles of one scenario as bands against time.

    The band is the range over the vehicles at each time, the darker band the 10th to
    90th percentile, the line the median; the limits are dashed.

    Args:
        ctrl: ``(m, n+1, d)`` control points of the scenario's paths (m).
        scenario: the scenario, unbatched (``scenarios[k]``).
        axes: two axes (speed, acceleration); new ones when ``None``.
        num_points: samples per path.
        color: the bands' colour.

    Returns:
        The two axes.
    """
    paths, _ = _paths(ctrl, "plot_profile_bands")
    scenario = _scenario_of(scenario, "plot_profile_bands")
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    duration = float(scenario.duration)
    s = np.linspace(0.0, 1.0, num_points)
    time = s * duration
    curves = (
        np.linalg.norm(
            np.asarray(bezier.evaluate(bezier.derivative(paths, k, duration), s)), axis=-1
        )
        for k in (1, 2)
    )
    limits = (
        ((scenario.min_speed, "min_speed"), (scenario.max_speed, "max_speed")),
        ((scenario.max_accel, "max_accel"),),
    )
    names = ("speed (m/s)", "acceleration (m/s^2)")
    for ax, values, lines, name in zip(axes, curves, limits, names, strict=True):
        low, p10, median, p90, high = np.percentile(values, [0, 10, 50, 90, 100], axis=0)
        ax.fill_between(time, low, high, color=color, alpha=0.2, lw=0, label="all vehicles")
        ax.fill_between(time, p10, p90, color=color, alpha=0.4, lw=0, label="10-90 %")
        ax.plot(time, median, color=color, lw=1.5, label="median")
        for value, text in lines:
            ax.axhline(float(value), color="k", ls="--", lw=1)
            ax.annotate(text, (duration, float(value)), fontsize=7, ha="right", va="bottom")
        ax.set_ylabel(name)
    axes[0].set_title(f"{len(paths)} vehicles")
    axes[0].legend(fontsize=8, loc="best")
    axes[1].set_xlabel("time (s)")
    return axes
