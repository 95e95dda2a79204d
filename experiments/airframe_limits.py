"""The paper preset solved under airframe limits: success, cost, which limit binds.

For each limit of a grid (one kind at a time: climb angle, turn rate, load factor), the
same scenarios ``generate(seed, runs, "paper", <limit>=value)`` solved by ``jaxbez.solve``
(``--config``, default: the default config), every success re-checked by
`jaxbez.verify.verify`. Reported per limit: certified successes, proven infeasible
(a boundary velocity steeper than the climb limit, or the clearance screen), verifier
rejections of successes (must be 0), the median energy over the unlimited solve's on the
scenarios both solve, and the share of successes where the limit binds (a multiplier of
its rows above ``--active`` times the scenario's largest). With ``--reference N``, IPOPT
(`jaxbez.reference`) on the first ``N`` scenarios of each limit: its verified successes,
and those that jaxbez missed (a solver failure rather than an infeasible scenario).

Usage:
    python experiments/airframe_limits.py [--runs 252] [--seed 0] [--reference 0]
        [--config "{'method': 'sqp'}"] [--json out.json] [--figure docs/airframe_limits.png]
"""

from __future__ import annotations

import argparse
import ast
import json
import time

import numpy as np

GRID = {  # argument: (values, the margin's field, to the printed unit, unit)
    "max_climb_angle": (np.deg2rad([10.0, 15.0, 20.0, 30.0, 45.0]), "climb", np.rad2deg, "deg"),
    "max_turn_rate": (np.deg2rad([1.0, 1.5, 2.0, 3.0, 6.0]), "turn_rate", np.rad2deg, "deg/s"),
    "max_load_factor": (np.array([1.01, 1.02, 1.05, 1.1]), "load_factor", lambda x: x, ""),
}


def run_limit(jaxbez, base, plain, name, value, config, active, reference):
    scenarios = base.replace(**{name: value})
    start = time.perf_counter()
    solution = jaxbez.solve(scenarios, config=config)
    seconds = time.perf_counter() - start
    check = jaxbez.verify.verify(scenarios, solution.ctrl)
    success = np.asarray(solution.success)
    passed = np.asarray(check.passed)
    binds = jaxbez.analysis.binding_blocks(scenarios, solution, active=active)[GRID[name][1]]
    common = success & np.asarray(plain.success)
    ratio = np.asarray(solution.energy)[common] / np.asarray(plain.energy)[common]
    row = dict(
        limit=name,
        value=float(value),
        runs=len(success),
        certified=int(success.sum()),
        infeasible=int((np.asarray(solution.status) == int(jaxbez.Status.INFEASIBLE)).sum()),
        rejected=int((success & ~passed).sum()),
        energy_ratio_median=float(np.median(ratio)) if ratio.size else float("nan"),
        energy_ratio_p90=float(np.percentile(ratio, 90)) if ratio.size else float("nan"),
        binding=float(np.mean(binds[success])) if success.any() else float("nan"),
        seconds=seconds,
    )
    if reference:
        results = jaxbez.reference.solve_scipy_batch(
            scenarios[:reference], method="ipopt", progress=False
        )
        found = np.array([r.success for r in results])
        ctrl = np.stack([np.asarray(r.ctrl) for r in results])
        found &= np.asarray(jaxbez.verify.verify(scenarios[:reference], ctrl).passed)
        row.update(
            reference_runs=reference,
            reference_certified=int(found.sum()),
            reference_only=int((found & ~success[:reference]).sum()),
            jaxbez_only=int((~found & success[:reference]).sum()),
        )
    return row


def figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(11, 6), sharey="row", constrained_layout=True)
    for k, (name, (_, _, unit_of, unit)) in enumerate(GRID.items()):
        mine = [r for r in rows if r["limit"] == name]
        x = [unit_of(r["value"]) for r in mine]
        axes[0, k].plot(x, [r["certified"] / r["runs"] for r in mine], "o-", label="certified")
        axes[0, k].plot(
            x, [r["infeasible"] / r["runs"] for r in mine], "s--", label="proven infeasible"
        )
        axes[0, k].plot(x, [r["binding"] for r in mine], "^:", label="limit binds (of successes)")
        axes[1, k].plot(x, [r["energy_ratio_median"] for r in mine], "o-", label="median")
        axes[1, k].plot(x, [r["energy_ratio_p90"] for r in mine], "s--", label="90th percentile")
        label = name.removeprefix("max_").replace("_", " ") + (
            f" limit ({unit})" if unit else " limit"
        )
        axes[1, k].set_xlabel(label)
        for ax in axes[:, k]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("share of scenarios")
    axes[1, 0].set_ylabel("energy / energy without the limit")
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    fig.suptitle(
        f"The paper preset ({rows[0]['runs']} scenarios) under one airframe limit at a time"
    )
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=252)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reference", type=int, default=0)
    parser.add_argument("--active", type=float, default=1e-6)
    parser.add_argument("--config", default="{}")
    parser.add_argument("--json")
    parser.add_argument("--figure")
    args = parser.parse_args()

    import jaxbez
    import jaxbez.analysis  # subpackages that jaxbez does not import
    import jaxbez.reference

    config = jaxbez.SolverConfig(**ast.literal_eval(args.config))
    base = jaxbez.scenarios.generate(args.seed, args.runs, "paper")
    plain = jaxbez.solve(base, config=config)
    print(f"without limits: {int(plain.success.sum())} of {args.runs} certified")
    print(
        "| limit | value | certified | proven infeasible | verify rejections | "
        "energy ratio, median / 90th pct | binds | time (s) |"
        + (" IPOPT | only IPOPT |" if args.reference else "")
    )
    print("|---|---|---|---|---|---|---|---|" + ("---|---|" if args.reference else ""))
    rows = []
    for name, (values, _, unit_of, unit) in GRID.items():
        for value in values:
            row = run_limit(jaxbez, base, plain, name, value, config, args.active, args.reference)
            rows.append(row)
            line = (
                f"| {name} | {unit_of(value):.4g} {unit} | {row['certified']} | "
                f"{row['infeasible']} | {row['rejected']} | {row['energy_ratio_median']:.3f} / "
                f"{row['energy_ratio_p90']:.3f} | {100 * row['binding']:.0f} % | "
                f"{row['seconds']:.1f} |"
            )
            if args.reference:
                line += (
                    f" {row['reference_certified']} of {row['reference_runs']} | "
                    f"{row['reference_only']} |"
                )
            print(line, flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(runs=args.runs, seed=args.seed, rows=rows), f, indent=1)
    if args.figure:
        figure(rows, args.figure)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
