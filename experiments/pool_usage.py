"""Where a pooled jaxbez.solve spends its time and its lane-iterations.

On ``generate(seed, B, "paper")`` (a second call, after compilation), for the default
config and for ``screen=False``: the wall time of the loop's segments, of the repair's
cold checks, of the final certified check and of the screen; the lane-iterations the
segments ran against the iterations the instances used; and the mean inner iterations
by status. For ``screen=False``, the share of all iterations spent on the scenarios
that ``feasibility.clearance_bound`` proves infeasible.

The timings wrap the solver's kernels (``jaxbez.solver._kernel.compiled_segment``,
``compiled_start``, ``compiled_check``, ``certification.finish``, ``driver.screen``);
they are a diagnostic, not an API.

Usage:
    python experiments/pool_usage.py [--batch 4096] [--lanes 256] [--seed 0] [VARIANT ...]

Each VARIANT is a dict of SolverConfig fields (default: ``"{}" "{'screen': False}"``).
"""

from __future__ import annotations

import argparse
import ast
import collections
import time

import jax
import numpy as np

import jaxbez
from jaxbez import feasibility, scenarios
from jaxbez.solver import SolverConfig, Status
from jaxbez.solver import _certification as certification
from jaxbez.solver import _driver as driver
from jaxbez.solver import _kernel as kernel

SECONDS = collections.defaultdict(float)
LANE_ITERATIONS = [0]


def timed(name, fn):
    def run(*args, **kwargs):
        start = time.perf_counter()
        out = jax.block_until_ready(fn(*args, **kwargs))
        SECONDS[name] += time.perf_counter() - start
        return out

    return run


def instrument():
    """Wraps the solver's internals so that every call is timed and counted."""
    segment_of, check_of = kernel.compiled_segment, kernel.compiled_check
    start_of = kernel.compiled_start

    def segment_wrapped(key):
        segment = segment_of(key)

        def counted(state, x0, scenario):
            # An upper bound per call: one group, for a whole segment.
            LANE_ITERATIONS[0] += key.group_size * key.segment_steps
            return timed("segments", segment)(state, x0, scenario)

        return counted

    kernel.compiled_segment = segment_wrapped
    kernel.compiled_start = lambda key: timed("lane starts", start_of(key))
    kernel.compiled_check = lambda key: timed("repair checks", check_of(key))
    certification.finish = timed("final certified check", certification.finish)
    driver.screen = timed("screen", driver.screen)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--lanes", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "variants",
        nargs="*",
        default=["{}", "{'screen': False}"],
        help="dicts of SolverConfig fields (default: the default config, then screen=False)",
    )
    args = parser.parse_args()
    scen = scenarios.generate(args.seed, args.batch, "paper")
    proven = feasibility.clearance_bound(scen).bound < np.asarray(scen.min_separation)
    configs = [SolverConfig(batch_size=args.lanes, **ast.literal_eval(v)) for v in args.variants]
    instrument()
    for label, cfg in zip(args.variants, configs, strict=True):
        jaxbez.solve(scen[: args.lanes], config=cfg)  # compile
        SECONDS.clear()
        LANE_ITERATIONS[0] = 0
        start = time.perf_counter()
        out = jaxbez.solve(scen, config=cfg)
        total = time.perf_counter() - start
        used = np.asarray(out.inner_iterations)
        status = np.asarray(out.status)
        print(
            f"\n{label}: {total:.1f} s, success {float(np.mean(out.success)):.4f}, "
            f"mean inner iterations {used.mean():.1f}"
        )
        for name, seconds in SECONDS.items():
            print(f"  {name}: {seconds:.1f} s")
        ran = LANE_ITERATIONS[0]
        print(
            f"  lane-iterations run (at most) {ran}, used {used.sum()} "
            f"({100 * (1 - used.sum() / ran):.0f} % idle)"
        )
        for code in Status:
            mask = status == code
            if mask.any():
                print(
                    f"  {code.name}: {mask.sum()} runs, mean inner iterations "
                    f"{used[mask].mean():.1f}"
                )
        if not cfg.screen:
            print(
                f"  proven infeasible: {proven.mean():.3f} of the runs, "
                f"{used[proven].sum() / used.sum():.3f} of the iterations"
            )


if __name__ == "__main__":
    main()
