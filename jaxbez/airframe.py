"""Airframe limits along Bézier paths, certified: climb angle, turn rate, load factor.

Each limit of a fixed-wing airframe is a polynomial inequality ``p(s) <= 0`` along a
path of degree ``n`` (``docs/problem.md``, "Airframe limits", has the derivations), so the
Bernstein coefficients of ``p`` on ``2**depth`` pieces bound it for **every** ``s``:

==============  ==================================================  ===========
limit           polynomial ``p <= 0`` (time derivatives, z up)      degree
==============  ==================================================  ===========
climb angle     ``z'^2 - tan^2(gamma_max) (x'^2 + y'^2)``           ``2n - 2``
turn rate       ``+-(x' y'' - y' x'') - omega_max (x'^2 + y'^2)``   ``2n - 2``
load factor     ``|P''|^2 + 2 g z'' + g^2 (1 - n_max^2)``           ``2n - 4``
==============  ==================================================  ===========

(the turn rate's cross term, of degree ``2n - 3``, and the load factor's ``z''``, of
degree ``n - 2``, are degree-elevated to add them to the squares.)
[`airframe_margins`][jaxbez.airframe.airframe_margins] returns, per path, each limit's
dimensionless margin from these bounds: ``>= 0`` proves the limit along the whole path.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._checks import as_count, as_ctrl, as_duration, is_concrete
from jaxbez._types import Array, ArrayLike, ControlPoints

__all__ = ["GRAVITY", "AirframeMargins", "airframe_margins"]

GRAVITY = 9.80665  # m/s^2, standard gravity (also jaxbez.dynamics.GRAVITY)


class AirframeMargins(NamedTuple):
    """Certified margins of each limit, per path: ``>= 0`` proves it along the whole path.

    Each margin is ``-upper(p) / scale`` for the limit's polynomial ``p <= 0``, with
    ``upper`` its certified Bernstein bound and a positive scale (bounded the same way)
    that makes it read as a share of the limit: ``0`` where the limit is reached,
    negative beyond it; climb and turn rate are ``1`` in straight level flight. A
    positive margin is at most its definition's value with the true maxima (``-max p /
    scale``) and tends to it with ``depth``. ``+inf`` where no limit was given.

    Attributes:
        climb: ``scale = tan^2(gamma_max) max(x'^2 + y'^2)``: near ``1 - tan^2(gamma) /
            tan^2(gamma_max)`` at the steepest point (``gamma`` the flight-path angle).
        turn_rate: ``scale = omega_max max(x'^2 + y'^2)``: near ``1 - |chi'| / omega_max``
            at the fastest turn (``chi`` the heading).
        load_factor: ``scale = n_max^2 g^2``: ``1 - (n / n_max)^2`` at the largest
            load factor ``n = |P'' + g e_z| / g``, up to the bound's excess (no
            approximation in the definition, unlike the other two).
    """

    climb: Array
    turn_rate: Array
    load_factor: Array


def airframe_margins(
    ctrl: ControlPoints,
    duration: ArrayLike,
    *,
    max_climb_angle: ArrayLike | None = None,
    max_turn_rate: ArrayLike | None = None,
    max_load_factor: ArrayLike | None = None,
    gravity: float = GRAVITY,
    depth: int = 4,
) -> AirframeMargins:
    """Certified margins of paths against the limits of a fixed-wing airframe.

    Args:
        ctrl: ``(..., n+1, 3)`` control points (m), ``z`` up, degree ``n >= 2``.
        duration: ``T`` (s) of each path, a scalar or ``(...)``. It and the limits
            broadcast against the batch shape ``(...)`` as numpy does (the trailing axes
            first: limits per scenario of ``ctrl (B, m, n+1, 3)`` are ``(B, 1)``).
        max_climb_angle: ``gamma_max`` (rad) in ``(0, pi/2)``: ``|z'| <= tan(gamma_max)
            |(x', y')|`` (climb and dive alike); ``None``: no limit.
        max_turn_rate: ``omega_max`` (rad/s) ``> 0``: the horizontal heading rate,
            ``|x' y'' - y' x''| <= omega_max (x'^2 + y'^2)``; ``None``: no limit.
        max_load_factor: ``n_max`` ``> 0`` (dimensionless, ``1`` in level flight):
            ``|P'' + g e_z| <= n_max g``, the specific force of thrust, drag and lift,
            which bounds the lift per weight and the bank angle (``cos(phi) >= 1 /
            n_max`` in a level turn); ``None``: no limit.
        gravity: ``g`` (m/s^2).
        depth: each polynomial is bounded on ``2**depth`` pieces (``0..12``); the
            bound's excess shrinks like ``4**-depth``.

    Returns:
        [`AirframeMargins`][jaxbez.airframe.AirframeMargins], each of the batch shape
        ``(...)``; NaN control points give ``-inf``.

    Raises:
        ValueError: bad shapes (``d`` must be 3), a degree below 2, a limit outside its
            range, or a concrete ``duration`` that is not finite and positive.

    Examples:
        >>> import numpy as np
        >>> line = np.linspace([0.0, 0.0, 0.0], [4000.0, 0.0, 400.0], 6)  # 5.7 deg climb
        >>> m = airframe_margins(line, 200.0, max_climb_angle=np.deg2rad(10.0))
        >>> round(float(m.climb), 4)  # 1 - tan^2(5.7 deg) / tan^2(10 deg)
        0.6784
    """
    ctrl = as_ctrl(ctrl, min_points=3)
    if ctrl.shape[-1] != 3:
        raise ValueError(f"ctrl must be 3-D paths (..., n+1, 3); got d = {ctrl.shape[-1]}.")
    duration = _broadcast(as_duration(duration), ctrl.shape[:-2], "duration")
    depth = as_count(depth, "depth", 0, 12)
    if not (np.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity must be finite and > 0; got {gravity!r}.")
    limits = dict(
        max_climb_angle=_limit(max_climb_angle, "max_climb_angle", upper=np.pi / 2),
        max_turn_rate=_limit(max_turn_rate, "max_turn_rate"),
        max_load_factor=_limit(max_load_factor, "max_load_factor"),
    )
    present = tuple(name for name, value in limits.items() if value is not None)
    values = {name: _broadcast(limits[name], ctrl.shape[:-2], name) for name in present}
    return _margins(ctrl, duration, values, float(gravity), depth)


def _broadcast(value: Array, shape: tuple, name: str) -> Array:
    try:
        return jnp.broadcast_to(value, shape)
    except ValueError as err:
        raise ValueError(
            f"{name} has shape {jnp.shape(value)}, which does not broadcast to the paths' "
            f"batch shape {shape}."
        ) from err


def _limit(value, name: str, upper: float = np.inf):
    if value is None:
        return None
    if is_concrete(value) and not np.all(
        (np.asarray(value, np.float64) > 0) & (np.asarray(value, np.float64) < upper)
    ):
        rule = f"in (0, {upper:.6g})" if np.isfinite(upper) else "finite and > 0"
        raise ValueError(f"{name} must be {rule}; got {value!r}.")
    return jnp.asarray(value, dtype=jnp.float64)


@functools.partial(jax.jit, static_argnums=(3, 4))
def _margins(ctrl, duration, limits: dict, gravity: float, depth: int) -> AirframeMargins:
    T = duration[..., None]
    velocity = bezier.derivative(ctrl, 1)  # (..., n, 3), s-derivatives
    accel = bezier.derivative(ctrl, 2)  # (..., n-1, 3)
    horizontal, vertical = velocity[..., :2], velocity[..., 2:]
    horizontal2 = bezier.product(horizontal, horizontal)  # (..., 2n-1): degree 2n-2
    unlimited = jnp.full(ctrl.shape[:-2], jnp.inf)

    def upper(coeffs):
        return bezier.bounds(coeffs, depth)[1]

    climb = turn = load = unlimited
    if "max_climb_angle" in limits:  # both sides divided by T^2: s-derivatives
        tan2 = jnp.tan(limits["max_climb_angle"])[..., None] ** 2
        p = bezier.product(vertical, vertical) - tan2 * horizontal2
        climb = -upper(p) / (tan2[..., 0] * upper(horizontal2))
    if "max_turn_rate" in limits:  # multiplied by T^2: cross_s / T - omega h_s'^2
        omega = limits["max_turn_rate"][..., None]
        cross = _cross(horizontal, accel[..., :2])  # (..., 2n-2): degree 2n-3
        cross = bezier.elevate(cross[..., None], 1)[..., 0]  # degree 2n-2
        bound = jnp.maximum(
            upper(cross / T - omega * horizontal2), upper(-cross / T - omega * horizontal2)
        )
        turn = -bound / (omega[..., 0] * upper(horizontal2))
    if "max_load_factor" in limits:  # time derivatives: P''_s / T^2
        n_max = limits["max_load_factor"][..., None]
        accel2 = bezier.product(accel, accel) / T**4  # (..., 2n-3): degree 2n-4
        lift = accel[..., 2:] / T[..., None] ** 2  # (..., n-1, 1): z''
        lift = bezier.elevate(lift, accel.shape[-2] - 1)[..., 0]  # degree 2n-4
        p = accel2 + 2.0 * gravity * lift + gravity**2 * (1.0 - n_max**2)
        load = -upper(p) / (n_max[..., 0] ** 2 * gravity**2)
    finite = jnp.all(jnp.isfinite(ctrl), axis=(-2, -1))
    climb, turn, load = (
        jnp.where(finite & ~jnp.isnan(x), x, -jnp.inf) for x in (climb, turn, load)
    )
    return AirframeMargins(climb, turn, load)


def _cross(a: Array, b: Array) -> Array:
    """Bernstein coefficients of ``a_x b_y - a_y b_x`` for planar ``a (..., k+1, 2)``,
    ``b (..., l+1, 2)``: ``(..., k+l+1)``."""
    rotated = jnp.stack([b[..., 1], -b[..., 0]], axis=-1)  # (b_y, -b_x)
    return bezier.product(a, rotated)
