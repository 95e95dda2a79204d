"""How conservative are the certified constraints on the paper preset?

For paths of the `paper` preset (the 45-degree and line initial guesses of 252
scenarios: 756 paths each), compares the certified bounds with the true extremes,
measured densely (4001 samples):

* max speed: sqrt(max Bernstein coefficient of |v|^2) - true max |v|   (m/s)
* min speed: true min |v| - sqrt(max(0, min coefficient))              (m/s)
* max accel: sqrt(max coefficient of |a|^2) - true max |a|             (m/s^2)
* separation: the global separation_margin, the error of `separation`, and the
  shortfall of certified_separation (what the certified mode enforces) below the
  certified distance                                                   (m)

Usage:
    python experiments/certified_gap.py [--runs 252] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import bezier, distance, problem, scenarios

DENSE = np.linspace(0.0, 1.0, 4001)


def speed_bounds(ctrl, duration, order, depth):
    deriv = bezier.derivative(ctrl, order, duration)
    squared = bezier.product(deriv, deriv)
    pieces = np.asarray(bezier.subdivide(squared[..., None], depth))[..., 0]
    pieces = pieces.reshape(*squared.shape[:-1], -1)
    true = np.linalg.norm(np.asarray(bezier.evaluate(deriv, DENSE)), axis=-1)
    return (
        np.sqrt(pieces.max(-1)),
        np.sqrt(np.maximum(pieces.min(-1), 0.0)),
        true.max(-1),
        true.min(-1),
    )


def summary(values):
    values = np.asarray(values).ravel()
    return f"{np.median(values):.3g} / {np.percentile(values, 95):.3g} / {values.max():.3g}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=252)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scen = scenarios.generate(args.seed, args.runs, "paper")
    print(f"paper preset, {args.runs} scenarios, seed {args.seed}; median / 95th pct / worst\n")
    print("| paths | quantity | bound_depth 0 | 1 | 2 (default) | 3 |")
    print("|---|---|---|---|---|---|")
    for kind in ("45deg", "line"):
        ctrl = problem.control_points(problem.initial_guess(scen, kind), scen)
        rows = {"max speed (m/s)": [], "min speed (m/s)": [], "max accel (m/s^2)": []}
        for depth in range(4):
            hi, lo, true_hi, true_lo = speed_bounds(ctrl, 400.0, 1, depth)
            rows["max speed (m/s)"].append(summary(hi - true_hi))
            rows["min speed (m/s)"].append(summary(true_lo - lo))
            hi, _, true_hi, _ = speed_bounds(ctrl, 400.0, 2, depth)
            rows["max accel (m/s^2)"].append(summary(hi - true_hi))
        for name, cells in rows.items():
            print(f"| {kind} | {name} | " + " | ".join(cells) + " |")
        certified = np.asarray(distance.pairwise_min_distance(ctrl, tol=1e-3).upper)
        cells, errors, local = [], [], []
        for depth in (2, 3, 4, 5):
            sep, margin = (np.asarray(x) for x in distance.pairwise_separation(ctrl, depth=depth))
            bound = np.asarray(distance.pairwise_certified_separation(ctrl, depth=depth))
            cells.append(summary(margin))
            errors.append(summary(np.abs(sep - certified)))
            local.append(summary(certified - bound))
        print(
            f"| {kind} | global separation_margin (m), depth 2/3/4/5 | " + " | ".join(cells) + " |"
        )
        print(f"| {kind} | separation error (m), depth 2/3/4/5 | " + " | ".join(errors) + " |")
        print(
            f"| {kind} | true distance - certified_separation (m), depth 2/3/4/5 | "
            + " | ".join(local)
            + " |"
        )


if __name__ == "__main__":
    main()
