"""Compile time of a first ``jaxbez.solve`` call: cold, with a warm cache, a new batch size.

Each measurement runs in a fresh Python process (``python -c``), so that nothing is
compiled yet: ``cold`` has no persistent cache; ``cache, first`` fills an empty cache
directory (``jaxbez.enable_compilation_cache``); ``cache, warm`` is a second process
with that directory; ``new batch size`` is, in the warm process, a second call with
another batch size. The times are the wall time of ``solve`` on ``--batch`` paper
scenarios (compilation and solving), and of the same call once compiled (``solve
only``) for reference. ``--repeats`` times each, medians.

    python experiments/bench_compile.py [--batch 64] [--repeats 3]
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


def run(cache: str, batch: int) -> dict:
    out = subprocess.run([sys.executable, "-c", PROGRAM, cache, str(batch)], check=True,
                         capture_output=True, text=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = {"cold (no cache)": [], "cache, first process": [], "cache, warm process": [],
            "new batch size, after the first call": [], "solve only (compiled)": []}  # fmt: skip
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
        print(f"repeat {k}: cold {cold}, cache first {filling['first']:.1f} s, "
              f"warm {warm['first']:.1f} s", flush=True)  # fmt: skip
    print(f"\nbatch {args.batch} (new batch size: {args.batch + 37}); medians of {args.repeats}:")
    for name, values in rows.items():
        print(f"  {name:40s} {np.median(values):6.2f} s  ({', '.join(f'{v:.2f}' for v in values)})")


if __name__ == "__main__":
    main()
