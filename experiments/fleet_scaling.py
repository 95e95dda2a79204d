"""Fleets: certified successes and solve time against the number of vehicles.

For each preset of ``--presets``, each vehicle count of ``--sizes`` and each kind of
separation of ``--kinds``, one fresh process (so that its peak memory is its own): draws
``--batch`` scenarios (seed 0; ``--batch-large`` from 64 vehicles on), solves them once
batched (the first call, compilation included), again batched (compiled), and the first
of them alone (compiled, a batch of one; whether that one is a certified success). The
solver is the default `SolverConfig` but for ``group_size``, set to the batch (the
default 64 lanes would compute 64 instances for every few), the method and
``--pair-slots`` (``SolverConfig.pair_slots``: 0, the default, is automatic; a number at least
``m (m-1) / 2`` gives every pair a slot, no culling). Reported: the certified successes,
those `jaxbez.verify.verify` rejects (must be 0), the proven infeasible, the statuses,
the median iterations, the times, the peak resident memory of the process, and per
preset and kind the growth exponent of the batched time per scenario against m (least
squares on log-log from m = 16 on). ``--methods`` takes several methods: each cell then
runs them back to back (in the order given), and the table has a column with the
batched time per scenario of each method over the first one's, measured in the same
cell. A cell whose worker stopped with `HangError` (XLA's CPU deadlock, see
`jaxbez._threads`) is run again with ``JAXBEZ_THREADS=1`` and marked. Writes the table
to stdout and, with ``--json``, the rows to a file.

Usage:
    python experiments/fleet_scaling.py [--sizes 3,8,16,32,64,100]
        [--presets crossing,swarm] [--kinds spatial,temporal] [--batch 4]
        [--batch-large 2] [--methods augmented-lagrangian[,sqp]] [--pair-slots 0]
        [--json docs/fleet_scaling.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

import numpy as np

WORKER = r"""
import json, resource, sys, time
import numpy as np
import jaxbez
from jaxbez import Status, verify
preset, kind, method = sys.argv[1], sys.argv[3], sys.argv[5]
m, batch, slots = int(sys.argv[2]), int(sys.argv[4]), int(sys.argv[6])
scen = jaxbez.scenarios.generate(0, batch, preset, num_vehicles=m, separation=kind)
config = jaxbez.SolverConfig(method=method, group_size=batch, batch_size=batch, pair_slots=slots)
alone = jaxbez.SolverConfig(method=method, group_size=1, batch_size=1, pair_slots=slots)
start = time.perf_counter(); solution = jaxbez.solve(scen, config=config)
first = time.perf_counter() - start
start = time.perf_counter(); jaxbez.solve(scen, config=config)
batched = time.perf_counter() - start
jaxbez.solve(scen[:1], config=alone)  # compiles the batch of one
start = time.perf_counter(); one = jaxbez.solve(scen[:1], config=alone)
single = time.perf_counter() - start
status = np.asarray(solution.status)
success = np.asarray(solution.success)
passed = np.asarray(verify.verify(scen, solution.ctrl).passed)
attempted = status != int(Status.INFEASIBLE)
iterations = np.asarray(solution.inner_iterations)[attempted]
print(json.dumps(dict(
    preset=preset, m=m, kind=kind, batch=batch, successes=int(success.sum()),
    rejected=int(np.sum(success & ~passed)), infeasible=int(np.sum(~attempted)),
    statuses={s.name.lower(): int(np.sum(status == s)) for s in Status if np.any(status == s)},
    iterations=float(np.median(iterations)) if iterations.size else None,
    first_s=first, batched_s=batched, per_scenario_s=batched / batch, alone_s=single,
    alone_success=bool(one.success[0]), method=method,
    peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
)))
"""


def _exponent(rows) -> float:
    """The slope of log(batched time per scenario) against log(m), from m = 16 on."""
    points = [(r["m"], r["per_scenario_s"]) for r in rows if r["m"] >= 16]
    if len(points) < 2:
        return float("nan")
    m, t = np.log(np.array(points)).T
    return float(np.polyfit(m, t, 1)[0])


def _cell(preset, m, kind, batch, method, pair_slots) -> dict:
    """One worker process; again with one thread for compiled calls after a `HangError`."""
    command = [
        sys.executable,
        "-c",
        WORKER,
        preset,
        str(m),
        kind,
        str(batch),
        method,
        str(pair_slots),
    ]
    for threads in (None, 1):
        env = dict(os.environ)
        if threads is not None:
            env["JAXBEZ_THREADS"] = str(threads)
        done = subprocess.run(command, capture_output=True, text=True, env=env)
        if done.returncode == 0:
            row = json.loads(done.stdout.strip().splitlines()[-1])
            return row | ({"threads": threads} if threads else {})
        error = (done.stderr.strip().splitlines() or ["?"])[-1]
        if "HangError" not in done.stderr:
            break
    return {"error": error}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="3,8,16,32,64,100")
    parser.add_argument("--presets", default="crossing,swarm")
    parser.add_argument("--kinds", default="spatial,temporal")
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--batch-large", type=int, default=2)
    parser.add_argument("--methods", "--method", default="augmented-lagrangian")
    parser.add_argument("--pair-slots", type=int, default=0)
    parser.add_argument("--json")
    args = parser.parse_args()
    machine = platform.processor() or platform.machine()
    slots = "automatic" if args.pair_slots == 0 else args.pair_slots
    methods = args.methods.split(",")
    print(f"# {os.cpu_count()} cores ({machine}), {args.methods}, pair_slots {slots}", flush=True)
    print(
        "| preset | m | kind | method | B | certified | rejected by verify | proven infeasible "
        "| statuses | median iterations | first call (s) | batched per scenario (s) "
        f"| time / {methods[0]} | alone (s) | alone certified | peak MB |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    rows = []
    for preset in args.presets.split(","):
        for kind in args.kinds.split(","):
            for m in (int(x) for x in args.sizes.split(",")):
                batch = args.batch if m < 64 else args.batch_large
                first = None
                for method in methods:
                    row = _cell(preset, m, kind, batch, method, args.pair_slots)
                    if "error" in row:  # reported, and the study goes on
                        print(
                            f"| {preset} | {m} | {kind} | {method} | {batch} | failed: "
                            f"{row['error']} |",
                            flush=True,
                        )
                        continue
                    rows.append(row)
                    first = row if method == methods[0] else first
                    ratio = (
                        "-"
                        if first is None
                        else f"{row['per_scenario_s'] / first['per_scenario_s']:.2f}"
                    )
                    statuses = ", ".join(f"{k} {v}" for k, v in row["statuses"].items())
                    iterations = "-" if row["iterations"] is None else f"{row['iterations']:.0f}"
                    marked = " (threads 1)" if row.get("threads") == 1 else ""
                    print(
                        f"| {preset} | {m} | {kind} | {method}{marked} | {batch} "
                        f"| {row['successes']} "
                        f"| {row['rejected']} | {row['infeasible']} | {statuses} | {iterations} "
                        f"| {row['first_s']:.1f} | {row['per_scenario_s']:.2f} | {ratio} "
                        f"| {row['alone_s']:.2f} | {'yes' if row['alone_success'] else 'no'} "
                        f"| {row['peak_mb']:.0f} |",
                        flush=True,
                    )
            for method in methods:
                same = [
                    r
                    for r in rows
                    if (r["preset"], r["kind"], r["method"]) == (preset, kind, method)
                ]
                print(f"<!-- {preset} {kind} {method}: growth exponent {_exponent(same):.2f} -->")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
