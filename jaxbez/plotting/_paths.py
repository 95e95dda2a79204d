"""Figures of paths: curves, speed enclosures, speed and acceleration profiles, 3D paths.

matplotlib is imported inside each function (through `_axes` or directly).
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


def _paths(ctrl, name: str, dims=(2, 3)) -> tuple[np.ndarray, bool]:
    """``ctrl`` as ``(m, n+1, d)`` and whether it was one path ``(n+1, d)``."""
    array = np.asarray(ctrl)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name}: control points must be real numbers; got dtype {array.dtype}.")
    if array.ndim not in (2, 3) or array.shape[-1] not in dims or array.shape[-2] < 2:
        raise ValueError(
            f"{name} draws one path (n+1, d) or the paths of one scenario (m, n+1, d), d in "
            f"{dims}, n >= 1; got shape {array.shape}. For a Solution, pass solution.ctrl[k]."
        )
    return (array[None], True) if array.ndim == 2 else (array, False)


def _is_rgb(value) -> bool:
    return (
        isinstance(value, tuple | list)
        and len(value) in (3, 4)
        and all(isinstance(v, int | float) for v in value)
    )


def _styles(count: int, color, label, default_label) -> list[tuple]:
    """``(colour, label)`` per path: one value for every path, or a sequence of ``count``.

    A single label for several paths is numbered (``"UAV" -> "UAV 1", "UAV 2"``).
    """
    if color is None:
        # One path takes the axes' next colour (several calls on one axes differ).
        colors = [None] if count == 1 else [f"C{k}" for k in range(count)]
    elif isinstance(color, str) or _is_rgb(color):
        colors = [color] * count
    else:
        colors = list(color)
    if label is None:
        labels = [default_label(k) for k in range(count)]
    elif isinstance(label, str):
        labels = [label] if count == 1 else [f"{label} {k + 1}" for k in range(count)]
    else:
        labels = list(label)
    for name, values in (("color", colors), ("label", labels)):
        if len(values) != count:
            raise ValueError(f"{name} has {len(values)} entries for {count} paths.")
    return list(zip(colors, labels, strict=True))


def plot_curve(ctrl, *, ax=None, num_points=200, control_polygon=True, label=None, color=None):
    """Draws one curve or the paths of one scenario in x-y, with their control polygons.

    Each path starts at a circle and ends at a triangle; the axes get ``x (m)`` and
    ``y (m)`` labels (unless they have labels already) and a legend when a path has a
    label.

    Args:
        ctrl: ``(n+1, d)`` control points of one curve or ``(m, n+1, d)`` of ``m``
            paths (metres, ``d`` = 2 or 3; 3D paths are drawn in x-y).
        ax: axes to draw into; a new figure's axes when ``None``.
        num_points: samples along each curve.
        control_polygon: also draw the control points joined by dashed lines.
        label: legend label (one curve), or one per path (default ``UAV k`` for
            several paths, none for one curve).
        color: matplotlib colour (one curve, or one for all), or one per path (default:
            the axes' colour cycle for one curve, ``C0, C1, ...`` for several).

    Returns:
        The axes.

    Raises:
        ValueError: a shape other than ``(n+1, d)`` or ``(m, n+1, d)``, or a list of
            colours or labels of another length.
    """
    paths, single = _paths(ctrl, "plot_curve")
    styles = _styles(len(paths), color, label, lambda k: None if single else f"UAV {k + 1}")
    ax = _axes(ax)
    for path, (colour, name) in zip(paths, styles, strict=True):
        points = np.asarray(bezier.evaluate(path, np.linspace(0.0, 1.0, num_points)))
        (line,) = ax.plot(points[:, 0], points[:, 1], color=colour, label=name, lw=2)
        colour = line.get_color()
        if control_polygon:
            ax.plot(path[:, 0], path[:, 1], "o--", color=colour, alpha=0.5, ms=4, lw=1)
        ax.plot(*points[0, :2], "o", color=colour, ms=7, mec="k", mew=0.6)
        ax.plot(*points[-1, :2], "^", color=colour, ms=8, mec="k", mew=0.6)
    if not ax.get_xlabel():
        ax.set_xlabel("x (m)")
    if not ax.get_ylabel():
        ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    if any(name for _, name in styles) or ax.get_legend() is not None:
        _legend_with_ends(ax)
    return ax


def _legend_with_ends(ax) -> None:
    """The axes' legend, with one grey entry each for the start and end markers."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    keep = [(h, t) for h, t in zip(handles, labels, strict=True) if t not in ("start", "end")]
    ends = [
        Line2D([], [], ls="", marker=m, color="0.6", mec="k", mew=0.6, ms=s, label=t)
        for m, s, t in (("o", 7, "start"), ("^", 8, "end"))
    ]
    handles = [h for h, _ in keep] + ends
    ax.legend(handles, [h.get_label() for h in handles], loc="best", fontsize=8)


def plot_speed_bounds(ctrl, duration, *, depth=3, ax=None, num_points=400, label=None, color=None):
    """Speed ``|P'(tau)|`` along each path with its certified per-piece enclosures.

    The squared speed is a Bernstein polynomial (``bezier.product``); each of the
    ``2**depth`` pieces gets the enclosure of ``bezier.bounds``, drawn as a band in
    the path's colour.

    Args:
        ctrl: ``(n+1, d)`` control points of one path or ``(m, n+1, d)`` of a
            scenario's paths, in metres.
        duration: ``T`` in seconds.
        depth: subdivision depth of the enclosure.
        ax: axes to draw into; a new figure's axes when ``None``.
        num_points: samples of the true speed.
        label: legend label (one path), or one per path (default ``UAV k``).
        color: a colour (one path, or one for all), or one per path.

    Returns:
        The axes.
    """
    paths, single = _paths(ctrl, "plot_speed_bounds", dims=(1, 2, 3))
    default = (lambda k: "speed") if single else (lambda k: f"UAV {k + 1}")
    styles = _styles(len(paths), color, label, default)
    ax = _axes(ax)
    edges = np.linspace(0.0, float(duration), 2**depth + 1)
    s = np.linspace(0.0, 1.0, num_points)
    for k, (path, (colour, name)) in enumerate(zip(paths, styles, strict=True)):
        velocity = bezier.derivative(path, 1, duration)
        speed = np.linalg.norm(np.asarray(bezier.evaluate(velocity, s)), axis=-1)
        (line,) = ax.plot(s * duration, speed, color=colour, lw=2, label=name)
        squared = bezier.product(velocity, velocity)
        pieces = np.asarray(bezier.subdivide(squared[:, None], depth))[:, :, 0]
        lower, upper = (np.asarray(b) for b in bezier.bounds(pieces, 0))
        for j in range(2**depth):
            ax.fill_between(
                edges[j : j + 2],
                np.sqrt(max(float(lower[j]), 0.0)),
                np.sqrt(float(upper[j])),
                color=line.get_color(),
                alpha=0.25,
                lw=0,
                label="certified enclosure" if (k == 0 and j == 0) else None,
            )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_profiles(ctrl, scenario, *, axes=None, num_points=400, label=None, color=None):
    """Speed and acceleration of every vehicle of one solved scenario, with the limits.

    Args:
        ctrl: ``(m, n+1, d)`` control points of the scenario's paths (m), e.g.
            ``solution.ctrl[k]``.
        scenario: the scenario, unbatched (``scenarios[k]``): its duration, speed
            limits and acceleration bound are drawn as lines.
        axes: two axes (speed, acceleration); new ones when ``None``.
        num_points: samples per path.
        label: one label per vehicle (default ``UAV k``).
        color: one colour per vehicle (default the colour cycle).

    Returns:
        The two axes.

    Raises:
        ValueError: a bad shape, or a batched scenario.
    """
    paths, _ = _paths(ctrl, "plot_profiles", dims=(2, 3))
    if np.ndim(scenario.duration) != 0:
        raise ValueError(
            f"plot_profiles takes one scenario; got batch shape {np.shape(scenario.duration)}: "
            "index it first (scenarios[k])."
        )
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top, bottom = axes
    duration = float(scenario.duration)
    s = np.linspace(0.0, 1.0, num_points)
    styles = _styles(len(paths), color, label, lambda k: f"UAV {k + 1}")
    for path, (colour, name) in zip(paths, styles, strict=True):
        velocity = np.asarray(bezier.evaluate(bezier.derivative(path, 1, duration), s))
        accel = np.asarray(bezier.evaluate(bezier.derivative(path, 2, duration), s))
        top.plot(s * duration, np.linalg.norm(velocity, axis=-1), color=colour, lw=2, label=name)
        bottom.plot(s * duration, np.linalg.norm(accel, axis=-1), color=colour, lw=2, label=name)
    for value, text in ((scenario.min_speed, "min_speed"), (scenario.max_speed, "max_speed")):
        top.axhline(float(value), color="k", ls="--", lw=1)
        top.annotate(text, (duration, float(value)), fontsize=7, ha="right", va="bottom")
    bottom.axhline(float(scenario.max_accel), color="k", ls="--", lw=1)
    bottom.annotate(
        "max_accel", (duration, float(scenario.max_accel)), fontsize=7, ha="right", va="bottom"
    )
    top.set_ylabel("speed (m/s)")
    bottom.set_ylabel("acceleration (m/s^2)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8, loc="best")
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


def _limits(ax, points: np.ndarray, margin: float = 0.08) -> None:
    """Equal-scale 3D limits around ``points (..., 3)`` with a relative margin."""
    low, high = points.reshape(-1, 3).min(0), points.reshape(-1, 3).max(0)
    centre, half = (low + high) / 2, (1 + margin) * max(float(np.max(high - low)) / 2, 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)


def plot_paths_3d(
    ctrl, *, centre=None, radius=None, ax=None, num_points=200, zoom=True, label=None, color=None
):
    """Paths of one scenario in 3D (the paper's Fig. 7), zoomed to the paths.

    Args:
        ctrl: ``(m, n+1, 3)`` control points (m), or ``(n+1, 3)`` for one path.
        centre: the airspace sphere's centre (m; default the origin).
        radius: the airspace sphere's radius (m); not drawn when ``None``.
        ax: a 3D axes; a new one when ``None``.
        num_points: samples per path.
        zoom: limits around the paths (equal scale); the airspace sphere with the
            paths is then drawn small in an inset, as context. ``False`` shows the
            whole sphere in the main axes.
        label: one label per path (default ``UAV k``).
        color: one colour per path, or one for all.

    Returns:
        The axes. Start points are circles, end points triangles.
    """
    paths, _ = _paths(ctrl, "plot_paths_3d", dims=(3,))
    ax = _axes(ax, projection="3d")
    centre = np.zeros(3) if centre is None else np.asarray(centre, float)
    points = np.asarray(bezier.evaluate(paths, np.linspace(0.0, 1.0, num_points)))
    styles = _styles(len(paths), color, label, lambda k: f"UAV {k + 1}")

    def draw(target, width):
        for path, (colour, name) in zip(points, styles, strict=True):
            target.plot(path[:, 0], path[:, 1], path[:, 2], color=colour, lw=width, label=name)
            target.plot(*path[0], "o", color=colour, ms=2 + width)
            target.plot(*path[-1], "^", color=colour, ms=2 + width)

    draw(ax, 2)
    if radius is not None and not zoom:
        _sphere(ax, centre, float(radius))
    if zoom:
        _limits(ax, points)
        if radius is not None:
            # Upper right, where the z axis would have its ticks: they move to the
            # other vertical edge of the box, the inset stays below the title's height.
            ax.zaxis.set_ticks_position("lower")
            ax.zaxis.set_label_position("lower")
            inset = ax.inset_axes([0.74, 0.64, 0.3, 0.3], projection="3d")
            _sphere(inset, centre, float(radius))
            draw(inset, 1)
            for axis in (inset.xaxis, inset.yaxis, inset.zaxis):
                axis.set_ticklabels([])
            inset.set_title(f"airspace, r = {float(radius) / 1000:g} km", fontsize=7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if zoom and radius is not None:
        # mplot3d would draw the label of a left z axis upside down: a plain text instead.
        ax.set_zlabel("")
        ax.text2D(-0.1, 0.45, "z (m)", rotation=90, va="center", transform=ax.transAxes)
    else:
        ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    return ax


def plot_control_points(initial, final, *, ax=None, num_points=200):
    """Initial and final control points and paths of one scenario, in x-y (Fig. 8).

    Args:
        initial: ``(m, n+1, d)`` initial control points (m), ``d >= 2``.
        final: ``(m, n+1, d)`` final control points (m).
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
