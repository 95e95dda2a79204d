"""Accuracy of jaxbez.bezier against the `bezier` package and tight quadrature.

Prints the worst error over random curves of degree 1..10 in 2D and 3D, at scales
1e-3, 1 and 1e4, relative to each curve's scale (max |control point|), and the
arc-length error against scipy.quad (epsrel 1e-13) on curves whose speed stays above
a quarter of its mean, and on a cusp.

Usage:
    python experiments/accuracy_bezier.py [--curves-per-case 10]
"""

from __future__ import annotations

import argparse
import itertools
from math import comb

import bezier as oracle
import jax.numpy as jnp
import numpy as np
import scipy.integrate

import jaxbez  # noqa: F401  (float64)
from jaxbez import bezier


def oracle_curve(ctrl):
    return oracle.Curve(np.asfortranarray(ctrl.T), degree=ctrl.shape[0] - 1)


def reference_length(ctrl):
    hodograph = np.asarray(bezier.derivative(ctrl))
    n = hodograph.shape[0] - 1

    def speed(t):
        basis = [comb(n, i) * t**i * (1 - t) ** (n - i) for i in range(n + 1)]
        return np.linalg.norm(np.dot(basis, hodograph))

    return scipy.integrate.quad(speed, 0.0, 1.0, epsabs=0.0, epsrel=1e-13, limit=1000)[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves-per-case", type=int, default=10)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    s = np.concatenate([[0.0, 1.0], rng.uniform(size=30)])
    edges = np.linspace(0.0, 1.0, 9)
    worst = dict.fromkeys(["evaluate", "subdivide", "split", "hodograph", "elevate"], 0.0)
    for n, d, scale in itertools.product(range(1, 11), (2, 3), (1e-3, 1.0, 1e4)):
        ctrl = scale * rng.normal(size=(args.curves_per_case, n + 1, d))
        points = np.asarray(bezier.evaluate(ctrl, s))
        pieces = np.asarray(bezier.subdivide(ctrl, 3))
        left, _ = (np.asarray(x) for x in bezier.split(ctrl, 0.37))
        hodo = np.asarray(bezier.evaluate(bezier.derivative(ctrl), s))
        elevated = np.asarray(bezier.elevate(ctrl))
        for k, c in enumerate(ctrl):
            curve, size = oracle_curve(c), np.max(np.abs(c))
            errors = {
                "evaluate": points[k] - curve.evaluate_multi(s).T,
                "subdivide": pieces[k]
                - np.stack([curve.specialize(a, b).nodes.T for a, b in itertools.pairwise(edges)]),
                "split": left[k] - curve.specialize(0.0, 0.37).nodes.T,
                "hodograph": (hodo[k] - np.stack([curve.evaluate_hodograph(t)[:, 0] for t in s]))
                / n,
                "elevate": elevated[k] - curve.elevate().nodes.T,
            }
            for name, err in errors.items():
                worst[name] = max(worst[name], float(np.max(np.abs(err))) / size)

    print("| operation | worst error / curve scale (degree 1..10, 2D+3D, 600 curves) |")
    print("|---|---|")
    for name, value in worst.items():
        print(f"| {name} | {value:.1e} |")

    grid = np.linspace(0.0, 1.0, 2001)
    length_errors = []
    while len(length_errors) < 300:
        n, d = int(rng.integers(1, 11)), int(rng.integers(2, 4))
        ctrl = rng.normal(size=(n + 1, d))
        speed = np.linalg.norm(np.asarray(bezier.evaluate(bezier.derivative(ctrl), grid)), axis=-1)
        if speed.min() < 0.25 * speed.mean():
            continue
        ref = reference_length(ctrl)
        length_errors.append(
            [abs(float(bezier.arc_length(ctrl, num_pieces=p)) - ref) / ref for p in (8, 16, 32)]
        )
    length_errors = np.max(length_errors, axis=0)
    print("\narc length, 300 random curves with speed >= mean/4, 16 nodes per panel:")
    for p, e in zip((8, 16, 32), length_errors, strict=True):
        print(f"  {p:3d} panels: worst relative error {e:.1e}")
    cusp, _ = bezier.split(jnp.array([[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]), 0.7)
    ref = reference_length(np.asarray(cusp))
    print("cusp (P' = 0 at s = 5/7), relative error by panels:")
    for p in (8, 32, 128, 512):
        print(
            f"  {p:3d} panels: {abs(float(bezier.arc_length(cusp, num_pieces=p)) - ref) / ref:.1e}"
        )


if __name__ == "__main__":
    main()
