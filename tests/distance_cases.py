"""Reference implementations and random cases shared by the distance tests."""

from math import comb

import numpy as np
import scipy.optimize

TOL = 1e-6


# Degree pairs and dimensions of the random test: every degree 1..9 appears, mixed
# degrees too, without compiling the search for all 81 combinations.
DEGREE_PAIRS = [(1, 1), (2, 3), (4, 5), (6, 7), (8, 9), (9, 1), (5, 5)]


SCALES = (1e-3, 1e-1, 1.0, 1e2, 1e4)


def np_evaluate(ctrl, s):
    """Independent numpy Bézier evaluation (closed-form Bernstein basis)."""
    n = ctrl.shape[-2] - 1
    i = np.arange(n + 1)
    binom = np.array([comb(n, k) for k in i], dtype=np.float64)
    s = np.atleast_1d(s)[:, None]
    return (binom * s**i * (1 - s) ** (n - i)) @ ctrl


def np_hodograph(ctrl):
    return (ctrl.shape[-2] - 1) * np.diff(ctrl, axis=-2)


def brute_force(a, b, grid=201):
    """Dense sampling of the parameter square, refined by L-BFGS-B from the best samples."""
    s = np.linspace(0.0, 1.0, grid)
    pa, pb = np_evaluate(a, s), np_evaluate(b, s)
    dist2 = np.sum((pa[:, None, :] - pb[None, :, :]) ** 2, axis=-1)
    da, db = np_hodograph(a), np_hodograph(b)

    def fun(x):
        diff = np_evaluate(a, x[0])[0] - np_evaluate(b, x[1])[0]
        grad = np.array(
            [
                2 * diff @ (np_evaluate(da, x[0])[0] if a.shape[0] > 1 else 0.0),
                -2 * diff @ (np_evaluate(db, x[1])[0] if b.shape[0] > 1 else 0.0),
            ]
        )
        return diff @ diff, grad

    best = dist2.min()
    for flat in np.argsort(dist2, axis=None)[:3]:
        i, j = np.unravel_index(flat, dist2.shape)
        res = scipy.optimize.minimize(
            fun,
            [s[i], s[j]],
            jac=True,
            method="L-BFGS-B",
            bounds=[(0, 1), (0, 1)],
            options={"ftol": 1e-15, "gtol": 1e-14, "maxiter": 200},
        )
        best = min(best, res.fun)
    return np.sqrt(max(best, 0.0))


def random_pair(rng, n, m, d):
    scale = float(rng.choice(SCALES))
    a = rng.normal(size=(n + 1, d))
    b = rng.normal(size=(m + 1, d)) + rng.normal(size=d) * rng.uniform(0.0, 3.0)
    return scale * a, scale * b


def check_certified(result, a, b, expected=None, rounding=1e-12):
    """``lower <= true <= upper`` (true from brute force or a closed form)."""
    lower, upper = float(result.lower), float(result.upper)
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-300)
    reference = brute_force(a, b) if expected is None else expected
    # upper is a real distance on the curves ...
    on_curves = np.linalg.norm(
        np_evaluate(a, float(result.s))[0] - np_evaluate(b, float(result.t))[0]
    )
    np.testing.assert_allclose(upper, on_curves, rtol=1e-12, atol=rounding * scale)
    # ... the lower bound is below the true minimum ...
    assert lower <= reference + rounding * scale, (lower, reference)
    # ... and when converged, upper is within tol of it.
    if bool(result.converged):
        assert upper - lower <= TOL
        assert upper <= reference + TOL + rounding * scale, (upper, reference)
    return reference
