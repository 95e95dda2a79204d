"""Benchmark of jaxbez.dynamics.fly: vehicle-flights per second.

The ``paper`` preset's solved scenarios (``jaxbez.solve`` of ``generate(0, B)``), each
vehicle flown ``--draws`` times through moderate Dryden turbulence at 50 m and a 5 m/s
mean wind, for each diffrax solver of ``--solvers`` at each ``--steps`` value. Reported
per solver and step: the first call (compilation included), then the median of
``--repeats`` calls with new seeds (compiled), as flights per second for the whole call
(the flights and the flown distances of every pair and draw) and for its simulation
alone (the gusts and the closed loop: the part of the same calls spent in
``jaxbez.dynamics._flight._fly_all``), and the median and 90th percentile of the
largest tracking deviation. Compare with the machine's own runs only.

Usage:
    python experiments/bench_flight.py [--scenarios 64] [--draws 4] [--steps 0.2]
        [--solvers Tsit5,Bosh3] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import diffrax
import numpy as np

import jaxbez
from jaxbez import dynamics, scenarios
from jaxbez.dynamics import _flight


class _PhaseTimer:
    """Wraps the simulation phase of `fly` to time it inside real calls."""

    def __init__(self):
        self.seconds = 0.0
        self._inner = _flight._fly_all

    def __call__(self, *args):
        start = time.perf_counter()
        out = self._inner(*args)  # numpy arrays: the work is done when it returns
        self.seconds = time.perf_counter() - start
        return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", type=int, default=64)
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--steps", default="0.2")
    parser.add_argument("--solvers", default="Tsit5,Bosh3")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    scen = scenarios.generate(0, args.scenarios, "paper")
    solution = jaxbez.solve(scen)
    flights = args.scenarios * scen.num_vehicles * args.draws
    machine = platform.processor() or platform.machine()
    print(f"{machine}, {os.cpu_count()} CPUs; jaxbez {jaxbez.__version__}")
    print(f"{flights} flights of {float(scen.duration.mean()):.0f} s on average\n")
    print(
        "| solver | step (s) | first call (s) | fly: flights/s | simulation: flights/s "
        "| deviation median / p90 (m) |"
    )
    print("|---|---|---|---|---|---|")
    timer = _PhaseTimer()
    _flight._fly_all = timer
    for name in args.solvers.split(","):
        for step in (float(s) for s in args.steps.split(",")):
            options = dict(
                wind=[0.0, 5.0, 0.0],
                turbulence="moderate",
                draws=args.draws,
                step=step,
                solver=getattr(diffrax, name)(),
            )
            start = time.perf_counter()
            dynamics.fly(scen, solution, seed=0, **options)
            first = time.perf_counter() - start
            times, phases, deviation = [], [], None
            for k in range(args.repeats):
                start = time.perf_counter()
                flight = dynamics.fly(scen, solution, seed=k + 1, **options)
                times.append(time.perf_counter() - start)
                phases.append(timer.seconds)
                deviation = flight.max_deviation
            print(
                f"| {name} | {step} | {first:.1f} | {flights / statistics.median(times):.0f} | "
                f"{flights / statistics.median(phases):.0f} | "
                f"{np.nanmedian(deviation):.1f} / {np.nanpercentile(deviation, 90):.1f} |"
            )


if __name__ == "__main__":
    main()
