"""Fleets against the SLSQP reference: the same scenarios, both solvers, one run.

For each preset of ``--presets``, vehicle count of ``--sizes`` and kind of ``--kinds``,
``--batch`` scenarios (seed 0, the first of `experiments/fleet_scaling.py`'s draws) are
solved by jaxbez (the default `SolverConfig` with ``group_size`` set to the batch;
compiled first, then timed batched) and, one at a time, by
`jaxbez.reference.solve_scipy` (SLSQP, its defaults, the first call per shape compiled
first), each SLSQP run in a fresh process killed at ``--time-limit`` seconds (a run
that is killed counts as not finished). Both solvers' paths are checked by
`jaxbez.verify.verify`; reported per row: certified successes, SLSQP runs finished
within the limit, the median SLSQP time per scenario, the jaxbez time per scenario
batched, their ratio, and the median energy ratio SLSQP / jaxbez over the scenarios
both solved.

Usage:
    python experiments/fleet_reference.py [--sizes 3,8,16] [--presets crossing,swarm]
        [--kinds temporal] [--batch 2] [--time-limit 600]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

SLSQP_WORKER = r"""
import json, sys, time
import numpy as np
import jaxbez
from jaxbez import reference, verify
preset, m, kind, index = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
scen = jaxbez.scenarios.generate(0, index + 1, preset, num_vehicles=m, separation=kind)
one = scen[index]
reference.solve_scipy(one, maxiter=1)  # compiles the rows for this shape
result = reference.solve_scipy(one)
passed = bool(np.asarray(verify.verify(scen[index : index + 1], result.ctrl[None]).passed)[0])
print(json.dumps(dict(
    time_s=result.time_s, success=bool(result.success), verified=passed,
    energy=float(result.energy), status=int(result.status), iterations=int(result.iterations),
)))
"""


def _slsqp(preset, m, kind, index, limit):
    """One SLSQP run in a fresh process, or ``None`` if it did not finish in ``limit`` s."""
    command = [sys.executable, "-c", SLSQP_WORKER, preset, str(m), kind, str(index)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=limit, check=True)
    except subprocess.TimeoutExpired:
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def _jaxbez(preset, m, kind, batch):
    import jaxbez
    from jaxbez import verify

    scen = jaxbez.scenarios.generate(0, batch, preset, num_vehicles=m, separation=kind)
    config = jaxbez.SolverConfig(group_size=batch, batch_size=batch)
    jaxbez.solve(scen, config=config)  # compiles
    start = time.perf_counter()
    solution = jaxbez.solve(scen, config=config)
    wall = time.perf_counter() - start
    passed = np.asarray(verify.verify(scen, solution.ctrl).passed)
    success = np.asarray(solution.success)
    assert not np.any(success & ~passed), "a certified success that verify rejects"
    return wall / batch, success, np.asarray(solution.energy)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="3,8,16")
    parser.add_argument("--presets", default="crossing,swarm")
    parser.add_argument("--kinds", default="temporal")
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--time-limit", type=float, default=600.0)
    parser.add_argument("--json")
    args = parser.parse_args()
    machine = platform.processor() or platform.machine()
    print(f"# {os.cpu_count()} cores ({machine}), SLSQP time limit {args.time_limit:.0f} s")
    print(
        "| preset | m | kind | B | jaxbez certified | SLSQP finished | SLSQP certified "
        "| jaxbez batched per scenario (s) | SLSQP median per scenario (s) | time ratio "
        "SLSQP / jaxbez | energy ratio SLSQP / jaxbez |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    rows = []
    for preset in args.presets.split(","):
        for kind in args.kinds.split(","):
            for m in (int(x) for x in args.sizes.split(",")):
                per_scenario, success, energy = _jaxbez(preset, m, kind, args.batch)
                runs = [_slsqp(preset, m, kind, k, args.time_limit) for k in range(args.batch)]
                finished = [r for r in runs if r is not None]
                times = [r["time_s"] for r in finished]
                ok = [r is not None and r["success"] and r["verified"] for r in runs]
                both = [k for k in range(args.batch) if ok[k] and success[k]]
                energy_ratio = [runs[k]["energy"] / energy[k] for k in both]
                median = float(np.median(times)) if times else float("nan")
                row = dict(
                    preset=preset, m=m, kind=kind, batch=args.batch,
                    jaxbez_successes=int(success.sum()), slsqp_finished=len(finished),
                    slsqp_successes=int(sum(ok)), jaxbez_per_scenario_s=per_scenario,
                    slsqp_median_s=median, slsqp_runs=runs,
                    energy_ratio=float(np.median(energy_ratio)) if both else None,
                )  # fmt: skip
                rows.append(row)
                ratio = "-" if not times else f"{median / per_scenario:.0f}"
                energy_text = "-" if not both else f"{row['energy_ratio']:.4f}"
                limit = f"> {args.time_limit:.0f}" if not times else f"{median:.1f}"
                print(
                    f"| {preset} | {m} | {kind} | {args.batch} | {row['jaxbez_successes']} "
                    f"| {len(finished)} | {row['slsqp_successes']} | {per_scenario:.2f} "
                    f"| {limit} | {ratio} | {energy_text} |",
                    flush=True,
                )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
