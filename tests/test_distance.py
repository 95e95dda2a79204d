"""Tests of jaxbez.distance against brute force, closed forms and finite differences."""

from math import comb

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from jax.test_util import check_grads

from jaxbez import bezier, distance

TOL = 1e-6
# Degree pairs and dimensions of the random test: every degree 1..9 appears, mixed
# degrees too, without compiling the search for all 81 combinations.
DEGREE_PAIRS = [(1, 1), (2, 3), (4, 5), (6, 7), (8, 9), (9, 1), (5, 5)]
SCALES = (1e-3, 1e-1, 1.0, 1e2, 1e4)


# ------------------------------------------------------------ reference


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
            fun, [s[i], s[j]], jac=True, method="L-BFGS-B", bounds=[(0, 1), (0, 1)],
            options={"ftol": 1e-15, "gtol": 1e-14, "maxiter": 200},
        )  # fmt: skip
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


# ---------------------------------------------------------- certified bounds


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize(("n", "m"), DEGREE_PAIRS)
def test_min_distance_encloses_brute_force_on_random_pairs(rng, n, m, d):
    pairs = [random_pair(rng, n, m, d) for _ in range(75)]  # 14 groups: 1050 pairs
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    result = distance.min_distance(a, b, tol=TOL)
    assert result.lower.shape == (75,)
    assert bool(jnp.all(result.lower <= result.upper))
    for k, (pa, pb) in enumerate(pairs):
        check_certified(jax.tree.map(lambda x, k=k: x[k], result), pa, pb)
    # On these ordinary pairs the default budget converges.
    assert bool(jnp.all(result.converged))


def _hard_cases():
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    curve = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [2.0, -1.0, 0.0], [3.0, 0.0, 1.0]])
    point = np.array([[0.3, 2.0, 0.0]] * 4)
    km = 1000.0
    return {
        "crossing lines": (line, np.array([[0.5, -1.0, 0.0], [0.5, 1.0, 0.0]]), 0.0),
        "parallel lines": (line, line + np.array([0.0, 0.7, 0.0]), 0.7),
        "parallel, shifted": (line, line + np.array([2.0, 0.7, 0.0]), np.hypot(1.0, 0.7)),
        "collinear overlap": (line, line + np.array([0.5, 0.0, 0.0]), 0.0),
        "identical curves": (curve, curve.copy(), 0.0),
        "reversed curve": (curve, curve[::-1].copy(), 0.0),
        "shared endpoint": (curve, curve[::-1] + (curve[-1] - curve[0]), 0.0),
        "point and line": (point[:2], line, 2.0),
        "point and point": (point, point + np.array([0.0, 0.0, 3.0]), 3.0),
        "degenerate same point": (point, point.copy(), 0.0),
        "elevated line overlaps": (np.asarray(bezier.elevate(line, 5)), line, 0.0),
        "near miss over km": (
            km * np.array([[-5, 0, 0], [-3, 0.1, 0], [0, 0.2, 0], [3, 0.1, 0], [5, 0, 0.0]]),
            km
            * np.array(
                [[0, -5, 0.08], [0.1, -2, 0.08], [0.2, 0, 0.08], [0.1, 2, 0.08], [0, 5, 0.08]]
            ),
            None,
        ),
    }


@pytest.mark.parametrize("case", list(_hard_cases()))
def test_min_distance_hard_cases(case):
    a, b, expected = _hard_cases()[case]
    result = distance.min_distance(a, b, tol=TOL)
    assert bool(result.converged), result
    check_certified(result, a, b, expected)
    if expected is not None:
        assert abs(float(result.upper) - expected) <= TOL + 1e-12


def test_near_miss_paths_typical_of_deconfliction(rng):
    """Kilometre paths passing 50-100 m apart: the case the solver cares about."""
    km = 1000.0
    for _ in range(20):
        gap = rng.uniform(50.0, 100.0)
        base = np.linspace(-5 * km, 5 * km, 6)
        a = np.stack([base, rng.normal(0, 300, 6), np.zeros(6)], -1)
        a[:, 1] -= a[:, 1].max()  # a stays at y <= 0 ...
        b = np.stack([base + rng.normal(0, 100, 6), rng.normal(0, 300, 6), np.zeros(6)], -1)
        b[:, 1] += gap - b[:, 1].min()  # ... b's hull at y >= gap
        result = distance.min_distance(a, b, tol=TOL)
        assert bool(result.converged)
        reference = check_certified(result, a, b)
        assert reference >= gap - 1e-9  # convex hulls are gap apart


def test_budget_exhaustion_keeps_the_bound_certified(rng):
    """With a tiny budget the search stops early: still lower <= true <= upper."""
    for _ in range(10):
        a, b = random_pair(rng, 5, 5, 3)
        for kwargs in (dict(max_iterations=0), dict(max_iterations=2, capacity=16, batch=2)):
            result = distance.min_distance(a, b, tol=1e-12, **kwargs)
            check_certified(result, a, b)
    # Capacity overflow: many near-tied pairs (identical long wiggly curves, offset).
    wiggle = np.stack([np.linspace(0, 1, 10), 0.05 * (-1.0) ** np.arange(10)], -1)
    shifted = wiggle + np.array([0.0, 0.3])
    result = distance.min_distance(
        wiggle, shifted, tol=1e-12, capacity=16, batch=4, max_iterations=30
    )
    check_certified(result, wiggle, shifted)


def test_batched_equals_loop_and_broadcasting(rng):
    pairs = [random_pair(rng, 4, 3, 3) for _ in range(6)]
    a = np.stack([p[0] for p in pairs]).reshape(2, 3, 5, 3)
    b = np.stack([p[1] for p in pairs]).reshape(2, 3, 4, 3)
    batched = distance.min_distance(a, b)
    assert batched.upper.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            single = distance.min_distance(a[i, j], b[i, j])
            np.testing.assert_allclose(batched.upper[i, j], single.upper, rtol=1e-13)
            np.testing.assert_allclose(batched.lower[i, j], single.lower, rtol=1e-13)
    # One curve against a batch broadcasts.
    one = distance.min_distance(a[0, 0], b)
    np.testing.assert_allclose(one.upper[0, 0], batched.upper[0, 0], rtol=1e-13)
    assert one.upper.shape == (2, 3)


def test_pairwise_min_distance_orders_pairs(rng):
    ctrl = rng.normal(size=(2, 4, 6, 3)) + np.arange(4)[:, None, None] * 3.0
    result = distance.pairwise_min_distance(ctrl)
    assert result.upper.shape == (2, 6)
    i, j = distance.pair_indices(4)
    np.testing.assert_array_equal(i, [0, 0, 0, 1, 1, 2])
    np.testing.assert_array_equal(j, [1, 2, 3, 2, 3, 3])
    for k in range(6):
        single = distance.min_distance(ctrl[1, i[k]], ctrl[1, j[k]])
        np.testing.assert_allclose(result.upper[1, k], single.upper, rtol=1e-13)


def test_jit_and_vmap_of_min_distance(rng):
    a, b = random_pair(rng, 5, 5, 3)
    eager = distance.min_distance(a, b)
    jitted = jax.jit(distance.min_distance)(a, b)
    np.testing.assert_allclose(jitted.upper, eager.upper, rtol=1e-13)
    stacked = jax.vmap(distance.min_distance)(jnp.stack([a, a]), jnp.stack([b, b]))
    np.testing.assert_allclose(stacked.lower, [eager.lower] * 2, rtol=1e-13)


# --------------------------------------------------- differentiable separation


def test_polygon_deviation_bounds_curve_to_polygon_distance(rng):
    """The Nairn-Peters-Lutterkort bound, checked pointwise at Greville pairing."""
    s = np.linspace(0.0, 1.0, 401)
    for n in range(1, 10):
        for depth in (0, 2):
            ctrl = rng.normal(size=(n + 1, 3))
            bound = float(distance.polygon_deviation(ctrl, depth=depth))
            worst = 0.0
            for piece in np.asarray(bezier.subdivide(ctrl, depth)):
                curve = np_evaluate(piece, s)
                polygon = np.stack(
                    [np.interp(s, np.linspace(0, 1, n + 1), piece[:, k]) for k in range(3)], -1
                )
                worst = max(worst, np.max(np.linalg.norm(curve - polygon, axis=-1)))
            assert worst <= bound * (1 + 1e-12) + 1e-15
            if n == 2 and depth == 0:  # sharp for quadratics
                assert worst >= 0.999 * bound


@pytest.mark.parametrize("depth", [1, 2, 3, 4])
def test_separation_error_within_its_margin(rng, depth):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    sep = distance.separation(a, b, depth=depth)
    margin = distance.separation_margin(a, b, depth=depth)
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    slack = 1e-12 * scale + 1e-9
    assert bool(jnp.all(sep - margin <= certified.upper + slack))
    assert bool(jnp.all(sep + margin >= certified.lower - slack))
    # The polygon's segments contain points on the curve (piece endpoints) ...
    assert bool(jnp.all(sep <= distance.paper_min_distance(a, b, 1e9, max_depth=depth)[0] + slack))


@pytest.mark.parametrize("depth", [1, 3])
def test_certified_separation_is_a_tighter_lower_bound(rng, depth):
    pairs = [random_pair(rng, 5, 4, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    bound = distance.certified_separation(a, b, depth=depth)
    global_bound = distance.separation(a, b, depth=depth) - distance.separation_margin(
        a, b, depth=depth
    )
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    assert bool(jnp.all(bound <= certified.upper + 1e-12 * scale + 1e-9))
    assert bool(jnp.all(bound >= global_bound - 1e-12 * scale))
    assert bool(jnp.any(bound > global_bound + 1e-6 * scale))  # strictly tighter somewhere
    pairwise = distance.pairwise_certified_separation(jnp.stack([a[:5], a[5:10]], 1))
    np.testing.assert_allclose(pairwise[:, 0], distance.certified_separation(a[:5], a[5:10]))


def test_separation_margin_shrinks_fourfold_per_level(rng):
    ctrl = jnp.asarray(rng.normal(size=(6, 3)))
    margins = [float(distance.polygon_deviation(ctrl, depth=k)) for k in range(2, 8)]
    ratios = np.array(margins[:-1]) / np.array(margins[1:])
    assert np.all(ratios > 3.0)
    assert np.all(ratios < 5.0)


def test_separation_gradient_matches_finite_differences(rng):
    functions = [
        jax.jit(lambda x, y, f=f: f(x, y, depth=3))
        for f in (distance.separation, distance.separation_margin, distance.certified_separation)
    ]
    checked = 0
    while checked < 8:
        a, b = random_pair(rng, 5, 5, 3)
        a, b = a / np.max(np.abs(a)), b / np.max(np.abs(a))
        if float(distance.separation(a, b)) < 0.1:
            continue  # intersecting pairs have a zero, kinked distance
        for fn in functions:
            check_grads(fn, (a, b), order=1, modes=("rev",), eps=1e-7, atol=1e-5, rtol=1e-5)
        checked += 1


def test_separation_gradient_is_finite_when_curves_touch():
    line = jnp.array([[0.0, 0.0], [1.0, 0.0]])
    other = jnp.array([[0.5, -1.0], [0.5, 1.0]])
    grads = jax.grad(lambda x, y: distance.separation(x, y), argnums=(0, 1))(line, other)
    assert float(distance.separation(line, other)) == 0.0
    assert all(np.all(np.isfinite(np.asarray(g))) for g in grads)


def test_pairwise_separation_matches_pairs(rng):
    ctrl = jnp.asarray(rng.normal(size=(3, 4, 6, 3)))
    value, margin = distance.pairwise_separation(ctrl, depth=2)
    assert value.shape == margin.shape == (3, 6)
    i, j = distance.pair_indices(4)
    for k in range(6):
        np.testing.assert_allclose(
            value[:, k], distance.separation(ctrl[:, i[k]], ctrl[:, j[k]], depth=2), rtol=1e-14
        )
        np.testing.assert_allclose(
            margin[:, k],
            distance.separation_margin(ctrl[:, i[k]], ctrl[:, j[k]], depth=2),
            rtol=1e-14,
        )


# ------------------------------------------------------------- the paper's way


def test_paper_min_distance_overestimates_by_at_most_e_min(rng):
    for _ in range(10):
        a, b = random_pair(rng, 5, 5, 3)
        a, b = 1000.0 * a / np.max(np.abs(a)), 1000.0 * b / np.max(np.abs(a))
        value, s, t = distance.paper_min_distance(a, b, 60.0)
        certified = distance.min_distance(a, b)
        assert float(value) >= float(certified.lower) - 1e-9
        assert float(value) <= float(certified.upper) + 60.0
        np.testing.assert_allclose(
            value, np.linalg.norm(np_evaluate(a, float(s))[0] - np_evaluate(b, float(t))[0]),
            rtol=1e-12,
        )  # fmt: skip


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 3))), "same dimension"),
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), tol=0.0), "tol"),
        (lambda: distance.min_distance(np.zeros((2, 3, 2)), np.zeros((3, 3, 2))), "broadcast"),
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), capacity=8),
         "do not fit capacity"),
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), batch=100),
         "batch must be"),
        (lambda: distance.pairwise_min_distance(np.zeros((1, 3, 2))), "m >= 2"),
        (lambda: distance.separation(np.zeros((3, 2)), np.zeros((3, 2)), depth=13), "depth"),
        (lambda: distance.paper_min_distance(np.zeros((3, 2)), np.zeros((3, 2)), -1.0), "e_min"),
    ],
)  # fmt: skip
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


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
        lower2, squared, _, _ = (float(x) for x in distance._segment_lower_bound(p0, p1, q0, q1))
        # Reference: dense grid, then L-BFGS-B on the convex quadratic in (u, v).
        pts_p = p0 + u[:, None] * (p1 - p0)
        d = q1 - q0
        t = np.clip((pts_p - q0) @ d / max(d @ d, 1e-300), 0.0, 1.0)
        k0 = int(np.argmin(np.sum((pts_p - q0 - t[:, None] * d) ** 2, axis=-1)))

        def fun(x, p0=p0, p1=p1, q0=q0, d=d):
            diff = p0 + x[0] * (p1 - p0) - q0 - x[1] * d
            return diff @ diff, np.array([2 * diff @ (p1 - p0), -2 * diff @ d])

        exact2 = scipy.optimize.minimize(
            fun, [u[k0], t[k0]], jac=True, method="L-BFGS-B", bounds=[(0, 1), (0, 1)],
            options={"ftol": 1e-16, "gtol": 1e-14},
        ).fun  # fmt: skip
        assert lower2 <= exact2 + 1e-12
        assert squared <= exact2 + 1e-12  # the candidate is optimal
        assert squared - lower2 <= 1e-12  # so the bound is tight


def test_retry_converges_side_by_side_paths_and_stays_certified():
    """Formation-like paths 60 m apart: a long near-tie that overflows small frontiers."""
    x = np.linspace(-5000.0, 5000.0, 6)
    a = np.stack([x, 200.0 * np.sin(x / 2000.0), np.zeros(6)], -1)
    b = a + np.array([0.0, 60.0, 0.0]) + np.array([0, 3.0, -2.0, 4.0, -1.0, 0])[:, None] * [0, 1, 0]
    small = dict(capacity=16, batch=2, max_iterations=40)
    once = distance.min_distance(a, b, tol=1e-6, retry=False, **small)
    twice = distance.min_distance(a, b, tol=1e-6, retry=True, **small)
    assert not bool(once.converged)  # the small budget alone does not suffice ...
    check_certified(once, a, b)
    assert float(twice.upper - twice.lower) <= float(once.upper - once.lower)
    check_certified(twice, a, b)  # ... and the retry stays certified
    assert float(twice.lower) >= float(once.lower)


def test_pruned_certified_separation_is_certified_and_matches_full_search(rng):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(40)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    for depth, keep in [(2, 2), (3, 8), (5, 16)]:
        bound = distance.pruned_certified_separation(a, b, depth=depth, keep=keep)
        assert bound.shape == (40,)
        assert bool(jnp.all(bound <= certified.upper + 1e-12 * scale + 1e-9))
    # Examining every piece pair gives the full certified_separation.
    full = distance.pruned_certified_separation(a, b, depth=2, keep=10_000)
    np.testing.assert_allclose(full, distance.certified_separation(a, b, depth=2), rtol=1e-12)
    # Deeper is tighter in the median (deviations shrink 4x per level).
    coarse = distance.pruned_certified_separation(a, b, depth=2, keep=8)
    fine = distance.pruned_certified_separation(a, b, depth=5, keep=16)
    assert float(jnp.median(fine - coarse)) > 0.0
    check_grads(
        jax.jit(lambda x, y: distance.pruned_certified_separation(x, y, depth=4, keep=8)),
        (a[0] / scale[0], b[0] / scale[0]), order=1, modes=("rev",), eps=1e-7, atol=1e-5,
        rtol=1e-5,
    )  # fmt: skip


# ------------------------------------------- local distance (solver's in-loop rows)


def test_local_min_distance_is_an_upper_bound_and_usually_exact(rng):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    local, s, t = distance.local_min_distance(a, b, num_samples=32, num_starts=4)
    certified = distance.min_distance(a, b, tol=TOL)
    # The distance of two actual curve points, never below the certified lower bound ...
    on_curves = np.linalg.norm(
        np.stack([np_evaluate(pa, float(si))[0] - np_evaluate(pb, float(ti))[0]
                  for (pa, pb), si, ti in zip(pairs, s, t, strict=True)]), axis=-1,
    )  # fmt: skip
    np.testing.assert_allclose(local, on_curves, rtol=1e-12, atol=1e-12)
    assert bool(jnp.all(local >= certified.lower - 1e-12))
    # ... and on ordinary pairs it finds the global minimum (within TOL) nearly always.
    exact = np.asarray(local - certified.upper <= TOL + 1e-12 * np.abs(certified.upper))
    assert exact.mean() >= 0.9, exact.mean()


def test_local_min_distance_gradient_matches_finite_differences(rng):
    checked = 0
    while checked < 5:
        a, b = random_pair(rng, 5, 5, 3)
        a, b = a / np.max(np.abs(a)), b / np.max(np.abs(a))
        if float(distance.min_distance(a, b).lower) < 0.1:
            continue  # intersecting pairs have a zero, kinked distance

        def fn(x, y):
            return distance.local_min_distance(x, y, num_samples=32, refine_steps=12)[0]

        check_grads(fn, (a, b), order=1, modes=("rev",), eps=1e-6, atol=1e-4, rtol=1e-4)
        checked += 1


def test_trackers_follow_their_minimum_and_adopt_a_closer_one():
    # Two horizontal lines that meet a vertical one: a wide U and a bar through it.
    u_shape = jnp.array([[0.0, 1.0], [0.0, -1.0], [2.0, -1.0], [2.0, 1.0]])
    bar = jnp.array([[-0.5, 0.5], [2.5, 0.5]])
    trackers = distance._initial_trackers(u_shape, bar, 32, 4, 2)
    # Two distinct local minima (the bar crosses both arms), both at distance ~0.
    assert float(jnp.max(jnp.abs(trackers[0] - trackers[1]))) > 0.1
    rows = distance._tracked_distances(u_shape, bar, trackers, 4)
    np.testing.assert_allclose(rows, 0.0, atol=1e-6)
    # A tracker stuck in a far basin is replaced by the grid's closer pair.
    far = jnp.array([[1.0, 0.0], [1.0, 0.0]])  # both slots on the bar's far end
    updated = distance._update_trackers(u_shape, bar, far, 16, 4)
    assert float(jnp.min(distance._tracked_distances(u_shape, bar, updated, 4))) < 1e-3


def test_refine_only_trackers_descend_but_adopt_no_new_basin():
    # A wide U and a bar through both arms. One tracker starts near the right crossing
    # and descends onto it; the other sits at a stationary pair (the U's bottom middle
    # below the bar's middle, 1 apart) and stays: without the grid search nothing
    # offers it the left crossing.
    u_shape = jnp.array([[0.0, 1.0], [0.0, -1.0], [2.0, -1.0], [2.0, 1.0]])
    bar = jnp.array([[-0.5, 0.5], [2.5, 0.5]])
    start = jnp.array([[0.85, 0.8], [0.5, 0.5]])
    before = np.asarray(distance._tracked_distances(u_shape, bar, start, 0))
    refined = distance._refine_trackers(u_shape, bar, start, 4)
    after = np.asarray(distance._tracked_distances(u_shape, bar, refined, 0))
    assert np.all(after <= before + 1e-12)
    assert after[0] < 1e-3 < before[0]
    np.testing.assert_allclose(after[1], 1.0, atol=1e-9)
    np.testing.assert_allclose(refined[1], start[1], atol=1e-9)
