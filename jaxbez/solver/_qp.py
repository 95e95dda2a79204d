"""The SQP step's subproblem: the elastic (l1) QP, by a fixed-iteration interior point.

``min_d grad.d + 1/2 d^T hess d + weight sum_r max(0, g_r + J_r d)`` for one instance
(no batch axes), on rows kept in the problem's blocks
(`Linearization`): `elastic_qp` solves it,
`corrected_direction` re-solves it to first order with new row values (the
SQP's second-order correction). Used by `jaxbez.solver.sqp`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.solver._linearization import Linearization

__all__ = ["Iterate", "QPSolution", "corrected_direction", "elastic_qp"]

# How far from the boundary a warm start puts the multipliers and slacks.
WARM_OFFSET = 1e-3
# Fraction to the boundary of the interior-point steps.
_BOUNDARY = 0.995


class Iterate(NamedTuple):
    """A point of the elastic QP's interior-point method (the rows' axis ``M``).

    Attributes:
        direction: ``(N,)`` the step ``d``.
        elastic: ``(M,)`` ``t >= 0``, the rows' allowed violation.
        slack: ``(M,)`` ``s = t - g - J d >= 0``.
        multipliers: ``(M,)`` ``mu >= 0`` of the rows.
        bound: ``(M,)`` ``weight - mu >= 0``, the multipliers of ``t >= 0``.
    """

    direction: Array
    elastic: Array
    slack: Array
    multipliers: Array
    bound: Array


class QPSolution(NamedTuple):
    """The elastic QP's solution.

    Attributes:
        direction: ``(N,)`` the step ``d``.
        multipliers: ``(M,)`` the rows' multipliers, in ``[0, weight]``.
        violation: ``(M,)`` ``max(0, g + J d)``: the elastic terms.
        iterate: the interior point it was read from (`corrected_direction`).
    """

    direction: Array
    multipliers: Array
    violation: Array
    iterate: Iterate


def _to_boundary(values: Array, steps: Array) -> Array:
    """``()`` the longest ``alpha <= 1`` with ``values + alpha * steps >= 0``."""
    ratio = jnp.where(steps < 0, -values / jnp.where(steps < 0, steps, -1.0), jnp.inf)
    return jnp.minimum(1.0, jnp.min(ratio))


def _newton(hess: Array, grad: Array, lin: Linearization, x: Iterate):
    """The interior point's Newton system at ``x``, reduced to ``N x N`` and factored.

    Returns ``solve(r_s, r_t) -> Iterate``: the Newton step (every field a step) that
    changes ``s mu`` by ``r_s`` and ``t (weight - mu)`` by ``r_t`` to first order and
    zeroes the dual and primal residuals.
    """
    d, t, s, mu, w = x
    r_dual = hess @ d + grad + lin.transpose_times(mu)
    r_primal = lin.values + lin.times(d) - t + s
    scaling = 1.0 / (t / w + s / mu)
    factor = jnp.linalg.cholesky(hess + lin.gram(scaling))

    def solve(r_s, r_t):
        rhs_mu = r_primal - r_t / w + r_s / mu
        dd = jax.scipy.linalg.cho_solve(
            (factor, True), -r_dual - lin.transpose_times(scaling * rhs_mu)
        )
        dmu = scaling * (lin.times(dd) + rhs_mu)
        return Iterate(dd, (r_t + t * dmu) / w, (r_s - s * dmu) / mu, dmu, -dmu)

    return solve


def _solution(x: Iterate, lin: Linearization, weight: Array) -> QPSolution:
    return QPSolution(
        x.direction,
        jnp.clip(x.multipliers, 0.0, weight),
        jnp.maximum(lin.values + lin.times(x.direction), 0.0),
        x,
    )


def elastic_qp(
    hess: Array,
    grad: Array,
    lin: Linearization,
    weight: Array,
    *,
    iterations: int,
    warm: Iterate | None = None,
) -> QPSolution:
    """``min grad.d + 1/2 d^T hess d + weight sum_r max(0, g_r + J_r d)``.

    A primal-dual interior-point method (Mehrotra's predictor-corrector; Nocedal &
    Wright, *Numerical Optimization*, 2006, 16.6) on the equivalent smooth QP
    ``g + J d - t <= 0``, ``t >= 0``: slacks ``s``, multipliers ``mu`` of the rows
    and ``weight - mu`` of ``t``. The Newton system is reduced to ``(hess + J^T D J)
    dd = rhs`` with ``D = 1 / (t / (weight - mu) + s / mu)``: one ``N x N`` Cholesky
    per iteration, whatever the rows' rank (duplicate rows are harmless), and ``J^T
    D J`` in the Jacobian's blocks (`Linearization.gram`).

    Args:
        hess: ``(N, N)`` positive definite.
        grad: ``(N,)``.
        lin: the rows ``g (M,)`` (``lin.values``) and their Jacobian ``J``.
        weight: ``()`` the elastic weight (> 0).
        iterations: interior-point iterations (fixed: no test, no branch).

    Returns:
        `QPSolution`.
    """
    values = lin.values
    num_rows = values.shape[0]
    t = jnp.maximum(values, 0.0) + 1.0
    mu = jnp.full_like(values, 0.5) * jnp.minimum(1.0, weight)
    start = Iterate(jnp.zeros_like(grad), t, t - values, mu, weight - mu)
    if warm is not None:  # the last QP's multipliers, held off the boundary
        use = jnp.all(warm.bound > 0)
        mu_w = jnp.clip(warm.multipliers, WARM_OFFSET, weight - WARM_OFFSET)
        t_w = jnp.maximum(values, 0.0) + WARM_OFFSET
        guess = Iterate(jnp.zeros_like(grad), t_w, t_w - values, mu_w, weight - mu_w)
        start = jax.tree.map(lambda a, b: jnp.where(use, a, b), guess, start)

    def body(_, x: Iterate) -> Iterate:
        _, t, s, mu, w = x
        gap = (s @ mu + t @ w) / (2 * num_rows)
        solve = _newton(hess, grad, lin, x)

        def longest(step):
            return jnp.min(
                jnp.stack([_to_boundary(a, b) for a, b in zip(x[1:], step[1:], strict=True)])
            )

        affine = solve(-s * mu, -t * w)
        alpha = longest(affine)
        moved = [a + alpha * b for a, b in zip(x[1:], affine[1:], strict=True)]
        gap_affine = (moved[1] @ moved[2] + moved[0] @ moved[3]) / (2 * num_rows)
        sigma = jnp.clip(gap_affine / gap, 0.0, 1.0) ** 3
        _, dt, ds, dmu, dw = affine
        step = solve(-s * mu - ds * dmu + sigma * gap, -t * w - dt * dw + sigma * gap)
        alpha = jnp.minimum(1.0, _BOUNDARY * longest(step))
        new = Iterate(*(a + alpha * b for a, b in zip(x, step, strict=True)))
        # Once the gap has closed to round-off, the iterates stay (0 / 0 would follow).
        going = (gap > 1e-15 * (1.0 + weight)) & jnp.all(
            jnp.stack([jnp.all(jnp.isfinite(v)) for v in new])
        )
        return jax.tree.map(lambda a, b: jnp.where(going, a, b), new, x)

    return _solution(jax.lax.fori_loop(0, iterations, body, start), lin, weight)


def corrected_direction(
    hess: Array, grad: Array, lin: Linearization, weight: Array, qp: QPSolution, values: Array
) -> QPSolution:
    """The QP with the rows' values replaced by ``values``, by one Newton step from ``qp``.

    The second-order correction: ``values = g(z + d) - J d`` bends the step along
    curved rows. One step of the interior point's Newton system at the first QP's
    final iterate (its active set, read from ``D``), keeping the complementarity
    products: one more factorisation, not a whole solve.
    """
    lin = lin._replace(values=values)
    x = qp.iterate
    step = _newton(hess, grad, lin, x)(jnp.zeros_like(values), jnp.zeros_like(values))
    # The full step: the active rows' slacks are ~0, a step to the boundary would be
    # none at all; the point is only read for its direction and multipliers.
    return _solution(Iterate(*(a + b for a, b in zip(x, step, strict=True))), lin, weight)
