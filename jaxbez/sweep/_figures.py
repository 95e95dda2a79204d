"""A sweep's figures: success with Wilson bars against each axis, a heatmap of two axes.

matplotlib is imported inside [`write_figures`][jaxbez.sweep.write_figures] only.
"""

from __future__ import annotations

import pathlib

import numpy as np

from jaxbez.sweep._spec import SweepSpec
from jaxbez.sweep._summary import pooled

__all__ = ["write_figures"]

_RANGE_BINS = 8  # range axes are binned for the figures


# (words, unit) of each preset parameter a sweep can vary; others keep their field name.
_NAMES = {
    "final_heading": ("final heading", "deg"),
    "start_heading": ("start heading", "deg"),
    "max_accel": ("acceleration limit", "m/s²"),
    "duration": ("duration", "s"),
    "min_separation": ("separation E_min", "m"),
    "formation_spacing": ("formation spacing", "m"),
    "max_speed": ("speed limit", "m/s"),
    "min_speed": ("minimum speed", "m/s"),
    "speed": ("speed", "m/s"),
    "radius": ("airspace radius", "m"),
    "region_radius": ("region radius", "m"),
    "altitude": ("altitude", "m"),
}


def _words(axis: str) -> str:
    return _NAMES.get(axis, (axis, None))[0]


def _label(axis: str) -> str:
    words, unit = _NAMES.get(axis, (axis, None))
    return f"{words} ({unit})" if unit else words


def _success_against(ax, summary, spec: SweepSpec, axis: str) -> None:
    bins = None if axis in spec.grid else _RANGE_BINS
    table = pooled(summary, axis, bins=bins)
    x, rate = table[axis].to_numpy(), 100 * table["success_rate"].to_numpy()
    error = 100 * np.maximum(
        0.0,
        np.stack(
            [
                table["success_rate"] - table["success_low"],
                table["success_high"] - table["success_rate"],
            ]
        ),
    )
    ax.errorbar(x, rate, yerr=error, fmt="o-", capsize=3, label="verified success")
    ax.plot(
        x,
        100 * (1 - table["proven_infeasible"].to_numpy()),
        "k:",
        lw=1,
        label="not proven infeasible",
    )
    ax.set_xlabel(_label(axis))
    ax.set_ylabel("scenarios (%)")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    # Below the axes, where it can cover no point.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=8, frameon=False)
    n = int(table["scenarios"].min())
    others = [_words(other) for other in spec.axes if other != axis]
    detail = f"95 % Wilson intervals, at least {n} scenarios per point"
    if others:
        detail += f"; pooled over {' and '.join(others)}"
    ax.set_title(f"Verified success against {_words(axis)}\n{detail}", fontsize=10)


def _heatmap(fig, ax, summary, spec: SweepSpec, first: str, second: str) -> None:
    if first in spec.grid and second in spec.grid:
        grid = summary.pivot_table(index=second, columns=first, values="success_rate")
        xs, ys, values = grid.columns.to_numpy(), grid.index.to_numpy(), grid.to_numpy()
        image = ax.imshow(
            100 * values, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=100
        )
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        for (i, j), value in np.ndenumerate(values):
            ax.text(
                j,
                i,
                f"{100 * value:.0f}",
                ha="center",
                va="center",
                fontsize=7,
                color="w" if value < 0.6 else "k",
            )
    else:
        image = ax.scatter(
            summary[first],
            summary[second],
            c=100 * summary["success_rate"],
            cmap="viridis",
            vmin=0,
            vmax=100,
            s=30,
        )
    fig.colorbar(image, ax=ax, label="verified success (%)")
    ax.set_xlabel(_label(first))
    ax.set_ylabel(_label(second))
    n = int(summary["scenarios"].min())
    ax.set_title(f"Verified success per cell\nat least {n} scenarios each", fontsize=10)


def write_figures(out, summary, spec: SweepSpec) -> list[pathlib.Path]:
    """``success_vs_<axis>.png`` for every axis and ``success_heatmap.png`` for the first two.

    Returns:
        The paths written (none for a sweep without axes).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out, files = pathlib.Path(out), []
    for axis in spec.axes:
        fig, ax = plt.subplots(figsize=(7, 4))
        _success_against(ax, summary, spec, axis)
        files.append(out / f"success_vs_{axis}.png")
        fig.savefig(files[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)
    if len(spec.axes) >= 2:
        fig, ax = plt.subplots(figsize=(7, 5))
        _heatmap(fig, ax, summary, spec, *spec.axes[:2])
        files.append(out / "success_heatmap.png")
        fig.savefig(files[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)
    return files
