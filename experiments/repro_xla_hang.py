"""A minimal reproducer of XLA:CPU's deadlock under concurrent batched factorisations.

Plain JAX, no jaxbez: two Python threads each call one jitted ``jnp.linalg.cholesky``
(or ``eigh``) of a ``(batch, n, n)`` stack of positive definite matrices, ``--calls``
times. With jaxlib 0.10.2 on a 2-CPU machine, ``--batch 128 --n 18`` wedges within a
second: every thread asleep, no error. The native stacks (``gdb -p PID -batch -ex
"thread apply all bt"``) show both of XLA's intra-op pool threads ("tf_XLAEigen") in
``jax::ParallelBatchMap -> absl::BlockingCounter::Wait`` under
``CholeskyFactorization::Kernel`` (``lapack_dpotrf_ffi``): the LAPACK kernel splits a
large batch over the intra-op pool and waits for the pieces on a pool thread, and with
every pool thread such a waiter the pieces never run. Smaller batches are not split and
never hang; one thread alone never hangs.

The script reports ``ok`` (with the time) or ``HANG`` (the process used no CPU time for
``--quiet-seconds`` while the calls were pending) and exits with 0 or 3; a hung run
leaves its threads wedged, so it exits with ``os._exit``.

Measured (jaxlib 0.10.2, 2 CPUs, cholesky): n = 18: batch 64, 96, 102 ok; 110, 128,
256, 512 hang. n = 36: 16 ok, 32 hangs. n = 72: 4 ok, 8 hangs. n = 100: 3 ok, 4 hangs.
n = 600: 1 ok, 2 hangs. eigh, n = 18: 64 ok, 512 hangs. svd, LU solve and triangular
solve of (512, 18, 18): ok. ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false`` and
``jax_cpu_enable_async_dispatch=False`` do not prevent it.

Usage:
    python experiments/repro_xla_hang.py [--op cholesky|eigh] [--batch 128] [--n 18]
        [--threads 2] [--calls 200] [--quiet-seconds 3]
"""

from __future__ import annotations

import argparse
import os
import threading
import time

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--op", choices=("cholesky", "eigh"), default="cholesky")
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--n", type=int, default=18)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--quiet-seconds", type=float, default=3.0)
    args = parser.parse_args()
    jax.config.update("jax_enable_x64", True)
    rng = np.random.default_rng(0)
    m = rng.normal(size=(args.batch, args.n, args.n))
    matrices = m @ np.swapaxes(m, 1, 2) / args.n + np.eye(args.n)
    op = jnp.linalg.cholesky if args.op == "cholesky" else (lambda a: jnp.linalg.eigh(a)[0])
    fn = jax.jit(op)
    jax.block_until_ready(fn(matrices))  # compiled once, on this thread

    def run():
        for _ in range(args.calls):
            jax.block_until_ready(fn(matrices))

    threads = [threading.Thread(target=run, daemon=True) for _ in range(args.threads)]
    label = (
        f"{args.op} ({args.batch}, {args.n}, {args.n}) on {args.threads} threads, "
        f"jax {jax.__version__}, jaxlib {jaxlib.__version__}, {os.cpu_count()} CPUs:"
    )
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    cpu = time.process_time()
    while any(thread.is_alive() for thread in threads):
        time.sleep(args.quiet_seconds)
        used, cpu = time.process_time() - cpu, time.process_time()
        if used < 0.01 and any(thread.is_alive() for thread in threads):
            print(label, f"HANG (no CPU time for {args.quiet_seconds:g} s)", flush=True)
            os._exit(3)
    print(label, f"ok ({time.perf_counter() - start:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
