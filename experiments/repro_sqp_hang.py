"""The SQP method's deadlock inside one compiled call, on a batched fleet.

Solves ``--batch`` scenarios of the ``crossing`` preset (``--vehicles`` vehicles, temporal
separation) with ``SolverConfig(method="sqp", group_size=batch)``, ``--runs`` times, each
in a fresh process with ``JAXBEZ_THREADS`` (default 1: one compiled call at a time) and
the watchdog off, under a time limit of ``--limit`` seconds; prints per run ``ok`` (with
the time) or ``HANG``. With jaxlib 0.10.2 on 2 CPUs, 16 vehicles and 4 scenarios hang in
most runs; ``--batch 1`` (batch 1: the LAPACK kernel does not split) does not. While one
hangs, ``gdb -p PID -batch -ex "thread apply all bt"`` shows both of XLA's pool threads
in ``ParallelBatchMap -> BlockingCounter::Wait`` under ``CholeskyFactorization::Kernel``.

Usage:
    python experiments/repro_sqp_hang.py [--vehicles 16] [--batch 4] [--runs 3]
        [--limit 120] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

WORKER = r"""
import sys
import jaxbez
m, batch = int(sys.argv[1]), int(sys.argv[2])
scen = jaxbez.scenarios.generate(0, batch, "crossing", num_vehicles=m, separation="temporal")
jaxbez.solve(scen, config=jaxbez.SolverConfig(method="sqp", group_size=batch, batch_size=batch))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--vehicles", type=int, default=16)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--limit", type=float, default=120.0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    env = dict(os.environ, JAXBEZ_THREADS=str(args.threads), JAXBEZ_WATCHDOG_SECONDS="0")
    command = [sys.executable, "-c", WORKER, str(args.vehicles), str(args.batch)]
    for run in range(1, args.runs + 1):
        start = time.perf_counter()
        try:
            done = subprocess.run(command, env=env, capture_output=True, timeout=args.limit)
        except subprocess.TimeoutExpired:
            print(f"run {run}: HANG (no result in {args.limit:g} s)", flush=True)
            continue
        verdict = "ok" if done.returncode == 0 else f"failed (exit {done.returncode})"
        print(f"run {run}: {verdict} in {time.perf_counter() - start:.1f} s", flush=True)


if __name__ == "__main__":
    main()
