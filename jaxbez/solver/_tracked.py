"""The solver's in-loop rows: the kinematic rows and the tracked separation rows.

The rows of one scenario at the scaled variables ``z`` (`jaxbez.solver.rows`),
with their Jacobian in closed form (`Linearization`)
and along a line in closed form:

* **kinematic rows**, ``R`` per vehicle, vehicle-major (row ``v R + r``)
  (`jaxbez.solver._kinematic`);
* **tracked separation rows**, ``K = separation_trackers`` per vehicle pair (or per
  pair slot: every function takes ``pairs (S, 2)``, the slots' vehicles, `jaxbez.solver._slots`;
  ``None`` is every pair in order):
  ``1 - |a(s) - b(t)| / E_min`` at the parameters ``trackers (P, K, 2)`` of tracked
  local minima of the pair's distance (`jaxbez.distance.tracking`), which
  `initial_trackers` finds and `update_trackers` moves with the curves. For
  temporal separation the trackers are local minima of the distance at one instant,
  ``s = t`` (`jaxbez.distance.temporal`'s trackers): the same rows, Jacobian and line
  evaluation serve both kinds.

Every function is pure, for one scenario (no batch axes); the solver ``vmap``-s them.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance, problem
from jaxbez._numerics import safe_norm
from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver import rows
from jaxbez.solver._airframe_rows import Moments, extra_models, moments
from jaxbez.solver._kinematic import kinematic_model, kinematic_order, kinematic_rows
from jaxbez.solver._linearization import Linearization
from jaxbez.solver._scaling import Scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "TOUCHING",
    "initial_trackers",
    "separating_normal",
    "solution_order",
    "tracked_jacobian",
    "tracked_rows",
    "tracked_rows_along",
    "update_trackers",
]

# Below this fraction of E_min two curve points count as touching (the distance's
# gradient is then undefined; see separating_normal). Far above round-off (1e-13 m
# at kilometre coordinates), far below any distance that matters.
TOUCHING = 1e-6


def separating_normal(tangent_a: Array, tangent_b: Array) -> Array:
    """Unit vectors ``(..., d)`` normal to both tangents (to ``tangent_a`` in 2-D).

    The direction in which two paths that cross at a point can be pushed apart;
    for parallel tangents (or in 2-D) a normal of ``tangent_a``, for a zero
    tangent the first axis.
    """
    norm_a2 = jnp.sum(tangent_a**2, -1, keepdims=True)
    if tangent_a.shape[-1] == 3:
        candidates = [  # (vector, its squared norm for unit-angle tangents)
            (jnp.cross(tangent_a, tangent_b), norm_a2 * jnp.sum(tangent_b**2, -1, keepdims=True)),
            (jnp.cross(tangent_a, jnp.array([0.0, 0.0, 1.0])), norm_a2),
            (jnp.cross(tangent_a, jnp.array([1.0, 0.0, 0.0])), norm_a2),
        ]
    else:
        candidates = [(jnp.stack([-tangent_a[..., 1], tangent_a[..., 0]], -1), norm_a2)]
    out = jnp.zeros_like(tangent_a).at[..., 0].set(1.0)
    for vector, scale in candidates[::-1]:  # the first usable candidate wins
        norm2 = jnp.sum(vector**2, -1, keepdims=True)
        usable = norm2 > 1e-12 * scale
        out = jnp.where(usable, vector / jnp.sqrt(jnp.where(usable, norm2, 1.0)), out)
    return out


def _at(ctrl: Array, params: Array) -> tuple[Array, Array]:
    """``(P, k+1, d)`` curves at ``(P, K)`` parameters -> points ``(P, K, d)``, basis."""
    basis = bezier.bernstein(ctrl.shape[-2] - 1, params)
    return jnp.einsum("pki,pid->pkd", basis, ctrl), basis


def _tracked_difference(ctrl: Array, trackers: Array, scenario: Scenario, pairs=None) -> Array:
    """``(m, n+1, d)`` -> ``(P, K, d)``: pair point on ``a`` minus the one on ``b``."""
    if pairs is None:
        pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    else:
        pair_i, pair_j = pairs[:, 0], pairs[:, 1]
    return _at(ctrl[pair_i], trackers[..., 0])[0] - _at(ctrl[pair_j], trackers[..., 1])[0]


def _separation(
    z, scaling, scenario: Scenario, trackers, config: SolverConfig, with_jacobian, pairs=None
):
    """``(P K,)`` tracked separation rows, and their Jacobian's pair blocks ``(P, K, 2,
    L)`` (`Linearization.separation`) or ``None``."""
    n, scale = scenario.degree, scaling.length
    a, b = rows.pair_curves(z, scaling, scenario, pairs)
    (point_a, basis_a), (point_b, basis_b) = _at(a, trackers[..., 0]), _at(b, trackers[..., 1])
    diff = point_a - point_b
    dist = safe_norm(diff)
    values = (1.0 - dist / scenario.min_separation + config.constraint_margin).reshape(-1)
    if not with_jacobian:
        return values, None
    # Where the paths touch (distance ~0, e.g. two exactly crossing paths) the
    # norm has no gradient; any unit u gives the lower bound |a-b| >= u.(a-b),
    # and the one that separates crossing paths is normal to both tangents.
    touching = dist <= TOUCHING * scenario.min_separation
    tangent_a, _ = _at(bezier.derivative(a, 1), trackers[..., 0])
    tangent_b, _ = _at(bezier.derivative(b, 1), trackers[..., 1])
    normal = separating_normal(tangent_a, tangent_b)
    unit = jnp.where(touching[..., None], normal, diff / jnp.where(touching, 1.0, dist)[..., None])
    factor = scale / scenario.min_separation
    d_a = -factor * basis_a[..., 2 : n - 1, None] * unit[..., None, :]  # (P, K, n-3, d)
    d_b = factor * basis_b[..., 2 : n - 1, None] * unit[..., None, :]
    blocks = jnp.stack([d_a, d_b], axis=2)  # (P, K, 2, n-3, d)
    return values, blocks.reshape(*blocks.shape[:3], -1)


# ------------------------------------------------------------ trackers


def initial_trackers(
    z, scaling: Scaling, scenario: Scenario, config: SolverConfig, pairs=None
) -> Array:
    """``(P, K, 2)`` distinct local minima of every pair's distance at ``z``, best first."""
    if scenario.num_vehicles < 2:
        return jnp.zeros((0, config.separation_trackers, 2))
    kind, samples = rows.tracker_kind(scenario, config)
    start = functools.partial(
        kind.initial_trackers,
        num_samples=2 * samples,
        num_starts=config.separation_starts,
        num_trackers=config.separation_trackers,
    )
    return jax.vmap(start)(*rows.pair_curves(z, scaling, scenario, pairs))


def update_trackers(
    z,
    scaling: Scaling,
    scenario: Scenario,
    trackers: Array,
    config: SolverConfig,
    search=True,
    pairs=None,
) -> Array:
    """The trackers moved with the curves to ``z`` (not differentiated).

    With ``search`` (a traced bool is fine) a grid search may also put a newly found
    basin in a slot; without, Newton refinement only (cheaper).
    """
    if scenario.num_vehicles < 2:
        return trackers
    kind, samples = rows.tracker_kind(scenario, config)
    update = functools.partial(
        kind.update_trackers,
        num_samples=samples,
        refine_steps=config.separation_refine,
    )
    refine = functools.partial(kind.refine_trackers, refine_steps=config.separation_refine)
    a, b = rows.pair_curves(z, scaling, scenario, pairs)
    return jax.lax.cond(
        search,
        lambda: jax.vmap(update)(a, b, trackers),
        lambda: jax.vmap(refine)(a, b, trackers),
    )


# ------------------------------------------------------------ all rows


def solution_order(
    num_vehicles: int,
    n: int,
    config: SolverConfig,
    num_rows: int,
    limits: tuple[str, ...] = (),
    num_zones: int = 0,
) -> np.ndarray:
    """``order[k]``: the tracked row of `Solution.multipliers`' row ``k``.

    The solution lists the kinematic rows in block order
    (`kinematic_order`, with the airframe ``limits`` and zones) and the ``num_rows - m R``
    separation rows as they are.
    """
    kinematic = kinematic_order(num_vehicles, n, config, limits, num_zones)
    return np.concatenate([kinematic, np.arange(len(kinematic), num_rows)])


def tracked_rows(
    z, scaling: Scaling, scenario: Scenario, trackers, config: SolverConfig, pairs=None
):
    """``(G,)`` the solver's rows at ``z``: kinematic, then tracked separation."""
    kin, _ = kinematic_rows(z, scaling, scenario, config, False)
    if scenario.num_vehicles < 2:
        return kin
    sep, _ = _separation(z, scaling, scenario, trackers, config, False, pairs)
    return jnp.concatenate([kin, sep])


def tracked_jacobian(
    z, scaling: Scaling, scenario: Scenario, trackers, config: SolverConfig, pairs=None
) -> Linearization:
    """The rows of `tracked_rows` and their Jacobian in closed form."""
    kin, jac = kinematic_rows(z, scaling, scenario, config, True)
    slot_pairs = pairs
    if pairs is None:
        slot_pairs = jnp.asarray(np.stack(distance.pair_indices(scenario.num_vehicles), -1))
    if scenario.num_vehicles < 2:
        empty = jnp.zeros((0, config.separation_trackers, 2, jac.shape[-1]), z.dtype)
        return Linearization(kin, jac, empty, slot_pairs.reshape(0, 2))
    sep, jac_sep = _separation(z, scaling, scenario, trackers, config, True, pairs)
    return Linearization(jnp.concatenate([kin, sep]), jac, jac_sep, slot_pairs)


def _moments_between(ctrl: Array, step: Array) -> Moments:
    """The `Moments`' coefficient of ``t`` along ``ctrl + t step`` (the cross terms)."""
    axes = jnp.einsum("via,vja->vaij", ctrl, step)
    cross = jnp.einsum("vi,vj->vij", ctrl[..., 0], step[..., 1]) + jnp.einsum(
        "vi,vj->vij", step[..., 0], ctrl[..., 1]
    )
    return Moments(axes + jnp.swapaxes(axes, -1, -2), cross, step)


def tracked_rows_along(
    z,
    scaling: Scaling,
    scenario: Scenario,
    trackers,
    direction,
    rates,
    config: SolverConfig,
    pairs=None,
) -> Array:
    """``(T, G)``: `tracked_rows` at ``z + rates[t] * direction`` for all ``T`` rates.

    In closed form along the line: the kinematic rows are linear in the control
    points' Gram matrix, which is quadratic in the step; a distance between curve
    points at fixed parameters is the norm of a difference affine in it.
    """
    model = kinematic_model(scenario, config)
    n = scenario.degree
    x = scaling.free(z)
    ctrl = problem.control_points(x, scenario)
    step = scaling.length * direction.reshape(scaling.origin.shape)
    dctrl = jnp.zeros_like(ctrl).at[:, 2 : n - 1].set(step)
    cross = jnp.einsum("vid,vjd->vij", ctrl, dctrl)
    grams = jnp.stack(
        [
            jnp.einsum("vid,vjd->vij", ctrl, ctrl),
            cross + jnp.swapaxes(cross, -1, -2),
            jnp.einsum("vid,vjd->vij", dctrl, dctrl),
        ]
    )
    offset = x - scenario.centre
    offset2 = jnp.stack(
        [jnp.sum(offset**2, -1), 2.0 * jnp.sum(offset * step, -1), jnp.sum(step**2, -1)]
    )
    linear = model.linear(grams, offset2)  # (3, m, R): the coefficients of 1, t, t^2
    extras = extra_models(scenario, config)
    if extras:
        c0, c1, c2 = linear
        now, along = moments(ctrl), _moments_between(ctrl, dctrl)
        curved = moments(dctrl)._replace(points=jnp.zeros_like(dctrl))  # t^2: no linear term
        c0 = jnp.concatenate(
            [c0 + model.constant, *(e.linear(now) + e.constant for e in extras)], -1
        )
        c1 = jnp.concatenate([c1, *(e.linear(along) for e in extras)], -1)
        c2 = jnp.concatenate([c2, *(e.linear(curved) for e in extras)], -1)
        c0, c1, c2 = c0.reshape(-1), c1.reshape(-1), c2.reshape(-1)
    else:
        c0, c1, c2 = linear.reshape(3, -1)
        c0 = c0 + np.tile(model.constant, scenario.num_vehicles)
    kin = c0 + rates[:, None] * (c1 + rates[:, None] * c2)  # (T, m R)
    if scenario.num_vehicles < 2:
        return kin
    diff = _tracked_difference(ctrl, trackers, scenario, pairs) + rates[:, None, None, None] * (
        _tracked_difference(dctrl, trackers, scenario, pairs)
    )  # (T, P, K, d)
    dist = safe_norm(diff).reshape(len(rates), -1)
    return jnp.concatenate(
        [kin, 1.0 - dist / scenario.min_separation + config.constraint_margin], axis=1
    )
