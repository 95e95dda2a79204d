"""Certified separation bounds on paper-preset paths: tightness and gradient cost.

For the line initial guesses of `paper` scenarios (3 vehicle pairs each), compares the
certified lower bounds of the path-to-path distance that the certified mode can
enforce, against the certified distance (`min_distance`, tol 1e-3 m):

* certified_separation, all segment pairs, depth 3 (the default of problem.constraints)
* pruned_certified_separation at depth 4 and 5, keep 16 and 32

Reports the shortfall (true distance - bound; never negative if the bound is sound),
median / 95th percentile / max / min, and the time of one jitted gradient of the
summed bound per scenario (median of 5, after compilation).

Usage:
    python experiments/bench_separation_bounds.py [--scenarios 256]
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import distance, problem, scenarios


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=256)
    args = parser.parse_args()
    scen = scenarios.generate(0, args.scenarios, "paper")
    ctrl = problem.control_points(problem.initial_guess(scen, "line"), scen)
    i, j = distance.pair_indices(3)
    a, b = ctrl[:, i], ctrl[:, j]
    true = np.asarray(distance.min_distance(a, b, tol=1e-3).upper)
    variants = [
        (
            "certified_separation, all pairs, depth 3",
            lambda a, b: distance.certified_separation(a, b, depth=3),
        ),
        (
            "pruned, depth 4, keep 16",
            lambda a, b: distance.pruned_certified_separation(a, b, depth=4, keep=16),
        ),
        (
            "pruned, depth 5, keep 16",
            lambda a, b: distance.pruned_certified_separation(a, b, depth=5, keep=16),
        ),
        (
            "pruned, depth 5, keep 32",
            lambda a, b: distance.pruned_certified_separation(a, b, depth=5, keep=32),
        ),
    ]
    print(f"{args.scenarios} paper scenarios (line guesses), 3 vehicle pairs each\n")
    print("| bound | shortfall median (m) | p95 | max | min | gradient (us/scenario) |")
    print("|---|---|---|---|---|---|")
    for name, fn in variants:
        value = np.asarray(jax.jit(fn)(a, b))
        grad = jax.jit(jax.grad(lambda a, b, fn=fn: fn(a, b).sum()))
        jax.block_until_ready(grad(a, b))
        times = []
        for _ in range(5):
            start = time.perf_counter()
            jax.block_until_ready(grad(a, b))
            times.append(time.perf_counter() - start)
        short = (true - value).ravel()
        print(
            f"| {name} | {np.median(short):.2f} | {np.percentile(short, 95):.2f} "
            f"| {short.max():.2f} | {short.min():.2e} "
            f"| {1e6 * statistics.median(times) / args.scenarios:.0f} |"
        )


if __name__ == "__main__":
    main()
