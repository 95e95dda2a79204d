"""The Lagrangian of one scenario at a returned point, in metres, and its KKT system.

What the adjoint (`jaxbez.solver.adjoint`) differentiates. The variables are
the free points ``x (N,)``, ``N = m (n-3) d``, in metres; the parameters ``theta``
are the scenario's fields; the rows are those of
`multipliers`, in its order and units:

    L(x, lambda, theta) = f(x, theta) + sum_r lambda_r (g_r(x, theta) + margin)

with ``f`` the objective (m^2/s or m) and ``g`` the solver's rows (kinematic in
closed form, and the separation ``1 - |a(s) - b(t)| / E_min`` at the trackers
``(s, t)``). For first derivatives the trackers are held fixed (by the envelope
theorem the closest points' motion does not enter); for second derivatives they
follow the curves to first order (`jaxbez.distance.tracking.follow_trackers`, or its
temporal counterpart),
which gives the Hessian of the true local minimum distance.

Every function is for one scenario (no batch axes); the adjoint ``vmap``-s them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp

from jaxbez import distance, problem
from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver import _tracked, rows
from jaxbez.solver._curvature import row_curvature
from jaxbez.solver._scaling import Scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "ActiveSet",
    "active_set",
    "lagrangian",
    "lagrangian_hessian",
    "refined_trackers",
    "solution_rows",
]


def _metres(free: Array) -> Scaling:
    """The `Scaling` whose variables are the free points in metres."""
    return Scaling(jnp.zeros_like(free), jnp.ones((), free.dtype), 1.0)


def refined_trackers(free: Array, scenario: Scenario, trackers: Array, config: SolverConfig):
    """``(P, K, 2)`` the returned trackers refined at ``free`` (Newton only, not differentiated)."""
    if scenario.num_vehicles < 2:
        return trackers
    return _tracked.update_trackers(
        free.reshape(-1), _metres(free), scenario, trackers, config, search=False
    )


def _followed(free: Array, scenario: Scenario, trackers: Array):
    """Trackers that follow the curves to first order, and ``(P, K)`` regular flags."""
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    ctrl = problem.control_points(free, scenario)
    kind, _ = rows.tracker_kind(scenario)
    return jax.vmap(kind.follow_trackers)(ctrl[pair_i], ctrl[pair_j], trackers)


def solution_rows(
    free: Array, scenario: Scenario, trackers: Array, config: SolverConfig, *, follow=False
) -> Array:
    """``(G,)`` the rows ``g + margin`` at the free points ``(m, n-3, d)`` (m).

    In `Solution.multipliers`' order: kinematic rows in block order, then the
    ``P K`` separation rows at ``trackers (P, K, 2)`` (held fixed, or following the
    curves with ``follow``).
    """
    if follow and scenario.num_vehicles >= 2:
        trackers, _ = _followed(free, scenario, trackers)
    values = _tracked.tracked_rows(free.reshape(-1), _metres(free), scenario, trackers, config)
    order = _tracked.solution_order(
        scenario.num_vehicles,
        scenario.degree,
        config,
        values.shape[0],
        scenario.limits,
        scenario.num_zones,
    )
    return values[order]


def lagrangian(
    free: Array,
    scenario: Scenario,
    multipliers: Array,
    trackers: Array,
    config: SolverConfig,
    *,
    follow=False,
) -> Array:
    """``()`` the Lagrangian ``f + multipliers . (g + margin)`` in the objective's units."""
    cost = problem.objective(free, scenario, config.objective)
    return cost + multipliers @ solution_rows(free, scenario, trackers, config, follow=follow)


def lagrangian_hessian(
    free: Array, scenario: Scenario, multipliers: Array, trackers: Array, config: SolverConfig
) -> Array:
    """``(N, N)`` the Lagrangian's Hessian in the free points, trackers following the curves.

    Equal to ``jax.hessian`` of `lagrangian` with ``follow=True`` (tested), at a
    fraction of its cost: the cost's Hessian plus the rows' curvature in closed form
    (`jaxbez.solver._curvature.row_curvature`, which the SQP method's model uses
    too), with the closest points of every separation row following the curves (the
    implicit function theorem on their stationarity; parameters at an end of ``[0, 1]``
    do not move).
    """
    x = free.reshape(-1)
    hess_cost = jax.hessian(
        lambda v: problem.objective(v.reshape(free.shape), scenario, config.objective)
    )(x)
    order = _tracked.solution_order(
        scenario.num_vehicles,
        scenario.degree,
        config,
        multipliers.shape[0],
        scenario.limits,
        scenario.num_zones,
    )
    weights = jnp.zeros_like(multipliers).at[order].set(multipliers)  # the solver's row order
    return hess_cost + row_curvature(x, _metres(free), scenario, trackers, weights, config)


class ActiveSet(NamedTuple):
    """The active set of one returned point and the linear map of its KKT system.

    Attributes:
        rows: ``(A,)`` indices of the candidate rows (the ``A`` strongest).
        strong: ``(A,)`` bool, candidate rows taken as active (multiplier above the
            threshold).
        weak: ``()`` bool, a row is at its bound with a multiplier below the
            threshold and is not implied by the active rows (no strict
            complementarity: ``x*`` has a kink there).
        singular: ``()`` bool, the KKT system has no unique solution: the reduced
            Hessian is not positive definite, active rows are dependent in a way
            that does not hold for every scenario (their combination moves with
            ``theta``), more rows are active than candidates, or the closest points
            of an active separation row are not isolated.
        from_gradient: ``(N, N)`` the map ``d(grad_x L) -> dx``.
        from_rows: ``(N, A)`` the map ``d(g_active) -> dx``.
    """

    rows: Array
    strong: Array
    weak: Array
    singular: Array
    from_gradient: Array
    from_rows: Array


class _Range(NamedTuple):
    """The SVD of the active rows' Jacobian ``J (A, N)``."""

    pseudo_inverse: Array  # (N, A)
    null: Array  # (N, N): the null space's columns, zeros elsewhere
    row_space: Array  # (N, N): the row space's columns, zeros elsewhere
    dependencies: Array  # (A, A): combinations w with w J = 0 as columns, zeros elsewhere


def _svd(jac: Array) -> _Range:
    num_rows, num = jac.shape
    u, sigma, vt = jnp.linalg.svd(jac, full_matrices=True)
    k = sigma.shape[0]  # min(A, N)
    in_range = sigma > 1e-10 * jnp.maximum(sigma[0], 1e-300)
    inverse = jnp.where(in_range, 1.0 / jnp.where(in_range, sigma, 1.0), 0.0)
    columns = jnp.zeros(num, bool).at[:k].set(in_range)
    left = jnp.zeros(num_rows, bool).at[:k].set(in_range)
    return _Range(
        pseudo_inverse=(vt[:k].T * inverse) @ u[:, :k].T,
        null=vt.T * ~columns,
        row_space=vt.T * columns,
        dependencies=u * ~left,
    )


def _kkt_map(hess: Array, basis: _Range):
    """``(from_gradient, from_rows, definite)``: the solution map of the perturbed KKT
    system on the null space of ``J``, and whether the reduced Hessian is definite."""
    num = hess.shape[0]
    null = basis.null
    has = jnp.any(null != 0.0, axis=0)
    scale = jnp.maximum(jnp.max(jnp.abs(jnp.diag(hess))), 1e-300)
    reduced = null.T @ hess @ null + scale * jnp.diag((~has).astype(hess.dtype))
    # One eigendecomposition gives both the test and the inverse. (XLA's CPU runtime can
    # wedge when two batched LAPACK calls run at once on a small thread pool, so this
    # module makes exactly two, the SVD and this, one after the other.)
    eigenvalues, vectors = jnp.linalg.eigh(reduced)
    definite = eigenvalues[0] > 1e-10 * scale
    inverse = jnp.where(
        eigenvalues > 0.0, 1.0 / jnp.where(eigenvalues > 0.0, eigenvalues, 1.0), 0.0
    )
    solve_reduced = null @ (vectors * inverse) @ vectors.T @ null.T  # (N, N)
    from_rows = -(jnp.eye(num, dtype=hess.dtype) - solve_reduced @ hess) @ basis.pseudo_inverse
    return -solve_reduced, from_rows, definite


def _consistent(rows_of_theta, scenario: Scenario, dependencies: Array) -> Array:
    """``()`` bool: every dependency ``w`` of the active rows holds for every scenario
    (``d_theta (w . g) = 0``), as the identities between Bernstein coefficients of
    neighbouring pieces and duplicate trackers do; then ``J dx = -d g`` is solvable.

    Tested along two fixed random directions of ``theta`` (a dependency that moves
    with ``theta`` moves along almost every direction): two forward passes.
    """
    leaves, treedef = jax.tree.flatten(scenario)
    worst = jnp.zeros(())
    for seed in range(2):
        keys = jax.random.split(jax.random.key(seed), len(leaves))
        direction = treedef.unflatten(
            [
                jax.random.normal(k, leaf.shape, leaf.dtype)
                for k, leaf in zip(keys, leaves, strict=True)
            ]
        )
        _, change = jax.jvp(rows_of_theta, (scenario,), (direction,))  # (A,)
        moved = jnp.max(jnp.abs(dependencies.T @ change))
        worst = jnp.maximum(worst, moved / jnp.maximum(jnp.max(jnp.abs(change)), 1e-300))
    return worst <= 1e-8


def active_set(
    free: Array,
    scenario: Scenario,
    multipliers: Array,
    trackers: Array,
    config: SolverConfig,
    *,
    max_active: int,
    multiplier_tol: float,
    activity_tol: float,
) -> ActiveSet:
    """The active set at a returned point and the solution map of its KKT system.

    With ``H = d^2 L / dx^2`` (trackers following the curves) and ``J`` the
    Jacobian of the active rows, the perturbed KKT conditions
    ``H dx + J^T dlambda = -d(grad_x L)``, ``J dx = -d(g_active)`` are solved on the
    null space of ``J`` through its SVD, so that dependent rows that stay dependent
    (duplicates, the Bernstein coefficients that neighbouring pieces share or tie by
    continuity) are allowed: ``dx = from_gradient @ d(grad_x L) + from_rows @
    d(g_active)``.

    Args:
        free: ``(m, n-3, d)`` returned free points (m).
        scenario: one scenario.
        multipliers: ``(G,)`` the multipliers of [`Solution`][jaxbez.solver.Solution].
        trackers: ``(P, K, 2)`` trackers (refined, `refined_trackers`).
        config: the solve's config.
        max_active: ``A``, candidate rows (the strongest).
        multiplier_tol: a row is active where ``multiplier * |grad g| >
            multiplier_tol * max_r (multiplier_r * |grad g_r|)``.
        activity_tol: a row with ``g + margin > -activity_tol`` is at its bound.

    Returns:
        An `ActiveSet`.
    """
    x = free.reshape(-1)

    def rows_at(v, s=scenario):
        return solution_rows(v.reshape(free.shape), s, trackers, config)

    values, jac = rows_at(x), jax.jacfwd(rows_at)(x)  # (G,), (G, N)
    hess = lagrangian_hessian(free, scenario, multipliers, trackers, config)
    strength = multipliers * jnp.linalg.norm(jac, axis=1)
    threshold = multiplier_tol * jnp.max(strength, initial=0.0)
    candidates = jax.lax.top_k(strength, max_active)[1]
    strong = strength[candidates] > threshold
    basis = _svd(jnp.where(strong[:, None], jac[candidates], 0.0))
    from_gradient, from_rows, definite = _kkt_map(hess, basis)
    # A row at its bound without a multiplier is weak unless the active rows imply it.
    outside = jnp.linalg.norm(jac - jac @ basis.row_space @ basis.row_space.T, axis=1)
    implied = outside <= 1e-8 * jnp.linalg.norm(jac, axis=1)
    weak = jnp.any((values > -activity_tol) & (strength <= threshold) & ~implied)

    def active_rows(s):
        return jnp.where(strong, rows_at(x, s)[candidates], 0.0)

    consistent = _consistent(active_rows, scenario, basis.dependencies)
    isolated = jnp.ones((), bool)
    if scenario.num_vehicles >= 2:
        _, regular = _followed(free, scenario, trackers)
        first = values.shape[0] - regular.size  # the separation rows come last
        tracked = regular.reshape(-1)[jnp.clip(candidates - first, 0)]
        isolated = jnp.all(~strong | (candidates < first) | tracked)
    overflow = jnp.sum(strength > threshold) > max_active
    finite = jnp.all(jnp.isfinite(hess)) & jnp.all(jnp.isfinite(from_rows))
    singular = ~consistent | overflow | ~definite | ~isolated | ~finite
    return ActiveSet(candidates, strong, weak, singular, from_gradient, from_rows)
