"""Where a fleet's solve spends its time: the screen, the iterations, the final check.

For ``--preset`` with ``--vehicles`` and ``--separation``, ``--batch`` scenarios (seed
0) are solved by `jaxbez.solve` (default `SolverConfig`, ``group_size`` set to the
batch; after one call that compiles everything) and its parts are timed alone,
compiled, each the median of ``--repeats`` calls: the clearance screen
(`jaxbez.feasibility.clearance_bound`), the certified final check of the returned
points (`jaxbez.solver.certify`, what ``success`` is), and the whole solve; the
iterations are the rest. For one iteration's parts, see
`experiments/profile_step.py` (same options).

Usage:
    python experiments/fleet_profile.py [--preset swarm] [--vehicles 100]
        [--separation temporal] [--batch 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxbez
from jaxbez import feasibility


def _median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="swarm")
    parser.add_argument("--vehicles", type=int, default=100)
    parser.add_argument("--separation", default="temporal")
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scen = jaxbez.scenarios.generate(
        0, args.batch, args.preset, num_vehicles=args.vehicles, separation=args.separation
    )
    config = jaxbez.SolverConfig(group_size=args.batch, batch_size=args.batch)
    solution = jaxbez.solve(scen, config=config)  # compiles
    parts = {
        "whole solve": lambda: jaxbez.solve(scen, config=config).ctrl,
        "clearance screen": lambda: feasibility.clearance_bound(scen).bound,
        "final check": lambda: jaxbez.solver.certify(solution.free, scen)[0],
    }
    for name in ("clearance screen", "final check"):
        parts[name]()  # compiles
    times = {name: _median_s(fn, args.repeats) for name, fn in parts.items()}
    times["iterations (the rest)"] = (
        times["whole solve"] - times["clearance screen"] - times["final check"]
    )
    iterations = np.asarray(solution.inner_iterations)
    print(
        f"{args.preset}, m = {args.vehicles}, {args.separation}, B = {args.batch}, "
        f"iterations {iterations.tolist()}; seconds per scenario (median of {args.repeats})"
    )
    for name, seconds in times.items():
        share = 100.0 * seconds / times["whole solve"]
        print(f"{name:24s} {seconds / args.batch:8.3f}  {share:5.1f} %")


if __name__ == "__main__":
    main()
