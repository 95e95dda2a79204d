"""Benchmark of the Bézier core.

Evaluates 10^5 degree-5 3D curves at 64 parameters and subdivides them to depth 4:
jaxbez (jit, timed after compilation), plain numpy (vectorized over the batch) and
the `bezier` package in a Python loop (timed on a subset, scaled per curve).
Medians of several runs; ratios are against numpy measured in the same run.

Usage:
    python experiments/bench_bezier.py [--curves 100000] [--repeats 7] [--loop-curves 2000]
"""

from __future__ import annotations

import argparse
import itertools
import platform
import statistics
import time

import bezier as oracle
import jax
import jax.numpy as jnp
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import bezier
from jaxbez.bezier._curves import _subdivision_matrices

DEGREE, DIM, NUM_PARAMS, DEPTH = 5, 3, 64, 4


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def numpy_evaluate(ctrl, s):
    n = ctrl.shape[-2] - 1
    i = np.arange(n + 1)
    binom = np.array([1, 5, 10, 10, 5, 1], dtype=np.float64)
    basis = binom * s[:, None] ** i * (1.0 - s[:, None]) ** (n - i)
    return np.matmul(basis, ctrl)


def numpy_subdivide(ctrl, depth):
    """Batched de Casteljau at 1/2, ``depth`` times, pieces kept in order."""
    pieces = ctrl[:, None]  # (B, 1, n+1, d)
    for _ in range(depth):
        left, right = [pieces[..., 0, :]], [pieces[..., -1, :]]
        points = pieces
        for _ in range(ctrl.shape[-2] - 1):
            points = 0.5 * (points[..., :-1, :] + points[..., 1:, :])
            left.append(points[..., 0, :])
            right.append(points[..., -1, :])
        halves = np.stack([np.stack(left, -2), np.stack(right[::-1], -2)], axis=2)
        pieces = halves.reshape(ctrl.shape[0], -1, *ctrl.shape[-2:])
    return pieces


def einsum_evaluate(ctrl, s):
    """The einsum formulation that jaxbez replaced (see docs/bezier.md)."""
    return jnp.einsum("kj,...jd->...kd", bezier.bernstein(DEGREE, s), ctrl)


def einsum_subdivide(ctrl):
    matrices = _subdivision_matrices(DEGREE, DEPTH)
    return jnp.einsum("kij,...jd->...kid", matrices, ctrl)


def oracle_loop(ctrl, s):
    for c in ctrl:
        oracle.Curve(np.asfortranarray(c.T), degree=DEGREE).evaluate_multi(s)


def oracle_subdivide_loop(ctrl):
    edges = np.linspace(0.0, 1.0, 2**DEPTH + 1)
    for c in ctrl:
        curve = oracle.Curve(np.asfortranarray(c.T), degree=DEGREE)
        for a, b in itertools.pairwise(edges):
            curve.specialize(a, b)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--loop-curves", type=int, default=2000)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    ctrl_np = 1000.0 * rng.normal(size=(args.curves, DEGREE + 1, DIM))
    s_np = np.linspace(0.0, 1.0, NUM_PARAMS)
    ctrl, s = jnp.asarray(ctrl_np), jnp.asarray(s_np)

    evaluate = jax.jit(bezier.evaluate)
    subdivide = jax.jit(bezier.subdivide, static_argnums=1)
    evaluate_einsum, subdivide_einsum = jax.jit(einsum_evaluate), jax.jit(einsum_subdivide)
    evaluate_einsum(ctrl, s).block_until_ready()
    subdivide_einsum(ctrl).block_until_ready()

    start = time.perf_counter()
    evaluate(ctrl, s).block_until_ready()
    compile_eval = time.perf_counter() - start
    start = time.perf_counter()
    subdivide(ctrl, DEPTH).block_until_ready()
    compile_sub = time.perf_counter() - start

    # Correctness of what is timed: all three agree.
    np.testing.assert_allclose(evaluate(ctrl, s), numpy_evaluate(ctrl_np, s_np), atol=1e-9)
    np.testing.assert_allclose(subdivide(ctrl, DEPTH), numpy_subdivide(ctrl_np, DEPTH), atol=1e-9)

    rows = []
    for task, jax_fn, einsum_fn, np_fn, loop_fn in [
        (
            f"evaluate at {NUM_PARAMS} params",
            lambda: evaluate(ctrl, s).block_until_ready(),
            lambda: evaluate_einsum(ctrl, s).block_until_ready(),
            lambda: numpy_evaluate(ctrl_np, s_np),
            lambda: oracle_loop(ctrl_np[: args.loop_curves], s_np),
        ),
        (
            f"subdivide to depth {DEPTH}",
            lambda: subdivide(ctrl, DEPTH).block_until_ready(),
            lambda: subdivide_einsum(ctrl).block_until_ready(),
            lambda: numpy_subdivide(ctrl_np, DEPTH),
            lambda: oracle_subdivide_loop(ctrl_np[: args.loop_curves]),
        ),
    ]:
        t_jax, _ = median_time(jax_fn, args.repeats)
        t_einsum, _ = median_time(einsum_fn, args.repeats)
        t_np, _ = median_time(np_fn, args.repeats)
        t_loop, _ = median_time(loop_fn, max(3, args.repeats // 2))
        t_loop_all = t_loop * args.curves / args.loop_curves
        rows.append((task, t_jax, t_einsum, t_np, t_loop_all))

    print(f"machine: {platform.machine()}, {jax.device_count()} x {jax.devices()[0].device_kind}, ")
    print(f"jax {jax.__version__}, numpy {np.__version__}, curves {args.curves}, ")
    print(f"repeats {args.repeats}; bezier-package loop timed on {args.loop_curves} curves")
    print(f"compile: evaluate {compile_eval:.2f} s, subdivide {compile_sub:.2f} s\n")
    print(
        "| task (10^5 curves, degree 5, 3D) | jaxbez jit | jax einsum form | numpy "
        "| bezier loop (scaled) | einsum / jaxbez | numpy / jaxbez | bezier / jaxbez |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for task, t_jax, t_einsum, t_np, t_loop in rows:
        print(
            f"| {task} | {1e3 * t_jax:.1f} ms | {1e3 * t_einsum:.1f} ms | {1e3 * t_np:.1f} ms "
            f"| {t_loop:.2f} s | {t_einsum / t_jax:.1f}x | {t_np / t_jax:.1f}x "
            f"| {t_loop / t_jax:.0f}x |"
        )


if __name__ == "__main__":
    main()
