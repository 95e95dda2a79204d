"""The closed loop: point masses under their autopilots' commands (`_autopilot`) in wind
and turbulence, a batch of flights integrated by diffrax as one system.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._types import Array
from jaxbez.dynamics._autopilot import _EAST, _UP, Autopilot, _acceleration, _commands, _direction
from jaxbez.dynamics._inverse import AEROSONDE, Airframe

__all__ = ["Trajectory", "fly_path"]


class Trajectory(NamedTuple):
    """A flown trajectory at its output times ``(..., k)``, in SI units.

    Attributes:
        position: ``(..., k, 3)`` (m).
        velocity: ``(..., k, 3)`` ground velocity (m/s).
        acceleration: ``(..., k, 3)`` (m/s^2), of the clipped commands in the true air.
        airspeed: ``(..., k)`` speed through the air, gusts included (m/s).
        flight_path_angle: ``(..., k)`` of the air-relative velocity (rad).
        heading: ``(..., k)`` direction of the air-relative velocity, counterclockwise
            from ``+x`` (rad).
        bank: ``(..., k)`` commanded bank after clipping, positive right wing down (rad).
        load_factor: ``(..., k)`` commanded load factor after clipping (g's).
        specific_thrust: ``(..., k)`` commanded thrust per mass after clipping (N/kg).
        saturated: ``(..., k)`` whether a command was clipped.
    """

    position: Array
    velocity: Array
    acceleration: Array
    airspeed: Array
    flight_path_angle: Array
    heading: Array
    bank: Array
    load_factor: Array
    specific_thrust: Array
    saturated: Array


def _gust_at(t, gusts, step):
    """Linear interpolation of ``gusts (k, 3)`` sampled every ``step`` seconds."""
    x = t / step
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, gusts.shape[0] - 2)
    frac = jnp.clip(x - i, 0.0, 1.0)
    return (1 - frac) * gusts[i] + frac * gusts[i + 1]


def _true_wind(t, v, mean_wind, gusts, step):
    """The mean wind plus the gust at ``t``, in the frame of the horizontal flight."""
    gust = _gust_at(t, gusts, step)  # along the flight, to its left, up
    heading, _ = _direction((v - mean_wind) * jnp.array([1.0, 1.0, 0.0]), _EAST)
    left = jnp.array([-heading[1], heading[0], 0.0])
    return mean_wind + gust[0] * heading + gust[1] * left + gust[2] * _UP


def _integrate(commands, wind, y0, lanes, fractions, steps, airframe, solver):
    """Point masses from ``y0 (N, 6) = (p, v)`` under ``commands(s, t, p, v, lane) ->
    (thrust, load, bank)`` in the air ``wind(t, v, lane)``: ``(N, k, 6)`` states at the
    ``fractions (k,)`` of each flight's duration.

    The flights of a batch are one system in the normalised time ``s = t / T`` (each
    lane's ``T`` is ``lanes["duration"]``, ``(N,)`` or ``()``; ``lane`` is one row of
    the pytree ``lanes``, `_lane_axes`), integrated by the diffrax ``solver`` in
    ``steps`` constant steps of ``T / steps``: one step count and one clock for the
    batch, however long each flight is."""
    import diffrax

    def field(s, y, lanes):
        def one(y, lane):
            t = lane["duration"] * s
            p, v = y[:3], y[3:]
            thrust, load, bank = commands(s, t, p, v, lane)
            acceleration = _acceleration(v, wind(t, v, lane), thrust, load, bank, airframe)
            return lane["duration"] * jnp.concatenate([v, acceleration])

        return jax.vmap(one, in_axes=(0, _lane_axes(lanes)))(y, lanes)

    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        solver,
        t0=0.0,
        t1=1.0,
        dt0=1.0 / steps,
        y0=y0,
        args=lanes,
        saveat=diffrax.SaveAt(ts=fractions),
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=steps + 1,
    )
    return jnp.moveaxis(solution.ys, 0, 1)


def _reference(lane, s):
    """The plan's position, velocity and acceleration at ``s = t / T`` (the Bernstein
    bases at ``s`` are shared by the batch)."""
    return tuple(bezier.evaluate(lane[name], s[None])[0] for name in _PLAN)


_PLAN = ("position", "velocity", "acceleration")


def _lane_axes(lanes):
    """The ``vmap`` axes of a batch's ``lanes``: a field of shape ``()`` is shared (a
    common duration makes the time, hence the gusts' index, one for the batch: a slice
    instead of a gather)."""
    return jax.tree.map(lambda x: None if jnp.ndim(x) == 0 else 0, lanes)


def _fly_batch(
    ctrl,
    duration,
    mean_wind,
    gusts,
    start_error,
    fractions,
    step,
    steps,
    autopilot,
    airframe,
    solver,
):
    """Flights ``(N,)`` of plans ``ctrl (N, n+1, 3)`` lasting ``duration (N,)`` (or ``()``,
    one for all) in the
    mean winds ``(N, 3)`` and gusts ``(N, k_g, 3)`` sampled every ``step`` seconds, from
    ``start_error (N, 6)``: ``(Trajectory (N, k), planned positions (N, k, 3))`` at the
    ``fractions (k,)`` of each duration."""
    per_lane = None if jnp.ndim(duration) == 0 else 0
    lanes = {
        "position": ctrl,
        **{
            name: jax.vmap(
                lambda c, T, order=order: bezier.derivative(c, order, duration=T),
                in_axes=(0, per_lane),
            )(ctrl, duration)
            for order, name in ((1, "velocity"), (2, "acceleration"))
        },
        "duration": duration,
        "wind": mean_wind,
        "gusts": gusts,
    }

    def commands(s, t, p, v, lane):
        reference = _reference(lane, s)
        return _commands(p, v, reference, lane["wind"], autopilot, airframe)[:3]

    def wind(t, v, lane):
        return _true_wind(t, v, lane["wind"], lane["gusts"], step)

    def start(lane, error):
        p0, v0, _ = _reference(lane, jnp.zeros(()))
        return jnp.concatenate([p0, v0]) + error

    axes = _lane_axes(lanes)
    y0 = jax.vmap(start, in_axes=(axes, 0))(lanes, start_error)
    ys = _integrate(commands, wind, y0, lanes, fractions, steps, airframe, solver)

    def record(s, y, lane):
        t = lane["duration"] * s
        p, v = y[:3], y[3:]
        reference = _reference(lane, s)
        thrust, load, bank, clipped = _commands(p, v, reference, lane["wind"], autopilot, airframe)
        air_wind = wind(t, v, lane)
        air = v - air_wind
        airspeed = jnp.sqrt(air @ air)
        trajectory = Trajectory(
            position=p,
            velocity=v,
            acceleration=_acceleration(v, air_wind, thrust, load, bank, airframe),
            airspeed=airspeed,
            flight_path_angle=jnp.arcsin(
                jnp.clip(air[2] / jnp.maximum(airspeed, 1e-12), -1.0, 1.0)
            ),
            heading=jnp.arctan2(air[1], air[0]),
            bank=jnp.arctan2(bank[1], bank[0]),
            load_factor=load,
            specific_thrust=thrust,
            saturated=clipped,
        )
        return trajectory, reference[0]

    over_times = jax.vmap(record, in_axes=(0, 0, None))
    return jax.vmap(over_times, in_axes=(None, 0, axes))(fractions, ys, lanes)


def fly_path(
    ctrl,
    duration: float,
    times,
    *,
    wind=None,
    gusts=None,
    step: float = 0.05,
    gust_interval: float | None = None,
    start_error=None,
    autopilot: Autopilot | None = None,
    airframe: Airframe = AEROSONDE,
    solver=None,
) -> tuple[Array, Array, Array]:
    """One vehicle's closed-loop flight along one planned path, in pure JAX.

    The building block of `fly`: differentiable (``jax.grad`` with respect to the path,
    the wind, the gusts, the autopilot's gains and limits and the airframe) and
    vmappable over paths and draws.

    Args:
        ctrl: ``(n+1, 3)`` control points of the plan (m).
        duration: its flight time ``T`` (s), a number (it sets the step count).
        times: ``(k,)`` output times in ``[0, T]`` (s).
        wind: the mean wind ``(3,)`` (m/s), known to the autopilot; ``None``: still air.
        gusts: ``(k_g, 3)`` gusts sampled every ``gust_interval`` from ``t = 0`` (m/s; along
            the horizontal direction of flight, to its left, up; e.g. from
            [`turbulence`][jaxbez.dynamics.turbulence]), unknown to the autopilot and
            interpolated linearly; ``None``: none.
        step: the longest integration step (s): the constant step is
            ``T / ceil(T / step)``.
        gust_interval: the gusts' sample interval (s); ``None``: ``step``.
        start_error: ``(6,)`` initial position (m) and velocity (m/s) error.
        autopilot: the `Autopilot`; default ``Autopilot()``.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].
        solver: the diffrax solver, at constant steps; ``None``: ``diffrax.Tsit5()``
            (5th order, 6 evaluations a step). ``diffrax.Bosh3()`` (3rd order, 3
            evaluations) is about twice as fast (``docs/dynamics.md``: how close).

    Returns:
        ``(flown, planned, saturated)``: ``(k, 3)`` flown and planned positions (m) at
        ``times``, and the share of ``times`` with a clipped command.
    """
    duration = float(duration)
    interval = step if gust_interval is None else gust_interval
    if not all(math.isfinite(x) and x > 0 for x in (duration, step, interval)):
        raise ValueError(
            "duration, step and gust_interval must be finite and > 0; "
            f"got {duration!r}, {step!r}, {gust_interval!r}."
        )
    gusts = jnp.zeros((2, 3)) if gusts is None else jnp.asarray(gusts, jnp.float64)
    wind = jnp.zeros(3) if wind is None else jnp.asarray(wind, jnp.float64)
    error = jnp.zeros(6) if start_error is None else jnp.asarray(start_error, jnp.float64)
    trajectory, planned = _fly_batch_compiled(
        jnp.asarray(ctrl, jnp.float64)[None],
        jnp.asarray(duration),
        wind[None],
        gusts[None],
        error[None],
        jnp.asarray(times, jnp.float64) / duration,
        interval,
        _step_count(duration, step),
        Autopilot() if autopilot is None else autopilot,
        airframe,
        _solver(solver),
    )
    return trajectory.position[0], planned[0], jnp.mean(trajectory.saturated[0])


def _solver(solver):
    """``solver``, or Tsit5 for ``None``; a clear error for anything but a diffrax solver."""
    import diffrax

    if solver is None:
        return diffrax.Tsit5()
    if not isinstance(solver, diffrax.AbstractSolver):
        raise TypeError(f"solver must be a diffrax solver such as diffrax.Tsit5(); got {solver!r}.")
    return solver


def _step_count(duration: float, step: float) -> int:
    """Constant steps of at most ``step`` over ``duration`` (1e-9 of slack for round-off
    in ``duration / step``)."""
    return max(1, math.ceil(duration / step - 1e-9))


# One compiled program per shape and step count (the setup around diffrax's solve would
# otherwise run operation by operation).
_fly_batch_compiled = jax.jit(_fly_batch, static_argnums=7)
