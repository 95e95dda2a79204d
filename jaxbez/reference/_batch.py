"""The references over a batch: one process per core, results in scenario order."""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os

import jax
import numpy as np

from jaxbez._cache import ENVIRONMENT_VARIABLE, compilation_cache_directory
from jaxbez.reference._common import ReferenceResult
from jaxbez.reference._ipopt import solve_ipopt
from jaxbez.reference._scipy import SCIPY_METHODS, solve_scipy
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig

__all__ = ["METHODS", "solve_reference", "solve_scipy_batch"]

METHODS = (*SCIPY_METHODS, "ipopt")


def solve_reference(
    scenario: Scenario, *, method: str = "SLSQP", config: SolverConfig | None = None, **options
) -> ReferenceResult:
    """One scenario by the reference ``method`` (one of `METHODS`).

    ``"ipopt"`` calls [`solve_ipopt`][jaxbez.reference.solve_ipopt], the others
    [`solve_scipy`][jaxbez.reference.solve_scipy]; ``options`` go to that function.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}.")
    if method == "ipopt":
        return solve_ipopt(scenario, config=config, **options)
    return solve_scipy(scenario, method=method, config=config, **options)


def _worker(args):
    fields, indices, method, config, options = args
    import jaxbez  # noqa: F401  (float64 in the spawned process)

    batch = Scenario(**fields)
    out = []
    for k in indices:
        one = jax.tree.map(lambda x, k=k: x[k], batch)
        out.append(solve_reference(one, method=method, config=config, **options))
    return indices, out


def _in_processes(tasks, processes):
    """`_worker`'s results on ``processes`` spawned processes, as they finish.

    A worker that dies (a crash, or a script that starts the batch at import, which
    every spawned process re-imports) raises a clear error here instead of leaving the
    batch waiting forever, as a `multiprocessing.Pool` would."""
    context = multiprocessing.get_context("spawn")
    with (
        _worker_environment(),
        concurrent.futures.ProcessPoolExecutor(processes, mp_context=context) as pool,
    ):
        futures = [pool.submit(_worker, task) for task in tasks]
        try:
            for future in concurrent.futures.as_completed(futures):
                yield future.result()
        except concurrent.futures.process.BrokenProcessPool as err:
            raise RuntimeError(
                "a worker process of the reference batch died (its error, if any, is "
                "printed above). A script that calls solve_scipy_batch (or jaxbez.paper, "
                "jaxbez.testing's references) with processes > 1 must do so under "
                '`if __name__ == "__main__":`, since each spawned worker imports the '
                "script again; or pass processes=1."
            ) from err
        finally:
            for future in futures:
                future.cancel()


@contextlib.contextmanager
def _worker_environment():
    """Environment for worker processes: one XLA/BLAS thread each, and this process's
    compilation cache (if any), so that the workers compile once per machine.

    Each worker is one process per core; XLA's default intra-op thread pool (one
    thread per core in every process) oversubscribes the machine: two default workers
    on two cores were slower than one process.
    """
    cache = compilation_cache_directory()
    changes = {
        "XLA_FLAGS": (
            os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
            " intra_op_parallelism_threads=1"
        ).strip(),
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        **({ENVIRONMENT_VARIABLE: str(cache)} if cache is not None else {}),
    }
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
    progress: bool = True,
    **options,
) -> list[ReferenceResult]:
    """A reference solver for every scenario of a batch ``(B,)``, on all cores.

    The name is historical: ``method="ipopt"`` runs
    [`solve_ipopt`][jaxbez.reference.solve_ipopt] (CasADi), the others
    [`solve_scipy`][jaxbez.reference.solve_scipy].

    Args:
        scenarios: batch shape ``(B,)``.
        method: one of `METHODS`.
        config: as in [`solve_scipy`][jaxbez.reference.solve_scipy].
        processes: worker processes (default: the CPU count; 1 runs in this
            process). Each worker compiles the JAX functions once.
        progress: show a progress bar.
        **options: keyword arguments of the per-scenario solver
            ([`solve_scipy`][jaxbez.reference.solve_scipy]: ``maxiter``, ``ftol``;
            [`solve_ipopt`][jaxbez.reference.solve_ipopt]: ``maxiter``, ``tol``, ``max_exchanges``).

    Returns:
        ``B`` [`ReferenceResult`][jaxbez.reference.ReferenceResult] in scenario order.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}.")
    total = scenarios.batch_shape[0]
    processes = min(total, processes or os.cpu_count() or 1)
    fields = {name: np.asarray(value) for name, value in scenarios.as_numpy().items()}
    fields["degree"] = int(fields["degree"])
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc=f"reference {method}", unit="scenario")
    results: list = [None] * total
    # Small tasks keep every worker busy to the end; results come back per task.
    tasks = [np.arange(total)[k :: processes * 16] for k in range(processes * 16)]
    tasks = [(fields, t, method, config, options) for t in tasks if len(t)]
    try:
        if processes == 1:
            for task in tasks:
                indices, out = _worker(task)
                for k, r in zip(indices, out, strict=True):
                    results[k] = r
                if bar is not None:
                    bar.update(len(indices))
        else:
            for indices, out in _in_processes(tasks, processes):
                for k, r in zip(indices, out, strict=True):
                    results[k] = r
                if bar is not None:
                    bar.update(len(indices))
    finally:
        if bar is not None:
            bar.close()
    return results
