"""The inner step of the augmented Lagrangian: one step on the merit function.

Two methods, chosen by ``SolverConfig.inner``:

* ``"gauss-newton"`` (default): a damped Gauss-Newton direction (the cost's Hessian
  plus ``penalty * J_A^T J_A`` over the rows active in the augmented Lagrangian,
  Levenberg-Marquardt damping) and an Armijo backtracking line search, all trial
  steps at once in closed form (:func:`jaxbez.linesearch.scale_by_parallel_backtracking`)
  or optax's sequential one;
* ``"lbfgs"``: ``optax.lbfgs`` with its zoom line search (measured slower; kept for
  comparison).

The step does not know the problem: it is given the merit's value and gradient at
``z``, the model Hessian, and functions that evaluate the merit (at a point, and
along a line for the parallel search). One instance, no batch axes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from jaxbez._types import Array
from jaxbez.linesearch import scale_by_parallel_backtracking
from jaxbez.solver.config import SolverConfig

__all__ = [
    "InnerStep",
    "damped_newton_direction",
    "gauss_newton_step",
    "lbfgs",
    "lbfgs_step",
    "line_search_step",
    "next_damping",
]

# Levenberg-Marquardt damping of the inner model, in units of the scaled cost's
# curvature (the cost is divided by its initial value, lengths are in km).
DAMPING_START, DAMPING_MIN, DAMPING_MAX = 1e-2, 1e-8, 1e12


class InnerStep(NamedTuple):
    """What one inner step returns.

    Attributes:
        z: ``(N,)`` the new point (the old one where the step was rejected).
        trials: ``()`` merit evaluations of the line search.
        damping: ``()`` the next Levenberg-Marquardt damping (Gauss-Newton).
        opt_state: the L-BFGS state (``None`` for Gauss-Newton).
    """

    z: Array
    trials: Array
    damping: Array
    opt_state: object


def lbfgs(config: SolverConfig) -> optax.GradientTransformationExtraArgs:
    """``optax.lbfgs`` with the config's memory and a zoom line search."""
    return optax.lbfgs(
        memory_size=config.lbfgs_memory,
        linesearch=optax.scale_by_zoom_linesearch(
            max_linesearch_steps=config.max_backtracking, initial_guess_strategy="one"
        ),
    )


def _linesearch(config: SolverConfig) -> optax.GradientTransformationExtraArgs:
    if config.linesearch == "parallel":
        return scale_by_parallel_backtracking(
            config.max_backtracking, decrease_factor=0.5, slope_rtol=1e-4
        )
    return optax.scale_by_backtracking_linesearch(
        max_backtracking_steps=config.max_backtracking, decrease_factor=0.5, slope_rtol=1e-4
    )


def damped_newton_direction(hess: Array, grad: Array, damping: Array, objective: str) -> Array:
    """``-(|H| + damping I)^-1 grad`` for the symmetric ``(N, N)`` model ``H``.

    ``|H|`` takes absolute eigenvalues (the arc-length cost is not convex); the
    Levenberg-Marquardt damping keeps steps short where the model, which ignores
    inactive rows, would send them into new constraints. For the energy the model
    is positive semi-definite (a convex quadratic cost plus a Gauss-Newton term), so
    ``|H| = H`` and a Cholesky solve gives the same direction at a tenth of the
    eigendecomposition's cost; a round-off relative to ``H``'s diagonal keeps the
    factorisation defined when the penalty makes ``H`` huge.
    """
    if objective == "energy":
        size = hess.shape[0]
        shift = damping + 1e-13 * jnp.max(jnp.abs(jnp.diag(hess)))
        factor = jnp.linalg.cholesky(hess + shift * jnp.eye(size, dtype=hess.dtype))
        return -jax.scipy.linalg.cho_solve((factor, True), grad)
    eigenvalues, vectors = jnp.linalg.eigh(hess)
    return -vectors @ ((vectors.T @ grad) / (jnp.abs(eigenvalues) + damping))


def next_damping(damping: Array, *, accepted: Array, full_step: Array) -> Array:
    """The Levenberg-Marquardt damping after a step: a third after a full step, twice
    after a shortened one, ten times after a rejected one, within its bounds."""
    return jnp.clip(
        jnp.where(full_step, damping / 3.0, damping * jnp.where(accepted, 2.0, 10.0)),
        DAMPING_MIN, DAMPING_MAX,
    )  # fmt: skip


def line_search_step(
    z: Array,
    direction: Array,
    *,
    value: Array,
    grad: Array,
    damping: Array,
    value_fn: Callable[[Array], Array],
    line_value_fn: Callable[[Array], Callable[[Array], Array]],
    config: SolverConfig,
) -> InnerStep:
    """Armijo backtracking along ``direction`` and the damping's update.

    Args:
        z: ``(N,)`` the current point; direction: ``(N,)`` the search direction
            (steepest descent replaces it where it is not a finite descent direction).
        value: ``()`` the merit at ``z``; grad: ``(N,)`` its gradient.
        damping: ``()`` the current Levenberg-Marquardt damping.
        value_fn: the merit at a point (the sequential search).
        line_value_fn: ``direction -> (rates (T,) -> merit (T,))``, the merit at
            ``z + rate * direction`` for all rates at once (the parallel search).
        config: ``linesearch`` and ``max_backtracking`` are read.

    Returns:
        :class:`InnerStep`: the point moves only if the merit fell; the damping
        falls after a full step and grows after a short or rejected one.
    """
    linesearch = _linesearch(config)
    direction = jnp.where(
        jnp.all(jnp.isfinite(direction)) & (direction @ grad < 0), direction, -grad
    )
    extra = {}
    if config.linesearch == "parallel":
        extra = dict(line_value_fn=line_value_fn(direction))
    updates, ls_state = linesearch.update(
        direction, linesearch.init(z), z, value=value, grad=grad, value_fn=value_fn, **extra
    )
    if config.linesearch == "parallel":  # every trial is evaluated
        trials = jnp.array(config.max_backtracking + 1)
    else:
        trials = ls_state.info.num_linesearch_steps
    accepted = ls_state.value < value
    full_step = accepted & (ls_state.learning_rate >= 1.0)
    damping = next_damping(damping, accepted=accepted, full_step=full_step)
    return InnerStep(jnp.where(accepted, z + updates, z), trials, damping, None)


def gauss_newton_step(
    z: Array,
    *,
    value: Array,
    grad: Array,
    hess: Array,
    damping: Array,
    value_fn: Callable[[Array], Array],
    line_value_fn: Callable[[Array], Callable[[Array], Array]],
    config: SolverConfig,
) -> InnerStep:
    """A damped Gauss-Newton step with Armijo backtracking.

    The direction is ``-(hess + damping I)^-1 grad``
    (:func:`damped_newton_direction`); the rest is :func:`line_search_step`'s.

    Args:
        z: ``(N,)`` the current point.
        value: ``()`` the merit at ``z``; grad: ``(N,)`` its gradient.
        hess: ``(N, N)`` the Gauss-Newton model of the merit's Hessian.
        damping: ``()`` the current Levenberg-Marquardt damping.
        value_fn, line_value_fn, config: as :func:`line_search_step` (``objective``
            is read too).
    """
    hess = 0.5 * (hess + hess.T)
    direction = damped_newton_direction(hess, grad, damping, config.objective)
    return line_search_step(z, direction, value=value, grad=grad, damping=damping,
                            value_fn=value_fn, line_value_fn=line_value_fn,
                            config=config)  # fmt: skip


def lbfgs_step(
    z: Array,
    *,
    value: Array,
    grad: Array,
    damping: Array,
    opt_state,
    restart: Array,
    value_fn: Callable[[Array], Array],
    config: SolverConfig,
) -> InnerStep:
    """An ``optax.lbfgs`` step; its memory is cleared where ``restart`` (a new subproblem)."""
    solver = lbfgs(config)
    reset = jax.tree.map(lambda fresh, old: jnp.where(restart, fresh, old),
                         solver.init(z), opt_state)  # fmt: skip
    updates, opt_state = solver.update(grad, reset, z, value=value, grad=grad, value_fn=value_fn)
    trials = optax.tree_utils.tree_get(opt_state, "num_linesearch_steps")
    return InnerStep(z + updates, trials, damping, opt_state)
