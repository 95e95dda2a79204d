"""The scipy reference: one scenario at a time by ``scipy.optimize.minimize``.

[`solve_scipy`][jaxbez.reference.solve_scipy] minimises the problem of `jaxbez.reference._common`
(the JAX solver's scaled objective and cold rows) with jit-compiled JAX gradients and Jacobians:

* ``method="SLSQP"`` (default): sequential least-squares quadratic programming
  (Kraft 1988), the stand-in for fmincon's SQP / "active-set" algorithm that the
  paper used;
* ``method="trust-constr"``: a trust-region interior-point method (Byrd, Hribar &
  Nocedal 1999), for a second opinion.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.optimize

from jaxbez import problem
from jaxbez.reference._common import ReferenceResult, cost_and_grad, result_at
from jaxbez.reference._common import rows as cold_rows
from jaxbez.reference._common import rows_and_jacobian as cold_rows_and_jacobian
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, Status

__all__ = ["SCIPY_METHODS", "last_point_rows", "solve_scipy"]

SCIPY_METHODS = ("SLSQP", "trust-constr")

# SLSQP exit modes (scipy/optimize/_slsqp_py.py) -> Status.
_SLSQP_STATUS = {0: Status.CONVERGED, 9: Status.MAX_ITERATIONS}
# trust-constr: 0 iteration limit, 1 gtol, 2 xtol, 3 callback.
_TRUST_STATUS = {0: Status.MAX_ITERATIONS, 1: Status.CONVERGED, 2: Status.CONVERGED}


def last_point_rows(rows, rows_and_jacobian):
    """Constraint rows for scipy, cached at the last point; the Jacobian only on request.

    scipy evaluates the constraints at every line-search trial point but asks for
    their Jacobian only at accepted iterates, so the two are computed separately.

    Args:
        rows: ``z -> (G,)``.
        rows_and_jacobian: ``z -> ((G,), (G, N))``.

    Returns:
        ``f(z, with_jacobian=False)``: the rows, or ``(rows, jacobian)``, as numpy.
    """
    cache: dict = {}

    def cached(z, with_jacobian=False):
        key = z.tobytes()
        if cache.get("key") != key:
            cache.clear()
            cache["key"] = key
        if with_jacobian and "jac" not in cache:
            cache["rows"], cache["jac"] = map(np.asarray, rows_and_jacobian(z))
        elif "rows" not in cache:
            cache["rows"] = np.asarray(rows(z))
        return (cache["rows"], cache["jac"]) if with_jacobian else cache["rows"]

    return cached


def solve_scipy(
    scenario: Scenario,
    *,
    method: str = "SLSQP",
    config: SolverConfig | None = None,
    x0: np.ndarray | None = None,
    maxiter: int = 500,
    ftol: float = 1e-10,
) -> ReferenceResult:
    """Solves one scenario (batch shape ``()``) with scipy.

    Args:
        scenario: one scenario, e.g. ``scenarios[k]``.
        method: ``"SLSQP"`` or ``"trust-constr"``.
        config: the modelling options shared with [`jaxbez.solve`][] (``mode``,
            ``objective``, margin, depths); default ``SolverConfig()``.
        x0: ``(m, n-3, d)`` initial free points (m); default the 45-degree guess.
        maxiter: iteration budget.
        ftol: SLSQP's objective tolerance (trust-constr: ``gtol`` and ``xtol``).

    Returns:
        [`ReferenceResult`][jaxbez.reference.ReferenceResult].
    """
    cfg = SolverConfig() if config is None else config
    if method not in SCIPY_METHODS:
        raise ValueError(f"method must be one of {SCIPY_METHODS}; got {method!r}.")
    if not isinstance(scenario, Scenario) or scenario.batch_shape != ():
        raise ValueError("scenario must be one Scenario with batch shape (); index a batch.")
    x0 = np.asarray(problem.initial_guess(scenario, "45deg") if x0 is None else x0, np.float64)
    cached = last_point_rows(
        lambda z: cold_rows(z, x0, scenario, cfg),
        lambda z: cold_rows_and_jacobian(z, x0, scenario, cfg),
    )

    def fun(z):
        value, grad = cost_and_grad(z, x0, scenario, cfg)
        return float(value), np.asarray(grad)

    start = time.perf_counter()
    z0 = np.zeros(x0.size)
    if method == "SLSQP":
        inequality = dict(type="ineq", fun=lambda z: -cached(z), jac=lambda z: -cached(z, True)[1])
        result = scipy.optimize.minimize(
            fun,
            z0,
            jac=True,
            method="SLSQP",
            constraints=[inequality],
            options=dict(maxiter=maxiter, ftol=ftol),
        )
        status = _SLSQP_STATUS.get(int(result.status), Status.STALLED)
    else:
        constraint = scipy.optimize.NonlinearConstraint(
            cached, -np.inf, 0.0, jac=lambda z: cached(z, True)[1]
        )
        result = scipy.optimize.minimize(
            fun,
            z0,
            jac=True,
            method="trust-constr",
            constraints=[constraint],
            options=dict(maxiter=maxiter, gtol=ftol, xtol=ftol),
        )
        status = _TRUST_STATUS.get(int(result.status), Status.STALLED)
    elapsed = time.perf_counter() - start
    if not np.all(np.isfinite(result.x)):
        status = Status.NON_FINITE
    free = x0 + cfg.length_scale * np.where(np.isfinite(result.x), result.x, 0.0).reshape(x0.shape)
    return result_at(
        free,
        scenario,
        cfg,
        status=status,
        iterations=getattr(result, "nit", 0),
        function_evaluations=getattr(result, "nfev", 0),
        time_s=elapsed,
        solver_status=int(result.status),
        message=str(result.message),
    )
