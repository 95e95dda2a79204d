"""The airframe and no-fly-zone rows of one scenario in closed form.

The airframe rows are quadratic in the control points, but not the same form in every
coordinate: they are linear in the `Moments` of each vehicle's points (one Gram matrix
per axis, the ``x``-``y`` cross products, the points), through the forms of
[`jaxbez.bezier.derivative_forms`][] (``s`` derivatives):

* climb: ``(cos^2 g z'^2 - sin^2 g h'^2) / (T f_max)^2`` with ``h'^2 = x'^2 + y'^2``;
* turn rate: ``(+-(x' y'' - y' x'') / (w T) - h'^2) / (T f_max)^2``;
* load factor: ``(|P''|^2 / T^4 + 2 g z'' / T^2) / (n_max g)^2 + 1 / n_max^2 - 1``.

A scenario whose limit is NaN gets rows ``-1`` (weights 0). The no-fly zones' rows
(`ZoneModel`) follow, ``1 - |P - c|^2 / r^2`` per zone and coefficient, in the same
moments. `extra_models` gives the models a scenario has, in row order; `kinematic_forms`
the speed and acceleration forms that these rows share with the paper's
(`jaxbez.solver._kinematic`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, problem
from jaxbez._types import Array
from jaxbez.airframe import GRAVITY
from jaxbez.scenarios import Scenario

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "AirframeModel",
    "Moments",
    "ZoneModel",
    "airframe_model",
    "extra_models",
    "kinematic_forms",
    "moments",
    "zone_model",
]


def kinematic_forms(n: int, config: SolverConfig) -> tuple[np.ndarray, np.ndarray]:
    """The speed and acceleration forms of ``config.mode`` (``s`` derivatives)."""
    if config.mode == "certified":
        kwargs = dict(depth=config.bound_depth)
    else:
        kwargs = dict(depth=None, num_samples=config.num_samples)
    speed = bezier.squared_derivative_forms(n, 1, **kwargs)
    accel = bezier.squared_derivative_forms(n, 2, **kwargs)
    return speed, accel


class Moments(NamedTuple):
    """What the airframe rows are linear in, per vehicle (or a step's coefficient of it).

    ``axes (..., m, d, n+1, n+1)``: ``P[:, a] P[:, a]^T`` per axis; ``cross (..., m,
    n+1, n+1)``: ``P[:, x] P[:, y]^T``; ``points (..., m, n+1, d)``: ``P`` (the rows'
    linear terms).
    """

    axes: Array
    cross: Array
    points: Array


def moments(ctrl: Array) -> Moments:
    """The `Moments` of control points ``(..., m, n+1, 3)``."""
    axes = jnp.einsum("...via,...vja->...vaij", ctrl, ctrl)
    cross = jnp.einsum("...vi,...vj->...vij", ctrl[..., 0], ctrl[..., 1])
    return Moments(axes, cross, ctrl)


class AirframeModel(NamedTuple):
    """The airframe rows of one scenario: ``linear(moments)`` plus a constant.

    ``speed``, ``cross``, ``accel`` and ``lift`` are the forms of ``x'^2`` (per axis),
    ``x' y''``, ``x''^2`` and ``z''`` (`jaxbez.bezier.derivative_forms`); the
    weights are per scenario, 0 where a limit is NaN; ``limits`` the blocks present.
    """

    limits: tuple[str, ...]
    speed: np.ndarray  # (Q, n+1, n+1), symmetric
    cross: np.ndarray  # (Q, n+1, n+1)
    accel: np.ndarray  # (Q', n+1, n+1), symmetric
    lift: np.ndarray  # (Q', n+1)
    climb_vertical: Array
    climb_horizontal: Array
    turn_cross: Array
    turn_horizontal: Array
    load_accel: Array
    load_lift: Array
    constant: Array  # (R_a,) per vehicle, the margin included

    def axis_weights(self, name: str):
        """``(d,)`` weights of the ``speed`` (climb, turn) or ``accel`` (load) form per axis."""
        if name == "max_climb_angle":
            h, v = self.climb_horizontal, self.climb_vertical
            return jnp.stack([h, h, v])
        if name == "max_turn_rate":
            h = self.turn_horizontal
            return jnp.stack([h, h, jnp.zeros_like(h)])
        return jnp.stack([self.load_accel] * 3)

    def linear(self, m: Moments) -> Array:
        """`Moments` ``(..., m, ...)`` -> ``(..., m, R_a)`` without the constant."""
        blocks = []
        speed = jnp.einsum("qij,...vaij->...vaq", self.speed, m.axes)
        for name in self.limits:
            w = self.axis_weights(name)[:, None]
            if name == "max_climb_angle":
                blocks.append(jnp.sum(w * speed, axis=-2))
            elif name == "max_turn_rate":
                cross = self.turn_cross * jnp.einsum("qij,...vij->...vq", self.cross, m.cross)
                horizontal = jnp.sum(w * speed, axis=-2)
                blocks += [horizontal + cross, horizontal - cross]
            else:
                accel = jnp.einsum("qij,...vaij->...vq", self.accel, m.axes)
                lift = jnp.einsum("qi,...vi->...vq", self.lift, m.points[..., 2])
                blocks.append(self.load_accel * accel + self.load_lift * lift)
        return jnp.concatenate(blocks, axis=-1)

    def jacobian(self, ctrl: Array, free: slice) -> Array:
        """``(m, R_a, F, d)``: the rows' derivatives in the free points (m), ``F = n-3``."""
        dim = ctrl.shape[-1]
        blocks = []
        speed = 2.0 * jnp.einsum("qfj,vja->vqfa", self.speed[:, free], ctrl)
        for name in self.limits:
            w = self.axis_weights(name)
            if name == "max_climb_angle":
                blocks.append(w * speed)
            elif name == "max_turn_rate":
                k = self.cross
                d_x = jnp.einsum("qfj,vj->vqf", k[:, free], ctrl[..., 1])
                d_y = jnp.einsum("qjf,vj->vqf", k[:, :, free], ctrl[..., 0])
                zero = jnp.zeros_like(d_x)
                cross = self.turn_cross * jnp.stack([d_x, d_y, zero], axis=-1)
                blocks += [w * speed + cross, w * speed - cross]
            else:
                accel = (
                    2.0 * self.load_accel * jnp.einsum("qfj,vja->vqfa", self.accel[:, free], ctrl)
                )
                lift = self.load_lift * self.lift[:, free]  # (Q', F), on z
                zeros = jnp.zeros((*lift.shape, dim - 1), ctrl.dtype)
                blocks.append(accel + jnp.concatenate([zeros, lift[..., None]], axis=-1)[None])
        return jnp.concatenate(blocks, axis=1)

    def curvature(self, weights: Array, free: slice) -> Array:
        """``(m, F, d, F, d)``: ``sum_r w_r d^2 g_r / dP^2`` per vehicle, ``weights (m, R_a)``."""
        sizes = [len(self.speed) * (2 if name == "max_turn_rate" else 1) for name in self.limits]
        sizes = [
            len(self.accel) if name == "max_load_factor" else size
            for name, size in zip(self.limits, sizes, strict=True)
        ]
        parts = jnp.split(weights, np.cumsum(sizes)[:-1], axis=1)
        speed = 2.0 * self.speed[:, free, free]
        num_free = speed.shape[-1]
        out = jnp.zeros((weights.shape[0], num_free, 3, num_free, 3), weights.dtype)
        eye = jnp.eye(3, dtype=weights.dtype)
        for name, w in zip(self.limits, parts, strict=True):
            axes = self.axis_weights(name)
            if name == "max_turn_rate":
                plus, minus = jnp.split(w, 2, axis=1)
                form = jnp.einsum("vq,qij->vij", plus + minus, speed)
                k = jnp.einsum(
                    "vq,qij->vij", self.turn_cross * (plus - minus), self.cross[:, free, free]
                )
                out = out.at[:, :, 0, :, 1].add(k).at[:, :, 1, :, 0].add(jnp.swapaxes(k, 1, 2))
            elif name == "max_climb_angle":
                form = jnp.einsum("vq,qij->vij", w, speed)
            else:
                form = jnp.einsum("vq,qij->vij", w, 2.0 * self.accel[:, free, free])
            out = out + form[:, :, None, :, None] * (axes[:, None] * eye)[None, None, :, None, :]
        return out


def airframe_model(scenario: Scenario, config: SolverConfig) -> AirframeModel:
    """The `AirframeModel` of ``scenario``'s limits (``scenario.limits`` non-empty)."""
    n, limits = scenario.degree, scenario.limits
    if config.mode == "certified":
        kwargs = dict(depth=config.bound_depth, num_samples=None)
    else:
        kwargs = dict(depth=None, num_samples=config.num_samples)
    speed, accel = kinematic_forms(n, config)
    cross = bezier.derivative_forms(n, (1, 2), 2 * n - 2, **kwargs)
    lift = bezier.derivative_forms(n, (2,), 2 * n - 4, **kwargs)
    duration, f_max2 = scenario.duration, scenario.max_speed**2
    speed_scale = 1.0 / (duration**2 * f_max2)  # (T f_max)^-2 for s-derivatives squared
    zero = jnp.zeros(())
    weights = dict(
        climb_vertical=zero,
        climb_horizontal=zero,
        turn_cross=zero,
        turn_horizontal=zero,
        load_accel=zero,
        load_lift=zero,
    )
    constants = []

    def limit(name):
        value = getattr(scenario, name)
        none = jnp.isnan(value)
        return jnp.where(none, 1.0, value), none

    def block(size, value, none):
        return jnp.where(none, -1.0, jnp.full(size, value)) + config.constraint_margin

    if "max_climb_angle" in limits:
        gamma, none = limit("max_climb_angle")
        weights["climb_vertical"] = jnp.where(none, 0.0, jnp.cos(gamma) ** 2 * speed_scale)
        weights["climb_horizontal"] = jnp.where(none, 0.0, -(jnp.sin(gamma) ** 2) * speed_scale)
        constants.append(block(len(speed), 0.0, none))
    if "max_turn_rate" in limits:
        omega, none = limit("max_turn_rate")
        weights["turn_cross"] = jnp.where(none, 0.0, speed_scale / (omega * duration))
        weights["turn_horizontal"] = jnp.where(none, 0.0, -speed_scale)
        constants.append(block(2 * len(speed), 0.0, none))
    if "max_load_factor" in limits:
        n_max, none = limit("max_load_factor")
        scale = 1.0 / (n_max * GRAVITY) ** 2
        weights["load_accel"] = jnp.where(none, 0.0, scale / duration**4)
        weights["load_lift"] = jnp.where(none, 0.0, 2.0 * GRAVITY * scale / duration**2)
        constants.append(block(len(accel), 1.0 / n_max**2 - 1.0, none))
    return AirframeModel(
        limits=limits,
        speed=speed,
        cross=np.asarray(cross) - np.swapaxes(cross, 1, 2),
        accel=accel,
        lift=lift,
        constant=jnp.concatenate(constants),
        **weights,
    )


class ZoneModel(NamedTuple):
    """The zones' rows of one scenario: ``linear(moments)`` plus a constant.

    Row ``(k, q)`` is ``1 - sum_a w_ka (<F_q, G_a> - 2 c_ka <L_q, P_a> + c_ka^2)``, with
    ``G_a`` the axis Gram matrix, ``F`` and ``L`` the forms of ``P_a^2`` and ``P_a``
    raised to degree ``2n`` (`jaxbez.bezier.derivative_forms`), ``c_k`` the zone's centre
    and ``w_ka`` its axis weights over ``r_k^2`` (0 for padding, whose rows are ``-1``).
    """

    square: np.ndarray  # (Q, n+1, n+1), symmetric
    line: np.ndarray  # (Q, n+1)
    centre: Array  # (Z, 3)
    weights: Array  # (Z, 3)
    constant: Array  # (Z Q,) per vehicle, the margin included

    def linear(self, m: Moments) -> Array:
        """`Moments` ``(..., m, ...)`` -> ``(..., m, Z Q)`` without the constant."""
        square = jnp.einsum("qij,...vaij->...vaq", self.square, m.axes)  # (..., m, 3, Q)
        line = jnp.einsum("qi,...via->...vaq", self.line, m.points)
        rows = -jnp.einsum("ka,...vaq->...vkq", self.weights, square) + 2.0 * jnp.einsum(
            "ka,...vaq->...vkq", self.weights * self.centre, line
        )
        return rows.reshape(*rows.shape[:-2], -1)

    def jacobian(self, ctrl: Array, free: slice) -> Array:
        """``(m, Z Q, F, d)``: the rows' derivatives in the free points (m)."""
        square = jnp.einsum("qfj,vja->vqfa", self.square[:, free], ctrl)  # (m, Q, F, 3)
        jac = (
            -2.0
            * self.weights[None, :, None, None, :]
            * (
                square[:, None]
                - self.centre[None, :, None, None, :] * self.line[:, free][None, None, :, :, None]
            )
        )  # (m, Z, Q, F, 3)
        return jac.reshape(ctrl.shape[0], -1, *jac.shape[-2:])

    def curvature(self, weights: Array, free: slice) -> Array:
        """``(m, F, d, F, d)``: ``sum_r w_r d^2 g_r / dP^2`` per vehicle, ``weights (m, Z Q)``."""
        zones = self.weights.shape[0]
        w = weights.reshape(weights.shape[0], zones, -1)  # (m, Z, Q)
        form = -2.0 * jnp.einsum("vkq,ka,qij->vaij", w, self.weights, self.square[:, free, free])
        eye = jnp.eye(3, dtype=weights.dtype)
        return jnp.einsum("vaij,ab->viajb", form, eye)


def zone_model(scenario: Scenario, config: SolverConfig) -> ZoneModel:
    """The `ZoneModel` of ``scenario``'s zones (``scenario.num_zones > 0``)."""
    n = scenario.degree
    if config.mode == "certified":
        kwargs = dict(depth=config.bound_depth, num_samples=None)
    else:
        kwargs = dict(depth=None, num_samples=config.num_samples)
    square = bezier.derivative_forms(n, (0, 0), 2 * n, **kwargs)
    line = bezier.derivative_forms(n, (0,), 2 * n, **kwargs)
    centre, radius, axes, real = problem.zone_geometry(scenario)
    weights = jnp.where(real[:, None], axes / radius[:, None] ** 2, 0.0)
    constant = jnp.where(real, 1.0 - jnp.sum(weights * centre**2, -1), -1.0)
    constant = jnp.repeat(constant, len(square)) + config.constraint_margin
    return ZoneModel(
        square=0.5 * (square + np.swapaxes(square, 1, 2)),
        line=line,
        centre=centre,
        weights=weights,
        constant=constant,
    )


def extra_models(scenario: Scenario, config: SolverConfig) -> list:
    """The `AirframeModel` and `ZoneModel` of ``scenario``, those it has, in row order."""
    models = []
    if scenario.limits:
        models.append(airframe_model(scenario, config))
    if scenario.num_zones:
        models.append(zone_model(scenario, config))
    return models
