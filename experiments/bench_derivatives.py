"""Derivatives of the optimum against the solve: warm times, and a new batch size.

For each repeat, a new batch of ``--batch`` paper scenarios (seed = repeat) is solved
and differentiated (`jaxbez.sensitivity` + `jaxbez.derivative_status`), both already
compiled; the ratio of the two wall times is the figure. Then one batch of another size
(``--other``) is differentiated: the time it adds over a warm call of its own size is
what a new batch size costs (a recompilation, unless the sizes share a padded size).
Last, ``d x*/d min_separation`` of the first batch (`jax.jvp` of `jaxbez.optimal_free`),
the first call (compilation included) and a second one.

Usage:
    python experiments/bench_derivatives.py [--batch 128] [--other 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

import jaxbez


def _timed(fn):
    start = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - start


def _derivatives(scen, sol):
    return jaxbez.sensitivity(scen, sol), jaxbez.derivative_status(scen, sol)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--other", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    warm = jaxbez.scenarios.generate(99, args.batch, "paper")
    warm_sol = jaxbez.solve(warm)
    first = _timed(lambda: _derivatives(warm, warm_sol))  # compiles the derivatives
    solves, derivatives = [], []
    for seed in range(args.repeats):
        scen = jaxbez.scenarios.generate(seed, args.batch, "paper")
        start = time.perf_counter()
        solution = jaxbez.solve(scen)
        jax.block_until_ready(solution.ctrl)
        solves.append(time.perf_counter() - start)
        derivatives.append(_timed(lambda scen=scen, sol=solution: _derivatives(scen, sol)))
    ratios = [d / s for d, s in zip(derivatives, solves, strict=True)]

    other = jaxbez.scenarios.generate(7, args.other, "paper")
    other_sol = jaxbez.solve(other)
    new_size = _timed(lambda: _derivatives(other, other_sol))
    again = _timed(lambda: _derivatives(other, other_sol))

    def point_derivative():
        return jax.jvp(
            lambda e: jaxbez.optimal_free(warm.replace(min_separation=e), warm_sol),
            (warm.min_separation,),
            (jax.numpy.ones(args.batch),),
        )

    first_point, again_point = _timed(point_derivative), _timed(point_derivative)

    print(f"first derivatives of {args.batch} (compilation included): {first:.2f} s")
    print(f"solve of {args.batch}, warm: median {statistics.median(solves):.2f} s {solves}")
    print(
        f"sensitivity + derivative_status of {args.batch}, warm: median "
        f"{statistics.median(derivatives):.3f} s {derivatives}"
    )
    print(f"ratio derivatives / solve: median {statistics.median(ratios):.3f} {ratios}")
    print(f"a new batch size ({args.other}): {new_size:.2f} s, then {again:.2f} s warm")
    print(
        f"jvp of optimal_free of {args.batch}: first {first_point:.2f} s (compilation "
        f"included), then {again_point:.3f} s"
    )


if __name__ == "__main__":
    main()
