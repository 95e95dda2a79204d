"""Benchmark of jaxbez.distance: throughput and error of each method.

Pair sets (degree-5 curves in 3D, metres):
  random      control points ~ N(0, 1 km), second curve offset by N(0, 1 km)
  near-miss   paths over ~10 km passing 50-100 m apart: half side by side (formation
              flight, a long near-tie), half crossing with a 50-100 m vertical gap.

Methods: min_distance at tol 1e-3 m and 1e-6 m; separation at depths 1-4 (and the
certified estimate separation - margin); paper_min_distance with e_min = 60 m.
Errors are against min_distance at tol 1e-9 m (certified). Times are medians of
several runs after compilation. paper_min_distance is timed on the first
--paper-pairs pairs only (its exhaustive search is slow); its rate is per pair.

Usage:
    python experiments/bench_distance.py [--pairs 10000] [--repeats 3] [--paper-pairs 1000]
        [--plot docs/distance_benchmark.png]
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import distance

KM = 1000.0


def random_pairs(rng, num):
    a = KM * rng.normal(size=(num, 6, 3))
    b = KM * (rng.normal(size=(num, 6, 3)) + rng.normal(size=(num, 1, 3)))
    return a, b


def near_miss_pairs(rng, num):
    x = np.linspace(-5 * KM, 5 * KM, 6)
    a = np.zeros((num, 6, 3))
    a[..., 0] = x
    a[..., 1] = rng.normal(0.0, 300.0, (num, 6))
    a[..., 2] = rng.normal(0.0, 30.0, (num, 6))
    gap = rng.uniform(50.0, 100.0, num)
    b = a.copy()
    half = num // 2
    # Side by side: lateral offset plus small independent wiggles.
    b[:half, :, 1] += gap[:half, None] + rng.normal(0.0, 5.0, (half, 6))
    # Crossing at right angles, a vertical gap at the crossing.
    rot = b[half:].copy()
    rot[..., 0], rot[..., 1] = -a[half:, :, 1], a[half:, :, 0]
    rot[..., 2] = a[half:, :, 2] + gap[half:, None]
    b[half:] = rot
    return a, b


def timed(fn, repeats):
    jax.block_until_ready(fn())  # compile / warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run_set(name, a, b, repeats, paper_pairs):
    num = a.shape[0]
    reference = distance.min_distance(a, b, tol=1e-9, max_iterations=1000)
    ref = np.asarray(reference.upper)
    rows = []

    def record(method, seconds, estimate, certified=None, num=num):
        err = np.abs(np.asarray(estimate) - ref[: len(estimate)])
        row = dict(
            set=name,
            method=method,
            pairs_per_s=num / seconds,
            us_per_pair=1e6 * seconds / num,
            median_err=float(np.median(err)),
            max_err=float(np.max(err)),
            certified=certified,
        )
        rows.append(row)

    for tol in (1e-3, 1e-6):
        seconds = timed(lambda tol=tol: distance.min_distance(a, b, tol=tol), repeats)
        result = distance.min_distance(a, b, tol=tol)
        width = np.asarray(result.upper - result.lower)
        record(
            f"min_distance tol={tol:g}",
            seconds,
            result.upper,
            f"converged {np.mean(result.converged):.1%}, max width {width.max():.1e} m",
        )
    for depth in (1, 2, 3, 4):
        fn = jax.jit(lambda a, b, depth=depth: distance.separation(a, b, depth=depth))
        seconds = timed(lambda fn=fn: fn(a, b), repeats)
        sep = np.asarray(fn(a, b))
        margin = np.asarray(distance.separation_margin(a, b, depth=depth))
        ok = np.all(sep - margin <= ref + 1e-6) and np.all(sep + margin >= ref - 1e-6)
        record(
            f"separation depth={depth}",
            seconds,
            sep,
            f"median margin {np.median(margin):.2g} m, bound holds: {bool(ok)}",
        )
    pa, pb = a[:paper_pairs], b[:paper_pairs]
    seconds = timed(lambda: distance.paper_min_distance(pa, pb, 60.0), repeats)
    value = np.asarray(distance.paper_min_distance(pa, pb, 60.0)[0])
    record(
        "paper_min_distance e_min=60",
        seconds,
        value,
        f"not a bound; timed on {len(pa)} pairs",
        num=len(pa),
    )
    return rows, reference


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, name in zip(axes, ("random", "near-miss"), strict=True):
        for row in (r for r in rows if r["set"] == name):
            err = max(row["max_err"], 1e-12)
            ax.scatter(row["us_per_pair"], err, s=40)
            ax.annotate(
                row["method"],
                (row["us_per_pair"], err),
                fontsize=7,
                xytext=(4, 4),
                textcoords="offset points",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time per pair (us, 2-core CPU, batched)")
        ax.set_title(f"{name} pairs: worst error vs certified distance")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max |estimate - certified| (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--paper-pairs", type=int, default=1000)
    parser.add_argument("--plot", default="docs/distance_benchmark.png")
    args = parser.parse_args()
    rng = np.random.default_rng(0)

    rows = []
    for name, maker in (("random", random_pairs), ("near-miss", near_miss_pairs)):
        a, b = maker(rng, args.pairs)
        set_rows, reference = run_set(name, a, b, args.repeats, args.paper_pairs)
        rows += set_rows
        print(
            f"{name}: reference converged {np.mean(reference.converged):.1%}, "
            f"median iterations {np.median(reference.iterations):.0f}, "
            f"distance median {np.median(reference.upper):.1f} m"
        )
    print(f"\n{args.pairs} pairs per set, degree 5, 3D; jax {jax.__version__}\n")
    print("| set | method | pairs/s | us/pair | median error (m) | max error (m) | notes |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['set']} | {r['method']} | {r['pairs_per_s']:.0f} | {r['us_per_pair']:.1f} "
            f"| {r['median_err']:.1e} | {r['max_err']:.1e} | {r['certified']} |"
        )
    if args.plot:
        plot(rows, args.plot)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
