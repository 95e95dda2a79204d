"""Warm solve time of ``generate(seed, B, preset)`` by the default config, for comparing trees.

One process: a first ``jaxbez.solve`` (compiles), then ``--repeats`` timed solves of the
same batch; prints their median, the scenarios per second, and the successes that
`jaxbez.verify.verify` accepts per second. Run it alternately on two trees
(``PYTHONPATH=/path/to/other/tree``) in fresh processes to compare their speed on the same
machine and day.

Usage:
    python experiments/bench_paper_speed.py [--batch 4096] [--repeats 3] [--seed 0]
        [--preset paper]
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="paper")
    args = parser.parse_args()

    import jax

    import jaxbez

    scenarios = jaxbez.scenarios.generate(args.seed, args.batch, args.preset)
    first = jax.block_until_ready(jaxbez.solve(scenarios))
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        solution = jax.block_until_ready(jaxbez.solve(scenarios))
        times.append(time.perf_counter() - start)
    assert (solution.status == first.status).all()
    median = statistics.median(times)
    verified = int((solution.success & jaxbez.verify.verify(scenarios, solution.ctrl).passed).sum())
    print(
        f"{args.batch} {args.preset} scenarios: median {median:.2f} s of {args.repeats} "
        f"({', '.join(f'{t:.2f}' for t in times)}), {args.batch / median:.0f} scenarios/s, "
        f"{int(solution.success.sum())} certified, {verified} verified "
        f"({verified / median:.0f}/s); jaxbez from {jaxbez.__file__}"
    )


if __name__ == "__main__":
    main()
