"""Compile time of a first ``jaxbez.solve`` call: cold, with a warm cache, a new batch size.

Each measurement runs in a fresh Python process (``python -c``), so that nothing is
compiled yet: ``cold`` has no persistent cache; ``cache, first`` fills an empty cache
directory (``jaxbez.enable_compilation_cache``); ``cache, warm`` is a second process
with that directory; ``new batch size`` is, in the warm process, a second call with
another batch size. The times are the wall time of ``solve`` on ``--batch`` paper
scenarios (compilation and solving), and of the same call once compiled (``solve
only``) for reference. ``--repeats`` times each, medians.

    python experiments/bench_compile.py [--batch 64] [--repeats 3]

``--xla-options B`` instead compares the kernels' XLA options
(:func:`jaxbez._cache.kernel_compiler_options`) with XLA's defaults, alternating fresh
processes: each one's cold first call on ``--batch`` scenarios, then the compiled solve
of ``B`` other paper scenarios (the faster of two calls) and its successes.

    python experiments/bench_compile.py --xla-options 1024 [--batch 64] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

import numpy as np

PROGRAM = """
import json, sys, time
import jaxbez
from jaxbez import scenarios
if sys.argv[1] != "none":
    jaxbez.enable_compilation_cache(sys.argv[1])
batch = int(sys.argv[2])
first = scenarios.generate(0, batch, "paper")
begin = time.perf_counter(); jaxbez.solve(first); first_call = time.perf_counter() - begin
begin = time.perf_counter(); jaxbez.solve(first); again = time.perf_counter() - begin
other = scenarios.generate(1, batch + 37, "paper")
begin = time.perf_counter(); jaxbez.solve(other); new_batch = time.perf_counter() - begin
begin = time.perf_counter(); jaxbez.solve(other); new_again = time.perf_counter() - begin
print(json.dumps(dict(first=first_call, again=again, new_batch=new_batch, new_again=new_again)))
"""


OPTIONS_PROGRAM = """
import json, sys, time
import numpy as np
from jaxbez import _cache
if sys.argv[1] == "xla-defaults":
    _cache._CPU_OPTIONS = {}  # before any kernel is built
import jaxbez
from jaxbez import scenarios
first = scenarios.generate(0, int(sys.argv[2]), "paper")
begin = time.perf_counter(); jaxbez.solve(first); first_call = time.perf_counter() - begin
big = scenarios.generate(1, int(sys.argv[3]), "paper")
times = []
for _ in range(2):
    begin = time.perf_counter(); solution = jaxbez.solve(big)
    times.append(time.perf_counter() - begin)
print(json.dumps(dict(first=first_call, solve=min(times), successes=int(np.sum(solution.success)),
                      options=_cache.kernel_compiler_options())))
"""


def compare_options(batch: int, big: int, repeats: int) -> None:
    """The kernels' XLA options against XLA's defaults (``--xla-options``)."""
    settings = ("kernel options", "xla-defaults")
    rows = {name: [] for name in settings}
    for k in range(repeats):
        for name in settings:
            command = [sys.executable, "-c", OPTIONS_PROGRAM, name, str(batch), str(big)]
            out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
            rows[name].append(json.loads(out.strip().splitlines()[-1]))
            print(f"repeat {k}, {name}: {rows[name][-1]}", flush=True)
    print(f"\ncold first call on {batch} scenarios, compiled solve of {big}; medians of {repeats}:")
    for name, runs in rows.items():
        first, solve = (np.median([r[key] for r in runs]) for key in ("first", "solve"))
        print(
            f"  {name:15s} ({runs[0]['options']}): first call {first:6.2f} s, solve "
            f"{solve:6.2f} s ({big / solve:6.1f} scenarios/s), successes "
            f"{sorted({r['successes'] for r in runs})}"
        )
    ratio = [a["solve"] / b["solve"] for a, b in zip(*rows.values(), strict=True)]
    print(f"  solve time, kernel options / defaults, per repeat: {np.round(ratio, 3).tolist()}")


def run(cache: str, batch: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", PROGRAM, cache, str(batch)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--xla-options",
        type=int,
        default=0,
        metavar="B",
        help="compare the kernels' XLA options with XLA's defaults",
    )
    args = parser.parse_args()
    if args.xla_options:
        compare_options(args.batch, args.xla_options, args.repeats)
        return
    rows = {
        "cold (no cache)": [],
        "cache, first process": [],
        "cache, warm process": [],
        "new batch size, after the first call": [],
        "solve only (compiled)": [],
    }
    for k in range(args.repeats):
        cold = run("none", args.batch)
        with tempfile.TemporaryDirectory() as cache:
            filling = run(cache, args.batch)
            warm = run(cache, args.batch)
        rows["cold (no cache)"].append(cold["first"])
        rows["cache, first process"].append(filling["first"])
        rows["cache, warm process"].append(warm["first"])
        rows["new batch size, after the first call"].append(cold["new_batch"] - cold["new_again"])
        rows["solve only (compiled)"].append(cold["again"])
        print(
            f"repeat {k}: cold {cold}, cache first {filling['first']:.1f} s, "
            f"warm {warm['first']:.1f} s",
            flush=True,
        )
    print(f"\nbatch {args.batch} (new batch size: {args.batch + 37}); medians of {args.repeats}:")
    for name, values in rows.items():
        print(f"  {name:40s} {np.median(values):6.2f} s  ({', '.join(f'{v:.2f}' for v in values)})")


if __name__ == "__main__":
    main()
