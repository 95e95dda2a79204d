"""How the flown distance of `jaxbez.dynamics.fly` depends on its output rate.

The certified plans of the ``paper`` preset's scenarios 0-15 flown in a 5 m/s wind
through moderate turbulence and through that of a 10 m/s wind at 20 ft, 4 draws, a 0.2 s
step, with the output (and so the flown polylines) at 0.5, 1 and 4 Hz; printed: the
median and largest difference of every pair's flown distance from its value at 4 Hz.

    python experiments/flown_distance_rate.py
"""

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxbez  # noqa: E402
from jaxbez import dynamics, scenarios  # noqa: E402


def main():
    scen = scenarios.generate(0, 16, "paper")
    solution = jaxbez.solve(scen)
    ok = np.flatnonzero(np.asarray(solution.success))
    scen, solution = scen[ok], solution[ok]
    print("| turbulence | rate (Hz) | difference from 4 Hz, median / largest (m) |")
    print("|---|---|---|")
    for turbulence in ("moderate", 10.0):
        distance = {}
        for rate in (0.5, 1.0, 4.0):
            flight = dynamics.fly(
                scen,
                solution,
                wind=[0.0, 5.0, 0.0],
                turbulence=turbulence,
                draws=4,
                step=0.2,
                rate=rate,
            )
            distance[rate] = flight.flown_distance
        for rate in (0.5, 1.0):
            gap = np.abs(distance[rate] - distance[4.0])
            print(f"| {turbulence} | {rate} | {np.nanmedian(gap):.3f} / {np.nanmax(gap):.2f} |")


if __name__ == "__main__":
    main()
