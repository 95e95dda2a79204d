"""Compare SolverConfig variants on the same paper scenarios (success, time, statuses).

Each variant is a Python dict of SolverConfig fields. Times are calls after compilation
(all variants compiled first; with ``--repeats N``, N calls each, alternating between the
variants, median and range) on the default pool of lanes (``batch_size``): wall time, and
the process's CPU time over all threads, which other tenants of a shared machine disturb
less. Every variant after the first is compared with the first on the same scenarios:
who succeeds, and the relative cost on the common successes.

Usage:
    python experiments/compare_configs.py [--batch 8] [--seed 0] [--preset paper]
        [--overrides "{'num_vehicles': 16}"] [--repeats 1] "{}" "{'method': 'sqp'}"
"""

from __future__ import annotations

import argparse
import ast
import collections
import time

import jax
import numpy as np

import jaxbez
from jaxbez import scenarios
from jaxbez.solver import SolverConfig, Status


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("variants", nargs="+", help="dicts of SolverConfig fields")
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="paper")
    parser.add_argument(
        "--overrides",
        default="{}",
        help="dict of scenarios.generate overrides, e.g. \"{'num_vehicles': 16}\"",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="timed calls per variant, alternating between the variants",
    )
    args = parser.parse_args()
    scen = scenarios.generate(
        args.seed, args.batch, args.preset, **ast.literal_eval(args.overrides)
    )
    configs = [SolverConfig(**ast.literal_eval(text)) for text in args.variants]
    for config in configs:
        jax.block_until_ready(jaxbez.solve(scen, config=config))  # compile
    seconds = [[] for _ in configs]
    cpu_seconds = [[] for _ in configs]
    outs = [None] * len(configs)
    for _ in range(args.repeats):
        for k, config in enumerate(configs):
            start, cpu_start = time.perf_counter(), time.process_time()
            outs[k] = jax.block_until_ready(jaxbez.solve(scen, config=config))
            seconds[k].append(time.perf_counter() - start)
            cpu_seconds[k].append(time.process_time() - cpu_start)
    first = None
    for text, out, times, cpu in zip(args.variants, outs, seconds, cpu_seconds, strict=True):
        status = collections.Counter(Status(int(s)).name for s in np.asarray(out.status))
        times_ms = 1e3 * np.array(times) / args.batch
        spread = f" ({times_ms.min():.1f}-{times_ms.max():.1f})" if len(times) > 1 else ""
        cpu_ms = 1e3 * np.array(cpu) / args.batch
        cpu_spread = f" ({cpu_ms.min():.1f}-{cpu_ms.max():.1f})" if len(cpu) > 1 else ""
        print(
            f"{text}: success {int(out.success.sum())}/{args.batch}, "
            f"{np.median(times_ms):.1f}{spread} ms/scenario (CPU time, all threads: "
            f"{np.median(cpu_ms):.1f}{cpu_spread}), median inner/outer iterations "
            f"{np.median(out.inner_iterations):.0f}/{np.median(out.outer_iterations):.0f}, "
            f"mean inner {np.mean(out.inner_iterations):.1f}, "
            f"max violation "
            f"{float(out.max_violation.max()):.3g}, {dict(status)}",
            flush=True,
        )
        success, cost = np.asarray(out.success), np.asarray(out.cost)
        if first is None:
            first = success, cost
        else:
            both = success & first[0]
            relative = (cost[both] - first[1][both]) / first[1][both]
            print(
                f"    against the first: both succeed {both.sum()}, only this "
                f"{(success & ~first[0]).sum()}, only the first {(first[0] & ~success).sum()}; "
                f"relative cost median {np.median(relative):.2e}, 90th percentile "
                f"{np.percentile(relative, 90):.2e}, max {relative.max():.2e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
