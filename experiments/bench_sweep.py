"""The sweep engine's overhead against a bare ``jaxbez.solve``.

``--part overhead``: the same ``--scenarios`` scenarios (a 4 x 3 grid of
``final_heading`` and ``max_accel`` cells of the ``paper`` preset) solved by one
``jaxbez.solve`` call on the whole batch and by ``jaxbez.sweep.run`` in-process
(chunks of ``--chunk-size``, each written to Parquet, the cells drawn and validated,
the summary and no figures), alternating, ``--repeats`` times after one warm-up that
compiles; prints the median throughputs (verified-solved scenarios/s) and their ratio
from the same run, and checks that both found the same successes.

``--part rss``: only the sweep, in this process, and its peak resident memory
(``ru_maxrss``), to run once per size: memory should follow the chunk, not the sweep.

    python experiments/bench_sweep.py --part overhead [--scenarios 10000] [--repeats 3]
    python experiments/bench_sweep.py --part rss --scenarios 10000
"""

from __future__ import annotations

import argparse
import platform
import resource
import tempfile
import time

import numpy as np

import jaxbez
from jaxbez import scenarios, sweep

HEADINGS = [0.0, 45.0, 90.0, 135.0]
ACCELS = [0.6, 0.8, 1.0]


def make_spec(total: int, chunk_size: int) -> sweep.SweepSpec:
    per_cell = -(-total // (len(HEADINGS) * len(ACCELS)))
    grid = {"final_heading": HEADINGS, "max_accel": ACCELS}
    return sweep.SweepSpec(grid=grid, per_cell=per_cell, seed=11, chunk_size=chunk_size)


def bare(spec: sweep.SweepSpec) -> tuple[float, int]:
    cells = spec.cells()
    scen = scenarios.concatenate(
        [
            scenarios.generate(spec.cell_seed(c), spec.per_cell, spec.preset, **p)
            for c, p in enumerate(cells)
        ]
    )
    begin = time.perf_counter()
    solution = jaxbez.solve(scen, config=spec.solver)
    return time.perf_counter() - begin, int(np.asarray(solution.success).sum())


def swept(spec: sweep.SweepSpec) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as out:
        begin = time.perf_counter()
        result = sweep.run(spec, out, progress=False, figures=False)
        seconds = time.perf_counter() - begin
    return seconds, int(result.summary["successes"].sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--part", choices=("overhead", "rss"), default="overhead")
    parser.add_argument("--scenarios", type=int, default=10_000)
    parser.add_argument("--chunk-size", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    spec = make_spec(args.scenarios, args.chunk_size)
    print(
        f"machine: {platform.machine()}, {spec.total} scenarios in {spec.num_cells} cells, "
        f"chunks of {spec.chunk_size}",
        flush=True,
    )
    if args.part == "rss":
        seconds, solved = swept(spec)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"sweep {seconds:.1f} s, {solved} solved, peak RSS {peak:.0f} MiB")
        return
    jaxbez.solve(scenarios.generate(0, 64, "paper"))  # compiles
    times = {"bare": [], "sweep": []}
    counts = set()
    for k in range(args.repeats):
        order = ("bare", "sweep") if k % 2 == 0 else ("sweep", "bare")
        for name in order:
            seconds, solved = (bare if name == "bare" else swept)(spec)
            times[name].append(seconds)
            counts.add(solved)
            print(
                f"repeat {k}: {name:5s} {seconds:7.2f} s, {solved} verified solved, "
                f"{solved / seconds:6.1f} solved/s",
                flush=True,
            )
    if len(counts) != 1:
        raise SystemExit(f"the sweep and the bare solve disagree on successes: {counts}")
    solved = counts.pop()
    bare_rate = solved / np.median(times["bare"])
    sweep_rate = solved / np.median(times["sweep"])
    pairs = np.array(times["bare"]) / np.array(times["sweep"])
    print(
        f"median: bare {bare_rate:.1f} solved/s, sweep {sweep_rate:.1f} solved/s, "
        f"sweep/bare {sweep_rate / bare_rate:.3f} (pairs {np.round(pairs, 3).tolist()})"
    )


if __name__ == "__main__":
    main()
