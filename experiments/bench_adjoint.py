"""What the derivatives of the optimum cost against the solve itself.

For ``--batch`` paper scenarios solved with the default config: the median wall time
of the solve, of the optimal cost's gradient with respect to every scenario field
(``jaxbez.sensitivity``, reverse mode), of ``d x*/d theta`` for one field
(``jax.jvp`` of ``jaxbez.optimal_free`` along ``min_separation``) and of
``jaxbez.derivative_status``, each compiled once before it is timed, and the ratios
to the solve measured in the same run. Run::

    python experiments/bench_adjoint.py [--batch 4096] [--repeats 3]
"""

from __future__ import annotations

import argparse
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez
from jaxbez import scenarios


def median_time(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(call())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scen = scenarios.generate(0, args.batch, "paper")
    solution = jaxbez.solve(scen)  # compiles
    solve_time = median_time(lambda: jaxbez.solve(scen).cost, args.repeats)
    leaves, treedef = jax.tree.flatten(scen)
    along = treedef.unflatten(
        [
            jnp.ones_like(leaf) if name == "min_separation" else jnp.zeros_like(leaf)
            for name, leaf in zip(scenarios.FIELDS, leaves, strict=True)
        ]
    )
    calls = {
        "cost gradient, every field (sensitivity)": jax.jit(
            lambda s: jaxbez.sensitivity(s, solution)
        ),
        "d x*/d min_separation (jvp of optimal_free)": jax.jit(
            lambda s: jax.jvp(lambda q: jaxbez.optimal_free(q, solution), (s,), (along,))[1]
        ),
        "derivative_status": jax.jit(lambda s: jaxbez.derivative_status(s, solution)),
    }
    codes = np.asarray(calls["derivative_status"](scen))
    print(f"machine: {platform.processor() or platform.machine()}, {jax.device_count()} device(s)")
    print(f"batch {args.batch}, repeats {args.repeats}; derivative codes", end=" ")
    print({d.name: int((codes == d).sum()) for d in jaxbez.Derivative})
    print(f"| step | median s | / solve |\n|---|---:|---:|\n| solve | {solve_time:.2f} | 1 |")
    for name, call in calls.items():
        jax.block_until_ready(call(scen))  # compiles
        seconds = median_time(lambda call=call: call(scen), args.repeats)
        print(f"| {name} | {seconds:.3f} | {seconds / solve_time:.3f} |")


if __name__ == "__main__":
    main()
