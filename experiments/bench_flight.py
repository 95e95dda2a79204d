"""Benchmark of jaxbez.dynamics.fly: vehicle-flights per second.

The ``paper`` preset's solved scenarios (``jaxbez.solve`` of ``generate(0, B)``), each
vehicle flown ``--draws`` times through moderate Dryden turbulence at 50 m and a 5 m/s
mean wind, with diffrax's Tsit5 at each ``--steps`` value; the flights of a call run in
one compiled call. Reported per step: the first call (compilation included), then the
median of ``--repeats`` calls with new seeds (compiled), as flights per second and as
flight-seconds simulated per second, and the median and 90th percentile of the largest
tracking deviation. Compare with the machine's own runs only.

Usage:
    python experiments/bench_flight.py [--scenarios 16] [--draws 4] [--steps 0.05,0.2]
        [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

import jaxbez
from jaxbez import dynamics, scenarios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", type=int, default=16)
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--steps", default="0.05,0.2")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    scen = scenarios.generate(0, args.scenarios, "paper")
    solution = jaxbez.solve(scen)
    flights = args.scenarios * scen.num_vehicles * args.draws
    seconds = float(np.sum(np.asarray(scen.duration))) * scen.num_vehicles * args.draws
    machine = platform.processor() or platform.machine()
    print(f"{machine}, {os.cpu_count()} CPUs; jaxbez {jaxbez.__version__}")
    print(f"{flights} flights of {float(scen.duration.mean()):.0f} s on average\n")
    print("| step (s) | first call (s) | flights/s | flight-s per s | deviation median / p90 (m) |")
    print("|---|---|---|---|---|")
    for step in (float(s) for s in args.steps.split(",")):
        options = dict(wind=[0.0, 5.0, 0.0], turbulence="moderate", draws=args.draws, step=step)
        start = time.perf_counter()
        dynamics.fly(scen, solution, seed=0, **options)
        first = time.perf_counter() - start
        times, deviation = [], None
        for k in range(args.repeats):
            start = time.perf_counter()
            flight = dynamics.fly(scen, solution, seed=k + 1, **options)
            times.append(time.perf_counter() - start)
            deviation = flight.max_deviation
        median = statistics.median(times)
        print(
            f"| {step} | {first:.1f} | {flights / median:.0f} | {seconds / median:.0f} | "
            f"{np.nanmedian(deviation):.1f} / {np.nanpercentile(deviation, 90):.1f} |"
        )


if __name__ == "__main__":
    main()
