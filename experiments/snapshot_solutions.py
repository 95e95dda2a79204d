"""Solve a batch of scenarios and save every ``Solution`` field, or compare two such files.

The check behind a pure restructuring: the same scenarios, the same config, on two trees
(for example ``PYTHONPATH=/path/to/old/tree`` for the old one), and every field compared
bitwise (NaN equal to NaN).

Usage:
    python experiments/snapshot_solutions.py save OUT.npz [--batch 4096] [--seed 0]
        [--preset paper] [--config "{'method': 'sqp'}"]
    python experiments/snapshot_solutions.py compare A.npz B.npz [--not-attempted-nan]

Snapshots saved before a field was renamed are read under its new name (RENAMED).
"""

from __future__ import annotations

import argparse
import ast
import sys
import time

import numpy as np


def save(args) -> None:
    import jax

    import jaxbez

    scen = jaxbez.scenarios.generate(args.seed, args.batch, args.preset)
    config = jaxbez.SolverConfig(**ast.literal_eval(args.config))
    start = time.perf_counter()
    solution = jax.block_until_ready(jaxbez.solve(scen, config=config))
    seconds = time.perf_counter() - start
    names = getattr(solution, "fields", None) or solution._fields  # a NamedTuple before
    fields = {name: np.asarray(getattr(solution, name)) for name in names}
    np.savez(args.out, **fields)
    print(
        f"{args.out}: {args.batch} scenarios in {seconds:.1f} s (compilation included), "
        f"{int(fields['success'].sum())} successes, jaxbez from {jaxbez.__file__}"
    )


# Fields renamed since a snapshot was saved: old name -> new name.
RENAMED = {"min_separation": "achieved_separation"}
# Status codes of scenarios never attempted (INVALID_INPUT, INFEASIBLE), and the fields
# that are NaN there since they stopped reporting the initial guess's values.
NOT_ATTEMPTED = (4, 5)
GUESS_FIELDS = ("cost", "energy", "length")


def _load(path: str, not_attempted_nan: bool) -> dict:
    fields = {RENAMED.get(name, name): value for name, value in np.load(path).items()}
    if not_attempted_nan:
        skipped = np.isin(fields["status"], NOT_ATTEMPTED)
        for name in GUESS_FIELDS:
            fields[name] = np.where(skipped, np.nan, fields[name])
    return fields


def compare(args) -> int:
    a = _load(args.a, args.not_attempted_nan)
    b = _load(args.b, args.not_attempted_nan)
    names = sorted(set(a) | set(b))
    differ = 0
    for name in names:
        if name not in a or name not in b:
            print(f"{name}: only in {args.a if name in a else args.b}")
            differ += 1
            continue
        x, y = a[name], b[name]
        same = x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True)
        print(f"{name}: {'identical' if same else 'DIFFERENT'} {x.shape} {x.dtype}")
        differ += not same
    print("all fields identical" if not differ else f"{differ} fields differ")
    return 1 if differ else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    saver = commands.add_parser("save")
    saver.add_argument("out")
    saver.add_argument("--batch", type=int, default=4096)
    saver.add_argument("--seed", type=int, default=0)
    saver.add_argument("--preset", default="paper")
    saver.add_argument("--config", default="{}", help="dict of SolverConfig fields")
    comparer = commands.add_parser("compare")
    comparer.add_argument("a")
    comparer.add_argument("b")
    comparer.add_argument(
        "--not-attempted-nan",
        action="store_true",
        help="set cost, energy and length to NaN where a scenario was not attempted, in "
        "both files (to compare a snapshot saved before they became NaN there)",
    )
    args = parser.parse_args()
    if args.command == "save":
        save(args)
        return 0
    return compare(args)


if __name__ == "__main__":
    sys.exit(main())
