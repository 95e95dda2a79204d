"""The figure of docs/fleets.md: 32 vehicles flying from a grid into the letters "UAV".

One ``letters`` scenario (seed 0) with temporal separation, solved and checked by
`jaxbez.verify.verify`; drawn from above (`plotting.plot_fleet`) beside every pair's
certified closest approach (`plotting.plot_pair_distances`).

Usage:
    python experiments/fleet_figure.py [--vehicles 32] [--out docs/fleet_letters.png]
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import jaxbez
from jaxbez import plotting, scenarios, verify


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--vehicles", type=int, default=32)
    parser.add_argument("--out", default="docs/fleet_letters.png")
    args = parser.parse_args()
    scen = scenarios.generate(0, 1, "letters", num_vehicles=args.vehicles, separation="temporal")
    solution = jaxbez.solve(scen, config=jaxbez.SolverConfig(group_size=1, batch_size=1))
    check = verify.verify(scen, solution.ctrl)
    print(
        f"status {jaxbez.Status(int(solution.status[0])).name}, certified "
        f"{bool(solution.success[0])}, verified {bool(check.passed[0])}, closest approach "
        f"{float(check.min_separation[0]):.1f} m"
    )
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5.5))
    plotting.plot_fleet(solution.ctrl[0], ax=left)
    plotting.plot_pair_distances(solution.ctrl[0], float(scen.min_separation[0]), ax=right)
    left.set_title(f"{args.vehicles} vehicles from a grid into UAV (o start, ^ end)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}; energy {float(np.asarray(solution.energy)[0]):.4g} m^2/s")


if __name__ == "__main__":
    main()
