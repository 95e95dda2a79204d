"""The SQP method: [`SQP`][jaxbez.solver.SQP], Fletcher's Sl1QP with interior-point QPs.

Each iteration solves one small quadratic program per instance, the *elastic* (l1)
QP of the problem at the current point ``z``, on candidate rows ``C``:

    min_d  grad_f . d + 1/2 d^T B d + weight * sum_{r in C} max(0, g_r + J_r d),

with ``B`` the Lagrangian's exact Hessian at the last multipliers, convexified on the
active rows (`jaxbez.solver._sqp_rows.model_hessian`), ``weight`` the l1
penalty and ``C`` each vehicle's ``candidate_rows`` kinematic rows that matter most
and every separation row (`jaxbez.solver._sqp_rows.candidate_rows`). The QP is
always feasible (the elastic terms); its solution is the step ``d`` and the new
multipliers. It is solved by a fixed number of Mehrotra predictor-corrector
interior-point iterations (`jaxbez.solver._qp.elastic_qp`), each one ``N x N``
Cholesky of ``B + J^T D J``: robust to the duplicate and nearly dependent rows of this
problem, with ``J^T D J`` formed in the Jacobian's blocks. The last QP's multipliers
warm-start the next.

The step is globalised by the l1 merit ``f + weight * sum_r max(0, g_r)`` over all
rows (Fletcher, *Practical Methods of Optimization*, 2nd ed., 1987, ch. 12.4 and
14.4; Han 1977): Armijo backtracking on the predicted decrease of the l1 model, all
trial steps at once in closed form. Where the full step is rejected a second-order
correction is tried first (the Maratos effect of the curved speed-minimum and
separation rows; `jaxbez.solver._qp.corrected_direction`). A rejected step
raises the damping (a trust region in Levenberg-Marquardt form); the weight grows
tenfold while the linearised rows cannot be met (elastic terms active). There are no
outer iterations.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import jax
import jax.export
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.solver import _tracked
from jaxbez.solver._core import (
    DAMPING_MAX,
    DAMPING_START,
    Evaluation,
    Lane,
    Method,
    Start,
    State,
    kkt,
    next_damping,
    terminate,
)
from jaxbez.solver._linearization import Linearization
from jaxbez.solver._options import Bounds, check, option
from jaxbez.solver._qp import Iterate, QPSolution, corrected_direction, elastic_qp
from jaxbez.solver._solution import RUNNING
from jaxbez.solver._sqp_rows import candidate_bands, candidate_rows, model_hessian

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["SQP", "SQPState"]

# The l1 weight at the start, in units of the scaled cost; where the QP is not
# elastic it falls towards WEIGHT_MARGIN times the largest multiplier, by at most a
# factor WEIGHT_FALL per step, never below WEIGHT_MIN.
WEIGHT_START = 1.0
WEIGHT_MARGIN, WEIGHT_FALL, WEIGHT_MIN = 2.0, 0.1, 1e-3


class SQPState(NamedTuple):
    """The SQP method's own fields of an instance's state.

    Attributes:
        weight: ``()`` the l1 penalty weight.
        hess_cost: ``(N, N)`` the cost's Hessian (exact: the energy is quadratic).
        damping: ``()`` the Levenberg-Marquardt damping of the QP's model.
        last: the last QP's `Iterate` on all rows (the warm
            start).
    """

    weight: Array
    hess_cost: Array
    damping: Array
    last: Iterate


jax.export.register_namedtuple_serialization(SQPState, serialized_name="jaxbez.solver.SQPState")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SQP(Method):
    """An SQP method with exact Hessians and an interior-point QP per step (keyword-only).

    Fewer iterations than the augmented Lagrangian, each dearer; energy objective only
    (``docs/solver.md``, "How to choose a method").

    Examples:
        >>> import jaxbez
        >>> config = jaxbez.SolverConfig(method=jaxbez.solver.SQP())
        >>> config.method.qp_iterations
        12
    """

    name: ClassVar[str] = "sqp"

    qp_iterations: int = option(
        12,
        bounds=Bounds(1, 1000),
        why="interior-point iterations per step",
        doc="Interior-point iterations of each step's QP (fewer leave it too inexact).",
    )
    candidate_rows: int = option(
        32,
        bounds=Bounds(1, 10**6),
        why="kinematic rows per vehicle",
        doc="Kinematic rows per vehicle in the QP: those that matter most, re-chosen from "
        "all rows at every iteration (every separation row is in); at least the rows per "
        "vehicle: all of them.",
    )
    max_backtracking: int = option(
        10,
        bounds=Bounds(0, 60),
        why="the last trial step would be 2**-60",
        doc="Halvings of the step after the full one in the l1-merit line search.",
    )
    max_weight: float = option(
        1e8,
        bounds=Bounds(0.0, 1e300, "(]"),
        why="a cap",
        doc="Cap on the l1 weight; a QP still elastic there ends the run `STALLED`.",
    )

    def __post_init__(self):
        check(self)

    def init(self, lane: Lane, start: Start, config: SolverConfig) -> SQPState:
        zeros = jnp.zeros_like(lane.multipliers)
        cold = Iterate(jnp.zeros_like(lane.z), zeros, zeros, zeros, zeros)
        return SQPState(
            weight=jnp.asarray(WEIGHT_START, start.cost.dtype),
            hess_cost=start.hess_cost,
            damping=jnp.array(DAMPING_START),
            last=cold,
        )

    def step(self, state: State, here: Evaluation, config: SolverConfig) -> State:
        """One SQP iteration: the KKT test with the last QP's multipliers, then one
        elastic QP and its line search. A step that no damping makes acceptable, or a
        QP still elastic at the largest weight (a local minimum of the violation), ends
        the run [`STALLED`][jaxbez.solver.Status.STALLED]."""
        lane, own = state
        g, lin, weight, multipliers, last = (
            here.lin.values,
            here.lin,
            own.weight,
            lane.multipliers,
            own.last,
        )
        stationarity, converged = kkt(here, multipliers, config)
        chosen, sub = candidate_rows(
            lin, candidate_bands(lin, last.direction, last.multipliers), self.candidate_rows
        )
        model = model_hessian(lane, own, here, config)
        qp = elastic_qp(
            model,
            here.grad_cost,
            sub,
            weight,
            iterations=self.qp_iterations,
            warm=_rows_of(last, chosen),
        )
        found = _line_search(self, lane, own, here, config, model, qp, chosen, sub)
        accepted, rate = found.accepted, found.rate
        z = lane.z + rate * found.qp.direction
        new_multipliers = jnp.zeros_like(multipliers).at[chosen].set(found.qp.multipliers)
        elastic = jnp.max(found.qp.violation) > config.feasibility_tol
        new_weight = jnp.where(accepted, self._next_weight(weight, elastic, found.qp), weight)

        finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(g)) & jnp.isfinite(here.cost)
        steps = lane.steps + 1
        # No acceptable step at the largest damping, or the linearised rows cannot be met
        # at the largest weight (a local minimum of the violation: no use going on).
        stalled = ~accepted & (own.damping >= DAMPING_MAX)
        stalled |= elastic & (weight >= self.max_weight)
        status = terminate(
            finite=finite, converged=converged, stalled=stalled, spent=steps >= config.max_steps
        )
        keep = status != RUNNING
        new_lane = lane._replace(
            z=jnp.where(keep, lane.z, z),
            multipliers=jnp.where(
                keep | ~accepted, multipliers, multipliers + rate * (new_multipliers - multipliers)
            ),
            stationarity=stationarity,
            status=status,
            steps=steps,
            evaluations=lane.evaluations + 3 + self.max_backtracking,
            trackers=here.trackers,
        )
        new_own = SQPState(
            weight=new_weight,
            hess_cost=own.hess_cost,
            damping=next_damping(own.damping, accepted=accepted, full_step=found.full_step),
            last=jax.tree.map(
                lambda a, b: jnp.where(accepted, a, b),
                _on_all_rows(found.qp.iterate, chosen, g.shape[0]),
                last,
            ),
        )
        return State(new_lane, new_own)

    def _next_weight(self, weight: Array, elastic: Array, qp: QPSolution) -> Array:
        """The l1 weight after an accepted step: tenfold while the linearised rows cannot
        be met; otherwise it falls (by a tenth at most per step) towards twice the
        largest multiplier, what the l1 penalty needs to be exact: a weight far above the
        multipliers makes the merit reject the steps along curved rows that it should
        take."""
        lowered = jnp.maximum(WEIGHT_FALL * weight, WEIGHT_MARGIN * jnp.max(qp.multipliers))
        return jnp.where(
            elastic,
            jnp.minimum(10.0 * weight, self.max_weight),
            jnp.minimum(weight, jnp.maximum(lowered, WEIGHT_MIN)),
        )


def _rows_of(x: Iterate, chosen: Array) -> Iterate:
    """The interior point on the ``chosen`` rows (the direction as it is)."""
    return Iterate(x.direction, *(v[chosen] for v in x[1:]))


def _on_all_rows(x: Iterate, chosen: Array, num_rows: int) -> Iterate:
    """An interior point on the ``chosen`` rows put on all ``num_rows`` (zeros elsewhere)."""
    return Iterate(x.direction, *(jnp.zeros(num_rows, v.dtype).at[chosen].set(v) for v in x[1:]))


class _Accepted(NamedTuple):
    """The line search's verdict on a QP step."""

    qp: QPSolution  # the QP whose direction is taken (the corrected one where it won)
    rate: Array  # () the step along qp.direction (0: rejected)
    accepted: Array
    full_step: Array  # the full step, or the corrected one, was taken


def _line_search(
    method: SQP,
    lane: Lane,
    own: SQPState,
    here: Evaluation,
    config: SolverConfig,
    model: Array,
    qp: QPSolution,
    chosen: Array,
    sub: Linearization,
) -> _Accepted:
    """Armijo on the l1 merit over all rows, all trial rates at once; where the full
    step is rejected, the second-order correction first (Fletcher 1987, 14.4: the QP
    with the rows' values at ``z + d`` bends the step along curved active rows, the
    Maratos effect)."""
    lin, f, grad_f, weight = here.lin, here.cost, here.grad_cost, own.weight
    g, hess_f, direction = lin.values, own.hess_cost, qp.direction
    z, scale, scenario, trackers = lane.z, here.scale, here.scenario, here.trackers

    def merit(values, costs):
        return costs + weight * jnp.sum(jnp.maximum(values, 0.0), -1)

    rates = 0.5 ** jnp.arange(method.max_backtracking + 1, dtype=g.dtype)
    slope_f, curvature_f = grad_f @ direction, direction @ hess_f @ direction
    trial_rows = _tracked.tracked_rows_along(
        z, scale, scenario, trackers, direction, rates, config, here.pairs
    )
    trial = merit(trial_rows, f + rates * (slope_f + 0.5 * rates * curvature_f))
    here_merit = merit(g, f)
    predicted = here_merit - merit(
        g + lin.times(direction), f + slope_f + 0.5 * direction @ model @ direction
    )
    ok = (here_merit - trial >= 1e-4 * rates * predicted) & (predicted > 0) & jnp.isfinite(trial)

    corrected = corrected_direction(
        model, grad_f, sub, weight, qp, trial_rows[0][chosen] - sub.times(direction)
    )
    soc = corrected.direction
    soc_rows = _tracked.tracked_rows(z + soc, scale, scenario, trackers, config, here.pairs)
    soc_merit = merit(soc_rows, f + grad_f @ soc + 0.5 * soc @ hess_f @ soc)
    soc_ok = ~ok[0] & (here_merit - soc_merit >= 1e-4 * predicted) & (predicted > 0)
    soc_ok &= jnp.isfinite(soc_merit)

    accepted = jnp.any(ok) | soc_ok
    rate = jnp.where(soc_ok, 1.0, jnp.where(accepted, rates[jnp.argmax(ok)], 0.0))
    taken = jax.tree.map(lambda a, b: jnp.where(soc_ok, a, b), corrected, qp)
    return _Accepted(taken, rate, accepted, ok[0] | soc_ok)
