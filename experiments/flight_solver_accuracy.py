"""How close `jaxbez.dynamics.fly` comes to a converged flight, by solver and step.

The ``paper`` preset's solved scenarios (``generate(0, --scenarios)``), every vehicle
flown ``--draws`` times in a 5 m/s mean wind through Dryden turbulence at 50 m (none,
light, moderate), the gusts sampled every 0.2 s for every solver and step (the same
gusts), against Tsit5 at 0.025 s. Reported per condition: the share of the flights
that stay within the autopilot's limits and above 10 m/s of airspeed at every output
time ("tracked"), and the largest distance from the reference flight over the output
times, median and largest over the tracked flights and median over all.

Usage:
    python experiments/flight_solver_accuracy.py [--scenarios 16] [--draws 4]
"""

from __future__ import annotations

import argparse

import diffrax
import numpy as np

import jaxbez
from jaxbez import dynamics, scenarios

CANDIDATES = (("Tsit5", 0.2), ("Bosh3", 0.2), ("Bosh3", 0.1), ("Tsit5", 0.05))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", type=int, default=16)
    parser.add_argument("--draws", type=int, default=4)
    args = parser.parse_args()
    scen = scenarios.generate(0, args.scenarios, "paper")
    solution = jaxbez.solve(scen)

    def flown(turbulence, solver, step):
        flight = dynamics.fly(
            scen,
            solution,
            wind=[0.0, 5.0, 0.0],
            turbulence=turbulence,
            draws=args.draws,
            step=step,
            gust_interval=0.2,
            solver=getattr(diffrax, solver)(),
            keep_trajectories=True,
        )
        return flight

    print(
        "| turbulence | tracked share | solver, step (s) | error, tracked: median / max (m) "
        "| error, all: median (m) |"
    )
    print("|---|---|---|---|---|")
    for turbulence in (None, "light", "moderate"):
        reference = flown(turbulence, "Tsit5", 0.025)
        tracked = (reference.saturated == 0) & (reference.min_airspeed > 10.0)
        for solver, step in CANDIDATES:
            flight = flown(turbulence, solver, step)
            error = np.linalg.norm(
                flight.trajectory.position - reference.trajectory.position, axis=-1
            ).max(-1)
            print(
                f"| {turbulence or 'none'} | {tracked.mean():.2f} | {solver}, {step} | "
                f"{np.median(error[tracked]):.1e} / {error[tracked].max():.1e} | "
                f"{np.median(error):.1e} |"
            )


if __name__ == "__main__":
    main()
