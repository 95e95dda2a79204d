"""Which airframe limits do the paper preset's solved paths respect?

Solves ``generate(seed, runs, "paper")`` with the default config, keeps the certified
successes, and for every path finds certified upper bounds of its steepest flight-path
angle, fastest horizontal turn and largest load factor: the smallest limit that
`jaxbez.airframe.airframe_margins` certifies (bisection on the limit, per path; each
bound is within ``--tol`` of that smallest limit). Prints their distribution over the
paths, and the share of solved scenarios (all vehicles) that fly within a grid of limits.

With ``--figure PATH``, a PNG of the share of paths and of scenarios (every vehicle)
within each limit, against the limit (empirical distribution functions).

Usage:
    python experiments/airframe_paper.py [--runs 252] [--seed 0] [--depth 6] [--tol 1e-4]
        [--figure docs/airframe_paper.png]
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import jaxbez
from jaxbez import airframe

LIMITS = {  # name: (argument, the bisection's bracket, to the printed unit)
    "climb angle (deg)": ("max_climb_angle", (1e-6, np.pi / 2 - 1e-6), np.rad2deg),
    "turn rate (deg/s)": ("max_turn_rate", (1e-6, 2.0), np.rad2deg),
    "load factor": ("max_load_factor", (1.0, 3.0), lambda x: x),
}
FIELDS = {
    "max_climb_angle": "climb",
    "max_turn_rate": "turn_rate",
    "max_load_factor": "load_factor",
}
GRID = {
    "climb angle (deg)": (2.0, 5.0, 10.0, 15.0),
    "turn rate (deg/s)": (1.0, 2.0, 3.0, 6.0),
    "load factor": (1.005, 1.01, 1.05, 1.1),
}


def certified_extreme(ctrl, duration, argument, bracket, depth, tol):
    """Per path, a limit within ``tol`` above the smallest one certified (bisection)."""
    low = np.full(ctrl.shape[:-2], bracket[0])
    high = np.full(ctrl.shape[:-2], bracket[1])
    while np.max(high - low) > tol:
        middle = 0.5 * (low + high)
        margin = getattr(
            airframe.airframe_margins(ctrl, duration, depth=depth, **{argument: middle}),
            FIELDS[argument],
        )
        holds = np.asarray(margin) >= 0.0
        high, low = np.where(holds, middle, high), np.where(holds, low, middle)
    return high


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=252)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--depth", type=int, default=6)
    parser.add_argument("--tol", type=float, default=1e-4)
    parser.add_argument("--figure", default=None, help="write the figure here (PNG)")
    args = parser.parse_args()
    scen = jaxbez.scenarios.generate(args.seed, args.runs, "paper")
    solution = jax.block_until_ready(jaxbez.solve(scen))
    solved = np.flatnonzero(np.asarray(solution.success))
    ctrl = np.asarray(solution.ctrl)[solved]  # (S, m, n+1, 3)
    duration = np.broadcast_to(np.asarray(scen.duration)[solved, None], ctrl.shape[:2])
    print(
        f"paper preset, seed {args.seed}: {len(solved)} of {args.runs} scenarios certified, "
        f"{ctrl.shape[0] * ctrl.shape[1]} paths; bounds at depth {args.depth}\n"
    )
    print("| certified upper bound per path | median | 95th pct | max |")
    print("|---|---|---|---|")
    extremes = {}
    for name, (argument, bracket, unit) in LIMITS.items():
        value = unit(certified_extreme(ctrl, duration, argument, bracket, args.depth, args.tol))
        extremes[name] = value
        print(
            f"| {name} | {np.median(value):.3g} | {np.percentile(value, 95):.3g} | "
            f"{value.max():.3g} |"
        )
    print("\n| limit | solved scenarios within it (every vehicle), by limit value |")
    print("|---|---|")
    for name, values in GRID.items():
        within = [f"{v:g}: {np.mean(np.all(extremes[name] <= v, axis=1)):.1%}" for v in values]
        print(f"| {name} | {', '.join(within)} |")
    if args.figure:
        figure(extremes, args.figure, len(solved), args.seed)


def figure(extremes: dict, path: str, num_solved: int, seed: int) -> None:
    """The share of paths and of scenarios within each limit, against the limit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(extremes), figsize=(12, 3.6), constrained_layout=True)
    for ax, (name, values) in zip(axes, extremes.items(), strict=True):
        for sample, label in ((values.ravel(), "paths"), (values.max(axis=1), "scenarios")):
            x = np.sort(sample)
            ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", label=label)
        ax.set_xlabel(f"limit: {name}")
        ax.set_ylabel("share within the limit")
        ax.grid(alpha=0.3)
        if name.startswith("turn"):
            ax.set_xscale("log")
    axes[0].legend(loc="lower right")
    fig.suptitle(
        f"The paper preset's certified paths ({num_solved} scenarios, seed {seed}) "
        "against airframe limits (certified bounds)"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
