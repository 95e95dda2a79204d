"""Closed-loop flight of the planned paths in wind and turbulence (diffrax).

Each vehicle is the point mass of `jaxbez.dynamics.point_mass`, commanded by thrust, load
factor and bank within its limits; its autopilot tracks the planned path by dynamic
inversion with feedback on the position and velocity errors (``docs/dynamics.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._types import Array
from jaxbez.distance import pair_indices
from jaxbez.dynamics._inverse import AEROSONDE, Airframe, _concrete_number, _unit
from jaxbez.dynamics._planned import _paths, _wind
from jaxbez.dynamics._wind import dryden_scales
from jaxbez.scenarios import Scenario

__all__ = ["Autopilot", "Flight", "fly", "fly_path"]

_UP = jnp.array([0.0, 0.0, 1.0])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, kw_only=True)
class Autopilot:
    """The tracking law and the limits of the commands (a pytree: its gains and limits
    are differentiable).

    The commanded acceleration is the plan's plus proportional-derivative feedback,
    ``a_c = a_ref + velocity_gain (v_ref - v) + position_gain (p_ref - p)``, inverted
    for thrust, load factor and bank with the point-mass model and the mean wind (the
    autopilot does not know the gusts); the commands are then clipped to the limits.
    Without saturation the tracking error obeys ``e'' + k_d e' + k_p e = d`` for a
    disturbance acceleration ``d``: natural frequency ``sqrt(k_p)``, damping ratio
    ``k_d / (2 sqrt(k_p))``.

    Attributes:
        position_gain: ``k_p`` (1/s^2).
        velocity_gain: ``k_d`` (1/s).
        max_bank: bank limit (rad).
        max_load_factor: load-factor limit (g's); the lower limit is 0.
        max_specific_thrust: thrust limit per unit mass (N/kg).
        min_specific_thrust: its lower limit (N/kg); negative is a brake (airbrakes,
            spoilers). The defaults let the point mass fly the ``paper`` preset's
            paths, which climb and dive at up to about 65 degrees and need about 1 g
            of thrust and of braking; a small fixed-wing's engine gives far less, and
            ``min_specific_thrust=0`` has no brake.
    """

    position_gain: float = 0.04
    velocity_gain: float = 0.4
    max_bank: float = math.radians(45.0)
    max_load_factor: float = 3.0
    max_specific_thrust: float = 10.0
    min_specific_thrust: float = -10.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "min_specific_thrust":
                continue
            if _concrete_number(value) and not (math.isfinite(float(value)) and value > 0):
                raise ValueError(f"Autopilot.{field.name} must be finite and > 0; got {value!r}.")
        low, high = self.min_specific_thrust, self.max_specific_thrust
        if (
            _concrete_number(low)
            and _concrete_number(high)
            and not (math.isfinite(low) and low < high)
        ):
            raise ValueError(
                "Autopilot.min_specific_thrust must be finite and < max_specific_thrust; "
                f"got {low!r}."
            )


class Flight(NamedTuple):
    """What `fly` returns, per scenario ``B``, vehicle ``m`` and draw ``D``.

    Attributes:
        times: ``(k,)`` output times (s) of ``positions``.
        positions: ``(B, m, D, k, 3)`` flown positions (m), or ``None`` unless asked.
        max_deviation: ``(B, m, D)`` largest distance between the flown and the
            planned position at the same time (m), over the output times.
        rms_deviation: ``(B, m, D)`` its root mean square (m).
        separation_bound: ``(B, D)`` a lower bound of the flown paths' spatial
            separation: the plan's certified ``achieved_separation`` less, for the
            worst pair, the sum of the two vehicles' ``max_deviation`` (m; a bound up
            to how much a deviation changes between two output times).
        kept: ``(B, D)`` ``separation_bound >= min_separation``.
        kept_share: ``(B,)`` the share of the draws that kept ``E_min``; NaN for a
            scenario whose plan is not a certified success.
        saturated: ``(B, m, D)`` the share of the output times with a clipped command.
    """

    times: np.ndarray
    positions: np.ndarray | None
    max_deviation: np.ndarray
    rms_deviation: np.ndarray
    separation_bound: np.ndarray
    kept: np.ndarray
    kept_share: np.ndarray
    saturated: np.ndarray


def _commands(t, p, v, reference, wind_estimate, autopilot, airframe):
    """Thrust per mass, load factor and bank (clipped) and whether any was clipped."""
    p_ref, v_ref, a_ref = reference(t)
    command = a_ref + autopilot.velocity_gain * (v_ref - v) + autopilot.position_gain * (p_ref - p)
    u, airspeed = _unit(v - wind_estimate)
    force = command + airframe.gravity * _UP
    along = force @ u
    normal = force - along * u
    up, _ = _unit(_UP - u[2] * u)
    bank = jnp.arctan2(normal @ jnp.cross(u, up), normal @ up)
    load = jnp.sqrt(normal @ normal) / airframe.gravity
    thrust = along + _drag(airspeed, load, airframe)
    clipped = (
        (jnp.abs(bank) > autopilot.max_bank)
        | (load > autopilot.max_load_factor)
        | (thrust < autopilot.min_specific_thrust)
        | (thrust > autopilot.max_specific_thrust)
    )
    bank = jnp.clip(bank, -autopilot.max_bank, autopilot.max_bank)
    load = jnp.clip(load, 0.0, autopilot.max_load_factor)
    thrust = jnp.clip(thrust, autopilot.min_specific_thrust, autopilot.max_specific_thrust)
    return thrust, load, bank, clipped


def _drag(airspeed, load, airframe):
    """``D / m`` (N/kg) of the parabolic polar at this airspeed and load factor."""
    q = 0.5 * airframe.air_density * airspeed**2
    lift_coefficient = airframe.mass * load * airframe.gravity / (q * airframe.wing_area)
    drag = airframe.zero_lift_drag + airframe.induced_drag_factor * lift_coefficient**2
    return q * airframe.wing_area * drag / airframe.mass


def _acceleration(v, wind, thrust, load, bank, airframe):
    """The point mass's acceleration (m/s^2) under these commands in the true wind."""
    u, airspeed = _unit(v - wind)
    up, _ = _unit(_UP - u[2] * u)
    lift_direction = jnp.cos(bank) * up + jnp.sin(bank) * jnp.cross(u, up)
    along = thrust - _drag(airspeed, load, airframe)
    return along * u + load * airframe.gravity * lift_direction - airframe.gravity * _UP


def _gust_at(t, gusts, step):
    """Linear interpolation of ``gusts (k, 3)`` sampled every ``step`` seconds."""
    x = t / step
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, gusts.shape[0] - 2)
    frac = jnp.clip(x - i, 0.0, 1.0)
    return (1 - frac) * gusts[i] + frac * gusts[i + 1]


def _fly_one(
    ctrl, duration, mean_wind, gusts, start_error, times, step, max_steps, autopilot, airframe
):
    """One vehicle's flight: ``(flown (k, 3), planned (k, 3), saturated share)``."""
    import diffrax

    velocity_ctrl = bezier.derivative(ctrl, 1, duration=duration)
    accel_ctrl = bezier.derivative(ctrl, 2, duration=duration)

    def reference(t):
        s = jnp.clip(t / duration, 0.0, 1.0)[None]
        return (
            bezier.evaluate(ctrl, s)[0],
            bezier.evaluate(velocity_ctrl, s)[0],
            bezier.evaluate(accel_ctrl, s)[0],
        )

    def true_wind(t, v):
        gust = _gust_at(t, gusts, step)  # along the flight, to its left, up
        heading, _ = _unit((v - mean_wind) * jnp.array([1.0, 1.0, 0.0]))
        left = jnp.array([-heading[1], heading[0], 0.0])
        return mean_wind + gust[0] * heading + gust[1] * left + gust[2] * _UP

    def field(t, y, args):
        p, v = y[:3], y[3:]
        thrust, load, bank, _ = _commands(t, p, v, reference, mean_wind, autopilot, airframe)
        return jnp.concatenate([v, _acceleration(v, true_wind(t, v), thrust, load, bank, airframe)])

    p0, v0, _ = reference(0.0)
    y0 = jnp.concatenate([p0, v0]) + start_error
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=duration,
        dt0=step,
        y0=y0,
        saveat=diffrax.SaveAt(ts=times),
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=max_steps,
    )
    ys = solution.ys
    _, _, _, clipped = jax.vmap(
        lambda t, y: _commands(t, y[:3], y[3:], reference, mean_wind, autopilot, airframe)
    )(times, ys)
    planned = jax.vmap(lambda t: reference(t)[0])(times)
    return ys[:, :3], planned, jnp.mean(clipped)


def fly_path(
    ctrl,
    duration: float,
    times,
    *,
    wind=None,
    gusts=None,
    step: float = 0.05,
    start_error=None,
    autopilot: Autopilot | None = None,
    airframe: Airframe = AEROSONDE,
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
        gusts: ``(k_g, 3)`` gusts sampled every ``step`` from ``t = 0`` (m/s; along
            the horizontal direction of flight, to its left, up; e.g. from
            [`turbulence`][jaxbez.dynamics.turbulence]), unknown to the autopilot and
            interpolated linearly; ``None``: none.
        step: the integration step (s), diffrax's Tsit5 at a constant step.
        start_error: ``(6,)`` initial position (m) and velocity (m/s) error.
        autopilot: the `Autopilot`; default ``Autopilot()``.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].

    Returns:
        ``(flown, planned, saturated)``: ``(k, 3)`` flown and planned positions (m) at
        ``times``, and the share of ``times`` with a clipped command.
    """
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0) or not (math.isfinite(step) and step > 0):
        raise ValueError(f"duration and step must be finite and > 0; got {duration!r}, {step!r}.")
    gusts = jnp.zeros((2, 3)) if gusts is None else jnp.asarray(gusts, jnp.float64)
    wind = jnp.zeros(3) if wind is None else jnp.asarray(wind, jnp.float64)
    error = jnp.zeros(6) if start_error is None else jnp.asarray(start_error, jnp.float64)
    return _fly_one_compiled(
        jnp.asarray(ctrl, jnp.float64),
        duration,
        wind,
        gusts,
        error,
        jnp.asarray(times, jnp.float64),
        step,
        math.ceil(duration / step) + 1,
        Autopilot() if autopilot is None else autopilot,
        airframe,
    )


# One compiled program per shape and step count (the setup around diffrax's solve would
# otherwise run operation by operation).
_fly_one_compiled = jax.jit(_fly_one, static_argnums=7)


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
    samples: int = 401,
    start_error=None,
    autopilot: Autopilot | None = None,
    airframe: Airframe = AEROSONDE,
    keep_positions: bool = False,
) -> Flight:
    """Flies every vehicle of every scenario along its planned path, ``draws`` times.

    Each flight integrates the closed loop (the `Autopilot` tracking the plan, the
    point mass in the mean wind plus Dryden gusts of its own draw) with diffrax's
    Tsit5 at a constant ``step``; the flights of a batch run in one compiled call.

    Args:
        scenarios: batch ``(B,)``.
        solution: the [`Solution`][jaxbez.Solution] of these scenarios.
        wind: the mean wind (m/s), ``(d,)`` or ``(B, d)``; ``None``: still air.
        turbulence: ``"light"``, ``"moderate"``, ``"severe"``, a wind speed at 20 ft
            (m/s), or ``None`` for none (`jaxbez.dynamics.turbulence`).
        altitude: height above ground for the turbulence's scales (m).
        draws: independent gust draws per vehicle.
        seed: the draws' seed (the same seed, the same gusts).
        step: the integration step and the gusts' sample interval (s).
        samples: output times per flight, evenly spaced from 0 to the duration.
        start_error: ``(6,)`` or ``(B, m, 6)`` initial position (m) and velocity (m/s)
            error; ``None``: on the plan.
        autopilot: the `Autopilot` (gains and limits); default ``Autopilot()``.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].
        keep_positions: return the flown positions (``B m D samples 3`` floats).

    Returns:
        A `Flight`.

    Raises:
        TypeError: ``solution`` is not a Solution.
        ValueError: a solution of other scenarios, non-finite inputs, a bad wind or
            turbulence, non-positive ``draws``, ``step`` or ``samples < 2``.
    """
    from jaxbez.solver import Solution

    if not isinstance(solution, Solution):
        raise TypeError(f"solution must be a jaxbez Solution; got {type(solution).__name__}.")
    ctrl, success = _paths(scenarios, solution)
    autopilot = Autopilot() if autopilot is None else autopilot
    for name, value in (("draws", draws), ("samples", samples)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"{name} must be a positive int; got {value!r}.")
    if samples < 2:
        raise ValueError(f"samples must be >= 2; got {samples}.")
    step = float(step)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be finite and > 0 (s); got {step!r}.")
    total, m = ctrl.shape[:2]
    if ctrl.shape[-1] == 2:
        ctrl = np.concatenate([ctrl, np.zeros((*ctrl.shape[:-1], 1))], axis=-1)
    duration = np.asarray(scenarios.duration)
    mean_wind = _wind(wind, total, scenarios.dim)[:, 0]  # (B, 3)
    errors = np.zeros((total, m, 6)) if start_error is None else np.asarray(start_error, float)
    errors = np.broadcast_to(errors, (total, m, 6))
    if not np.all(np.isfinite(errors)):
        raise ValueError("start_error is not finite.")
    count = math.ceil(float(duration.max()) / step) + 2  # gust samples
    nominal = float(
        np.mean((np.asarray(scenarios.min_speed) + np.asarray(scenarios.max_speed)) / 2)
    )
    if turbulence is None:
        length, sigma = np.ones(3), np.zeros(3)
    else:
        length, sigma = dryden_scales(altitude, turbulence)
    times = duration[:, None] * np.linspace(0.0, 1.0, int(samples))  # (B, k)
    flights = total * m * int(draws)
    per_flight = {
        "ctrl": np.repeat(np.repeat(ctrl[:, :, None], draws, 2), 1, 0).reshape(
            flights, *ctrl.shape[2:]
        ),
        "duration": np.repeat(duration, m * draws),
        "wind": np.repeat(mean_wind, m * draws, axis=0),
        "error": np.repeat(errors[:, :, None], draws, 2).reshape(flights, 6),
        "times": np.repeat(times, m * draws, axis=0),
        "key": jax.random.split(jax.random.key(int(seed)), flights),
    }
    max_steps = math.ceil(float(duration.max()) / step) + 1
    flown, planned, saturated = _fly_all(
        per_flight, count, step, max_steps, nominal, length, sigma, autopilot, airframe
    )
    shape = (total, m, int(draws))
    deviation = np.linalg.norm(np.asarray(flown) - np.asarray(planned), axis=-1).reshape(*shape, -1)
    max_deviation = deviation.max(-1)
    i, j = pair_indices(m)
    achieved = np.asarray(solution.achieved_separation)
    worst = (
        (max_deviation[:, i] + max_deviation[:, j]).max(1) if len(i) else np.zeros((total, draws))
    )
    bound = achieved[:, None] - worst
    kept = bound >= np.asarray(scenarios.min_separation)[:, None]
    share = np.where(success, kept.mean(1), np.nan)
    return Flight(
        times=times,
        positions=np.asarray(flown).reshape(*shape, -1, 3) if keep_positions else None,
        max_deviation=max_deviation,
        rms_deviation=np.sqrt((deviation**2).mean(-1)),
        separation_bound=bound,
        kept=kept,
        kept_share=share,
        saturated=np.asarray(saturated).reshape(shape),
    )


_CHUNK = 64  # flights per vectorised batch of the compiled map


@functools.partial(jax.jit, static_argnums=(1, 3))
def _fly_all(per_flight, count, step, max_steps, nominal, length, sigma, autopilot, airframe):
    from jaxbez.dynamics._wind import _draw

    def one(flight):
        unit = _draw(flight["key"], (), count, step, nominal, length, jnp.ones(3))
        gusts = unit * sigma
        return _fly_one(
            flight["ctrl"],
            flight["duration"],
            flight["wind"],
            gusts,
            flight["error"],
            flight["times"],
            step,
            max_steps,
            autopilot,
            airframe,
        )

    return jax.lax.map(one, per_flight, batch_size=_CHUNK)
