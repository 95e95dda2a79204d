"""Wall time of the README's quick start, as a new user runs it: fresh processes.

``cold``: no persistent compilation cache (a script's default); ``cache, first``: with
``JAXBEZ_COMPILATION_CACHE`` set to an empty directory; ``cache, warm``: a second
process with that directory. Each is the wall time of ``python -c <the README's python
block>`` (imports, compilation, solve, verify, table), ``--repeats`` times, medians.

    python experiments/bench_quickstart.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

README = pathlib.Path(__file__).parents[1] / "README.md"


def _run(code: str, cache: str | None) -> float:
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env.pop("JAXBEZ_COMPILATION_CACHE", None)
    if cache is not None:
        env["JAXBEZ_COMPILATION_CACHE"] = cache
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    code = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)[0]
    times: dict[str, list[float]] = {"cold": [], "cache, first": [], "cache, warm": []}
    for _ in range(args.repeats):
        times["cold"].append(_run(code, None))
        with tempfile.TemporaryDirectory() as cache:
            times["cache, first"].append(_run(code, cache))
            times["cache, warm"].append(_run(code, cache))
    print("| the README's quick start | median (s) | runs (s) |")
    print("|---|---|---|")
    for name, values in times.items():
        runs = ", ".join(f"{v:.1f}" for v in values)
        print(f"| {name} | {statistics.median(values):.1f} | {runs} |")


if __name__ == "__main__":
    main()
