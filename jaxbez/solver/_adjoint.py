"""Derivatives of the optimum with respect to the scenario, from outside the solve.

[`jaxbez.solve`][] is a host-driven loop and is not differentiated. Its
`Solution` carries what the derivatives need: the
returned point ``x*``, the multipliers ``lambda*`` (in the cost's units) and the
trackers. The functions here take ``(scenarios, solution)`` and return values that
``jax.grad``, ``jacfwd``, ``jacrev``, ``vmap`` and ``jit`` differentiate with
respect to every field of the scenarios (the solution is a constant):

* [`optimal_cost`][jaxbez.solver.optimal_cost]: the envelope theorem, ``d f*/d theta = d_theta L(x*,
  lambda*, theta)`` (`jaxbez.solver.lagrangian`), a ``custom_jvp``;
* [`optimal_free`][jaxbez.solver.optimal_free] (and [`optimal_ctrl`][jaxbez.solver.optimal_ctrl]):
  the implicit function theorem on the KKT conditions of the active set, a ``custom_jvp`` whose
  tangent is a dense linear map per scenario (``N = m (n-3) d`` unknowns, 18 for the paper preset);
  reverse mode by JAX's transposition of that linear map;
* [`sensitivity`][jaxbez.solver.sensitivity]: ``d cost*/d field`` per scenario, a
  ``Scenario``-shaped pytree;
* [`derivative_status`][jaxbez.solver.derivative_status]: per scenario, whether the derivatives
  exist and can be trusted ([`Derivative`][jaxbez.solver.Derivative]). Where they cannot, they are
  NaN for that scenario only; the values themselves are always those of the solution.
"""

from __future__ import annotations

import enum
import functools
import threading

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import problem
from jaxbez._chunks import padded_rows, unpadded_rows
from jaxbez._types import Array
from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import _lagrangian as lag
from jaxbez.solver._config import SolverConfig
from jaxbez.solver._kinematic import kinematic_sizes
from jaxbez.solver._solution import Solution, Status, check_solution_of

__all__ = [
    "Derivative",
    "derivative_status",
    "optimal_cost",
    "optimal_ctrl",
    "optimal_free",
    "sensitivity",
]


class Derivative(enum.IntEnum):
    """Whether the derivatives of a scenario's optimum exist and can be trusted."""

    OK = 0
    """A certified, converged KKT point with a regular, strictly complementary active set."""

    NOT_A_SUCCESS = 1
    """The certified check failed, or the scenario was not attempted."""

    NOT_CONVERGED = 2
    """The optimiser stopped without meeting its KKT test."""

    WEAKLY_ACTIVE = 3
    """A row at its bound with a zero multiplier: x* has a kink here."""

    SINGULAR = 4
    """Dependent active rows, an indefinite reduced Hessian, or a tracked closest point that is not
    isolated: the KKT system has no unique solution."""


# The derivative kernels' batched eigendecompositions and SVDs run one call at a time
# in a process: XLA's CPU runtime deadlocked (every thread asleep, no error) with two
# `derivative_status` calls at once on a sweep's chunk threads.
_ONE_AT_A_TIME = threading.RLock()

# Defaults of the active set (docs/differentiation.md): a row is active where its
# multiplier's share of the largest one (both times the row's gradient norm) is
# above MULTIPLIER_TOL, and at its bound where g + margin > -ACTIVITY_TOL.
MULTIPLIER_TOL = 1e-6
ACTIVITY_TOL = 1e-7


def _checked(scenarios: Scenario, solution: Solution, config: SolverConfig | None):
    """The config, and the solution's arrays the derivatives use (constants)."""
    cfg = SolverConfig() if config is None else config
    if not isinstance(cfg, SolverConfig):
        raise TypeError(f"config must be a SolverConfig; got {type(cfg).__name__}.")
    if not isinstance(solution, Solution):
        raise TypeError(f"solution must be a Solution; got {type(solution).__name__}.")
    check_batch(scenarios)
    total, m, n = scenarios.batch_shape[0], scenarios.num_vehicles, scenarios.degree
    pairs, trackers = m * (m - 1) // 2, cfg.separation_trackers
    kinematic = kinematic_sizes(n, cfg, scenarios.limits, scenarios.num_zones)
    rows = m * sum(kinematic) + pairs * trackers
    expected = {
        "free": (total, m, n - 3, scenarios.start.shape[-1]),
        "multipliers": (total, rows),
        "trackers": (total, pairs, trackers, 2),
    }
    for name, shape in expected.items():
        if tuple(getattr(solution, name).shape) != shape:
            raise ValueError(
                f"solution.{name} has shape {tuple(getattr(solution, name).shape)}, but these "
                f"scenarios and config give {shape}: pass the config of the solve."
            )
    if not _traced((scenarios, solution)):
        _check_same_problem(scenarios, solution, cfg)
    constants = (solution.free, solution.multipliers, solution.trackers)
    return cfg, tuple(jax.lax.stop_gradient(jnp.asarray(x)) for x in constants)


def _check_same_problem(scenarios: Scenario, solution: Solution, config: SolverConfig):
    """A solution of other scenarios (same shapes) or of another objective is an error."""
    check_solution_of(scenarios, solution)
    cost = np.asarray(solution.cost)
    kind = np.asarray(getattr(solution, config.objective))
    attempted = np.isfinite(cost)
    # Energy (m^2/s) and length (m) differ by orders of magnitude: a loose test tells
    # them apart and lets a caller's own (polished, exact) cost through.
    if not np.allclose(cost[attempted], kind[attempted], rtol=1e-3, atol=0.0):
        raise ValueError(
            f"the solution's cost is not its {config.objective}: it comes from a solve with "
            "another objective; pass that solve's config."
        )


def _traced(tree) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(tree))


def _refined(scenarios, free, trackers, config):
    refine = functools.partial(lag.refined_trackers, config=config)
    return jax.vmap(refine)(free, jax.lax.stop_gradient(scenarios), trackers)


def _active_sets(scenarios, free, multipliers, trackers, config, max_active):
    total_rows = multipliers.shape[-1]
    size = min(total_rows, max_active or 2 * int(np.prod(free.shape[1:])))
    find = functools.partial(
        lag.active_set,
        config=config,
        max_active=size,
        multiplier_tol=MULTIPLIER_TOL,
        activity_tol=ACTIVITY_TOL,
    )
    return jax.vmap(find)(free, jax.lax.stop_gradient(scenarios), multipliers, trackers)


def _codes(success: Array, status: Array, active) -> Array:
    """``(B,)`` [`Derivative`][jaxbez.solver.Derivative] codes (the first that applies, in enum
    order)."""
    code = jnp.full(success.shape, int(Derivative.OK), jnp.int32)
    if active is not None:
        code = jnp.where(active.weak, int(Derivative.WEAKLY_ACTIVE), code)
        code = jnp.where(active.singular, int(Derivative.SINGULAR), code)
    code = jnp.where(status != int(Status.CONVERGED), int(Derivative.NOT_CONVERGED), code)
    return jnp.where(~success, int(Derivative.NOT_A_SUCCESS), code)


def _nan_unless(ok: Array) -> Array:
    return jax.lax.stop_gradient(jnp.where(ok, 1.0, jnp.nan))


def derivative_status(
    scenarios: Scenario,
    solution: Solution,
    *,
    config: SolverConfig | None = None,
    max_active: int | None = None,
) -> Array:
    """``(B,)`` [`Derivative`][jaxbez.solver.Derivative] codes: may the optimum of each scenario be
    differentiated?

    [`optimal_free`][jaxbez.solver.optimal_free] is NaN-differentiated where the code is not ``OK``;
    [`optimal_cost`][jaxbez.solver.optimal_cost] where it is ``NOT_A_SUCCESS`` or ``NOT_CONVERGED``
    (the envelope theorem holds without strict complementarity).

    Args:
        scenarios: batch ``(B,)``, the scenarios that were solved.
        solution: what [`jaxbez.solve`][] returned for them.
        config: the config of that solve (the rows depend on it).
        max_active: candidate active rows per scenario (default ``2 N``).
    """
    cfg, constants = _checked(scenarios, solution, config)
    total = scenarios.batch_shape[0]
    batch = padded_rows((scenarios, *constants, solution.success, solution.status), total)
    with _ONE_AT_A_TIME:
        return unpadded_rows(_status(cfg, max_active, *batch), total)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _status(config, max_active, scenarios, free, multipliers, trackers, success, status):
    trackers = _refined(scenarios, free, trackers, config)
    active = _active_sets(scenarios, free, multipliers, trackers, config, max_active)
    return _codes(success, status, active)


# ------------------------------------------------------------------ the cost


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _cost(config, scenarios, free, multipliers, trackers, cost, scale):
    del scenarios, free, multipliers, trackers, scale
    return cost


@_cost.defjvp
def _cost_jvp(config, primals, tangents):
    scenarios, free, multipliers, trackers, cost, scale = primals
    one = functools.partial(lag.lagrangian, config=config)

    def value(s):
        return jax.vmap(one)(free, s, multipliers, trackers)

    _, change = jax.jvp(value, (scenarios,), (tangents[0],))
    return cost, change * scale


def optimal_cost(
    scenarios: Scenario, solution: Solution, *, config: SolverConfig | None = None
) -> Array:
    """``(B,)`` the optimal cost, differentiable with respect to the scenarios.

    Its value is ``solution.cost``. Its derivative with respect to any field of
    ``scenarios`` is the envelope theorem's, ``d_theta L(x*, lambda*, theta)``, at
    the returned point with the solution's multipliers and (refined) trackers, for
    the energy or the length objective (``config.objective``). NaN for a scenario
    that is not a certified, ``CONVERGED`` success
    ([`derivative_status`][jaxbez.solver.derivative_status]).

    Args:
        scenarios: batch ``(B,)``: the scenarios that were solved (traced is fine).
        solution: what [`jaxbez.solve`][] returned for them (a constant).
        config: the config of that solve.

    Returns:
        ``(B,)`` costs (m^2/s for the energy, m for the length).

    Examples:
        >>> import jax, jaxbez
        >>> scen = jaxbez.scenarios.generate(0, 2, "paper")
        >>> sol = jaxbez.solve(scen)
        >>> grads = jax.grad(lambda s: jaxbez.optimal_cost(s, sol).sum())(scen)
        >>> grads.min_separation.shape  # d cost* / d E_min of each scenario
        (2,)
    """
    cfg, constants = _checked(scenarios, solution, config)
    cost = jax.lax.stop_gradient(jnp.asarray(solution.cost))
    total = scenarios.batch_shape[0]
    batch = padded_rows((scenarios, *constants, cost, solution.success, solution.status), total)
    return unpadded_rows(_optimal_cost(cfg, *batch), total)


@functools.partial(jax.jit, static_argnums=0)
def _optimal_cost(config, scenarios, free, multipliers, trackers, cost, success, status):
    trackers = _refined(scenarios, free, trackers, config)
    scale = _nan_unless(_codes(success, status, None) == int(Derivative.OK))
    return _cost(config, scenarios, free, multipliers, trackers, cost, scale)


def sensitivity(
    scenarios: Scenario, solution: Solution, *, config: SolverConfig | None = None
) -> Scenario:
    """``d cost*/d field`` of every scenario, as a ``Scenario``-shaped pytree.

    Each leaf has the field's shape ``(B, ...)``: ``sensitivity(...).max_accel[b]``
    is ``d cost*_b / d max_accel_b`` (m^2/s per m/s^2 for the energy). The
    pytree is not validated (derivatives need not be valid scenario data); read
    its fields, or [`as_numpy`][jaxbez.scenarios.Scenario.as_numpy] it. NaN for the
    scenarios [`optimal_cost`][jaxbez.solver.optimal_cost] marks. The derivative kernels are
    compiled for batch sizes padded to a power of two (at least 8): a new batch size in the same
    range reuses the compilation.
    """
    if _traced(scenarios):  # inside the caller's transformation: differentiate in it
        return jax.grad(lambda s: jnp.sum(optimal_cost(s, solution, config=config)))(scenarios)
    cfg, constants = _checked(scenarios, solution, config)
    cost = jax.lax.stop_gradient(jnp.asarray(solution.cost))
    total = scenarios.batch_shape[0]
    batch = padded_rows((scenarios, *constants, cost, solution.success, solution.status), total)
    with _ONE_AT_A_TIME:
        grads = _sensitivity(cfg, *batch)  # one compiled gradient per padded size
        return jax.tree.map(lambda x: unpadded_rows(x, total), grads)


@functools.partial(jax.jit, static_argnums=0)
def _sensitivity(config, scenarios, *solution_arrays):
    def total_cost(s):
        return jnp.sum(_optimal_cost(config, s, *solution_arrays))

    return jax.grad(total_cost)(scenarios)


# ------------------------------------------------------------------ the point


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _free(config, scenarios, free, multipliers, trackers, active, scale):
    del config, scenarios, multipliers, trackers, active, scale
    return free


@_free.defjvp
def _free_jvp(config, primals, tangents):
    scenarios, free, multipliers, trackers, active, scale = primals
    shape = free.shape

    def gradient(s):  # (B, N): grad_x L, the trackers following the curves
        def one(x, sc, lam, trk):
            def lagr(v):
                return lag.lagrangian(v.reshape(x.shape), sc, lam, trk, config, follow=True)

            return jax.grad(lagr)(x.reshape(-1))

        return jax.vmap(one)(free, s, multipliers, trackers)

    def active_rows(s):  # (B, A): the candidate rows, zero where not active
        values = jax.vmap(functools.partial(lag.solution_rows, config=config))(free, s, trackers)
        return jnp.where(active.strong, jnp.take_along_axis(values, active.rows, axis=1), 0.0)

    _, d_gradient = jax.jvp(gradient, (scenarios,), (tangents[0],))
    _, d_rows = jax.jvp(active_rows, (scenarios,), (tangents[0],))
    change = jnp.einsum("bij,bj->bi", active.from_gradient, d_gradient)
    change += jnp.einsum("bij,bj->bi", active.from_rows, d_rows)
    return free, change.reshape(shape) * scale.reshape(-1, *([1] * (len(shape) - 1)))


def optimal_free(
    scenarios: Scenario,
    solution: Solution,
    *,
    config: SolverConfig | None = None,
    max_active: int | None = None,
) -> Array:
    """``(B, m, n-3, d)`` the optimal free points, differentiable with respect to the scenarios.

    Its value is ``solution.free``. Its derivative ``d x*/d theta`` solves the
    KKT conditions of the active set perturbed by ``d theta``
    (`jaxbez.solver.lagrangian.active_set`): forward mode (``jax.jvp``,
    ``jacfwd``) and reverse mode (``jax.vjp``, ``grad``, ``jacrev``) alike. NaN for
    a scenario whose [`derivative_status`][jaxbez.solver.derivative_status] is not ``OK``.

    Args:
        scenarios: batch ``(B,)``: the scenarios that were solved (traced is fine).
        solution: what [`jaxbez.solve`][] returned for them (a constant).
        config: the config of that solve.
        max_active: candidate active rows per scenario (default ``2 N``).

    Returns:
        ``(B, m, n-3, d)`` free control points (m).
    """
    cfg, constants = _checked(scenarios, solution, config)
    total = scenarios.batch_shape[0]
    batch = padded_rows((scenarios, *constants, solution.success, solution.status), total)
    return unpadded_rows(_optimal_free(cfg, max_active, *batch), total)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _optimal_free(config, max_active, scenarios, free, multipliers, trackers, success, status):
    trackers = _refined(scenarios, free, trackers, config)
    active = _active_sets(scenarios, free, multipliers, trackers, config, max_active)
    active = jax.tree.map(jax.lax.stop_gradient, active)
    scale = _nan_unless(_codes(success, status, active) == int(Derivative.OK))
    return _free(config, scenarios, free, multipliers, trackers, active, scale)


def optimal_ctrl(
    scenarios: Scenario,
    solution: Solution,
    *,
    config: SolverConfig | None = None,
    max_active: int | None = None,
) -> Array:
    """``(B, m, n+1, d)`` the optimal control points: [`optimal_free`][jaxbez.solver.optimal_free]
    with the fixed points of the scenarios (differentiable in both)."""
    free = optimal_free(scenarios, solution, config=config, max_active=max_active)
    return problem.control_points(free, scenarios)
