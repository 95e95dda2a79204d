"""The Newton inner direction (``SolverConfig.inner="newton"``): the AL model minimised.

The Gauss-Newton step (:func:`jaxbez.solver.inner.gauss_newton_step`) takes
``-(H_f + penalty J_A^T J_A)^-1 grad`` with ``A`` the rows active in the augmented
Lagrangian *at the current point*. Measured on the paper preset, two things keep it
linear (``docs/solver.md``, "The Newton inner method"):

* rows that the step itself makes active are not in the model, so the step runs
  into them and the next one comes back (the speed-minimum rows of a vehicle
  toggle every other iteration, the merit falls by ~0.1 % per step);
* the model ignores the rows' curvature: the speed-minimum rows are concave, so the
  Gauss-Newton model is stiffer than the merit and full steps are too short
  (a constant ratio ~0.85 per iteration near the solution).

This direction fixes both. With ``s = g + multipliers / penalty`` (the shifted rows at
the current point ``z``) it minimises the model of the merit ``M(z + d)``

    q(d) = grad_f . d + 1/2 d^T (H_f + C) d + penalty / 2 sum_r max(0, s_r + J_r d)^2,

where ``C = sum_r penalty max(0, s_r) d^2 g_r`` is the rows' weighted curvature
(:func:`jaxbez.solver.curvature.row_curvature`; with it the model's Hessian at
``d = 0`` is the merit's generalised Hessian), by a few semismooth Newton passes on
``q``: each pass takes the rows active in the linearisation at the previous pass's
``d`` (a primal-dual active-set iteration, Hintermueller, Ito & Kunisch, SIAM J.
Optim. 13, 2002) and solves one damped ``N x N`` system. ``q`` is convex where
``H_f + C`` is positive definite, and then ``q(d) < q(0)`` makes ``d`` a descent
direction of the merit (its slope at ``d = 0`` is the merit's). Where ``H_f + C +
damping I`` has no Cholesky factor (the separation rows' curvature can make it
indefinite) the passes run on the Gauss-Newton model (``C = 0``) instead (for the
arc length, whose Hessian is indefinite, a direction without a factor is not finite
and the line search takes steepest descent). The step along ``d`` is the Gauss-Newton
step's Armijo search on the true merit.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.solver.inner import damped_newton_direction
from jaxbez.solver.linearization import Linearization

__all__ = ["model_direction"]


def model_direction(
    *,
    grad_f: Array,
    hess_f: Array,
    curvature: Array,
    lin: Linearization,
    shifted: Array,
    penalty: Array,
    damping: Array,
    passes: int,
) -> Array:
    """``(N,)`` the minimiser of the merit's model ``q`` after ``passes`` active-set passes.

    Args:
        grad_f: ``(N,)`` the cost's gradient; hess_f: ``(N, N)`` its Hessian.
        curvature: ``(N, N)`` the rows' curvature ``C`` (weights ``penalty *
            max(0, shifted)``; zeros give the Gauss-Newton model).
        lin: the rows and their Jacobian at ``z``.
        shifted: ``(G,)`` ``g + multipliers / penalty`` at ``z``.
        penalty: ``()`` the penalty.
        damping: ``()`` the Levenberg-Marquardt damping added to every system.
        passes: active-set passes after the first solve (``0``: a Newton step on
            the rows active at ``z``).

    Returns:
        The direction (not checked for descent: the line search does that).
    """
    dtype = grad_f.dtype
    base = 0.5 * (hess_f + hess_f.T)
    exact = base + 0.5 * (curvature + curvature.T)

    # Every pass's matrix is the model plus penalty J_A^T J_A (positive semi-definite)
    # plus the damping: one Cholesky of the model decides for all passes.
    size = base.shape[0]
    shift = damping + 1e-13 * jnp.max(jnp.abs(jnp.diag(exact)))
    definite = jnp.all(
        jnp.isfinite(jnp.linalg.cholesky(exact + shift * jnp.eye(size, dtype=dtype)))
    )
    model = jnp.where(definite, exact, base)

    def direction_for(active):
        matrix = model + penalty * lin.gram(active)
        rhs = grad_f + lin.transpose_times(penalty * active * shifted)
        # The matrix is positive definite by construction: the Cholesky form.
        return damped_newton_direction(matrix, rhs, damping, "energy")

    active = (shifted > 0).astype(dtype)
    direction = direction_for(active)
    for _ in range(passes):
        active = (shifted + lin.times(direction) > 0).astype(dtype)
        direction = direction_for(active)
    return direction
