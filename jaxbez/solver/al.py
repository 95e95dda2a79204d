"""One instance's augmented-Lagrangian iteration: ``init``, ``step``, ``terminate``.

A safeguarded Powell-Hestenes-Rockafellar augmented Lagrangian for ``g(z) <= 0``
(ALGENCAN's multiplier and penalty rules, KKT-based stopping), written for one
instance (one scenario and one start, no batch axes) in the style of optimistix:

* :func:`init` ``(x0, scenario, config) -> State``: the trackers, the initial
  penalty, the cost's Hessian;
* :func:`step` ``(state, x0, scenario, config, search) -> State``: the trackers follow
  the curves, the KKT test and the outer (multiplier and penalty) update at the
  current point, then one inner step (:mod:`jaxbez.solver.inner`) on the merit
  function with the updated multipliers;
* :func:`terminate`: the status after a step.

The inner and outer iterations are one flat loop: every step takes one inner step,
and an instance whose inner problem is solved (or has had ``inner_steps`` steps)
updates its multipliers and penalty in the same step. The pool (``vmap`` over lanes,
a compiled loop) is :mod:`jaxbez.solver.kernel`'s.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.export
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver import curvature, inner, newton, rows
from jaxbez.solver.config import SolverConfig
from jaxbez.solver.solution import RUNNING, Status

__all__ = ["State", "init", "step", "terminate"]


class State(NamedTuple):
    """The iteration state of one instance.

    Attributes:
        z: ``(N,)`` scaled free variables (:class:`jaxbez.solver.rows.Scaling`).
        multipliers: ``(G,)`` the rows' multipliers, in the scaled cost's units.
        penalty: ``()`` the penalty parameter.
        measure: ``()`` infeasibility/complementarity measure at the last update.
        stationarity: ``()`` inf-norm of the Lagrangian's gradient at the last step.
        since_update: ``()`` inner iterations since the last multiplier update.
        outer: ``()`` multiplier updates; steps: inner iterations; evaluations:
            evaluations of the rows (line-search trials included).
        status: ``()`` :class:`~jaxbez.solver.solution.Status` code, or ``RUNNING``.
        trackers: ``(P, K, 2)`` closest-point parameters per vehicle pair.
        opt_state: the optax L-BFGS state (``inner="lbfgs"``); ``None`` otherwise.
        hess_f0: ``(N, N)`` the cost's Hessian at the start (exact for the energy).
        damping: ``()`` Levenberg-Marquardt damping of the Gauss-Newton model.
    """

    z: Array
    multipliers: Array
    penalty: Array
    measure: Array
    stationarity: Array
    since_update: Array
    outer: Array
    steps: Array
    evaluations: Array
    status: Array
    trackers: Array
    opt_state: object
    hess_f0: Array
    damping: Array


# The pool's kernels take and return States: their programs are stored on disk
# (jaxbez._cache.StoredProgram), which needs the type's serialisation.
jax.export.register_namedtuple_serialization(State, serialized_name="jaxbez.solver.al.State")


def _sanitize(x0: Array, scenario: Scenario) -> tuple[Array, Array]:
    """Invalid instances run on a harmless stand-in (``x0 = 0``) and are marked."""
    leaves_ok = jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(scenario)])
    input_ok = jnp.all(leaves_ok) & jnp.all(jnp.isfinite(x0))
    return jnp.where(input_ok, x0, 0.0), input_ok


def init(x0: Array, scenario: Scenario, config: SolverConfig) -> State:
    """The state of an instance that starts at ``x0 (m, n-3, d)`` (m).

    Non-finite scenario data or ``x0`` give :attr:`Status.INVALID_INPUT` (the
    instance is not attempted).
    """
    x0, input_ok = _sanitize(x0, scenario)
    scale = rows.scaling(x0, scenario, config)
    z0 = jnp.zeros(x0.size)
    trackers0 = rows.initial_trackers(z0, scale, scenario, config)
    g0 = rows.tracked_rows(z0, scale, scenario, trackers0, config)
    g0 = jnp.where(jnp.isfinite(g0), g0, 0.0)

    def cost(z):
        return rows.cost(z, scale, scenario, config)

    f0 = cost(z0)
    hess_f0 = jax.hessian(cost)(z0)  # exact for the (quadratic) energy
    # ALGENCAN's initial penalty: balance the cost against the infeasibility.
    penalty0 = jnp.clip(
        10.0 * jnp.maximum(1.0, jnp.abs(f0))
        / jnp.maximum(1.0, 0.5 * jnp.sum(jnp.maximum(g0, 0.0) ** 2)),
        1e-8, config.penalty_max,
    )  # fmt: skip
    return State(
        z=z0,
        multipliers=jnp.zeros_like(g0),
        penalty=penalty0,
        measure=jnp.array(jnp.inf),
        stationarity=jnp.array(jnp.inf),
        since_update=jnp.array(0),
        outer=jnp.array(0),
        steps=jnp.array(0),
        evaluations=jnp.array(0),
        status=jnp.where(input_ok, RUNNING, int(Status.INVALID_INPUT)),
        trackers=trackers0,
        opt_state=inner.lbfgs(config).init(z0) if config.inner == "lbfgs" else None,
        hess_f0=hess_f0,
        damping=jnp.array(inner.DAMPING_START),
    )


class _Outer(NamedTuple):
    """The KKT test and ALGENCAN's outer update at the current point."""

    estimate: Array  # (G,) first-order multiplier estimate
    stationarity: Array
    converged: Array
    inner_done: Array  # the inner problem is solved or has had its steps
    stalled: Array
    multipliers: Array  # (G,) for the next inner step
    penalty: Array
    measure: Array


def _outer(st: State, g: Array, grad_f: Array, lin: rows.Linearization, config) -> _Outer:
    estimate = jnp.clip(st.multipliers + st.penalty * g, 0.0, config.multiplier_max)
    stationarity = jnp.max(jnp.abs(grad_f + lin.transpose_times(estimate)))
    infeasibility = jnp.max(jnp.maximum(g, 0.0))
    complementarity = jnp.max(jnp.abs(jnp.minimum(-g, estimate)))
    converged = (
        (infeasibility <= config.feasibility_tol)
        & (complementarity <= config.feasibility_tol)
        & (stationarity <= config.stationarity_tol)
    )
    grad_l = grad_f + lin.transpose_times(
        st.penalty * jnp.maximum(0.0, g + st.multipliers / st.penalty)
    )
    inner_done = (jnp.max(jnp.abs(grad_l)) <= config.stationarity_tol) | (
        st.since_update >= config.inner_steps
    )
    measure = jnp.max(jnp.abs(jnp.maximum(g, -st.multipliers / st.penalty)))
    # Raise the penalty when the measure did not fall enough, unless the point is
    # already feasible and complementary to tolerance (then the remaining work is
    # stationarity, which a larger penalty only makes harder).
    grow = (measure > config.decrease_ratio * st.measure) & (measure > config.feasibility_tol)
    stalled = inner_done & (st.penalty >= config.penalty_max) & (measure >= st.measure)
    penalty = jnp.where(
        inner_done & grow, jnp.minimum(config.penalty_growth * st.penalty, config.penalty_max),
        st.penalty,
    )  # fmt: skip
    return _Outer(
        estimate=estimate,
        stationarity=stationarity,
        converged=converged,
        inner_done=inner_done,
        stalled=stalled,
        multipliers=jnp.where(inner_done, estimate, st.multipliers),
        penalty=penalty,
        measure=measure,
    )


def terminate(*, finite: Array, converged: Array, stalled: Array, outer: Array, steps: Array,
              config: SolverConfig) -> Array:  # fmt: skip
    """The status code after a step (``RUNNING`` if the instance goes on)."""
    return jnp.select(
        [~finite, converged, stalled, (outer >= config.max_outer) | (steps >= config.max_steps)],
        [int(Status.NON_FINITE), int(Status.CONVERGED), int(Status.STALLED),
         int(Status.MAX_ITERATIONS)],
        RUNNING,
    )  # fmt: skip


def _merit_along(z, scale, scenario, trackers, config, *, cost, f, grad_f, hess_f,
                 multipliers, penalty):  # fmt: skip
    """``direction -> (rates (T,) -> merit (T,))``: the augmented Lagrangian on a line.

    The merit at ``z + rate * direction`` for all rates at once: the rows in closed
    form (:func:`jaxbez.solver.rows.tracked_rows_along`), the energy exactly (it is
    quadratic: ``f``, its slope and curvature), the arc length evaluated at each rate.
    """

    def line_value_fn(direction):
        slope_f = grad_f @ direction
        curvature_f = direction @ hess_f @ direction

        def along(rates):
            trial_rows = rows.tracked_rows_along(
                z, scale, scenario, trackers, direction, rates, config
            )
            if config.objective == "energy":
                costs = f + rates * (slope_f + 0.5 * rates * curvature_f)
            else:
                costs = jax.vmap(lambda r: cost(z + r * direction))(rates)
            shifted_t = jnp.maximum(0.0, trial_rows + multipliers / penalty)
            return (
                costs + 0.5 * penalty * jnp.sum(shifted_t**2, -1)
                - 0.5 * jnp.sum(multipliers**2) / penalty
            )  # fmt: skip

        return along

    return line_value_fn


def _inner_step(st: State, scale, scenario, trackers, config: SolverConfig, *, cost, f, grad_f,
                hess_f, lin: rows.Linearization, multipliers, penalty, restart):  # fmt: skip
    """One inner step on the augmented Lagrangian (``config.inner``): ``(step, merit at z)``.

    The merit ``f + penalty/2 sum(max(0, g + multipliers/penalty)^2) - ...`` with the
    rows at the iteration's (fixed) trackers; ``lin`` holds the rows and their
    Jacobian at ``st.z``, ``restart`` marks a new subproblem (L-BFGS memory).
    """
    g = lin.values

    def augmented(z):
        # The trackers the gradient was taken with: value and slope agree.
        shifted = jnp.maximum(
            0.0, rows.tracked_rows(z, scale, scenario, trackers, config) + multipliers / penalty
        )
        return (
            cost(z) + 0.5 * penalty * jnp.sum(shifted**2) - 0.5 * jnp.sum(multipliers**2) / penalty
        )

    shifted = jnp.maximum(0.0, g + multipliers / penalty)
    value = f + 0.5 * penalty * jnp.sum(shifted**2) - 0.5 * jnp.sum(multipliers**2) / penalty
    grad = grad_f + lin.transpose_times(penalty * shifted)
    if config.inner in ("gauss-newton", "newton"):
        line_value_fn = _merit_along(
            st.z, scale, scenario, trackers, config, cost=cost, f=f, grad_f=grad_f,
            hess_f=hess_f, multipliers=multipliers, penalty=penalty,
        )  # fmt: skip
        line_search = dict(value=value, grad=grad, damping=st.damping, value_fn=augmented,
                           line_value_fn=line_value_fn, config=config)  # fmt: skip
    if config.inner == "gauss-newton":
        # Gauss-Newton model of the augmented Lagrangian: the cost's Hessian plus
        # penalty * J_A^T J_A over the rows that are active in it.
        taken = inner.gauss_newton_step(
            st.z, hess=hess_f + penalty * lin.gram((shifted > 0).astype(g.dtype)), **line_search
        )
    elif config.inner == "newton":
        # The merit's model with the rows' curvature and the rows the step makes
        # active (jaxbez.solver.newton).
        rows_curvature = curvature.row_curvature(
            st.z, scale, scenario, trackers, penalty * shifted, config
        )
        direction = newton.model_direction(
            grad_f=grad_f, hess_f=hess_f, curvature=rows_curvature, lin=lin,
            shifted=g + multipliers / penalty, penalty=penalty, damping=st.damping,
            passes=config.active_set_passes,
        )  # fmt: skip
        taken = inner.line_search_step(st.z, direction, **line_search)
    else:
        taken = inner.lbfgs_step(
            st.z, value=value, grad=grad, damping=st.damping, opt_state=st.opt_state,
            restart=restart, value_fn=augmented, config=config,
        )  # fmt: skip

    return taken, value


def step(st: State, x0: Array, scenario: Scenario, config: SolverConfig, search=True) -> State:
    """One iteration of an instance: outer update where due, then one inner step.

    Args:
        st: the state (``st.status == RUNNING``; the caller keeps finished ones).
        x0: ``(m, n-3, d)`` the instance's start (m): the origin of ``z``.
        scenario: the instance's scenario (no batch axes).
        config: the solver options.
        search: run the trackers' grid search (else Newton refinement only).
    """
    x0, _ = _sanitize(x0, scenario)
    scale = rows.scaling(x0, scenario, config)

    def cost(z):
        return rows.cost(z, scale, scenario, config)

    # Between iterations the trackers follow the moving curves (and may take a newly
    # found closest pair); within the iteration they are fixed, so the line search
    # sees the same smooth rows as the Jacobian.
    trackers = rows.update_trackers(st.z, scale, scenario, st.trackers, config, search)
    lin = rows.tracked_jacobian(st.z, scale, scenario, trackers, config)
    g = lin.values
    f, grad_f = jax.value_and_grad(cost)(st.z)
    hess_f = st.hess_f0 if config.objective == "energy" else jax.hessian(cost)(st.z)
    out = _outer(st, g, grad_f, lin, config)
    multipliers, penalty = out.multipliers, out.penalty
    outer = st.outer + out.inner_done
    since_update = jnp.where(out.inner_done, 0, st.since_update)

    taken, value = _inner_step(
        st, scale, scenario, trackers, config, cost=cost, f=f, grad_f=grad_f, hess_f=hess_f,
        lin=lin, multipliers=multipliers, penalty=penalty, restart=out.inner_done,
    )  # fmt: skip

    finite = jnp.all(jnp.isfinite(taken.z)) & jnp.isfinite(value) & jnp.all(jnp.isfinite(g))
    steps = st.steps + 1
    status = terminate(
        finite=finite, converged=out.converged, stalled=out.stalled, outer=outer, steps=steps,
        config=config,
    )  # fmt: skip
    # A converged, stalled or broken instance keeps the point it was judged at.
    keep = status != RUNNING
    return State(
        z=jnp.where(keep, st.z, taken.z),
        multipliers=jnp.where(out.converged, out.estimate, multipliers),
        penalty=penalty,
        measure=jnp.where(out.inner_done, out.measure, st.measure),
        stationarity=out.stationarity,
        since_update=since_update + 1,
        outer=outer,
        steps=steps,
        evaluations=st.evaluations + 1 + taken.trials,
        status=status,
        trackers=trackers,
        opt_state=taken.opt_state,
        hess_f0=st.hess_f0,
        damping=taken.damping,
    )
