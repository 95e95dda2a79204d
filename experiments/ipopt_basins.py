"""Scenario 6 of the paper fixture against IPOPT: two minima, and a polish that leaves one.

    python experiments/ipopt_basins.py

Solves ``generate(0, 16, "paper")`` with the default config and, with
``SolverConfig.tight()``, scenario 6 from the 45-degree guess and from IPOPT's polish
of jaxbez's answer; prints each objective, stationarity and derivative code, how far
IPOPT's polish moved the free points, and what ``assert_matches_reference(...,
method="ipopt")`` decides (the numbers ``docs/testing.md`` explains).
"""

import numpy as np

import jaxbez
from jaxbez import scenarios
from jaxbez.reference import solve_ipopt, solve_scipy_batch
from jaxbez.testing import assert_matches_reference

SCENARIO = 6


def main():
    batch = scenarios.generate(0, 16, "paper")
    solution = jaxbez.solve(batch)
    k = SCENARIO
    code = jaxbez.Derivative(int(np.asarray(jaxbez.derivative_status(batch, solution))[k]))
    print(f"default config: cost {float(solution.cost[k]):.3f}, code {code.name}")
    polish = solve_ipopt(batch[k], x0=np.asarray(solution.free[k]))
    moved = np.abs(np.asarray(polish.free) - np.asarray(solution.free[k])).max()
    print(f"IPOPT from it: cost {polish.cost:.3f} (success {polish.success}), moved {moved:.1f} m")
    tight = jaxbez.SolverConfig.tight()
    one = batch[k : k + 1]
    for label, x0 in (("45-degree guess", None), ("IPOPT's polish", np.asarray(polish.free)[None])):
        again = jaxbez.solve(one, config=tight, x0=x0)
        print(
            f"tight jaxbez from {label}: cost {float(again.cost[0]):.3f}, stationarity "
            f"{float(again.stationarity[0]):.1e}, {jaxbez.Status(int(again.status[0])).name}"
        )
    reference = solve_scipy_batch(batch, method="ipopt", progress=False)
    comparison = assert_matches_reference(batch, solution, reference, method="ipopt")
    print(
        "assert_matches_reference: passed; other minima",
        np.flatnonzero(comparison.other_minimum).tolist(),
        f"of {int(comparison.common.sum())} common successes",
    )


if __name__ == "__main__":
    main()
