"""The broad phase's depth: how many pairs it keeps near, against the truth, and its cost.

For ``--presets`` with ``--vehicles`` and temporal separation, ``--batch`` scenarios
(seed 0) at the 45-degree initial guess: per depth of ``--depths``, the most pairs (over
the scenarios) whose `jaxbez.distance.pair_lower_bounds` is below ``k E_min`` for k in
1, 1.5, 2, 3, against the certified closest approach (``true``), and the time per
scenario of the bound (jit of vmap, after one warm call).

Usage:
    python experiments/cull_depth.py [--presets swarm,crossing] [--vehicles 100]
        [--batch 4] [--depths 2,3,4,5]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxbez
from jaxbez import distance

FACTORS = (1.0, 1.5, 2.0, 3.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", default="swarm,crossing")
    parser.add_argument("--vehicles", type=int, default=100)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--depths", default="2,3,4,5")
    args = parser.parse_args()
    print("| preset | depth | " + " | ".join(f"< {k:g} E_min" for k in FACTORS) + " | ms |")
    print("|---|---|" + "---|" * (len(FACTORS) + 1))
    for preset in args.presets.split(","):
        scen = jaxbez.scenarios.generate(
            0, args.batch, preset, num_vehicles=args.vehicles, separation="temporal"
        )
        ctrl = jaxbez.problem.control_points(jaxbez.problem.initial_guess(scen, "45deg"), scen)
        e_min = np.asarray(scen.min_separation)[:, None]

        def counts(bounds, e_min=e_min):
            return " | ".join(str(int(np.sum(bounds < k * e_min, 1).max())) for k in FACTORS)

        true = np.asarray(distance.pairwise_closest_approach(ctrl).lower)
        print(f"| {preset} | true | {counts(true)} | |")
        for depth in (int(x) for x in args.depths.split(",")):
            fn = jax.jit(
                jax.vmap(
                    lambda c, depth=depth: distance.pair_lower_bounds(
                        c, separation="temporal", depth=depth
                    )
                )
            )
            bounds = np.asarray(fn(ctrl))
            start = time.perf_counter()
            fn(ctrl).block_until_ready()
            ms = 1e3 * (time.perf_counter() - start) / args.batch
            print(f"| {preset} | {depth} | {counts(bounds)} | {ms:.1f} |", flush=True)


if __name__ == "__main__":
    main()
