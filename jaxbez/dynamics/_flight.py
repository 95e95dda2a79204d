"""Monte Carlo of the flown separation: every vehicle of every scenario flies its plan
through its own gusts, ``draws`` times, in vectorised batches on every core; then how far
each strayed and how close each pair came."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._chunks import map_padded
from jaxbez._threads import worker_count
from jaxbez.distance import pair_indices, pairwise_closest_approach, pairwise_min_distance
from jaxbez.dynamics._autopilot import Autopilot
from jaxbez.dynamics._closed_loop import (
    Trajectory,
    _fly_batch,
    _solver,
    _step_count,
)
from jaxbez.dynamics._inverse import AEROSONDE, Airframe
from jaxbez.dynamics._planned import _as_3d, _paths, _wind
from jaxbez.dynamics._separation import closest_approaches, polyline_distances
from jaxbez.dynamics._wind import dryden_scales
from jaxbez.scenarios import Scenario

__all__ = ["Flight", "fly"]


class Flight(NamedTuple):
    """What `fly` returns, per scenario ``B``, vehicle ``m``, pair ``P = m (m - 1) / 2``
    (pair ``p`` is ``jaxbez.distance.pair_indices(m)[0][p], [1][p]``) and draw ``D``.

    Attributes:
        times: ``(B, k)`` output times (s): ``k`` evenly spaced times from 0 to each
            scenario's duration ``T``, ``k = ceil(rate max(T)) + 1`` (at least ``rate``
            per second: ``0, 1/rate, ..., T`` when ``rate T`` is a whole number).
        trajectory: the flown [`Trajectory`][jaxbez.dynamics.Trajectory] of shape
            ``(B, m, D, k)``, or ``None`` unless asked for.
        max_deviation: ``(B, m, D)`` largest distance between the flown and the
            planned position at the same time (m), over the output times.
        rms_deviation: ``(B, m, D)`` its root mean square (m).
        planned_distance: ``(B, P)`` each pair's planned spatial separation, a
            certified lower bound (m).
        flown_distance: ``(B, P, D)`` each pair's smallest flown spatial distance (m):
            between the flown paths through the output positions, with the error of
            that sampling corrected by the plan's (``docs/dynamics.md``).
        planned_closest_approach: ``(B, P)`` each pair's planned smallest distance at
            the same instant (the temporal separation of the plans), a certified lower
            bound (m).
        closest_approach: ``(B, P, D)`` each pair's smallest flown distance at the same
            instant (m), linear in time between output times.
        flown_separation: ``(B, D)`` the smallest ``flown_distance`` over the pairs.
        kept: ``(B, D)`` ``flown_separation >= min_separation``.
        kept_share: ``(B,)`` the share of the draws that kept ``E_min``; NaN for a
            scenario whose plan is not a certified success (it is flown all the same,
            unless its paths are not finite: then every output is NaN).
        saturated: ``(B, m, D)`` the share of the output times with a clipped command.
        min_airspeed: ``(B, m, D)`` the lowest airspeed at the output times (m/s). The
            point mass has no stall: compare it with your airframe's stall speed (a
            plan's ground speed in a tailwind of about that speed leaves the wing no
            air; below 1 m/s the forces are taken as at 1 m/s).
    """

    times: np.ndarray
    trajectory: Trajectory | None
    max_deviation: np.ndarray
    rms_deviation: np.ndarray
    planned_distance: np.ndarray
    flown_distance: np.ndarray
    planned_closest_approach: np.ndarray
    closest_approach: np.ndarray
    flown_separation: np.ndarray
    kept: np.ndarray
    kept_share: np.ndarray
    saturated: np.ndarray
    min_airspeed: np.ndarray


def fly(
    scenarios: Scenario,
    solution,
    *,
    wind=None,
    turbulence="light",
    altitude: float = 50.0,
    draws: int = 8,
    seed: int = 0,
    step: float = 0.05,
    gust_interval: float | None = None,
    rate: float = 1.0,
    start_error=None,
    autopilot: Autopilot | None = None,
    airframe: Airframe = AEROSONDE,
    solver=None,
    keep_trajectories: bool = False,
) -> Flight:
    """Flies every vehicle of every scenario along its planned path, ``draws`` times.

    Each flight integrates the closed loop (the `Autopilot` tracking the plan, the
    point mass in the mean wind plus Dryden gusts of its own draw) with diffrax's
    Tsit5 (or ``solver``) at a constant ``step``; the flights run in vectorised batches,
    as many at once as there are cores.
    Draw ``d`` of every vehicle of a scenario is one flight of the whole group, so
    the pairs' distances compare flights that happen together.

    Args:
        scenarios: batch ``(B,)``.
        solution: the [`Solution`][jaxbez.Solution] of these scenarios.
        wind: the mean wind (m/s), ``(d,)`` or ``(B, d)``; ``None``: still air.
        turbulence: ``"light"``, ``"moderate"``, ``"severe"``, a wind speed at 20 ft
            (m/s, >= 0), or ``None`` for none (`jaxbez.dynamics.turbulence`).
        altitude: height above ground for the turbulence's scales (m).
        draws: independent gust draws per vehicle.
        seed: the draws' seed (the same seed, the same gusts).
        step: the longest integration step (s): each flight's constant step is its
            duration over ``ceil(max duration / step)``.
        gust_interval: the gusts' sample interval (s); ``None``: ``step`` (the same
            gusts for two solvers or steps: give them the same ``gust_interval``).
        rate: output times per second (Hz): the deviations, the distances and the
            trajectory are taken at them.
        start_error: ``(6,)`` or ``(B, m, 6)`` initial position (m) and velocity (m/s)
            error; ``None``: on the plan.
        autopilot: the `Autopilot` (gains and limits); default ``Autopilot()``.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].
        solver: the diffrax solver at constant steps; ``None``: ``diffrax.Tsit5()``
            (see [`fly_path`][jaxbez.dynamics.fly_path]).
        keep_trajectories: return the flown `Trajectory` (``B m D k`` states of 16
            floats).

    Returns:
        A `Flight`.

    Raises:
        TypeError: ``solution`` is not a Solution.
        ValueError: a solution of other scenarios or with no finite plan, non-finite
            inputs, a bad wind or turbulence, non-positive ``draws``, ``step``,
            ``gust_interval`` or ``rate``; a ``solver`` that is not a diffrax solver
            (TypeError).
    """
    from jaxbez.solver import Solution

    if not isinstance(solution, Solution):
        raise TypeError(f"solution must be a jaxbez Solution; got {type(solution).__name__}.")
    ctrl, success = _paths(scenarios, solution)
    autopilot = Autopilot() if autopilot is None else autopilot
    draws, step, interval, rate = _checked_options(draws, step, gust_interval, rate)
    total, m = ctrl.shape[:2]
    finite = np.all(np.isfinite(ctrl), axis=(1, 2, 3))
    if not finite.any():
        raise ValueError("no scenario of the solution has finite paths to fly.")
    ctrl = _as_3d(np.where(finite[:, None, None, None], ctrl, ctrl[np.argmax(finite)]))
    duration = np.asarray(scenarios.duration)
    fractions = np.linspace(0.0, 1.0, math.ceil(rate * float(duration.max()) - 1e-9) + 1)
    mean_wind = _wind(wind, total, scenarios.dim)[:, 0]  # (B, 3)
    errors = np.zeros((total, m, 6)) if start_error is None else np.asarray(start_error, float)
    errors = np.broadcast_to(errors, (total, m, 6))
    if not np.all(np.isfinite(errors)):
        raise ValueError("start_error is not finite.")
    if turbulence is None:
        length, sigma = np.ones(3), np.zeros(3)
    else:
        length, sigma = dryden_scales(altitude, turbulence)
    nominal = float(
        np.mean((np.asarray(scenarios.min_speed) + np.asarray(scenarios.max_speed)) / 2)
    )
    trajectory, planned = _fly_all(
        _per_flight(ctrl, duration, mean_wind, errors, draws, seed),
        fractions,
        math.ceil(float(duration.max()) / interval) + 2,  # gust samples
        interval,
        _step_count(float(duration.max()), step),
        nominal,
        length,
        sigma,
        autopilot,
        airframe,
        _solver(solver),
        keep_trajectories,
        bool(np.all(duration == duration[0])),
    )
    if not keep_trajectories:
        trajectory = Trajectory(**{name: trajectory.get(name) for name in Trajectory._fields})
    return _flight(
        scenarios, ctrl, finite, success, fractions, draws, trajectory, planned, keep_trajectories
    )


def _checked_options(draws, step, gust_interval, rate) -> tuple[int, float, float, float]:
    """``draws``, ``step``, the gust interval and ``rate``, checked (ValueError)."""
    if isinstance(draws, bool) or not isinstance(draws, int | np.integer) or draws < 1:
        raise ValueError(f"draws must be a positive int; got {draws!r}.")
    step = float(step)
    interval = step if gust_interval is None else float(gust_interval)
    if not (math.isfinite(step) and step > 0 and math.isfinite(interval) and interval > 0):
        raise ValueError(
            f"step and gust_interval must be finite and > 0 (s); got {step!r}, {gust_interval!r}."
        )
    rate = float(rate)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a finite number of samples per second > 0; got {rate!r}.")
    return int(draws), step, interval, rate


def _flight(
    scenarios, ctrl, finite, success, fractions, draws, trajectory, planned, keep_trajectories
) -> Flight:
    """The `Flight` of the flown ``trajectory`` (flat over ``B m D``) against the
    ``planned`` positions; NaN (False) for the scenarios that were not flown."""
    total, m = ctrl.shape[:2]
    shape = (total, m, draws)
    flown = np.asarray(trajectory.position).reshape(*shape, -1, 3)
    planned = np.asarray(planned).reshape(*shape, -1, 3)[:, :, 0]  # (B, m, k, 3)
    deviation = np.linalg.norm(flown - planned[:, :, None], axis=-1)
    weights = 1.0 / fractions.size
    distances = _pair_distances(ctrl, flown, planned)
    saturated = np.asarray(trajectory.saturated).reshape(*shape, -1)

    def flown_only(x):
        x = np.asarray(x)
        where = finite.reshape(-1, *[1] * (x.ndim - 1))
        return np.where(where, x, False if x.dtype == bool else np.nan)

    separation = flown_only(distances["flown_distance"].min(1, initial=np.inf))
    kept = separation >= np.asarray(scenarios.min_separation)[:, None]
    ok = finite if success is None else finite & success
    return Flight(
        times=np.asarray(scenarios.duration)[:, None] * fractions,
        trajectory=(
            jax.tree.map(
                lambda x: flown_only(np.asarray(x).reshape(*shape, *x.shape[1:])), trajectory
            )
            if keep_trajectories
            else None
        ),
        max_deviation=flown_only(deviation.max(-1)),
        rms_deviation=flown_only(np.sqrt((weights * deviation**2).sum(-1))),
        **{name: flown_only(value) for name, value in distances.items()},
        flown_separation=separation,
        kept=kept,
        kept_share=np.where(ok, kept.mean(1), np.nan),
        saturated=flown_only((weights * saturated).sum(-1)),
        min_airspeed=flown_only(np.asarray(trajectory.airspeed).reshape(*shape, -1).min(-1)),
    )


def _per_flight(ctrl, duration, mean_wind, errors, draws, seed) -> dict:
    """The inputs of every flight, scenario by vehicle by draw, flattened: ``B m D``."""
    total, m = ctrl.shape[:2]
    flights = total * m * draws
    return {
        "ctrl": np.repeat(ctrl[:, :, None], draws, 2).reshape(flights, *ctrl.shape[2:]),
        "duration": np.repeat(duration, m * draws),
        "wind": np.repeat(mean_wind, m * draws, axis=0),
        "error": np.repeat(errors[:, :, None], draws, 2).reshape(flights, 6),
        "key": jax.random.split(jax.random.key(int(seed)), flights),
    }


def _pair_distances(ctrl, flown, planned) -> dict[str, np.ndarray]:
    """The pairs' planned and flown distances and closest approaches (m).

    The flown distance is the distance between the flown polylines through the output
    positions, less that between the planned polylines, plus the plan's certified
    separation: the two polylines cut the same corners, so their difference is the
    flight's change of the distance, and the plan's own sampling error goes."""
    total, m, draws = flown.shape[:3]
    i, j = pair_indices(m)
    pairs = len(i)
    if pairs == 0:
        empty = np.zeros((total, 0, draws))
        return {
            "planned_distance": np.zeros((total, 0)),
            "flown_distance": empty,
            "planned_closest_approach": np.zeros((total, 0)),
            "closest_approach": empty,
        }
    certified = np.asarray(pairwise_min_distance(ctrl).lower)  # (B, P)
    a, b = planned[:, i], planned[:, j]  # (B, P, k, 3)
    planned_polyline = polyline_distances(a.reshape(-1, *a.shape[2:]), b.reshape(-1, *b.shape[2:]))
    a = np.moveaxis(flown[:, i], 2, 1)  # (B, D, P, k, 3)
    b = np.moveaxis(flown[:, j], 2, 1)
    a, b = a.reshape(-1, *a.shape[3:]), b.reshape(-1, *b.shape[3:])
    flown_polyline = polyline_distances(a, b).reshape(total, draws, pairs)
    shift = (certified - planned_polyline.reshape(total, pairs))[:, :, None]
    return {
        "planned_distance": certified,
        "flown_distance": np.moveaxis(flown_polyline, 1, 2) + shift,
        "planned_closest_approach": np.asarray(pairwise_closest_approach(ctrl).lower),
        "closest_approach": np.moveaxis(
            closest_approaches(a, b).reshape(total, draws, pairs), 1, 2
        ),
    }


_CHUNK = 1024  # flights per vectorised batch (wider is faster on CPU, to about this)
_SUMMARY = ("position", "airspeed", "saturated")


def _fly_all(per_flight, *args):
    """Every flight: its `Trajectory` (if ``args``' ``full``, else a dict of its
    `_SUMMARY` fields) and planned positions, as numpy arrays (``args``: `_fly_chunk`'s
    after the flights).

    XLA runs one compiled call on about one core: the flights go in padded chunks of at
    most `_CHUNK`, as many chunks as threads at least, run at once (`map_padded`)."""
    total = per_flight["duration"].shape[0]
    size = min(_CHUNK, -(-total // worker_count()))
    return map_padded(
        lambda chunk: _fly_chunk(chunk, *args), total, size, per_flight, kernel="dynamics.fly"
    )


@functools.partial(jax.jit, static_argnums=(2, 4, 11, 12))
def _fly_chunk(
    flights,
    fractions,
    count,
    step,
    steps,
    nominal,
    length,
    sigma,
    autopilot,
    airframe,
    solver,
    full,
    uniform,
):
    """`_fly_all` on one chunk of flights: one system of ODEs (``uniform``: the flights
    all last as long as the first)."""
    from jaxbez.dynamics._wind import _draw

    unit = jax.vmap(lambda key: _draw(key, (), count, step, nominal, length, jnp.ones(3)))(
        flights["key"]
    )
    trajectory, planned = _fly_batch(
        flights["ctrl"],
        flights["duration"][0] if uniform else flights["duration"],
        flights["wind"],
        unit * sigma,
        flights["error"],
        fractions,
        step,
        steps,
        autopilot,
        airframe,
        solver,
    )
    if not full:  # what the statistics need
        trajectory = {name: getattr(trajectory, name) for name in _SUMMARY}
    return trajectory, planned
