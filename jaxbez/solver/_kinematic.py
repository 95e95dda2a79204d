"""The kinematic rows of one scenario in closed form: speed, acceleration, airspace.

``|P'|^2`` and ``|P''|^2`` are quadratic forms of the control points
([`jaxbez.bezier.squared_derivative_forms`][]): in ``certified`` mode the Bernstein
coefficients of ``2**bound_depth`` pieces, in ``sampled`` mode samples. So every row
is a linear function of the control points' Gram matrix plus a constant, and its
gradient is one small matrix product. ``R`` rows per vehicle, vehicle-major (row
``v R + r``): speed minimum, speed maximum, acceleration, airspace, then the airframe
limits the scenario has (climb, turn rate both signs, load factor) and its no-fly zones
(their models in `jaxbez.solver._airframe_rows`). `kinematic_order` maps them to
[`jaxbez.problem.Constraints.flat`][]'s block order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxbez import problem
from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver._airframe_rows import extra_models, kinematic_forms, moments
from jaxbez.solver._scaling import Scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "KinematicModel",
    "kinematic_model",
    "kinematic_order",
    "kinematic_rows",
    "kinematic_sizes",
]


def kinematic_sizes(
    n: int, config: SolverConfig, limits: tuple[str, ...] = (), num_zones: int = 0
) -> list[int]:
    """Rows per vehicle of the blocks speed_min, speed_max, accel, airspace, of the
    airframe ``limits`` present (`Scenario.limits`: climb, turn_rate, load_factor) and
    of the zones (``num_zones`` groups of ``2**bound_depth (2n+1)`` or ``num_samples``)."""
    speed, accel = kinematic_forms(n, config)
    extra = dict(max_climb_angle=len(speed), max_turn_rate=2 * len(speed))
    extra["max_load_factor"] = len(accel)
    sizes = [len(speed), len(speed), len(accel), n - 3, *(extra[name] for name in limits)]
    if num_zones:
        per_zone = (
            config.num_samples if config.mode == "sampled" else 2**config.bound_depth * (2 * n + 1)
        )
        sizes.append(num_zones * per_zone)
    return sizes


def kinematic_order(
    num_vehicles: int,
    n: int,
    config: SolverConfig,
    limits: tuple[str, ...] = (),
    num_zones: int = 0,
) -> np.ndarray:
    """``order[k]``: the tracked (vehicle-major) row of block-order kinematic row ``k``.

    Block order is [`jaxbez.problem.Constraints.flat`][]'s: speed_min, speed_max,
    accel, airspace, then the airframe blocks of ``limits`` and the zones, each
    vehicle-major.
    """
    sizes = kinematic_sizes(n, config, limits, num_zones)
    starts = np.cumsum([0, *sizes[:-1]])
    return np.concatenate(
        [
            (np.arange(num_vehicles)[:, None] * sum(sizes) + start + np.arange(size)).reshape(-1)
            for start, size in zip(starts, sizes, strict=True)
        ]
    )


class KinematicModel(NamedTuple):
    """Rows ``= linear(Gram matrix of the control points, |offset|^2) + constant``."""

    speed_forms: np.ndarray  # (Q, n+1, n+1)
    accel_forms: np.ndarray  # (Q', n+1, n+1)
    min_weight: Array
    max_weight: Array
    accel_weight: Array
    radius2: Array
    constant: np.ndarray  # (R,) per vehicle, the margin included

    def linear(self, gram: Array, offset2: Array) -> Array:
        """``(..., m, n+1, n+1)``, ``(..., m, n-3)`` -> ``(..., m, R)`` without the constant."""
        speed2 = jnp.einsum("qij,...vij->...vq", self.speed_forms, gram)
        accel2 = jnp.einsum("qij,...vij->...vq", self.accel_forms, gram)
        return jnp.concatenate(
            [
                self.min_weight * speed2,
                self.max_weight * speed2,
                self.accel_weight * accel2,
                offset2 / self.radius2,
            ],
            axis=-1,
        )


def kinematic_model(scenario: Scenario, config: SolverConfig) -> KinematicModel:
    n = scenario.degree
    speed_forms, accel_forms = kinematic_forms(n, config)
    duration2 = scenario.duration**2
    speed_weight = 1.0 / duration2
    sizes = kinematic_sizes(n, config)
    # The constants per row of [speed_min, speed_max, accel, airspace].
    constant = (
        np.concatenate(
            [
                np.full(size, value)
                for size, value in zip(sizes, [1.0, -1.0, -1.0, -1.0], strict=True)
            ]
        )
        + config.constraint_margin
    )
    return KinematicModel(
        speed_forms=speed_forms,
        accel_forms=accel_forms,
        min_weight=-speed_weight / scenario.min_speed**2,
        max_weight=speed_weight / scenario.max_speed**2,
        accel_weight=1.0 / (duration2**2 * scenario.max_accel**2),
        radius2=scenario.radius**2,
        constant=constant,
    )


def kinematic_rows(z, scaling: Scaling, scenario: Scenario, config: SolverConfig, with_jacobian):
    """``(m R,)`` kinematic rows, and their ``(m, R, L)`` Jacobian or ``None``."""
    model = kinematic_model(scenario, config)
    n, scale = scenario.degree, scaling.length
    num_vehicles, num_free, dim = scaling.origin.shape
    x = scaling.free(z)
    ctrl = problem.control_points(x, scenario)  # (m, n+1, d)
    gram = jnp.einsum("vid,vjd->vij", ctrl, ctrl)
    offset = x - scenario.centre
    values = model.linear(gram, jnp.sum(offset**2, -1)) + model.constant
    extras = extra_models(scenario, config)
    if extras:
        now = moments(ctrl)
        values = jnp.concatenate(
            [values, *(extra.linear(now) + extra.constant for extra in extras)], axis=-1
        )
    if not with_jacobian:
        return values.reshape(-1), None
    inner = slice(2, n - 1)  # the free points' columns
    d_speed = 2.0 * scale * jnp.einsum("qfj,vjd->vqfd", model.speed_forms[:, inner], ctrl)
    d_accel = (
        2.0
        * scale
        * model.accel_weight
        * jnp.einsum("qfj,vjd->vqfd", model.accel_forms[:, inner], ctrl)
    )
    eye = jnp.eye(num_free, dtype=x.dtype)
    d_air = (2.0 * scale / model.radius2) * eye[None, :, :, None] * offset[:, None, :, :]
    blocks = [model.min_weight * d_speed, model.max_weight * d_speed, d_accel, d_air]
    blocks += [scale * extra.jacobian(ctrl, inner) for extra in extras]
    jac = jnp.concatenate(blocks, axis=1).reshape(num_vehicles, values.shape[-1], num_free * dim)
    return values.reshape(-1), jac
