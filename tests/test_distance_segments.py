"""Tests of jaxbez.distance.segments: segment geometry against dense sampling and scipy."""

import numpy as np
import scipy.optimize

from jaxbez.distance import segments


def test_segment_lower_bound_is_certified_and_tight(rng):
    """The convex-duality bound on squared segment distance, incl. near-parallel segments."""
    u = np.linspace(0.0, 1.0, 801)
    for k in range(300):
        p0, p1, q0 = rng.normal(size=(3, 3))
        if k % 3 == 0:  # nearly parallel
            q1 = q0 + (p1 - p0) * rng.uniform(0.2, 2.0) + 1e-9 * rng.normal(size=3)
        elif k % 3 == 1:  # exactly parallel or degenerate
            q1 = q0 + (p1 - p0) * rng.choice([0.0, 1.0, -0.5])
        else:
            q1 = rng.normal(size=3)
        lower2, squared, _, _ = (float(x) for x in segments.segment_lower_bound(p0, p1, q0, q1))
        # Reference: dense grid, then L-BFGS-B on the convex quadratic in (u, v).
        pts_p = p0 + u[:, None] * (p1 - p0)
        d = q1 - q0
        t = np.clip((pts_p - q0) @ d / max(d @ d, 1e-300), 0.0, 1.0)
        k0 = int(np.argmin(np.sum((pts_p - q0 - t[:, None] * d) ** 2, axis=-1)))

        def fun(x, p0=p0, p1=p1, q0=q0, d=d):
            diff = p0 + x[0] * (p1 - p0) - q0 - x[1] * d
            return diff @ diff, np.array([2 * diff @ (p1 - p0), -2 * diff @ d])

        exact2 = scipy.optimize.minimize(
            fun,
            [u[k0], t[k0]],
            jac=True,
            method="L-BFGS-B",
            bounds=[(0, 1), (0, 1)],
            options={"ftol": 1e-16, "gtol": 1e-14},
        ).fun
        assert lower2 <= exact2 + 1e-12
        assert squared <= exact2 + 1e-12  # the candidate is optimal
        assert squared - lower2 <= 1e-12  # so the bound is tight
