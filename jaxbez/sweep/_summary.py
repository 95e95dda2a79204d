"""Per-cell statistics of a sweep's dataset ([`summarize`][jaxbez.sweep.summarize])."""

from __future__ import annotations

import numpy as np

from jaxbez import analysis
from jaxbez.sweep._spec import SweepSpec

__all__ = ["SUMMARY_COLUMNS", "pooled", "summarize"]

# What summarize reads from the dataset (a few columns: bounded memory).
SUMMARY_COLUMNS = ("cell", "success", "proven_infeasible", "cost", "inner_iterations")


def _interval(successes: int, trials: int) -> tuple[float, float]:
    return analysis.wilson_interval(successes, trials) if trials else (np.nan, np.nan)


def summarize(table, spec: SweepSpec):
    """One row per cell: its parameters, success with a 95 % Wilson interval, and more.

    Args:
        table: the dataset (a ``pyarrow.Table`` or a pandas DataFrame) with at least
            `SUMMARY_COLUMNS`.
        spec: the sweep's spec (the cells' parameters).

    Returns:
        A pandas DataFrame: ``cell``, the axes, ``scenarios``, ``successes``,
        ``success_rate``, ``success_low`` and ``success_high`` (Wilson, 95 %),
        ``proven_infeasible`` (share of the cell), ``cost_q10``, ``cost_median`` and
        ``cost_q90`` (over successes; NaN where none), ``median_inner_iterations``.
        Cells with no rows yet (an unfinished sweep) are left out.
    """
    import pandas as pd

    frame = table if isinstance(table, pd.DataFrame) else table.to_pandas()
    cells = spec.cells()
    rows = []
    for cell, group in frame.groupby("cell", sort=True):
        n, successes = len(group), int(group["success"].sum())
        low, high = _interval(successes, n)
        cost = group["cost"][group["success"]].to_numpy()
        quantiles = np.quantile(cost, [0.1, 0.5, 0.9]) if len(cost) else [np.nan] * 3
        rows.append(
            dict(
                cell=int(cell),
                **cells[int(cell)],
                scenarios=n,
                successes=successes,
                success_rate=successes / n,
                success_low=low,
                success_high=high,
                proven_infeasible=float(group["proven_infeasible"].mean()),
                cost_q10=quantiles[0],
                cost_median=quantiles[1],
                cost_q90=quantiles[2],
                median_inner_iterations=float(group["inner_iterations"].median()),
            )
        )
    return pd.DataFrame(rows)


def pooled(summary, axis: str, *, bins: int | None = None):
    """Success over ``axis`` alone, pooling the other axes' cells.

    Args:
        summary: [`summarize`][jaxbez.sweep.summarize]'s DataFrame.
        axis: an axis name.
        bins: ``None`` groups by the axis's values (grid axes); an int groups into
            that many equal-width bins (range axes), labelled by their centres.

    Returns:
        A DataFrame with ``axis``, ``scenarios``, ``successes``, ``success_rate``,
        ``success_low``, ``success_high`` and ``proven_infeasible``, sorted by ``axis``.
    """
    import pandas as pd

    key = summary[axis]
    if bins is not None:
        edges = np.linspace(key.min(), key.max(), bins + 1)
        which = np.clip(np.searchsorted(edges, key, side="right") - 1, 0, bins - 1)
        key = pd.Series(0.5 * (edges[which] + edges[which + 1]), index=summary.index)
    rows = []
    for value, group in summary.groupby(key, sort=True):
        n, successes = int(group["scenarios"].sum()), int(group["successes"].sum())
        low, high = _interval(successes, n)
        infeasible = float((group["proven_infeasible"] * group["scenarios"]).sum() / n)
        rows.append(
            {
                axis: value,
                "scenarios": n,
                "successes": successes,
                "success_rate": successes / n,
                "success_low": low,
                "success_high": high,
                "proven_infeasible": infeasible,
            }
        )
    return pd.DataFrame(rows)
