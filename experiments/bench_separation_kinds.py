"""Spatial against temporal separation on the same scenarios: successes, statuses, time.

For each case (a preset, a vehicle count and a batch size), the same draws are solved
with ``separation="spatial"`` (the paper's) and ``"temporal"``, alternating, with the
default `SolverConfig` (or ``--method``). Reported per case and kind: the certified
successes, how many of them `jaxbez.verify.verify` rejects (it must be 0), the proven
infeasible (the screen), the statuses, the median iterations of the attempted
scenarios, the first call (compilation included) and the median of ``--repeats``
further calls (compiled), and the temporal/spatial ratio of those medians. Compare
with the machine's own runs only.

Usage:
    python experiments/bench_separation_kinds.py [--repeats 3] [--method augmented-lagrangian]
        [--cases paper:3:64,crossing:4:16,crossing:8:16,swarm:8:16]
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import statistics
import time

import jax
import numpy as np

import jaxbez
from jaxbez import Status, scenarios, verify

KINDS = ("spatial", "temporal")


def _case(text: str) -> tuple[str, int, int]:
    preset, vehicles, batch = text.split(":")
    return preset, int(vehicles), int(batch)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", default="paper:3:64,crossing:4:16,crossing:8:16,swarm:8:16")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--method", default="augmented-lagrangian")
    args = parser.parse_args()
    config = jaxbez.SolverConfig(method=args.method)
    machine = platform.processor() or platform.machine()
    print(f"# {os.cpu_count()} cores ({machine}), jax {jax.__version__}, {args.method}")
    print(
        "| case | kind | certified successes | rejected by verify | proven infeasible "
        "| statuses | median iterations | first call (s) | median call (s) | temporal / spatial |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for preset, vehicles, batch in map(_case, args.cases.split(",")):
        batches = {
            kind: scenarios.generate(0, batch, preset, num_vehicles=vehicles, separation=kind)
            for kind in KINDS
        }
        first, times, solutions = {}, collections.defaultdict(list), {}
        for repeat in range(args.repeats + 1):
            for kind in KINDS:  # alternating, so that load changes hit both alike
                start = time.perf_counter()
                solution = jaxbez.solve(batches[kind], config=config)
                seconds = time.perf_counter() - start
                if repeat == 0:
                    first[kind], solutions[kind] = seconds, solution
                else:
                    times[kind].append(seconds)
        medians = {kind: statistics.median(times[kind]) for kind in KINDS}
        for kind in KINDS:
            solution, scen = solutions[kind], batches[kind]
            success = np.asarray(solution.success)
            passed = np.asarray(verify.verify(scen, solution.ctrl).passed)
            status = np.asarray(solution.status)
            counts = collections.Counter(Status(int(s)).name.lower() for s in status)
            attempted = status != int(Status.INFEASIBLE)
            iterations = np.asarray(solution.inner_iterations)[attempted]
            ratio = f"{medians['temporal'] / medians['spatial']:.2f}" if kind == "temporal" else ""
            print(
                f"| {preset}, m = {vehicles}, B = {batch} | {kind} | {success.sum()} / {batch} "
                f"| {int(np.sum(success & ~passed))} | {counts.get('infeasible', 0)} "
                f"| {', '.join(f'{k} {v}' for k, v in sorted(counts.items()))} "
                f"| {np.median(iterations) if iterations.size else float('nan'):.0f} "
                f"| {first[kind]:.1f} | {medians[kind]:.2f} | {ratio} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
