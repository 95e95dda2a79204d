"""Atmospheric turbulence: the Dryden model of MIL-F-8785C at low altitude.

Gust velocities along a flight at a nominal airspeed, drawn reproducibly from a key,
by the exact discretisation of the model's forming filters (``docs/dynamics.md``).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array

__all__ = ["INTENSITIES", "DrydenScales", "dryden_scales", "gust_correlation", "turbulence"]

_FOOT = 0.3048  # m
_KNOT = 1852.0 / 3600.0  # m/s

INTENSITIES = {"light": 15 * _KNOT, "moderate": 30 * _KNOT, "severe": 45 * _KNOT}
"""The wind speed at 20 ft (6.1 m) of MIL-F-8785C's light, moderate and severe
turbulence: 15, 30 and 45 knots (m/s here)."""


class DrydenScales(NamedTuple):
    """The Dryden model's scales at one altitude.

    Attributes:
        length: ``(3,)`` turbulence scale lengths ``L_u, L_v, L_w`` (m).
        sigma: ``(3,)`` gust standard deviations ``sigma_u, sigma_v, sigma_w`` (m/s).
    """

    length: np.ndarray
    sigma: np.ndarray


def _wind_speed_20ft(intensity) -> float:
    if isinstance(intensity, str):
        if intensity not in INTENSITIES:
            raise ValueError(
                f"intensity must be one of {sorted(INTENSITIES)} or a wind speed (m/s); "
                f"got {intensity!r}."
            )
        return INTENSITIES[intensity]
    speed = float(intensity)
    if not (math.isfinite(speed) and speed >= 0):
        raise ValueError(
            f"intensity as a wind speed at 20 ft must be finite and >= 0 (m/s); got {intensity!r}."
        )
    return speed


def dryden_scales(altitude: float, intensity="light") -> DrydenScales:
    """Scale lengths and intensities of MIL-F-8785C's low-altitude Dryden model.

    With the altitude ``h`` in feet (10 to 1000 ft) and the wind speed ``W20`` at 20 ft:
    ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
    ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``.

    Args:
        altitude: height above ground (m), in ``[3.048, 304.8]`` (10 to 1000 ft).
        intensity: ``"light"``, ``"moderate"``, ``"severe"`` (`INTENSITIES`) or the
            wind speed at 20 ft in m/s.

    Returns:
        The [`DrydenScales`][jaxbez.dynamics.DrydenScales] in metres and m/s.

    Raises:
        ValueError: an altitude outside the low-altitude model's range, an unknown
            intensity or a negative wind speed.

    Examples:
        >>> scales = dryden_scales(304.8, "moderate")  # 1000 ft: isotropic
        >>> [round(float(x), 1) for x in scales.length], round(float(scales.sigma[2]), 2)
        ([304.8, 304.8, 304.8], 1.54)
    """
    height = float(altitude)
    if not (math.isfinite(height) and 10 * _FOOT <= height <= 1000 * _FOOT):
        raise ValueError(
            f"altitude must be in [{10 * _FOOT:.4g}, {1000 * _FOOT:.4g}] m (10 to 1000 ft, "
            f"the Dryden model's low-altitude range); got {altitude!r}."
        )
    feet = height / _FOOT
    factor = 0.177 + 0.000823 * feet
    horizontal = feet / factor**1.2 * _FOOT
    sigma_w = 0.1 * _wind_speed_20ft(intensity)
    sigma_h = sigma_w / factor**0.4
    return DrydenScales(
        length=np.array([horizontal, horizontal, height]),
        sigma=np.array([sigma_h, sigma_h, sigma_w]),
    )


def gust_correlation(lag, length, sigma, airspeed, component: str) -> Array:
    """The Dryden autocorrelation of one gust component at time lags ``lag`` (s).

    Longitudinal: ``sigma^2 exp(-V t / L)``; lateral and vertical:
    ``sigma^2 (1 - V t / (2 L)) exp(-V t / L)`` (Taylor's frozen field at airspeed ``V``).

    Args:
        lag: time lags (s), >= 0.
        length: the component's scale length (m).
        sigma: its standard deviation (m/s).
        airspeed: ``V`` (m/s).
        component: ``"longitudinal"``, ``"lateral"`` or ``"vertical"``.

    Returns:
        ``(m/s)^2`` of ``lag``'s shape.
    """
    x = airspeed * jnp.asarray(lag, jnp.float64) / length
    if component == "longitudinal":
        return sigma**2 * jnp.exp(-x)
    if component in ("lateral", "vertical"):
        return sigma**2 * (1 - x / 2) * jnp.exp(-x)
    raise ValueError(f"component must be longitudinal, lateral or vertical; got {component!r}.")


def _transverse_filter(length, airspeed, step):
    """The exact discretisation ``(A_d, chol(Q_d), P, C)`` of the transverse forming
    filter ``(1 + sqrt(3) a s) / (1 + a s)^2``, ``a = L / V``, scaled to unit variance.

    ``P`` is the stationary state covariance (the Lyapunov equation), ``Q_d = P - A_d P
    A_d^T`` the exact one-step noise of a stationary process, and ``C`` the output row.
    """
    a = length / airspeed
    matrix = jnp.array([[0.0, 1.0], [-1.0 / a**2, -2.0 / a]])
    noise = jnp.array([[0.0, 0.0], [0.0, 1.0]])
    # A P + P A^T + B B^T = 0 as a 4x4 linear system (row-major vec(P)).
    eye = jnp.eye(2)
    lyapunov = jnp.kron(matrix, eye) + jnp.kron(eye, matrix)
    covariance = jnp.linalg.solve(lyapunov, -noise.reshape(-1)).reshape(2, 2)
    output = jnp.array([1.0, jnp.sqrt(3.0) * a])
    output = output / jnp.sqrt(output @ covariance @ output)  # unit output variance
    transition = jax.scipy.linalg.expm(matrix * step)
    step_noise = covariance - transition @ covariance @ transition.T
    step_noise = 0.5 * (step_noise + step_noise.T) + 1e-300 * eye
    return transition, jnp.linalg.cholesky(step_noise), covariance, output


def turbulence(
    key: Array,
    *,
    duration: float,
    step: float,
    airspeed: float,
    altitude: float = 50.0,
    intensity="light",
    shape: tuple[int, ...] = (),
) -> tuple[np.ndarray, Array]:
    """Dryden gust velocities along a flight, drawn from ``key``.

    Each component is the forming filter of MIL-F-8785C driven by white noise,
    discretised exactly at ``step`` (no error from the step: the samples have the
    model's autocorrelation, `gust_correlation`, at every lag), and started in its
    stationary distribution. The components are independent, in the path's frame:
    along the horizontal direction of flight, to its left, and up.

    Args:
        key: a ``jax.random`` key; the same key gives the same gusts.
        duration: seconds of flight to cover (> 0).
        step: the sample interval (s, > 0); resolve the shortest time scale
            ``L_w / V`` with several samples.
        airspeed: the nominal airspeed ``V`` (m/s, > 0) that turns the frozen field's
            lengths into times.
        altitude: height above ground (m) for the scales (`dryden_scales`).
        intensity: ``"light"``, ``"moderate"``, ``"severe"`` or the wind speed at 20 ft
            (m/s).
        shape: independent draws, e.g. ``(scenarios, vehicles, draws)``.

    Returns:
        ``(times, gusts)``: ``times (k,)`` from 0 to at least ``duration`` (s) and
        ``gusts (*shape, k, 3)`` in m/s.

    Raises:
        ValueError: non-positive duration, step or airspeed, more than 10^6 samples,
            and what `dryden_scales` refuses.

    Examples:
        >>> import jax
        >>> times, gusts = turbulence(jax.random.key(0), duration=10.0, step=0.1, airspeed=25.0)
        >>> gusts.shape
        (101, 3)
    """
    for name, value in (("duration", duration), ("step", step), ("airspeed", airspeed)):
        if not (math.isfinite(float(value)) and float(value) > 0):
            raise ValueError(f"{name} must be finite and > 0; got {value!r}.")
    count = math.ceil(float(duration) / float(step) - 1e-9) + 1
    if count > 10**6:
        raise ValueError(f"{count} samples of {step} s: use a longer step or a shorter flight.")
    scales = dryden_scales(altitude, intensity)
    gusts = _draw(
        key, tuple(shape), count, float(step), float(airspeed), scales.length, scales.sigma
    )
    return np.arange(count) * float(step), gusts


@functools.partial(jax.jit, static_argnums=(1, 2))
def _draw(key, shape, count, step, airspeed, length, sigma):
    # One recursion for the three filters: the longitudinal one an Ornstein-Uhlenbeck
    # process (first order), the transverse ones second order. The white noise is
    # drawn in single precision (it is noise: half the time of double precision) and
    # the recursion runs in double.
    white = jax.random.normal(key, (count, *shape, 5), jnp.float32).astype(jnp.float64)
    decay = jnp.exp(-airspeed * step / length[0])
    filters = [_transverse_filter(length[k], airspeed, step) for k in (1, 2)]
    start = (
        white[0, ..., 0],
        *(
            white[0, ..., 1 + 2 * k : 3 + 2 * k] @ jnp.linalg.cholesky(f[2]).T
            for k, f in enumerate(filters)
        ),
    )

    def second_order(x, noise, matrix, factor):  # x @ matrix.T + noise @ factor.T
        return jnp.stack(
            [
                matrix[i, 0] * x[..., 0]
                + matrix[i, 1] * x[..., 1]
                + factor[i, 0] * noise[..., 0]
                + factor[i, 1] * noise[..., 1]
                for i in range(2)
            ],
            -1,
        )

    def advance(state, noise):
        u, v, w = state
        u = decay * u + jnp.sqrt(1 - decay**2) * noise[..., 0]
        v = second_order(v, noise[..., 1:3], filters[0][0], filters[0][1])
        w = second_order(w, noise[..., 3:5], filters[1][0], filters[1][1])
        return (u, v, w), (u, v, w)

    _, (u, v, w) = jax.lax.scan(advance, start, white[1:])
    u = jnp.concatenate([start[0][None], u])
    v = jnp.concatenate([start[1][None], v]) @ filters[0][3]
    w = jnp.concatenate([start[2][None], w]) @ filters[1][3]
    unit = jnp.stack([u, v, w], axis=-1)  # (count, *shape, 3), unit variance
    return jnp.moveaxis(unit, 0, -2) * sigma
