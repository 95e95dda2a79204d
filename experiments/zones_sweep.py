"""The ``zones`` preset swept over zone density and turn-rate limit: success, detours, binding.

For each cell of the grid ``zone_probability`` (the share of the 4 zone slots drawn) x
``max_turn_rate`` (the preset's, or tighter), the same seeds ``generate(seed, runs,
"zones", ...)`` solved by ``jaxbez.solve`` (default config) and re-checked by
`jaxbez.verify.verify`. Reported per cell: certified successes, proven infeasible,
certified among the not proven infeasible, verifier rejections (must be 0), the median
energy over the ``paper`` preset's solve of the same draws on the scenarios both solve (the
cost of the detours), and per constraint the share of successes where it binds (a
multiplier of its rows above ``--active`` times the scenario's largest: climb, turn rate,
load factor, zones, separation).

Usage:
    python experiments/zones_sweep.py [--runs 128] [--seed 0]
        [--densities 0,0.25,0.5,0.75,1] [--turn-rates preset,3,1.5] [--json out.json]
        [--figure docs/zones_sweep.png]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

BINDS = ("climb", "turn_rate", "load_factor", "zones", "separation")


def cell(jaxbez, paper, runs, seed, density, turn_rate, active):
    limit = {} if turn_rate is None else dict(max_turn_rate=np.deg2rad(turn_rate))
    scenarios = jaxbez.scenarios.generate(seed, runs, "zones", zone_probability=density, **limit)
    turn_rate = float(np.rad2deg(np.asarray(scenarios.max_turn_rate)[0]))
    start = time.perf_counter()
    solution = jaxbez.solve(scenarios)
    seconds = time.perf_counter() - start
    check = jaxbez.verify.verify(scenarios, solution.ctrl)
    success = np.asarray(solution.success)
    infeasible = np.asarray(solution.status) == int(jaxbez.Status.INFEASIBLE)
    common = success & np.asarray(paper.success)
    ratio = np.asarray(solution.energy)[common] / np.asarray(paper.energy)[common]
    active_rows = jaxbez.analysis.binding_blocks(scenarios, solution, active=active)
    binds = {
        name: float(np.mean(active_rows[name][success])) if success.any() else float("nan")
        for name in BINDS
    }
    zones = np.sum(~np.isnan(np.asarray(scenarios.zone_radius)), axis=-1)
    return dict(
        density=density,
        turn_rate_deg_s=turn_rate,
        runs=runs,
        mean_zones=float(zones.mean()),
        certified=int(success.sum()),
        infeasible=int(infeasible.sum()),
        certified_of_feasible=float(success.sum() / max(1, (~infeasible).sum())),
        rejected=int((success & ~np.asarray(check.passed)).sum()),
        energy_ratio_median=float(np.median(ratio)) if ratio.size else float("nan"),
        binds=binds,
        seconds=seconds,
    )


def figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = sorted({r["turn_rate_deg_s"] for r in rows}, reverse=True)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), constrained_layout=True)
    for rate in rates:
        mine = sorted((r for r in rows if r["turn_rate_deg_s"] == rate), key=lambda r: r["density"])
        x = [r["mean_zones"] for r in mine]
        label = f"turn rate <= {rate:.3g} deg/s"
        axes[0].plot(x, [r["certified_of_feasible"] for r in mine], "o-", label=label)
        axes[1].plot(x, [r["energy_ratio_median"] for r in mine], "o-", label=label)
    top = [r for r in rows if r["turn_rate_deg_s"] == rates[0]]
    top.sort(key=lambda r: r["density"])
    for name in BINDS:
        axes[2].plot(
            [r["mean_zones"] for r in top], [r["binds"][name] for r in top], "o-", label=name
        )
    axes[0].set_ylabel("certified, of the not proven infeasible")
    axes[1].set_ylabel("median energy / paper preset's")
    axes[2].set_ylabel(f"share of successes where it binds\n(turn rate <= {rates[0]:.3g} deg/s)")
    for ax in axes:
        ax.set_xlabel("zones per scenario (mean)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=8)
    fig.suptitle(f"The zones preset ({rows[0]['runs']} scenarios per point), default config")
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--densities", default="0,0.25,0.5,0.75,1")
    parser.add_argument("--turn-rates", default="preset,3,1.5", help="deg/s, or the preset's")
    parser.add_argument("--active", type=float, default=1e-6)
    parser.add_argument("--json")
    parser.add_argument("--figure")
    args = parser.parse_args()

    import jaxbez
    import jaxbez.analysis  # a module that jaxbez does not import

    paper = jaxbez.solve(jaxbez.scenarios.generate(args.seed, args.runs, "paper"))
    print(f"paper preset, same draws: {int(paper.success.sum())} of {args.runs} certified")
    print(
        "| zones (mean) | turn rate (deg/s) | certified | proven infeasible | certified of the "
        "rest | rejections | median energy / paper | binds: climb, turn, load, zones, "
        "separation | time (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for rate in (None if x == "preset" else float(x) for x in args.turn_rates.split(",")):
        for density in (float(x) for x in args.densities.split(",")):
            row = cell(jaxbez, paper, args.runs, args.seed, density, rate, args.active)
            rows.append(row)
            binds = ", ".join(f"{100 * row['binds'][name]:.0f} %" for name in BINDS)
            print(
                f"| {row['mean_zones']:.2f} | {row['turn_rate_deg_s']:.3g} | {row['certified']} | "
                f"{row['infeasible']} | {100 * row['certified_of_feasible']:.1f} % | "
                f"{row['rejected']} | {row['energy_ratio_median']:.3f} | {binds} | "
                f"{row['seconds']:.1f} |",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(runs=args.runs, seed=args.seed, rows=rows), f, indent=1)
    if args.figure:
        figure(rows, args.figure)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
