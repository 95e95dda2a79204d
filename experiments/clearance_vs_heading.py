"""How much of the paper preset is infeasible by construction: the clearance bound.

In the ``paper`` preset the three vehicles arrive with the same velocity at
``pf, pf + 150 m x, pf + 300 m x`` (world x, whatever the heading). The clearance
bound (:func:`jaxbez.feasibility.clearance_bound`) of the end geometry then depends on
the final heading alone. This script sweeps the heading, reports the share of
headings for which the bound is below ``E_min`` (the scenario is then infeasible
whatever the start), checks it against a Monte-Carlo draw of the preset (starts
included), and draws the bound against the heading.

Run: ``python experiments/clearance_vs_heading.py [--draws 10000] [--out docs]``
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import analysis, feasibility, scenarios
from jaxbez.scenarios import Scenario


def end_geometry(headings: np.ndarray) -> Scenario:
    """The preset's final formation for each heading; starts far apart and away."""
    num = len(headings)
    velocity = 20.0 * np.stack([np.cos(headings), np.sin(headings), 0 * headings], -1)
    final = np.array([[0.0, 0.0, 0.0], [150.0, 0.0, 0.0], [300.0, 0.0, 0.0]])
    start = np.array([[-4000.0, -4000.0, 0.0], [0.0, 4000.0, 0.0], [4000.0, -4000.0, 0.0]])
    start_velocity = np.array([[0.0, 20.0, 0.0], [20.0, 0.0, 0.0], [0.0, -20.0, 0.0]])

    def each(x):
        return np.broadcast_to(x, (num, *np.shape(x))).copy()

    return Scenario(
        start=each(start),
        start_velocity=each(start_velocity),
        final=each(final),
        final_velocity=np.repeat(velocity[:, None], 3, axis=1),
        duration=each(400.0),
        min_speed=each(10.0),
        max_speed=each(40.0),
        max_accel=each(0.8),
        min_separation=each(60.0),
        centre=each(np.zeros(3)),
        radius=each(8000.0),
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--headings", type=int, default=3600)
    parser.add_argument("--draws", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="docs")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    headings = (np.arange(args.headings) + 0.5) * 2 * np.pi / args.headings
    bound = feasibility.clearance_bound(end_geometry(headings)).bound
    share = float(np.mean(bound < 60.0))
    draws = scenarios.generate(args.seed, args.draws, "paper")
    drawn = feasibility.clearance_bound(draws).bound
    hits = int(np.sum(drawn < 60.0))
    low, high = analysis.wilson_interval(hits, args.draws)
    near = float(np.mean((bound >= 60.0) & (bound < 75.0)))
    summary = dict(
        headings=args.headings,
        share_infeasible_by_heading=share,
        share_nearly_infeasible_by_heading=near,
        draws=args.draws,
        seed=args.seed,
        infeasible_draws=hits,
        infeasible_share=hits / args.draws,
        wilson_95=[low, high],
    )
    print(json.dumps(summary, indent=2))
    (out / "clearance_vs_heading.json").write_text(json.dumps(summary, indent=2) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(np.degrees(headings), bound, lw=1.5, label="clearance bound of the end formation")
    ax.axhline(60.0, color="k", lw=1, label="E_min = 60 m")
    ax.fill_between(
        np.degrees(headings),
        0,
        60,
        where=bound < 60,
        color="tab:red",
        alpha=0.2,
        label=f"infeasible: {100 * share:.1f} % of headings",
    )
    ax.set_xlabel("final heading (degrees from world x)")
    ax.set_ylabel("bound (m)")
    ax.set_ylim(0, 200)
    ax.set_xticks(range(0, 361, 45))
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "clearance_vs_heading.png", dpi=110)


if __name__ == "__main__":
    main()
