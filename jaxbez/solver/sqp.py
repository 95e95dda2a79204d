"""The SQP method (``SolverConfig.inner="sqp"``): Fletcher's Sl1QP, interior-point QPs.

Each iteration solves one small quadratic program per instance, the *elastic* (l1)
QP of the problem at the current point ``z``, on candidate rows ``C``:

    min_d  grad_f . d + 1/2 d^T B d + weight * sum_{r in C} max(0, g_r + J_r d),

with ``B = H_f + sum_r lambda_r d^2 g_r + rho J_A^T J_A + damping I`` (the
Lagrangian's exact Hessian at the last multipliers,
:func:`jaxbez.solver.curvature.row_curvature`, convexified on the active rows ``A``
by the smallest ``rho`` that makes it positive definite; ``H_f`` alone where none
does), ``weight`` the l1 penalty and ``C`` each
vehicle's ``candidate_rows`` kinematic rows that matter most (a multiplier, then the
largest of ``g`` and its linearisation along the last step; chosen from all rows at
every iteration, :func:`candidate_rows`) and every separation row. The QP is always
feasible (the elastic terms); its solution is the step ``d`` and the new
multipliers. It is solved by a fixed number of Mehrotra predictor-corrector
interior-point iterations (:func:`jaxbez.solver.qp.elastic_qp`), each one ``N x N``
Cholesky of ``B + J^T D J``: robust to the duplicate and nearly dependent rows of this problem (the
obstacle of a Newton step on an identified active set, ``docs/solver.md``), with
``J^T D J`` formed in the Jacobian's blocks (a vehicle's kinematic rows touch its own
variables only). The last QP's multipliers warm-start the next.

The step is globalised by the l1 merit ``f + weight * sum_r max(0, g_r)`` over all
rows (Fletcher, *Practical Methods of Optimization*, 2nd ed., 1987, ch. 12.4 and
14.4; Han 1977): Armijo backtracking on the predicted decrease of the l1 model, all trial steps at
once in closed form (:func:`jaxbez.solver.rows.tracked_rows_along`). Where the full
step is rejected a second-order correction is tried first (the Maratos effect of
the curved speed-minimum and separation rows; :func:`jaxbez.solver.qp.corrected_direction`). A
rejected step raises the damping (a trust region in Levenberg-Marquardt form); the
weight grows tenfold while the linearised rows cannot be met (elastic terms active).

One instance, no batch axes: :func:`init` and :func:`step`, with the signatures of
:mod:`jaxbez.solver.al`'s, on the same :class:`~jaxbez.solver.al.State`: its
``penalty`` is the l1 weight, ``multipliers`` the QP's, ``opt_state`` the last QP's
:class:`~jaxbez.solver.qp.Iterate` (the warm start); there are no outer iterations.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver import al, curvature, inner, rows
from jaxbez.solver.config import SolverConfig
from jaxbez.solver.linearization import Linearization
from jaxbez.solver.qp import Iterate, QPSolution, corrected_direction, elastic_qp
from jaxbez.solver.solution import RUNNING

__all__ = ["candidate_rows", "convexified", "init", "step"]

# The l1 weight at the start, in units of the scaled cost; where the QP is not
# elastic it falls towards WEIGHT_MARGIN times the largest multiplier, by at most a
# factor WEIGHT_FALL per step, never below WEIGHT_MIN.
WEIGHT_START = 1.0
WEIGHT_MARGIN, WEIGHT_FALL, WEIGHT_MIN = 2.0, 0.1, 1e-3
# The model Hessian's convexification: ``rho`` tried in turn on the active rows'
# ``J^T J`` (rows whose multiplier is above ACTIVE_FRACTION of the largest).
CONVEX_RHOS = (0.0, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3)
ACTIVE_FRACTION = 1e-4
# The candidate rows' bands: rows with a multiplier, then by max(g, g + J d_last)
# above each level (the rows are dimensionless; active ones are near 0).
BAND_LEVELS = (0.0, -1e-4, -1e-3, -1e-2, -1e-1, -1.0)
NUM_BANDS = len(BAND_LEVELS) + 2


def init(x0: Array, scenario: Scenario, config: SolverConfig) -> al.State:
    """:func:`jaxbez.solver.al.init` with the l1 weight as ``penalty``, no warm QP."""
    state = al.init(x0, scenario, config)
    zeros = jnp.zeros_like(state.multipliers)
    cold = Iterate(jnp.zeros_like(state.z), zeros, zeros, zeros, zeros)
    return state._replace(penalty=jnp.asarray(WEIGHT_START, state.penalty.dtype), opt_state=cold)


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
        P K`` (every separation row is in), and ``sub`` the :class:`Linearization` of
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
    chosen = jnp.concatenate([(best + per_vehicle * jnp.arange(m)[:, None]).reshape(-1),
                              jnp.arange(m * per_vehicle, lin.values.shape[0])])  # fmt: skip
    kinematic = jnp.take_along_axis(lin.kinematic, best[..., None], axis=1)
    return chosen, Linearization(lin.values[chosen], kinematic, lin.separation)


def _rows_of(x: Iterate, chosen: Array) -> Iterate:
    """The interior point on the ``chosen`` rows (the direction as it is)."""
    return Iterate(x.direction, *(v[chosen] for v in x[1:]))


def _on_all_rows(x: Iterate, chosen: Array, num_rows: int) -> Iterate:
    """An interior point on the ``chosen`` rows put on all ``num_rows`` (zeros elsewhere)."""
    return Iterate(x.direction, *(jnp.zeros(num_rows, v.dtype).at[chosen].set(v) for v in x[1:]))


def convexified(exact: Array, fallback: Array, active: Array, damping: Array) -> Array:
    """``(N, N)``: ``exact + rho active + damping I`` for the smallest ``rho`` of
    :data:`CONVEX_RHOS` that makes it positive definite, else ``fallback + damping I``.

    Args:
        exact: ``(N, N)`` symmetric, possibly indefinite (the Lagrangian's Hessian).
        fallback: ``(N, N)`` positive semi-definite (the cost's Hessian).
        active: ``(N, N)`` ``J_A^T J_A`` of the active rows.
        damping: ``()`` the Levenberg-Marquardt damping (>= 0).
    """
    eye = jnp.eye(exact.shape[0], dtype=exact.dtype)
    model = fallback + damping * eye
    for rho in reversed(CONVEX_RHOS):  # the smallest that works is the last to win
        candidate = exact + rho * active + damping * eye
        definite = jnp.all(jnp.isfinite(jnp.linalg.cholesky(candidate)))
        model = jnp.where(definite, candidate, model)
    return model


def _model_hessian(st: al.State, scale, scenario: Scenario, trackers: Array,
                   config: SolverConfig, lin: Linearization) -> Array:  # fmt: skip
    """``(N, N)`` the QP's ``B``: the Lagrangian's Hessian at the last multipliers,
    convexified on the active rows (:func:`convexified`), plus the damping.

    The Lagrangian's Hessian ``H_L = H_f + sum_r lambda_r d^2 g_r`` is often
    indefinite here: a speed-minimum row is concave, its curvature times a positive
    multiplier is negative. Near a strict local minimum its restriction to the active
    rows' null space is positive definite all the same, and then so is ``H_L + rho
    J_A^T J_A`` for ``rho`` large enough (Debreu's lemma; the Hessian of the
    augmented Lagrangian, Bertsekas 1982, 2.1), where ``J_A`` stacks the rows whose
    multiplier is above :data:`ACTIVE_FRACTION` of the largest: the added term
    vanishes on the steps that keep the active rows' linearisation, so the QP's step
    is that of the exact Hessian once the active set is right. Where no ``rho``
    works, ``H_f`` alone (first-order convergence along curved rows).
    """
    exact = st.hess_f0 + curvature.row_curvature(st.z, scale, scenario, trackers,
                                                 st.multipliers, config)  # fmt: skip
    mu = st.multipliers
    active = lin.gram((mu > ACTIVE_FRACTION * jnp.max(mu)).astype(exact.dtype))
    return convexified(0.5 * (exact + exact.T), st.hess_f0, active, st.damping)


class _Accepted(NamedTuple):
    """The line search's verdict on a QP step."""

    qp: QPSolution  # the QP whose direction is taken (the corrected one where it won)
    rate: Array  # () the step along qp.direction (0: rejected)
    accepted: Array
    full_step: Array  # the full step, or the corrected one, was taken


def _line_search(st: al.State, scale, scenario: Scenario, trackers: Array, config: SolverConfig,
                 *, lin: Linearization, f: Array, grad_f: Array, model: Array, weight: Array,
                 qp: QPSolution, chosen: Array, sub: Linearization) -> _Accepted:  # fmt: skip
    """Armijo on the l1 merit over all rows, all trial rates at once; where the full
    step is rejected, the second-order correction first (Fletcher 1987, 14.4: the QP
    with the rows' values at ``z + d`` bends the step along curved active rows, the
    Maratos effect)."""
    g, hess_f, direction = lin.values, st.hess_f0, qp.direction

    def merit(values, costs):
        return costs + weight * jnp.sum(jnp.maximum(values, 0.0), -1)

    rates = 0.5 ** jnp.arange(config.max_backtracking + 1, dtype=g.dtype)
    slope_f, curvature_f = grad_f @ direction, direction @ hess_f @ direction
    trial_rows = rows.tracked_rows_along(st.z, scale, scenario, trackers, direction, rates, config)
    trial = merit(trial_rows, f + rates * (slope_f + 0.5 * rates * curvature_f))
    here = merit(g, f)
    predicted = here - merit(
        g + lin.times(direction), f + slope_f + 0.5 * direction @ model @ direction
    )
    ok = (here - trial >= 1e-4 * rates * predicted) & (predicted > 0) & jnp.isfinite(trial)

    corrected = corrected_direction(model, grad_f, sub, weight, qp,
                                    trial_rows[0][chosen] - sub.times(direction))  # fmt: skip
    soc = corrected.direction
    soc_rows = rows.tracked_rows(st.z + soc, scale, scenario, trackers, config)
    soc_merit = merit(soc_rows, f + grad_f @ soc + 0.5 * soc @ hess_f @ soc)
    soc_ok = ~ok[0] & (here - soc_merit >= 1e-4 * predicted) & (predicted > 0)
    soc_ok &= jnp.isfinite(soc_merit)

    accepted = jnp.any(ok) | soc_ok
    rate = jnp.where(soc_ok, 1.0, jnp.where(accepted, rates[jnp.argmax(ok)], 0.0))
    taken = jax.tree.map(lambda a, b: jnp.where(soc_ok, a, b), corrected, qp)
    return _Accepted(taken, rate, accepted, ok[0] | soc_ok)


def step(st: al.State, x0: Array, scenario: Scenario, config: SolverConfig,
         search=True) -> al.State:  # fmt: skip
    """One SQP iteration of an instance (the signature of :func:`jaxbez.solver.al.step`).

    The trackers follow the curves, the KKT test runs at the current point with the
    last QP's multipliers, then one elastic QP and its line search. A step that no
    damping makes acceptable, or a QP still elastic at the largest weight
    (``penalty_max``: a local minimum of the violation), ends the run
    :attr:`~jaxbez.solver.solution.Status.STALLED`.
    """
    x0, _ = al._sanitize(x0, scenario)
    scale = rows.scaling(x0, scenario, config)
    trackers = rows.update_trackers(st.z, scale, scenario, st.trackers, config, search)
    lin = rows.tracked_jacobian(st.z, scale, scenario, trackers, config)
    g = lin.values
    f, grad_f = jax.value_and_grad(lambda z: rows.cost(z, scale, scenario, config))(st.z)
    weight, multipliers, last = st.penalty, st.multipliers, st.opt_state

    # The KKT test at the current point, with the last QP's multipliers.
    stationarity = jnp.max(jnp.abs(grad_f + lin.transpose_times(multipliers)))
    converged = (
        (jnp.max(jnp.maximum(g, 0.0)) <= config.feasibility_tol)
        & (jnp.max(jnp.abs(jnp.minimum(-g, multipliers))) <= config.feasibility_tol)
        & (stationarity <= config.stationarity_tol)
    )

    # The QP's rows: each vehicle's `candidate_rows` kinematic rows that matter most
    # (a multiplier, then the largest of g and its linearisation along the last
    # step), and every separation row; chosen from all rows at every iteration.
    score = jnp.maximum(g, g + lin.times(last.direction))
    band = jnp.where(
        last.multipliers > 1e-8, 0, 1 + jnp.sum(score[:, None] < jnp.asarray(BAND_LEVELS), -1)
    )
    chosen, sub = candidate_rows(lin, band, config.candidate_rows)
    model = _model_hessian(st, scale, scenario, trackers, config, lin)
    qp = elastic_qp(model, grad_f, sub, weight, iterations=config.qp_iterations,
                    warm=_rows_of(last, chosen))  # fmt: skip
    found = _line_search(st, scale, scenario, trackers, config, lin=lin, f=f, grad_f=grad_f,
                         model=model, weight=weight, qp=qp, chosen=chosen, sub=sub)  # fmt: skip
    accepted, rate = found.accepted, found.rate
    z = st.z + rate * found.qp.direction
    new_multipliers = jnp.zeros_like(multipliers).at[chosen].set(found.qp.multipliers)
    elastic = jnp.max(found.qp.violation) > config.feasibility_tol
    # The l1 weight: tenfold while the linearised rows cannot be met; otherwise it
    # falls (by a tenth at most per step) towards twice the largest multiplier, what
    # the l1 penalty needs to be exact: a weight far above the multipliers makes the
    # merit reject the steps along curved rows that it should take.
    lowered = jnp.maximum(WEIGHT_FALL * weight, WEIGHT_MARGIN * jnp.max(found.qp.multipliers))
    new_weight = jnp.where(
        elastic, jnp.minimum(10.0 * weight, config.penalty_max),
        jnp.minimum(weight, jnp.maximum(lowered, WEIGHT_MIN)),
    )  # fmt: skip
    new_weight = jnp.where(accepted, new_weight, weight)

    finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(g)) & jnp.isfinite(f)
    steps = st.steps + 1
    # No acceptable step at the largest damping, or the linearised rows cannot be met
    # at the largest weight (a local minimum of the violation: no use going on).
    stalled = ~accepted & (st.damping >= inner.DAMPING_MAX)
    stalled |= elastic & (weight >= config.penalty_max)
    status = al.terminate(
        finite=finite, converged=converged, stalled=stalled, outer=st.outer, steps=steps,
        config=config,
    )  # fmt: skip
    keep = status != RUNNING
    return st._replace(
        z=jnp.where(keep, st.z, z),
        multipliers=jnp.where(
            keep | ~accepted, multipliers, multipliers + rate * (new_multipliers - multipliers)
        ),
        penalty=new_weight,
        stationarity=stationarity,
        steps=steps,
        evaluations=st.evaluations + 3 + config.max_backtracking,
        status=status,
        trackers=trackers,
        opt_state=jax.tree.map(lambda a, b: jnp.where(accepted, a, b),
                               _on_all_rows(found.qp.iterate, chosen, g.shape[0]), last),
        damping=inner.next_damping(st.damping, accepted=accepted, full_step=found.full_step),
    )  # fmt: skip
