"""The planned flight of solved scenarios: inverse dynamics per vehicle, and the sampled
trajectories as a table for an autopilot's simulator or a flight-log tool."""

from __future__ import annotations

import jax
import numpy as np

from jaxbez import bezier
from jaxbez.dynamics._inverse import AEROSONDE, Airframe, FlightState, along_paths
from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import Solution, check_solution_of

__all__ = ["TRAJECTORY_COLUMNS", "planned_flight", "trajectory_frame"]

TRAJECTORY_COLUMNS = (
    "scenario",
    "vehicle",
    "time",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "ax",
    "ay",
    "az",
    *FlightState._fields,
)
"""The columns of `trajectory_frame`, in order."""


def _paths(scenarios: Scenario, paths) -> tuple[np.ndarray, np.ndarray | None]:
    """``(ctrl (B, m, n+1, d), success (B,) or None)`` of a Solution or an array."""
    check_batch(scenarios)
    expected = (
        scenarios.batch_shape[0],
        scenarios.num_vehicles,
        scenarios.degree + 1,
        scenarios.dim,
    )
    if isinstance(paths, Solution):
        if paths.num_scenarios != expected[0]:
            raise ValueError(f"{expected[0]} scenarios but a solution of {paths.num_scenarios}.")
        check_solution_of(scenarios, paths)
        return np.asarray(paths.ctrl), np.asarray(paths.success)
    ctrl = np.asarray(paths, dtype=np.float64)
    if ctrl.shape != expected:
        raise ValueError(
            f"paths must be a Solution or control points of shape (B, m, n+1, d) = {expected}; "
            f"got {ctrl.shape}."
        )
    if not np.all(np.isfinite(ctrl)):
        raise ValueError("paths has non-finite control points.")
    return ctrl, None


def _time_grid(duration: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Times ``(B, k)`` at ``0, 1/rate, ...`` up to each duration and at the duration
    itself, the shorter rows padded with their duration; and each row's count ``(B,)``."""
    rate = float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a finite number of samples per second > 0; got {rate!r}.")
    on_grid = np.floor(duration * rate * (1 + 1e-12)).astype(np.int64) + 1  # t = j / rate <= T
    count = on_grid + (np.abs(on_grid - 1 - duration * rate) > 1e-9 * duration * rate)
    j = np.arange(int(count.max()))
    return np.where(j < on_grid[:, None], j / rate, duration[:, None]), count


def _wind(wind, total: int, dim: int) -> np.ndarray:
    """``(B, 1, 3)`` steady wind per scenario from None, ``(d,)`` or ``(B, d)``."""
    if wind is None:
        return np.zeros((total, 1, 3))
    value = np.asarray(wind, dtype=np.float64)
    if value.shape not in ((dim,), (total, dim)):
        raise ValueError(
            f"wind must have shape ({dim},) or ({total}, {dim}) (m/s); got {value.shape}."
        )
    if not np.all(np.isfinite(value)):
        raise ValueError("wind is not finite.")
    value = np.broadcast_to(value, (total, dim))
    if dim == 2:
        value = np.concatenate([value, np.zeros((total, 1))], axis=-1)
    return value[:, None, :]


@jax.jit
def _sampled(ctrl, duration, s, wind, airframe):
    """Positions, velocities, accelerations ``(B, m, k, 3)`` and the FlightState
    ``(B, m, k)`` at per-scenario curve parameters ``s (B, k)``."""

    def one(c, t, s, w):
        velocity = bezier.derivative(c, 1, duration=t)
        acceleration = bezier.derivative(c, 2, duration=t)
        state = along_paths(c, t, s, wind=w, airframe=airframe)
        return (
            bezier.evaluate(c, s),
            bezier.evaluate(velocity, s),
            bezier.evaluate(acceleration, s),
            state,
        )

    return jax.vmap(one)(ctrl, duration, s, wind)


def _as_3d(x: np.ndarray) -> np.ndarray:
    if x.shape[-1] == 3:
        return x
    return np.concatenate([x, np.zeros((*x.shape[:-1], 1))], axis=-1)


def planned_flight(
    scenarios: Scenario,
    paths,
    *,
    samples: int = 101,
    wind=None,
    airframe: Airframe = AEROSONDE,
) -> tuple[np.ndarray, FlightState]:
    """The inverse dynamics of every vehicle along its planned path.

    Args:
        scenarios: batch ``(B,)``.
        paths: a [`Solution`][jaxbez.Solution] of these scenarios, or control points
            ``(B, m, n+1, d)`` (m).
        samples: points per path, evenly spaced in time from 0 to ``T``.
        wind: steady wind (m/s): ``(d,)`` for all, ``(B, d)`` per scenario, or
            ``None`` for still air.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe] (default the Aerosonde).

    Returns:
        ``(times, state)``: ``times (B, samples)`` in seconds and a
        [`FlightState`][jaxbez.dynamics.FlightState] of shape ``(B, m, samples)``.
        A Solution's failures are computed like its successes (their paths are what
        the optimiser returned); select ``solution.success`` to keep flyable ones.

    Raises:
        ValueError: paths of another shape or batch, non-finite paths or wind, a wind
            of the wrong shape, ``samples < 2``.

    Examples:
        >>> import jaxbez
        >>> from jaxbez import dynamics, scenarios
        >>> scen = scenarios.generate(0, 4, "paper")
        >>> guess = jaxbez.problem.control_points(jaxbez.problem.initial_guess(scen), scen)
        >>> times, state = dynamics.planned_flight(scen, guess, samples=11)
        >>> state.bank.shape
        (4, 3, 11)
    """
    ctrl, _ = _paths(scenarios, paths)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 2:
        raise ValueError(f"samples must be an int >= 2; got {samples!r}.")
    total = ctrl.shape[0]
    duration = np.asarray(scenarios.duration)
    s = np.broadcast_to(np.linspace(0.0, 1.0, int(samples)), (total, int(samples)))
    wind = _wind(wind, total, scenarios.dim)
    _, _, _, state = _sampled(ctrl, duration, s, wind, airframe)
    return duration[:, None] * s, jax.tree.map(np.asarray, state)


def trajectory_frame(
    scenarios: Scenario,
    paths,
    *,
    rate: float = 10.0,
    wind=None,
    airframe: Airframe = AEROSONDE,
):
    """The planned trajectories sampled at ``rate`` Hz, one row per vehicle and time.

    The rows of a vehicle are at ``t = 0, 1/rate, 2/rate, ...`` up to its scenario's
    duration ``T``, and at ``T`` itself when it is not on that grid. Columns
    `TRAJECTORY_COLUMNS`: ``scenario`` and ``vehicle`` (indices), ``time`` (s),
    position ``x, y, z`` (m), velocity ``vx, vy, vz`` (m/s), acceleration
    ``ax, ay, az`` (m/s^2), then the [`FlightState`][jaxbez.dynamics.FlightState]
    fields (SI units, angles in radians); with a Solution also ``success``. Planar
    scenarios get ``z = 0``. Write it with ``frame.to_csv(...)`` or
    ``frame.to_parquet(...)`` (pyarrow).

    Args:
        scenarios: batch ``(B,)``.
        paths: a [`Solution`][jaxbez.Solution] of these scenarios, or control points
            ``(B, m, n+1, d)`` (m).
        rate: samples per second (Hz), > 0.
        wind: steady wind (m/s), as in [`planned_flight`][jaxbez.dynamics.planned_flight].
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].

    Returns:
        A ``pandas.DataFrame``.

    Raises:
        ValueError: as [`planned_flight`][jaxbez.dynamics.planned_flight]; a rate that
            is not a finite positive number, or more than 10^8 rows.
    """
    import pandas as pd

    ctrl, success = _paths(scenarios, paths)
    total, m = ctrl.shape[:2]
    duration = np.asarray(scenarios.duration)
    times, count = _time_grid(duration, rate)
    if int(count.sum()) * m > 10**8:
        raise ValueError(f"{int(count.sum()) * m} rows at {rate} Hz: lower the rate.")
    j = np.arange(times.shape[1])
    s = np.clip(times / duration[:, None], 0.0, 1.0)
    position, velocity, acceleration, state = _sampled(
        ctrl, duration, s, _wind(wind, total, scenarios.dim), airframe
    )
    keep = np.broadcast_to((j < count[:, None])[:, None, :], (total, m, j.size))
    columns = {
        "scenario": np.broadcast_to(np.arange(total)[:, None, None], keep.shape)[keep],
        "vehicle": np.broadcast_to(np.arange(m)[None, :, None], keep.shape)[keep],
        "time": np.broadcast_to(times[:, None, :], keep.shape)[keep],
    }
    for names, values in (("x y z", position), ("vx vy vz", velocity), ("ax ay az", acceleration)):
        values = _as_3d(np.asarray(values))
        for k, name in enumerate(names.split()):
            columns[name] = values[..., k][keep]
    for name, values in zip(FlightState._fields, state, strict=True):
        columns[name] = np.asarray(values)[keep]
    if success is not None:
        columns["success"] = np.broadcast_to(success[:, None, None], keep.shape)[keep]
    return pd.DataFrame(columns)
