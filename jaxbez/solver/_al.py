"""The augmented-Lagrangian method (the default):
[`AugmentedLagrangian`][jaxbez.solver.AugmentedLagrangian].

A safeguarded Powell-Hestenes-Rockafellar augmented Lagrangian for ``g(z) <= 0``
(ALGENCAN's multiplier and penalty rules, KKT-based stopping; Andreani, Birgin,
Martinez and Schuverdt, SIAM J. Optim. 18, 2007), written for one instance:

* ``init``: the initial penalty (the cost against the infeasibility), the cost's
  Hessian;
* ``step``: the KKT test and the outer (multiplier and penalty) update at the
  current point, then one inner step (`jaxbez.solver._gauss_newton`) on the
  merit function with the updated multipliers.

The inner and outer iterations are one flat loop: every step takes one inner step,
and an instance whose inner problem is solved (or has had ``inner_steps`` steps)
updates its multipliers and penalty in the same step.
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
    DAMPING_START,
    Evaluation,
    Lane,
    Method,
    Start,
    State,
    kkt,
    terminate,
)
from jaxbez.solver._gauss_newton import GaussNewton, gauss_newton_step
from jaxbez.solver._options import Bounds, check, option
from jaxbez.solver._solution import RUNNING

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["AugmentedLagrangian", "AugmentedLagrangianState"]


class AugmentedLagrangianState(NamedTuple):
    """The augmented Lagrangian's own fields of an instance's state.

    Attributes:
        penalty: ``()`` the penalty parameter.
        measure: ``()`` infeasibility/complementarity measure at the last update.
        since_update: ``()`` inner iterations since the last multiplier update.
        hess_cost: ``(N, N)`` the cost's Hessian at the start (exact for the energy).
        damping: ``()`` Levenberg-Marquardt damping of the Gauss-Newton model.
    """

    penalty: Array
    measure: Array
    since_update: Array
    hess_cost: Array
    damping: Array


jax.export.register_namedtuple_serialization(
    AugmentedLagrangianState, serialized_name="jaxbez.solver.AugmentedLagrangianState"
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class AugmentedLagrangian(Method):
    """The default method: a safeguarded augmented Lagrangian (keyword-only).

    Every iteration takes one inner step (``inner``, a [`GaussNewton`][jaxbez.solver.GaussNewton])
    on the augmented Lagrangian; an instance whose inner problem is solved updates its multipliers
    and penalty in the same iteration (``docs/solver.md``, "Algorithm").

    Examples:
        >>> import jaxbez
        >>> method = jaxbez.solver.AugmentedLagrangian(inner_steps=20)
        >>> config = jaxbez.SolverConfig(method=method)
        >>> config.method.inner
        GaussNewton(max_backtracking=10)
    """

    name: ClassVar[str] = "augmented-lagrangian"

    inner: GaussNewton = GaussNewton()
    max_outer: int = option(
        40, bounds=Bounds(1, 10**4), why="multiplier updates", doc="Multiplier updates at most."
    )
    inner_steps: int = option(
        30,
        bounds=Bounds(1, 10**5),
        why="inner iterations per multiplier update",
        doc="Inner iterations at most between two multiplier updates.",
    )
    penalty_growth: float = option(
        10.0,
        bounds=Bounds(1.0, 1e6, "(]"),
        why="a factor > 1 on the penalty",
        doc="Factor on the penalty when the infeasibility measure does not fall by "
        "`decrease_ratio`.",
    )
    decrease_ratio: float = option(
        0.5,
        bounds=Bounds(0.0, 0.999999, "(]"),
        why="a required fall of the infeasibility, < 1",
        doc="Required fall of the infeasibility/complementarity measure between updates.",
    )
    penalty_max: float = option(
        1e8, bounds=Bounds(0.0, 1e300, "(]"), why="a cap", doc="Cap on the penalty."
    )
    multiplier_max: float = option(
        1e8,
        bounds=Bounds(0.0, 1e300, "(]"),
        why="a cap",
        doc="Multipliers are clipped to `[0, multiplier_max]`.",
    )

    def __post_init__(self):
        if not isinstance(self.inner, GaussNewton):
            raise ValueError(f"inner must be a GaussNewton; got {self.inner!r}.")
        check(self)

    def init(self, lane: Lane, start: Start, config: SolverConfig) -> AugmentedLagrangianState:
        # ALGENCAN's initial penalty: balance the cost against the infeasibility.
        penalty = jnp.clip(
            10.0
            * jnp.maximum(1.0, jnp.abs(start.cost))
            / jnp.maximum(1.0, 0.5 * jnp.sum(jnp.maximum(start.rows, 0.0) ** 2)),
            1e-8,
            self.penalty_max,
        )
        return AugmentedLagrangianState(
            penalty=penalty,
            measure=jnp.array(jnp.inf),
            since_update=jnp.array(0),
            hess_cost=start.hess_cost,
            damping=jnp.array(DAMPING_START),
        )

    def step(self, state: State, here: Evaluation, config: SolverConfig) -> State:
        """One iteration: the outer update where due, then one inner step."""
        lane, own = state
        g = here.lin.values
        hess_f = (
            own.hess_cost if config.objective == "energy" else jax.hessian(here.cost_fn)(lane.z)
        )
        out = _outer(self, lane, own, here, config)
        multipliers, penalty = out.multipliers, out.penalty
        outer = lane.outer + out.inner_done
        since_update = jnp.where(out.inner_done, 0, own.since_update)

        # The merit f + penalty/2 sum(max(0, g + multipliers/penalty)^2) - ...; its
        # Gauss-Newton model: the cost's Hessian plus penalty J_A^T J_A over the rows
        # that are active in it.
        shifted = jnp.maximum(0.0, g + multipliers / penalty)
        value = (
            here.cost
            + 0.5 * penalty * jnp.sum(shifted**2)
            - 0.5 * jnp.sum(multipliers**2) / penalty
        )
        taken = gauss_newton_step(
            lane.z,
            value=value,
            grad=here.grad_cost + here.lin.transpose_times(penalty * shifted),
            hess=hess_f + penalty * here.lin.gram((shifted > 0).astype(g.dtype)),
            damping=own.damping,
            line_value_fn=_merit_along(lane.z, here, config, hess_f, multipliers, penalty),
            objective=config.objective,
            max_backtracking=self.inner.max_backtracking,
        )

        finite = jnp.all(jnp.isfinite(taken.z)) & jnp.isfinite(value) & jnp.all(jnp.isfinite(g))
        steps = lane.steps + 1
        status = terminate(
            finite=finite,
            converged=out.converged,
            stalled=out.stalled,
            spent=(outer >= self.max_outer) | (steps >= config.max_steps),
        )
        # A converged, stalled or broken instance keeps the point it was judged at.
        keep = status != RUNNING
        new_lane = Lane(
            z=jnp.where(keep, lane.z, taken.z),
            multipliers=jnp.where(out.converged, out.estimate, multipliers),
            stationarity=out.stationarity,
            status=status,
            outer=outer,
            steps=steps,
            evaluations=lane.evaluations + 1 + taken.trials,
            trackers=here.trackers,
            pairs=lane.pairs,
        )
        new_own = AugmentedLagrangianState(
            penalty=penalty,
            measure=jnp.where(out.inner_done, out.measure, own.measure),
            since_update=since_update + 1,
            hess_cost=own.hess_cost,
            damping=taken.damping,
        )
        return State(new_lane, new_own)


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


def _outer(
    method: AugmentedLagrangian,
    lane: Lane,
    own: AugmentedLagrangianState,
    here: Evaluation,
    config: SolverConfig,
) -> _Outer:
    g, lin = here.lin.values, here.lin
    estimate = jnp.clip(lane.multipliers + own.penalty * g, 0.0, method.multiplier_max)
    stationarity, converged = kkt(here, estimate, config)
    grad_l = here.grad_cost + lin.transpose_times(
        own.penalty * jnp.maximum(0.0, g + lane.multipliers / own.penalty)
    )
    inner_done = (jnp.max(jnp.abs(grad_l)) <= config.stationarity_tol) | (
        own.since_update >= method.inner_steps
    )
    measure = jnp.max(jnp.abs(jnp.maximum(g, -lane.multipliers / own.penalty)))
    # Raise the penalty when the measure did not fall enough, unless the point is
    # already feasible and complementary to tolerance (then the remaining work is
    # stationarity, which a larger penalty only makes harder).
    grow = (measure > method.decrease_ratio * own.measure) & (measure > config.feasibility_tol)
    stalled = inner_done & (own.penalty >= method.penalty_max) & (measure >= own.measure)
    penalty = jnp.where(
        inner_done & grow,
        jnp.minimum(method.penalty_growth * own.penalty, method.penalty_max),
        own.penalty,
    )
    return _Outer(
        estimate=estimate,
        stationarity=stationarity,
        converged=converged,
        inner_done=inner_done,
        stalled=stalled,
        multipliers=jnp.where(inner_done, estimate, lane.multipliers),
        penalty=penalty,
        measure=measure,
    )


def _merit_along(
    z: Array,
    here: Evaluation,
    config: SolverConfig,
    hess_f: Array,
    multipliers: Array,
    penalty: Array,
):
    """``direction -> (rates (T,) -> merit (T,))``: the augmented Lagrangian on a line.

    The merit at ``z + rate * direction`` for all rates at once: the rows in closed
    form (`jaxbez.solver._tracked.tracked_rows_along`), the energy exactly (it
    is quadratic: its value, slope and curvature), the arc length evaluated at each
    rate.
    """

    def line_value_fn(direction):
        slope_f = here.grad_cost @ direction
        curvature_f = direction @ hess_f @ direction

        def along(rates):
            trial_rows = _tracked.tracked_rows_along(
                z, here.scale, here.scenario, here.trackers, direction, rates, config, here.pairs
            )
            if config.objective == "energy":
                costs = here.cost + rates * (slope_f + 0.5 * rates * curvature_f)
            else:
                costs = jax.vmap(lambda r: here.cost_fn(z + r * direction))(rates)
            shifted_t = jnp.maximum(0.0, trial_rows + multipliers / penalty)
            return (
                costs
                + 0.5 * penalty * jnp.sum(shifted_t**2, -1)
                - 0.5 * jnp.sum(multipliers**2) / penalty
            )

        return along

    return line_value_fn
