"""The reference comparisons and the bound-depth table of docs/results.md (limits, zones).

1. ``generate(0, 32, "paper")`` under a 15-degree climb, 6 deg/s and 1.2 limits: jaxbez
   (1000 steps) against SLSQP and IPOPT, certified successes and those only the
   reference found. 2. ``generate(0, 64, "zones")``: jaxbez's SQP method (1000 steps)
   against IPOPT. 3. ``generate(0, 128, "zones")`` at ``bound_depth`` 2, 3, 4: certified
   successes and the second solve's time.

Usage:
    python experiments/limits_references.py
"""

import time

import numpy as np

import jaxbez
import jaxbez.reference


def main():
    # 1. The paper preset under three limits: jaxbez (1000 steps) against SLSQP and IPOPT.
    limited = jaxbez.scenarios.generate(
        0,
        32,
        "paper",
        max_climb_angle=np.deg2rad(15.0),
        max_turn_rate=np.deg2rad(6.0),
        max_load_factor=1.2,
    )
    ours = np.asarray(jaxbez.solve(limited, config=jaxbez.SolverConfig(max_steps=1000)).success)
    for method in ("SLSQP", "ipopt"):
        theirs = np.array(
            [r.success for r in jaxbez.reference.solve_scipy_batch(limited, method=method)]
        )
        print(
            method, theirs.sum(), "jaxbez", ours.sum(), "only the reference", (theirs & ~ours).sum()
        )
    # 2. The zones preset: the SQP method (1000 steps) against IPOPT.
    zoned = jaxbez.scenarios.generate(0, 64, "zones")
    config = jaxbez.SolverConfig(method="sqp", max_steps=1000)
    ours = np.asarray(jaxbez.solve(zoned, config=config).success)
    theirs = np.array(
        [r.success for r in jaxbez.reference.solve_scipy_batch(zoned, method="ipopt")]
    )
    print(
        "ipopt", theirs.sum(), "jaxbez", ours.sum(), (theirs & ~ours).sum(), (ours & ~theirs).sum()
    )
    # 3. The zones preset at three bound depths.
    zoned = jaxbez.scenarios.generate(0, 128, "zones")
    for depth in (2, 3, 4):
        config = jaxbez.SolverConfig(bound_depth=depth)
        jaxbez.solve(zoned, config=config)  # compiles
        start = time.perf_counter()
        solution = jaxbez.solve(zoned, config=config)
        print(depth, int(solution.success.sum()), f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
