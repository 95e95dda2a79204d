"""A `jaxbez.dynamics.fly` as tables: the separation per scenario and draw, and the flown
trajectories per vehicle and output time (pandas; write them as CSV or Parquet)."""

from __future__ import annotations

import numpy as np

from jaxbez import bezier
from jaxbez.dynamics._closed_loop import Trajectory
from jaxbez.dynamics._flight import Flight
from jaxbez.dynamics._planned import TRAJECTORY_COLUMNS, _as_3d, _paths
from jaxbez.scenarios import Scenario

__all__ = ["FLIGHT_COLUMNS", "SEPARATION_COLUMNS", "flight_frame", "separation_frame"]

SEPARATION_COLUMNS = (
    "scenario",
    "draw",
    "success",
    "min_separation",
    "planned_separation",
    "flown_separation",
    "loss",
    "kept",
    "closest_pair",
    "planned_closest_approach",
    "closest_approach",
    "max_deviation",
    "rms_deviation",
    "saturated",
    "min_airspeed",
)
"""The columns of `separation_frame`, in order."""

FLIGHT_COLUMNS = (
    "scenario",
    "vehicle",
    "draw",
    *TRAJECTORY_COLUMNS[2:12],  # time, position, velocity, acceleration
    "airspeed",
    "flight_path_angle",
    "heading",
    "bank",
    "load_factor",
    "specific_thrust",
    "saturated",
    "planned_x",
    "planned_y",
    "planned_z",
    "deviation",
)
"""The columns of `flight_frame`, in order."""


def _check(scenarios: Scenario, solution, flight: Flight):
    if not isinstance(flight, Flight):
        raise TypeError(f"flight must be what dynamics.fly returned; got {type(flight).__name__}.")
    ctrl, success = _paths(scenarios, solution)
    total, m, draws = flight.max_deviation.shape
    if (total, m) != ctrl.shape[:2]:
        raise ValueError(
            f"the flight has {total} scenarios of {m} vehicles; the scenarios {ctrl.shape[0]} "
            f"of {ctrl.shape[1]}."
        )
    return ctrl, success, draws


def separation_frame(scenarios: Scenario, solution, flight: Flight):
    """The flown separation of every scenario and draw, one row each.

    Args:
        scenarios: the flown batch ``(B,)``.
        solution: its [`Solution`][jaxbez.Solution] (the plans).
        flight: what [`fly`][jaxbez.dynamics.fly] returned for them.

    Returns:
        A ``pandas.DataFrame`` with `SEPARATION_COLUMNS`: ``scenario`` and ``draw``
        (indices), ``success`` (the plan's certified check), ``min_separation``
        (``E_min``, m), ``planned_separation`` (the plan's certified separation, the
        smallest over the pairs, m), ``flown_separation`` (the smallest flown
        distance over the pairs, m), ``loss`` (planned less flown, m), ``kept``
        (flown ``>= E_min``), ``closest_pair`` (the index of the pair of the
        smallest flown distance, ``-1`` with fewer than two vehicles),
        ``planned_closest_approach`` (the plans' smallest distance at the same instant
        over the pairs, a certified lower bound, m), ``closest_approach`` (the
        smallest flown distance at the same instant over the pairs, m), and over the
        vehicles the largest ``max_deviation`` and ``rms_deviation`` (m),
        ``saturated`` (share of the output times) and the lowest ``min_airspeed``
        (m/s).
        Rows of scenarios whose plan is not a success are there, with their
        ``success`` False; select ``frame[frame.success]`` for the study of
        certified plans.

    Raises:
        TypeError: ``flight`` is not a Flight.
        ValueError: a flight of another batch.
    """
    import pandas as pd

    _, success, draws = _check(scenarios, solution, flight)
    total = flight.max_deviation.shape[0]
    pairs = flight.flown_distance.shape[1]
    planned = flight.planned_distance.min(1, initial=np.inf) if pairs else np.full(total, np.inf)
    closest = flight.flown_distance.argmin(1) if pairs else np.full((total, draws), -1)
    closest = np.where(np.isnan(flight.flown_separation), -1, closest)

    def per_draw(x):
        return np.broadcast_to(x[:, None], (total, draws)).ravel()

    return pd.DataFrame(
        {
            "scenario": per_draw(np.arange(total)),
            "draw": np.broadcast_to(np.arange(draws), (total, draws)).ravel(),
            "success": per_draw(np.zeros(total, bool) if success is None else success),
            "min_separation": per_draw(np.asarray(scenarios.min_separation, float)),
            "planned_separation": per_draw(planned),
            "flown_separation": flight.flown_separation.ravel(),
            "loss": (planned[:, None] - flight.flown_separation).ravel(),
            "kept": flight.kept.ravel(),
            "closest_pair": closest.ravel(),
            "planned_closest_approach": per_draw(
                flight.planned_closest_approach.min(1) if pairs else np.full(total, np.inf)
            ),
            "closest_approach": (
                flight.closest_approach.min(1) if pairs else np.full((total, draws), np.inf)
            ).ravel(),
            "max_deviation": flight.max_deviation.max(1).ravel(),
            "rms_deviation": flight.rms_deviation.max(1).ravel(),
            "saturated": flight.saturated.max(1).ravel(),
            "min_airspeed": flight.min_airspeed.min(1).ravel(),
        }
    )


def flight_frame(scenarios: Scenario, solution, flight: Flight):
    """The flown and the planned trajectories of every flight, one row per output time.

    Args:
        scenarios: the flown batch ``(B,)``.
        solution: its [`Solution`][jaxbez.Solution] (the plans).
        flight: what [`fly`][jaxbez.dynamics.fly] returned with
            ``keep_trajectories=True``.

    Returns:
        A ``pandas.DataFrame`` with `FLIGHT_COLUMNS`: indices, ``time`` (s), the flown
        position ``x, y, z`` (m), velocity ``vx, vy, vz`` (m/s), acceleration
        ``ax, ay, az`` (m/s^2), the `Trajectory`'s air-relative state and commands
        (SI units, angles in radians), the planned position ``planned_x, planned_y,
        planned_z`` at that time (m) and the distance between the two ``deviation``
        (m). Rows are at the flight's output times, the ``rate`` of `fly`. Write it
        with ``frame.to_parquet(...)`` or ``frame.to_csv(...)``.

    Raises:
        TypeError: ``flight`` is not a Flight.
        ValueError: a flight without its trajectories, or of another batch.
    """
    import pandas as pd

    ctrl, _, _ = _check(scenarios, solution, flight)
    if flight.trajectory is None:
        raise ValueError("flight must be what dynamics.fly returned with keep_trajectories=True.")
    trajectory: Trajectory = flight.trajectory
    total, m, draws, samples = trajectory.position.shape[:4]
    ctrl = _as_3d(ctrl)
    fraction = flight.times / np.asarray(scenarios.duration)[:, None]  # (B, k), in [0, 1]
    planned = np.stack(
        [np.asarray(bezier.evaluate(ctrl[b], np.clip(fraction[b], 0.0, 1.0))) for b in range(total)]
    )  # (B, m, k, 3)
    planned = np.broadcast_to(planned[:, :, None], trajectory.position.shape)
    shape = (total, m, draws, samples)
    # The padding of shorter scenarios repeats their last time: one row per time.
    fresh = np.concatenate([np.ones((total, 1), bool), np.diff(flight.times, axis=1) > 0], 1)
    keep = np.broadcast_to(fresh[:, None, None], shape)
    index = np.indices(shape)
    columns = {
        "scenario": index[0][keep],
        "vehicle": index[1][keep],
        "draw": index[2][keep],
        "time": np.broadcast_to(flight.times[:, None, None], shape)[keep],
    }
    for prefix, values in (
        ("", trajectory.position),
        ("v", trajectory.velocity),
        ("a", trajectory.acceleration),
    ):
        for k, axis in enumerate("xyz"):
            columns[prefix + axis] = np.asarray(values)[..., k][keep]
    for name in FLIGHT_COLUMNS[13:20]:
        columns[name] = np.asarray(getattr(trajectory, name))[keep]
    for k, axis in enumerate("xyz"):
        columns[f"planned_{axis}"] = planned[..., k][keep]
    columns["deviation"] = np.linalg.norm(trajectory.position - planned, axis=-1)[keep]
    return pd.DataFrame(columns)
