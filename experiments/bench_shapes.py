"""jaxbez.solve across problem shapes: compile time, solve time, success, statuses.

For each shape (vehicles m, degree n, dimension d, preset) a first call on NaN
scenarios of the same shapes compiles everything and stops at once (its time is the
compile time); a second call on ``--batch`` scenarios is timed. Success is the
certified check, and every success is also re-checked by the independent verifier
(``jaxbez.verify``). Planar (d = 2) scenarios are the preset's projected on x-y.

Usage:
    python experiments/bench_shapes.py [--batch 32] [--seed 1]
"""

from __future__ import annotations

import argparse
import collections
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez
from jaxbez import scenarios
from jaxbez.scenarios import Scenario
from jaxbez.solver import Status

SHAPES = [  # (label, preset, overrides, planar)
    ("m=2, n=4, d=2", "abreast", dict(num_vehicles=2, degree=4), True),
    ("m=3, n=5, d=2", "abreast", dict(), True),
    ("m=3, n=5, d=3 (paper)", "paper", dict(), False),
    ("m=3, n=9, d=3", "abreast", dict(degree=9), False),
    ("m=4, n=7, d=3", "crossing", dict(degree=7), False),
    ("m=8, n=5, d=3", "swarm", dict(), False),
    ("m=16, n=5, d=3", "abreast", dict(num_vehicles=16), False),
]


def planar(scen: Scenario) -> Scenario:
    fields = {name: np.array(value) for name, value in scen.as_numpy().items()}
    degree = int(fields.pop("degree"))
    for name in ("start", "start_velocity", "final", "final_velocity", "centre"):
        fields[name] = fields[name][..., :2]
    return Scenario(**fields, degree=degree)


def invalid(scen: Scenario) -> Scenario:
    leaves, treedef = jax.tree.flatten(scen)
    leaves[0] = jnp.full_like(leaves[0], jnp.nan)  # leaf 0 is `start`
    return jax.tree.unflatten(treedef, leaves)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(
        "| shape | preset | compile (s) | solve (s) | ms/scenario | success | verifier "
        "rejects | statuses |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, preset, overrides, flat in SHAPES:
        scen = scenarios.generate(args.seed, args.batch, preset, **overrides)
        scen = planar(scen) if flat else scen
        start = time.perf_counter()
        jax.block_until_ready(jaxbez.solve(invalid(scen)))
        compile_s = time.perf_counter() - start
        start = time.perf_counter()
        out = jax.block_until_ready(jaxbez.solve(scen))
        solve_s = time.perf_counter() - start
        check = jaxbez.verify.verify(scen, out.ctrl)
        rejected = int(np.sum(np.asarray(out.success) & ~np.asarray(check.passed)))
        status = collections.Counter(Status(int(s)).name.lower() for s in np.asarray(out.status))
        print(
            f"| {label} | {preset} | {compile_s:.1f} | {solve_s:.1f} | "
            f"{1e3 * solve_s / args.batch:.0f} | {int(out.success.sum())}/{args.batch} | "
            f"{rejected} | {dict(status)} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
