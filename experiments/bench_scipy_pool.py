"""SLSQP over a batch: one process, against two workers with and without XLA threads.

``jaxbez.reference.solve_scipy_batch`` starts its workers with one XLA/BLAS thread
each. ``--default-threads`` also times two workers that keep XLA's default thread
pools (the oversubscription the single-threaded workers avoid).

Run: ``python experiments/bench_scipy_pool.py [--runs 96] [--default-threads]``
"""

from __future__ import annotations

import argparse
import contextlib
import time


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=96)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--default-threads", action="store_true")
    args = parser.parse_args(argv)

    import jaxbez  # noqa: F401  (float64)
    from jaxbez import reference, scenarios
    from jaxbez.reference import _batch

    scen = scenarios.generate(args.seed, args.runs, "paper")
    variants = [("1 process", 1, None), ("2 single-threaded workers", 2, None)]
    if args.default_threads:
        variants.append(("2 default-threaded workers", 2, contextlib.nullcontext))
    for label, processes, environment in variants:
        saved = _batch._worker_environment
        if environment is not None:
            _batch._worker_environment = environment
        try:
            start = time.perf_counter()
            results = reference.solve_scipy_batch(scen, processes=processes, progress=False)
            wall = time.perf_counter() - start
        finally:
            _batch._worker_environment = saved
        minimisation = sum(r.time_s for r in results)
        print(
            f"{label}: {wall:.1f} s wall, {minimisation:.1f} s in the minimisations, "
            f"{sum(r.success for r in results)}/{args.runs} successes",
            flush=True,
        )


if __name__ == "__main__":
    main()
