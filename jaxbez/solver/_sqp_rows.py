"""What the SQP method's QP is made of: its candidate rows and its model Hessian.

* `candidate_rows`: each vehicle's rows that matter most (a multiplier, then
  the largest of ``g`` and its linearisation along the last step,
  `candidate_bands`), chosen from all rows at every iteration, and every
  separation row;
* `model_hessian`: the Lagrangian's exact Hessian at the last multipliers
  (`jaxbez.solver._curvature.row_curvature`), convexified on the active rows
  (`convexified`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.solver._core import Evaluation, Lane
from jaxbez.solver._curvature import row_curvature
from jaxbez.solver._linearization import Linearization

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "ACTIVE_FRACTION",
    "BAND_LEVELS",
    "CONVEX_RHOS",
    "NUM_BANDS",
    "candidate_bands",
    "candidate_rows",
    "convexified",
    "model_hessian",
]

# The model Hessian's convexification: ``rho`` tried in turn on the active rows'
# ``J^T J`` (rows whose multiplier is above ACTIVE_FRACTION of the largest).
CONVEX_RHOS = (0.0, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3)
ACTIVE_FRACTION = 1e-4
# The candidate rows' bands: rows with a multiplier, then by max(g, g + J d_last)
# above each level (the rows are dimensionless; active ones are near 0).
BAND_LEVELS = (0.0, -1e-4, -1e-3, -1e-2, -1e-1, -1.0)
NUM_BANDS = len(BAND_LEVELS) + 2


def candidate_bands(lin: Linearization, direction: Array, multipliers: Array) -> Array:
    """``(G,)`` how much each row matters for the next QP (0: most).

    Band 0: rows with a multiplier in the last QP; then by ``max(g, g + J d)`` along
    the last step ``d``, above each of `BAND_LEVELS` in turn.
    """
    g = lin.values
    score = jnp.maximum(g, g + lin.times(direction))
    return jnp.where(
        multipliers > 1e-8, 0, 1 + jnp.sum(score[:, None] < jnp.asarray(BAND_LEVELS), -1)
    )


def candidate_rows(lin: Linearization, band: Array, count: int) -> tuple[Array, Linearization]:
    """The rows of the QP: each vehicle's first ``count`` kinematic rows by ``band``.

    Rows are taken band by band (band 0 first), in index order within a band: a
    counting sort, not a sort (XLA's ``top_k`` costs twice as much on the CPU:
    ``experiments/profile_sqp_step.py``).

    Args:
        lin: all ``G`` rows (``m R`` kinematic, vehicle-major, then ``P K``
            separation) and their block Jacobian.
        band: ``(G,)`` integers in ``[0, NUM_BANDS)``, how much each row matters (0:
            most).
        count: kinematic rows per vehicle (at least ``R``: all).

    Returns:
        ``(chosen, sub)``: ``chosen (M,)`` the rows' indices, ``M = m min(count, R) +
        P K`` (every separation row is in), and ``sub`` the `Linearization` of
        those rows, still in blocks.
    """
    m, per_vehicle, _ = lin.kinematic.shape
    count = min(count, per_vehicle)
    band = band[: m * per_vehicle].reshape(m, per_vehicle)
    onehot = band[..., None] == jnp.arange(NUM_BANDS)  # (m, R, bands)
    sizes = jnp.sum(onehot, axis=1)  # (m, bands)
    first = jnp.cumsum(sizes, axis=-1) - sizes  # each band's first slot
    within = jnp.sum(jnp.where(onehot, jnp.cumsum(onehot, axis=1) - 1, 0), axis=-1)
    slot = within + jnp.take_along_axis(first, band, axis=-1)  # (m, R), a permutation
    rows = jnp.broadcast_to(jnp.arange(per_vehicle, dtype=jnp.int32), (m, per_vehicle))
    best = (
        jnp.zeros((m, count), jnp.int32).at[jnp.arange(m)[:, None], slot].set(rows, mode="drop")
    )  # (m, count): the rows in slots below count
    chosen = jnp.concatenate(
        [
            (best + per_vehicle * jnp.arange(m)[:, None]).reshape(-1),
            jnp.arange(m * per_vehicle, lin.values.shape[0]),
        ]
    )
    kinematic = jnp.take_along_axis(lin.kinematic, best[..., None], axis=1)
    return chosen, Linearization(lin.values[chosen], kinematic, lin.separation, lin.pairs)


def convexified(exact: Array, fallback: Array, active: Array, damping: Array) -> Array:
    """``(N, N)``: ``exact + rho active + damping I`` for the smallest ``rho`` of
    `CONVEX_RHOS` that makes it positive definite, else ``fallback + damping I``.

    Args:
        exact: ``(N, N)`` symmetric, possibly indefinite (the Lagrangian's Hessian).
        fallback: ``(N, N)`` positive semi-definite (the cost's Hessian).
        active: ``(N, N)`` ``J_A^T J_A`` of the active rows.
        damping: ``()`` the Levenberg-Marquardt damping (>= 0).
    """
    eye = jnp.eye(exact.shape[0], dtype=exact.dtype)
    model = fallback + damping * eye
    # One Cholesky at a time (a loop, not a vmap over the candidates: a batched
    # factorisation here is what wedged XLA's CPU runtime, docs/devnotes.md).
    for rho in reversed(CONVEX_RHOS):  # the smallest that works is the last to win
        candidate = exact + rho * active + damping * eye
        definite = jnp.all(jnp.isfinite(jnp.linalg.cholesky(candidate)))
        model = jnp.where(definite, candidate, model)
    return model


def model_hessian(lane: Lane, own, here: Evaluation, config: SolverConfig) -> Array:
    """``(N, N)`` the QP's ``B``: the Lagrangian's Hessian at the last multipliers,
    convexified on the active rows (`convexified`), plus the damping.

    The Lagrangian's Hessian ``H_L = H_f + sum_r lambda_r d^2 g_r`` is often
    indefinite here: a speed-minimum row is concave, its curvature times a positive
    multiplier is negative. Near a strict local minimum its restriction to the active
    rows' null space is positive definite all the same, and then so is ``H_L + rho
    J_A^T J_A`` for ``rho`` large enough (Debreu's lemma; the Hessian of the
    augmented Lagrangian, Bertsekas 1982, 2.1), where ``J_A`` stacks the rows whose
    multiplier is above `ACTIVE_FRACTION` of the largest: the added term
    vanishes on the steps that keep the active rows' linearisation, so the QP's step
    is that of the exact Hessian once the active set is right. Where no ``rho``
    works, ``H_f`` alone (first-order convergence along curved rows).

    Args:
        lane: the instance's lane (``z`` and the last multipliers).
        own: the method's state (``hess_cost`` and ``damping`` are read).
        here: the evaluation at ``z``.
        config: the solver options.
    """
    curvature = row_curvature(
        lane.z, here.scale, here.scenario, here.trackers, lane.multipliers, config, here.pairs
    )
    exact = own.hess_cost + curvature
    mu = lane.multipliers
    active = here.lin.gram((mu > ACTIVE_FRACTION * jnp.max(mu)).astype(exact.dtype))
    return convexified(0.5 * (exact + exact.T), own.hess_cost, active, own.damping)
