"""The scipy reference solver: one scenario at a time, as the paper's fmincon did.

:func:`solve_scipy` minimises the same scaled objective under the same constraints
as :func:`jaxbez.solve` (:mod:`jaxbez.solver.rows`: same mode, same
margin, same initial guess; the separation is one row per vehicle pair, the cold
:func:`jaxbez.distance.local_min_distance`), with jit-compiled JAX gradients and
Jacobians, by ``scipy.optimize.minimize``:

* ``method="SLSQP"`` (default): sequential least-squares quadratic programming
  (Kraft 1988), the stand-in for fmincon's SQP / "active-set" algorithm that the
  paper used;
* ``method="trust-constr"``: a trust-region interior-point method (Byrd, Hribar &
  Nocedal 1999), for a second opinion.

:func:`solve_scipy_batch` runs it over a batch on all CPU cores (a process pool,
``spawn`` start: JAX is not fork-safe) with a progress bar. Success is decided by
the same certified check as the JAX solver's (:func:`jaxbez.solver.certify`), never
by scipy's exit flag, which is reported in ``status``.
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing
import os
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from jaxbez import bezier, problem
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, Status, certify
from jaxbez.solver import rows as solver_rows

__all__ = ["METHODS", "ReferenceResult", "last_point_rows", "solve_scipy", "solve_scipy_batch"]

METHODS = ("SLSQP", "trust-constr")

# SLSQP exit modes (scipy/optimize/_slsqp_py.py) -> Status.
_SLSQP_STATUS = {0: Status.CONVERGED, 9: Status.MAX_ITERATIONS}
# trust-constr: 0 iteration limit, 1 gtol, 2 xtol, 3 callback.
_TRUST_STATUS = {0: Status.MAX_ITERATIONS, 1: Status.CONVERGED, 2: Status.CONVERGED}


class ReferenceResult(NamedTuple):
    """What :func:`solve_scipy` returns for one scenario (fields as in ``Solution``).

    Attributes:
        ctrl: ``(m, n+1, d)`` control points (m). free: ``(m, n-3, d)``.
        cost, energy, length: the minimised objective, energy (m^2/s), length (m).
        max_violation: largest certified residual (0 passes). min_separation: (m).
        status: :class:`~jaxbez.solver.Status` mapped from scipy's exit status
            (other SLSQP modes, e.g. "positive directional derivative in line
            search" or "incompatible constraints", are ``STALLED``).
        success: the certified check passed.
        iterations, function_evaluations: scipy's ``nit`` and ``nfev``.
        time_s: wall time of the minimisation (s), compilation excluded after the
            first call per shape. scipy_status, message: scipy's own.
    """

    ctrl: np.ndarray
    free: np.ndarray
    cost: float
    energy: float
    length: float
    max_violation: float
    min_separation: float
    status: int
    success: bool
    iterations: int
    function_evaluations: int
    time_s: float
    scipy_status: int
    message: str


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


# The same scaled problem as the JAX solver (jaxbez.solver.rows), with the cold
# separation rows (no trackers).


@functools.partial(jax.jit, static_argnums=3)
def _cost_and_grad(z, x0, scenario, config):
    scale = solver_rows.scaling(x0, scenario, config)
    return jax.value_and_grad(lambda z: solver_rows.cost(z, scale, scenario, config))(z)


@functools.partial(jax.jit, static_argnums=3)
def _rows(z, x0, scenario, config):
    return solver_rows.cold_rows(z, solver_rows.scaling(x0, scenario, config), scenario, config)


@functools.partial(jax.jit, static_argnums=3)
def _rows_and_jac(z, x0, scenario, config):
    scale = solver_rows.scaling(x0, scenario, config)

    def cold(z):
        return solver_rows.cold_rows(z, scale, scenario, config)

    return cold(z), jax.jacfwd(cold)(z)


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
        config: the modelling options shared with :func:`jaxbez.solve` (``mode``,
            ``objective``, margin, depths); default ``SolverConfig()``.
        x0: ``(m, n-3, d)`` initial free points (m); default the 45-degree guess.
        maxiter: iteration budget.
        ftol: SLSQP's objective tolerance (trust-constr: ``gtol`` and ``xtol``).

    Returns:
        :class:`ReferenceResult`.
    """
    cfg = SolverConfig() if config is None else config
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}.")
    if not isinstance(scenario, Scenario) or scenario.batch_shape != ():
        raise ValueError("scenario must be one Scenario with batch shape (); index a batch.")
    x0 = np.asarray(problem.initial_guess(scenario, "45deg") if x0 is None else x0, np.float64)
    rows = last_point_rows(
        lambda z: _rows(z, x0, scenario, cfg), lambda z: _rows_and_jac(z, x0, scenario, cfg)
    )

    def fun(z):
        value, grad = _cost_and_grad(z, x0, scenario, cfg)
        return float(value), np.asarray(grad)

    start = time.perf_counter()
    z0 = np.zeros(x0.size)
    if method == "SLSQP":
        inequality = dict(type="ineq", fun=lambda z: -rows(z), jac=lambda z: -rows(z, True)[1])
        result = scipy.optimize.minimize(
            fun, z0, jac=True, method="SLSQP", constraints=[inequality],
            options=dict(maxiter=maxiter, ftol=ftol),
        )  # fmt: skip
        status = _SLSQP_STATUS.get(int(result.status), Status.STALLED)
    else:
        constraint = scipy.optimize.NonlinearConstraint(
            rows, -np.inf, 0.0, jac=lambda z: rows(z, True)[1]
        )
        result = scipy.optimize.minimize(
            fun, z0, jac=True, method="trust-constr", constraints=[constraint],
            options=dict(maxiter=maxiter, gtol=ftol, xtol=ftol),
        )  # fmt: skip
        status = _TRUST_STATUS.get(int(result.status), Status.STALLED)
    elapsed = time.perf_counter() - start
    if not np.all(np.isfinite(result.x)):
        status = Status.NON_FINITE
    free = x0 + cfg.length_scale * np.where(np.isfinite(result.x), result.x, 0.0).reshape(x0.shape)
    return _finish(free, scenario, cfg, status, result, elapsed)


def _finish(free, scenario, cfg, status, result, elapsed) -> ReferenceResult:
    batch = jax.tree.map(lambda x: jnp.asarray(x)[None], scenario)
    max_violation, min_sep = certify(free[None], batch, bound_depth=cfg.bound_depth,
                                            tol=cfg.certify_tol)  # fmt: skip
    ctrl = np.asarray(problem.control_points(free, scenario))
    energy = float(jnp.sum(bezier.energy(ctrl, scenario.duration)))
    length = float(jnp.sum(bezier.arc_length(ctrl)))
    return ReferenceResult(
        ctrl=ctrl, free=free, cost=energy if cfg.objective == "energy" else length,
        energy=energy, length=length, max_violation=float(max_violation[0]),
        min_separation=float(min_sep[0]), status=int(status),
        success=bool(max_violation[0] <= 0.0), iterations=int(getattr(result, "nit", 0)),
        function_evaluations=int(getattr(result, "nfev", 0)), time_s=elapsed,
        scipy_status=int(result.status), message=str(result.message),
    )  # fmt: skip


def _worker(args):
    fields, indices, method, config, maxiter, ftol = args
    import jaxbez  # noqa: F401  (float64 in the spawned process)

    batch = Scenario(**fields)
    out = []
    for k in indices:
        one = jax.tree.map(lambda x, k=k: x[k], batch)
        out.append(solve_scipy(one, method=method, config=config, maxiter=maxiter, ftol=ftol))
    return indices, out


@contextlib.contextmanager
def _single_threaded_children():
    """Environment for worker processes: one XLA/BLAS thread each.

    Each worker is one process per core; XLA's default intra-op thread pool (one
    thread per core in every process) oversubscribes the machine. Measured on 32
    paper scenarios, 2 cores: 67 s with two default workers against 30 s for one
    process, their minimisations 4.7x slower each.
    """
    changes = {
        "XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
                      " intra_op_parallelism_threads=1").strip(),
        "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
    }  # fmt: skip
    saved = {name: os.environ.get(name) for name in changes}
    os.environ.update(changes)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def solve_scipy_batch(
    scenarios: Scenario,
    *,
    method: str = "SLSQP",
    config: SolverConfig | None = None,
    processes: int | None = None,
    maxiter: int = 500,
    ftol: float = 1e-10,
    progress: bool = True,
) -> list[ReferenceResult]:
    """:func:`solve_scipy` for every scenario of a batch ``(B,)``, on all cores.

    Args:
        scenarios: batch shape ``(B,)``.
        method: as in :func:`solve_scipy`.
        config: as in :func:`solve_scipy`.
        maxiter: as in :func:`solve_scipy`.
        ftol: as in :func:`solve_scipy`.
        processes: worker processes (default: the CPU count; 1 runs in this
            process). Each worker compiles the JAX functions once.
        progress: show a progress bar.

    Returns:
        ``B`` :class:`ReferenceResult` in scenario order.
    """
    total = scenarios.batch_shape[0]
    processes = min(total, processes or os.cpu_count() or 1)
    fields = {name: np.asarray(value) for name, value in scenarios.as_numpy().items()}
    fields["degree"] = int(fields["degree"])
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc=f"scipy {method}", unit="scenario")
    results: list = [None] * total
    # Small tasks keep every worker busy to the end; results come back per task.
    tasks = [np.arange(total)[k :: processes * 16] for k in range(processes * 16)]
    tasks = [(fields, t, method, config, maxiter, ftol) for t in tasks if len(t)]
    try:
        if processes == 1:
            for task in tasks:
                indices, out = _worker(task)
                for k, r in zip(indices, out, strict=True):
                    results[k] = r
                if bar is not None:
                    bar.update(len(indices))
        else:
            context = multiprocessing.get_context("spawn")
            with _single_threaded_children(), context.Pool(processes) as pool:
                for indices, out in pool.imap_unordered(_worker, tasks):
                    for k, r in zip(indices, out, strict=True):
                        results[k] = r
                    if bar is not None:
                        bar.update(len(indices))
    finally:
        if bar is not None:
            bar.close()
    return results
