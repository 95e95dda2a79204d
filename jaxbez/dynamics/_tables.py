"""The flown trajectories of a `jaxbez.dynamics.fly` as a table (CSV, Parquet)."""

from __future__ import annotations

import numpy as np

from jaxbez import bezier
from jaxbez.dynamics._flight import Flight
from jaxbez.dynamics._planned import _paths
from jaxbez.scenarios import Scenario

__all__ = ["FLIGHT_COLUMNS", "flight_frame"]

FLIGHT_COLUMNS = (
    "scenario",
    "vehicle",
    "draw",
    "time",
    "x",
    "y",
    "z",
    "planned_x",
    "planned_y",
    "planned_z",
    "deviation",
)
"""The columns of `flight_frame`, in order."""


def flight_frame(scenarios: Scenario, solution, flight: Flight):
    """The flown and the planned positions of every flight, one row per output time.

    Args:
        scenarios: the flown batch ``(B,)``.
        solution: its [`Solution`][jaxbez.Solution] (the plans).
        flight: what [`fly`][jaxbez.dynamics.fly] returned with ``keep_positions=True``.

    Returns:
        A ``pandas.DataFrame`` with `FLIGHT_COLUMNS`: indices, ``time`` (s), the flown
        ``x, y, z`` and the planned ``planned_x, planned_y, planned_z`` at that time (m),
        and their distance ``deviation`` (m). Write it with ``frame.to_parquet(...)``
        or ``frame.to_csv(...)``.

    Raises:
        ValueError: a flight without positions, or of another batch.
    """
    import pandas as pd

    if not isinstance(flight, Flight) or flight.positions is None:
        raise ValueError("flight must be what dynamics.fly returned with keep_positions=True.")
    ctrl, _ = _paths(scenarios, solution)
    total, m, _, samples = flight.positions.shape[:4]
    if (total, m) != ctrl.shape[:2] or flight.times.shape != (total, samples):
        raise ValueError(
            f"the flight has {total} scenarios of {m} vehicles; the scenarios {ctrl.shape[0]} "
            f"of {ctrl.shape[1]}."
        )
    if ctrl.shape[-1] == 2:
        ctrl = np.concatenate([ctrl, np.zeros((*ctrl.shape[:-1], 1))], axis=-1)
    fraction = flight.times / np.asarray(scenarios.duration)[:, None]  # (B, k), in [0, 1]
    planned = np.stack(
        [np.asarray(bezier.evaluate(ctrl[b], np.clip(fraction[b], 0.0, 1.0))) for b in range(total)]
    )  # (B, m, k, 3)
    planned = np.broadcast_to(planned[:, :, None], flight.positions.shape)
    shape = flight.positions.shape[:4]
    index = np.indices(shape)
    columns = {
        "scenario": index[0].ravel(),
        "vehicle": index[1].ravel(),
        "draw": index[2].ravel(),
        "time": np.broadcast_to(flight.times[:, None, None, :], shape).ravel(),
    }
    for k, axis in enumerate("xyz"):
        columns[axis] = flight.positions[..., k].ravel()
    for k, axis in enumerate("xyz"):
        columns[f"planned_{axis}"] = planned[..., k].ravel()
    columns["deviation"] = np.linalg.norm(flight.positions - planned, axis=-1).ravel()
    return pd.DataFrame(columns)
