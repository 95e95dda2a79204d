"""The augmented Lagrangian's inner step: damped Gauss-Newton with a parallel Armijo search.

[`GaussNewton`][jaxbez.solver.GaussNewton] holds the step's hyperparameters; `gauss_newton_step`
takes one step on a merit function. The direction is ``-(H + damping I)^-1 grad``
with ``H`` the Gauss-Newton model of the merit's Hessian (the cost's Hessian plus
``penalty J_A^T J_A`` over the rows active in the augmented Lagrangian) and a
Levenberg-Marquardt damping; the step along it is Armijo backtracking with every
trial step at once, in closed form
(`jaxbez.linesearch.scale_by_parallel_backtracking`, the step optax's
sequential ``scale_by_backtracking_linesearch`` would take).

The step does not know the problem: it is given the merit's value and gradient at
``z``, the model Hessian, and the merit along a line. One instance, no batch axes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez._types import Array
from jaxbez.linesearch import scale_by_parallel_backtracking
from jaxbez.solver._core import next_damping
from jaxbez.solver._options import Bounds, check, option

__all__ = ["GaussNewton", "InnerStep", "damped_newton_direction", "gauss_newton_step"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaussNewton:
    """The inner minimiser of [`AugmentedLagrangian`][jaxbez.solver.AugmentedLagrangian]: a damped
    Gauss-Newton direction and an Armijo backtracking line search, all its trial steps
    at once (keyword-only; ``docs/solver.md``).

    Examples:
        >>> import jaxbez
        >>> jaxbez.solver.GaussNewton(max_backtracking=12)
        GaussNewton(max_backtracking=12)
    """

    max_backtracking: int = option(
        10,
        bounds=Bounds(0, 60),
        why="the last trial step would be 2**-60",
        doc="Halvings of the step after the full one: `max_backtracking + 1` trial steps, "
        "all evaluated in every iteration.",
    )

    def __post_init__(self):
        check(self)


class InnerStep(NamedTuple):
    """What one inner step returns.

    Attributes:
        z: ``(N,)`` the new point (the old one where the step was rejected).
        trials: ``()`` merit evaluations of the line search.
        damping: ``()`` the next Levenberg-Marquardt damping.
    """

    z: Array
    trials: Array
    damping: Array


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


def line_search_step(
    z: Array,
    direction: Array,
    *,
    value: Array,
    grad: Array,
    damping: Array,
    line_value_fn: Callable[[Array], Callable[[Array], Array]],
    max_backtracking: int,
) -> InnerStep:
    """Armijo backtracking along ``direction`` and the damping's update.

    Args:
        z: ``(N,)`` the current point; direction: ``(N,)`` the search direction
            (steepest descent replaces it where it is not a finite descent direction).
        value: ``()`` the merit at ``z``; grad: ``(N,)`` its gradient.
        damping: ``()`` the current Levenberg-Marquardt damping.
        line_value_fn: ``direction -> (rates (T,) -> merit (T,))``, the merit at
            ``z + rate * direction`` for all rates at once.
        max_backtracking: halvings after the full step.

    Returns:
        `InnerStep`: the point moves only if the merit fell; the damping
        falls after a full step and grows after a short or rejected one.
    """
    search = scale_by_parallel_backtracking(max_backtracking, decrease_factor=0.5, slope_rtol=1e-4)
    direction = jnp.where(
        jnp.all(jnp.isfinite(direction)) & (direction @ grad < 0), direction, -grad
    )
    updates, found = search.update(
        direction,
        search.init(z),
        z,
        value=value,
        grad=grad,
        value_fn=None,
        line_value_fn=line_value_fn(direction),
    )
    accepted = found.value < value
    full_step = accepted & (found.learning_rate >= 1.0)
    damping = next_damping(damping, accepted=accepted, full_step=full_step)
    # Every trial is evaluated.
    return InnerStep(jnp.where(accepted, z + updates, z), jnp.array(max_backtracking + 1), damping)


def gauss_newton_step(
    z: Array,
    *,
    value: Array,
    grad: Array,
    hess: Array,
    damping: Array,
    line_value_fn: Callable[[Array], Callable[[Array], Array]],
    objective: str,
    max_backtracking: int,
) -> InnerStep:
    """A damped Gauss-Newton step with Armijo backtracking.

    The direction is ``-(hess + damping I)^-1 grad``
    (`damped_newton_direction`); the rest is `line_search_step`'s.

    Args:
        z: ``(N,)`` the current point.
        value: ``()`` the merit at ``z``; grad: ``(N,)`` its gradient.
        hess: ``(N, N)`` the Gauss-Newton model of the merit's Hessian.
        damping: ``()`` the current Levenberg-Marquardt damping.
        line_value_fn: as `line_search_step`.
        objective: ``"energy"`` (a convex model: Cholesky) or ``"length"``.
        max_backtracking: halvings after the full step.
    """
    hess = 0.5 * (hess + hess.T)
    direction = damped_newton_direction(hess, grad, damping, objective)
    return line_search_step(
        z,
        direction,
        value=value,
        grad=grad,
        damping=damping,
        line_value_fn=line_value_fn,
        max_backtracking=max_backtracking,
    )
