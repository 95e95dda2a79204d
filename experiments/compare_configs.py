"""Compare SolverConfig variants on the same paper scenarios (success, time, statuses).

Each variant is a Python dict of SolverConfig fields. Times are a second call (after
compilation) on the default pool of lanes (``batch_size``). Every variant after the
first is compared with the first on the same scenarios: who succeeds, and the relative
cost on the common successes.

Usage:
    python experiments/compare_configs.py [--batch 8] [--seed 0] "{}" "{'inner': 'lbfgs'}"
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
    args = parser.parse_args()
    scen = scenarios.generate(args.seed, args.batch, "paper")
    first = None
    for text in args.variants:
        config = SolverConfig(**ast.literal_eval(text))
        jax.block_until_ready(jaxbez.solve(scen, config=config))  # compile
        start = time.perf_counter()
        out = jax.block_until_ready(jaxbez.solve(scen, config=config))
        elapsed = time.perf_counter() - start
        status = collections.Counter(Status(int(s)).name for s in np.asarray(out.status))
        print(
            f"{text}: success {int(out.success.sum())}/{args.batch}, "
            f"{1e3 * elapsed / args.batch:.1f} ms/scenario, median inner/outer iterations "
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
