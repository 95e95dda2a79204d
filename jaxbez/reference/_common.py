"""What every reference solver shares: the scaled problem in JAX, the result, the check.

The references minimise the same scaled objective under the same rows as
[`jaxbez.solve`][] (`jaxbez.solver.rows`: same mode, margin and initial
guess) with the separation from the cold local distance search, and decide success
by the same certified check ([`jaxbez.solver.certify`][]), never by their own exit
flag.
"""

from __future__ import annotations

import functools
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, problem
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, certify
from jaxbez.solver import rows as solver_rows

__all__ = ["ReferenceResult", "cost_and_grad", "result_at", "rows", "rows_and_jacobian"]


class ReferenceResult(NamedTuple):
    """What a reference solver returns for one scenario (fields as in ``Solution``).

    Attributes:
        ctrl: ``(m, n+1, d)`` control points (m). free: ``(m, n-3, d)``.
        cost, energy, length: the minimised objective, energy (m^2/s), length (m).
        max_violation: largest certified residual (0 passes). achieved_separation:
            certified lower bound of the paths' smallest distance (m).
        status: [`Status`][jaxbez.solver.Status] mapped from the solver's exit status
            (other SLSQP modes, e.g. "positive directional derivative in line
            search" or "incompatible constraints", are ``STALLED``; IPOPT: see
            [`solve_ipopt`][jaxbez.reference.solve_ipopt]).
        success: the certified check passed.
        iterations, function_evaluations: scipy's ``nit`` and ``nfev`` (IPOPT:
            its iterations and objective evaluations, summed over the exchange
            rounds).
        time_s: wall time of the minimisation (s), compilation excluded after the
            first call per shape. scipy_status, message: the solver's own (IPOPT:
            0 for ``Solve_Succeeded``, else 1; its ``return_status`` string).
    """

    ctrl: np.ndarray
    free: np.ndarray
    cost: float
    energy: float
    length: float
    max_violation: float
    achieved_separation: float
    status: int
    success: bool
    iterations: int
    function_evaluations: int
    time_s: float
    scipy_status: int
    message: str

    @property
    def min_separation(self) -> float:
        """Deprecated: `achieved_separation`, as ``Solution``'s."""
        warnings.warn(
            "ReferenceResult.min_separation is now achieved_separation; the old name "
            "goes in the next release.",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.achieved_separation


# The same scaled problem as the JAX solver (jaxbez.solver.rows), with the cold
# separation rows (no trackers).


@functools.partial(jax.jit, static_argnums=3)
def cost_and_grad(z, x0, scenario, config):
    """The scaled cost ``()`` and its gradient ``(N,)`` at ``z (N,)``."""
    scale = solver_rows.scaling(x0, scenario, config)
    return jax.value_and_grad(lambda z: solver_rows.cost(z, scale, scenario, config))(z)


@functools.partial(jax.jit, static_argnums=3)
def rows(z, x0, scenario, config):
    """``(G,)`` the cold rows (`jaxbez.solver.rows.cold_rows`) at ``z (N,)``."""
    return solver_rows.cold_rows(z, solver_rows.scaling(x0, scenario, config), scenario, config)


@functools.partial(jax.jit, static_argnums=3)
def rows_and_jacobian(z, x0, scenario, config):
    """The cold rows ``(G,)`` and their Jacobian ``(G, N)`` at ``z (N,)``."""
    scale = solver_rows.scaling(x0, scenario, config)

    def cold(z):
        return solver_rows.cold_rows(z, scale, scenario, config)

    return cold(z), jax.jacfwd(cold)(z)


def result_at(
    free: np.ndarray,
    scenario: Scenario,
    config: SolverConfig,
    *,
    status: int,
    iterations: int,
    function_evaluations: int,
    time_s: float,
    solver_status: int,
    message: str,
) -> ReferenceResult:
    """The [`ReferenceResult`][jaxbez.reference.ReferenceResult] of the free points ``free (m, n-3,
    d)`` (m), checked."""
    batch = jax.tree.map(lambda x: jnp.asarray(x)[None], scenario)
    max_violation, min_sep = certify(
        free[None], batch, bound_depth=config.bound_depth, tol=config.certify_tol
    )
    ctrl = np.asarray(problem.control_points(free, scenario))
    energy = float(jnp.sum(bezier.energy(ctrl, scenario.duration)))
    length = float(jnp.sum(bezier.arc_length(ctrl)))
    return ReferenceResult(
        ctrl=ctrl,
        free=free,
        cost=energy if config.objective == "energy" else length,
        energy=energy,
        length=length,
        max_violation=float(max_violation[0]),
        achieved_separation=float(min_sep[0]),
        status=int(status),
        success=bool(max_violation[0] <= 0.0),
        iterations=int(iterations),
        function_evaluations=int(function_evaluations),
        time_s=time_s,
        scipy_status=int(solver_status),
        message=str(message),
    )
