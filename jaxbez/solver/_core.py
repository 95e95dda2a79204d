"""What every solving method shares: the lane's state, the evaluation, the KKT test.

A *method* ([`Method`][jaxbez.solver.Method]:
[`AugmentedLagrangian`][jaxbez.solver.AugmentedLagrangian], [`SQP`][jaxbez.solver.SQP]) is a frozen
dataclass of hyperparameters with a pure ``init``/``step`` pair for one instance (one scenario and
one start, no batch axes). Its state is a `State`: the `Lane` that the pool and the driver read
(point, multipliers, status, counts, trackers), and the method's own fields. Every step starts with
`evaluate` (the trackers follow the curves, the rows, their Jacobian, the
cost and its gradient at the current point) and tests `kkt`; `terminate` gives the status.

Variables are scaled (`jaxbez.solver.rows`): ``z (N,)`` with ``N = m (n-3) d``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import jax
import jax.export
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.scenarios import Scenario, is_valid
from jaxbez.solver import _slots, _tracked, rows
from jaxbez.solver._linearization import Linearization
from jaxbez.solver._solution import RUNNING, Status

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "DAMPING_MAX",
    "DAMPING_MIN",
    "DAMPING_START",
    "Evaluation",
    "Lane",
    "Method",
    "Start",
    "State",
    "evaluate",
    "init",
    "kkt",
    "next_damping",
    "terminate",
]

# Levenberg-Marquardt damping of a method's model, in units of the scaled cost's
# curvature (the cost is divided by its initial value, lengths are in km).
DAMPING_START, DAMPING_MIN, DAMPING_MAX = 1e-2, 1e-8, 1e12


class Lane(NamedTuple):
    """What every method's state holds, and all that the pool and the driver read.

    Attributes:
        z: ``(N,)`` scaled free variables.
        multipliers: ``(G,)`` the rows' multipliers, in the scaled cost's units.
        stationarity: ``()`` inf-norm of the Lagrangian's gradient at the last step.
        status: ``()`` [`Status`][jaxbez.solver.Status] code, or ``RUNNING``.
        outer: ``()`` multiplier updates (0 for a method without outer iterations).
        steps: ``()`` iterations.
        evaluations: ``()`` evaluations of the rows (line-search trials included).
        trackers: ``(S, K, 2)`` closest-point parameters per pair slot.
        pairs: ``(S, 2)`` the two vehicles of each pair slot (`jaxbez.solver._slots`:
            every pair in order, unless the instance's pairs are culled).
    """

    z: Array
    multipliers: Array
    stationarity: Array
    status: Array
    outer: Array
    steps: Array
    evaluations: Array
    trackers: Array
    pairs: Array


class State(NamedTuple):
    """One instance's state: the shared `Lane` and the method's own fields."""

    lane: Lane
    own: Any


class Start(NamedTuple):
    """The problem at an instance's start (``z = 0``), for a method's ``init``.

    Attributes:
        rows: ``(G,)`` the rows (non-finite ones replaced by 0).
        cost: ``()`` the scaled cost (1 for a finite, positive objective).
        hess_cost: ``(N, N)`` the cost's Hessian (exact for the quadratic energy).
    """

    rows: Array
    cost: Array
    hess_cost: Array


class Evaluation(NamedTuple):
    """The problem at the current point, as every step begins
    (`evaluate`).

    Attributes:
        scale: the instance's `Scaling`.
        trackers: ``(S, K, 2)`` the trackers moved with the curves to ``z``.
        pairs: ``(S, 2)`` the pair slots' vehicles, or ``None`` where every pair has
            a slot (in pair order).
        lin: the rows at ``z`` and their Jacobian (at these trackers).
        cost: ``()`` the scaled cost at ``z``; grad_cost: ``(N,)`` its gradient.
        cost_fn: the scaled cost at a point.
        scenario: the instance's scenario.
    """

    scale: rows.Scaling
    trackers: Array
    lin: Linearization
    cost: Array
    grad_cost: Array
    cost_fn: Callable[[Array], Array]
    scenario: Scenario
    pairs: Array | None


class Method:
    """A solving method: hyperparameters (a frozen dataclass) and a pure ``init``/``step``.

    A subclass sets `name` and implements ``init(lane, start, config) -> own``
    (its own state at the start, a NamedTuple) and ``step(state, here, config) ->
    State`` (one iteration from the `Evaluation` ``here`` at the current
    point; the caller keeps instances that have stopped). Methods are hashable, so
    that they key the compiled kernels.
    """

    name: ClassVar[str]

    def init(self, lane: Lane, start: Start, config: SolverConfig):
        raise NotImplementedError

    def step(self, state: State, here: Evaluation, config: SolverConfig) -> State:
        raise NotImplementedError


# The pool's kernels take and return States: their programs are stored on disk
# (jaxbez._cache.StoredProgram), which needs the types' serialisation.
jax.export.register_namedtuple_serialization(Lane, serialized_name="jaxbez.solver.Lane")
jax.export.register_namedtuple_serialization(State, serialized_name="jaxbez.solver.State")


def sanitize(x0: Array, scenario: Scenario) -> tuple[Array, Array]:
    """Invalid instances run on a harmless stand-in (``x0 = 0``) and are marked: a
    non-finite ``x0``, or a scenario that `jaxbez.scenarios.is_valid` refuses (one
    built without validation)."""
    input_ok = is_valid(scenario) & jnp.all(jnp.isfinite(x0))
    return jnp.where(input_ok, x0, 0.0), input_ok


def init(x0: Array, scenario: Scenario, config: SolverConfig) -> State:
    """The state of an instance that starts at ``x0 (m, n-3, d)`` (m), for
    ``config.method``.

    Non-finite scenario data or ``x0`` give
    [`Status.INVALID_INPUT`][jaxbez.solver.Status.INVALID_INPUT] (the instance is not attempted).
    """
    x0, input_ok = sanitize(x0, scenario)
    scale = rows.scaling(x0, scenario, config)
    z0 = jnp.zeros(x0.size)
    pairs0 = _slots.initial_pairs(x0, scenario, config)
    culled = pairs0 if _slots.culls(scenario, config) else None
    trackers0 = _tracked.initial_trackers(z0, scale, scenario, config, culled)
    g0 = _tracked.tracked_rows(z0, scale, scenario, trackers0, config, culled)
    g0 = jnp.where(jnp.isfinite(g0), g0, 0.0)

    def cost(z):
        return rows.cost(z, scale, scenario, config)

    start = Start(rows=g0, cost=cost(z0), hess_cost=jax.hessian(cost)(z0))
    lane = Lane(
        z=z0,
        multipliers=jnp.zeros_like(g0),
        stationarity=jnp.array(jnp.inf),
        status=jnp.where(input_ok, RUNNING, int(Status.INVALID_INPUT)),
        outer=jnp.array(0),
        steps=jnp.array(0),
        evaluations=jnp.array(0),
        trackers=trackers0,
        pairs=pairs0,
    )
    return State(lane, config.method.init(lane, start, config))


def evaluate(
    lane: Lane, x0: Array, scenario: Scenario, config: SolverConfig, search=True
) -> Evaluation:
    """The problem at ``lane.z``: what every step begins with.

    Between iterations the trackers follow the moving curves (with ``search``, a
    traced bool is fine, a grid search may put a newly found closest pair in a slot);
    within the iteration they are fixed, so a line search sees the same smooth rows
    as the Jacobian.

    Args:
        lane: the instance's `Lane`.
        x0: ``(m, n-3, d)`` the instance's start (m): the origin of ``z``.
        scenario: the instance's scenario (no batch axes).
        config: the solver options.
        search: run the trackers' grid search (else Newton refinement only).
    """
    x0, _ = sanitize(x0, scenario)
    scale = rows.scaling(x0, scenario, config)

    def cost(z):
        return rows.cost(z, scale, scenario, config)

    pairs = lane.pairs if _slots.culls(scenario, config) else None
    trackers = _tracked.update_trackers(
        lane.z, scale, scenario, lane.trackers, config, search, pairs
    )
    lin = _tracked.tracked_jacobian(lane.z, scale, scenario, trackers, config, pairs)
    f, grad_f = jax.value_and_grad(cost)(lane.z)
    return Evaluation(scale, trackers, lin, f, grad_f, cost, scenario, pairs)


def recull(state: State, x0: Array, scenario: Scenario, config: SolverConfig, search=True):
    """The state with its pair slots re-culled at ``lane.z`` where ``search`` (a traced
    bool is fine; `jaxbez.solver._slots.recull`); unchanged where every pair has a slot.

    Called before `evaluate` at the iterations with the trackers' grid search, which
    then finds the closest points of a pair that just took a slot.
    """
    if not _slots.culls(scenario, config):
        return state
    lane = state.lane
    x0, _ = sanitize(x0, scenario)
    free = rows.scaling(x0, scenario, config).free(lane.z)

    def culled():
        pairs, trackers, multipliers = _slots.recull(
            lane.pairs, lane.trackers, lane.multipliers, free, scenario, config
        )
        return lane._replace(pairs=pairs, trackers=trackers, multipliers=multipliers)

    return state._replace(lane=jax.lax.cond(search, culled, lambda: lane))


def kkt(here: Evaluation, multipliers: Array, config: SolverConfig) -> tuple[Array, Array]:
    """``(stationarity, converged)``: the KKT test at the current point.

    ``stationarity`` is the inf-norm of the Lagrangian's gradient ``grad f + J^T
    multipliers``; ``converged`` also asks ``max(g, 0)`` and the complementarity
    ``|min(-g, multipliers)|`` to be within ``feasibility_tol``.
    """
    g = here.lin.values
    stationarity = jnp.max(jnp.abs(here.grad_cost + here.lin.transpose_times(multipliers)))
    converged = (
        (jnp.max(jnp.maximum(g, 0.0)) <= config.feasibility_tol)
        & (jnp.max(jnp.abs(jnp.minimum(-g, multipliers))) <= config.feasibility_tol)
        & (stationarity <= config.stationarity_tol)
    )
    return stationarity, converged


def terminate(*, finite: Array, converged: Array, stalled: Array, spent: Array) -> Array:
    """The status code after a step (``RUNNING`` if the instance goes on), the first
    reason in this order: not finite, converged, stalled, budget ``spent``."""
    return jnp.select(
        [~finite, converged, stalled, spent],
        [
            int(Status.NON_FINITE),
            int(Status.CONVERGED),
            int(Status.STALLED),
            int(Status.MAX_ITERATIONS),
        ],
        RUNNING,
    )


def next_damping(damping: Array, *, accepted: Array, full_step: Array) -> Array:
    """The Levenberg-Marquardt damping after a step: a third after a full step, twice
    after a shortened one, ten times after a rejected one, within its bounds."""
    return jnp.clip(
        jnp.where(full_step, damping / 3.0, damping * jnp.where(accepted, 2.0, 10.0)),
        DAMPING_MIN,
        DAMPING_MAX,
    )
