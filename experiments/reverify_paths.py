"""Re-checks the successes of ``jaxbez paper``'s ``paths_*.npz`` with a stricter verifier.

Rebuilds the scenarios from each file alone (:func:`jaxbez.paper.load_paths`) and runs
:func:`jaxbez.verify.verify` with finer Bernstein bounds and a tighter distance
tolerance than the experiment's defaults.

Run: ``python experiments/reverify_paths.py out/paper [--depth 6] [--tol 1e-5]``
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import verify
from jaxbez.paper import load_paths


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder")
    parser.add_argument("--depth", type=int, default=6, help="Bernstein subdivision depth")
    parser.add_argument("--tol", type=float, default=1e-5, help="distance tolerance (m)")
    args = parser.parse_args(argv)
    for path in sorted(pathlib.Path(args.folder).glob("paths_*.npz")):
        scen, ctrl, success = load_paths(path)
        check = verify.verify(scen, ctrl, bound_depth=args.depth, distance_tol=args.tol)
        passed = np.asarray(check.passed)
        smallest = np.min(np.asarray(check.min_separation)[success], initial=np.inf)
        print(
            f"{path.name}: {int(success.sum())} successes, "
            f"{int(np.sum(success & ~passed))} fail the stricter check, "
            f"smallest certified separation of the successes {smallest:.3f} m"
        )


if __name__ == "__main__":
    main()
