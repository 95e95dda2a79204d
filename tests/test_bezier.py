"""Tests of jaxbez.bezier against the `bezier` package, closed forms and quadrature."""

import itertools
from math import comb

import bezier as oracle
import hypothesis.extra.numpy as hnp
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
from hypothesis import given
from hypothesis import strategies as st
from jax.test_util import check_grads

from jaxbez import bezier

DEGREES = range(1, 11)
DIMS = (2, 3)
SCALES = (1e-3, 1.0, 1e4)
CURVE_TOL = 1e-12  # max error relative to the curve's scale (issue 2)
LENGTH_TOL = 1e-10  # relative, on curves whose speed stays above a quarter of its mean


def random_curves(rng, n, d, num, scale=1.0):
    """``(num, n+1, d)`` random control points of the given scale."""
    return scale * rng.normal(size=(num, n + 1, d))


def oracle_curve(ctrl):
    """The `bezier` package's curve for ``ctrl (n+1, d)`` (it stores ``(d, n+1)``)."""
    ctrl = np.asarray(ctrl)
    return oracle.Curve(np.asfortranarray(ctrl.T), degree=ctrl.shape[0] - 1)


def scale_of(ctrl):
    return np.max(np.abs(ctrl), axis=(-2, -1), keepdims=True)


def rel_err(actual, expected, scale):
    return float(np.max(np.abs(np.asarray(actual) - np.asarray(expected)) / scale))


# ----------------------------------------------------------- against the oracle


@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("n", DEGREES)
def test_evaluate_matches_bezier_package(rng, n, d):
    s = np.concatenate([[0.0, 1.0], rng.uniform(size=30)])
    for scale in SCALES:
        ctrl = random_curves(rng, n, d, 8, scale)
        ours = np.asarray(bezier.evaluate(ctrl, s))
        theirs = np.stack([oracle_curve(c).evaluate_multi(s).T for c in ctrl])
        assert ours.shape == (8, s.size, d)
        assert rel_err(ours, theirs, scale_of(ctrl)) <= CURVE_TOL


@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("n", DEGREES)
def test_subdivide_and_split_match_specialize(rng, n, d):
    depth = 3
    for scale in SCALES:
        ctrl = random_curves(rng, n, d, 4, scale)
        pieces = np.asarray(bezier.subdivide(ctrl, depth))
        assert pieces.shape == (4, 2**depth, n + 1, d)
        s0 = rng.uniform(0.05, 0.95)
        left, right = (np.asarray(x) for x in bezier.split(ctrl, s0))
        for c, curve_pieces, lc, rc in zip(ctrl, pieces, left, right, strict=True):
            curve = oracle_curve(c)
            edges = np.linspace(0.0, 1.0, 2**depth + 1)
            expected = np.stack(
                [curve.specialize(a, b).nodes.T for a, b in itertools.pairwise(edges)]
            )
            assert rel_err(curve_pieces, expected, scale_of(c)) <= CURVE_TOL
            assert rel_err(lc, curve.specialize(0.0, s0).nodes.T, scale_of(c)) <= CURVE_TOL
            assert rel_err(rc, curve.specialize(s0, 1.0).nodes.T, scale_of(c)) <= CURVE_TOL


@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("n", DEGREES)
def test_hodograph_and_elevation_match_bezier_package(rng, n, d):
    s = rng.uniform(size=12)
    for scale in SCALES:
        ctrl = random_curves(rng, n, d, 4, scale)
        hodograph = np.asarray(bezier.evaluate(bezier.derivative(ctrl), s))
        elevated = np.asarray(bezier.elevate(ctrl))
        for c, h, e in zip(ctrl, hodograph, elevated, strict=True):
            curve = oracle_curve(c)
            expected = np.stack([curve.evaluate_hodograph(t)[:, 0] for t in s])
            assert rel_err(h, expected, n * scale_of(c)) <= CURVE_TOL
            assert rel_err(e, curve.elevate().nodes.T, scale_of(c)) <= CURVE_TOL


def _slow_curves(rng, num):
    """Random curves (degree 1..10, 2D/3D) whose speed stays above a quarter of its mean."""
    s = np.linspace(0.0, 1.0, 2001)
    found = []
    while len(found) < num:
        n, d = int(rng.integers(1, 11)), int(rng.integers(2, 4))
        ctrl = random_curves(rng, n, d, 1, float(rng.choice(SCALES)))[0]
        speed = np.linalg.norm(np.asarray(bezier.evaluate(bezier.derivative(ctrl), s)), axis=-1)
        if speed.min() >= 0.25 * speed.mean():
            found.append(ctrl)
    return found


def _reference_length(ctrl):
    hodograph = np.asarray(bezier.derivative(ctrl))
    n = hodograph.shape[0] - 1

    def speed(t):
        basis = [comb(n, i) * t**i * (1 - t) ** (n - i) for i in range(n + 1)]
        return np.linalg.norm(np.dot(basis, hodograph))

    value, _ = scipy.integrate.quad(speed, 0.0, 1.0, epsabs=0.0, epsrel=1e-13, limit=1000)
    return value


@pytest.mark.slow
def test_arc_length_matches_quadrature_and_bezier_package(rng):
    worst_quad, worst_oracle = 0.0, 0.0
    for ctrl in _slow_curves(rng, 120):
        ours = float(bezier.arc_length(ctrl))
        worst_quad = max(worst_quad, abs(ours - _reference_length(ctrl)) / ours)
        worst_oracle = max(worst_oracle, abs(ours - oracle_curve(ctrl).length) / ours)
    assert worst_quad <= LENGTH_TOL
    # The package integrates with scipy.quad's default epsrel = 1.49e-8; hold it to that.
    assert worst_oracle <= 1.49e-8


def test_arc_length_closed_forms():
    # Straight segment with uneven parametrisation: length is the chord.
    line = jnp.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.2], [3.0, 6.0, 6.0]])
    np.testing.assert_allclose(bezier.arc_length(line), 9.0, rtol=1e-14)
    # Parabola y = x**2 on [0, 1]: length = sqrt(5)/2 + asinh(2)/4.
    parabola = jnp.array([[0.0, 0.0], [0.5, 0.0], [1.0, 1.0]])
    expected = np.sqrt(5.0) / 2.0 + np.arcsinh(2.0) / 4.0
    np.testing.assert_allclose(bezier.arc_length(parabola), expected, rtol=1e-13)


def test_arc_length_near_a_cusp_converges_with_panels():
    """Documented behaviour: at a cusp the error only falls algebraically."""
    # P'(1/2) = 0 for the full cubic; keep [0, 0.7] so that the cusp (s = 5/7) is
    # off every panel boundary (on a boundary the quadrature would be exact).
    cusp, _ = bezier.split(jnp.array([[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]), 0.7)
    reference = _reference_length(np.asarray(cusp))
    errors = [
        abs(float(bezier.arc_length(cusp, num_pieces=p)) - reference) / reference
        for p in (1, 4, 32)
    ]
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] <= 1e-6


# --------------------------------------------------------------- closed forms


def test_bernstein_partition_of_unity_and_closed_form(rng):
    s = rng.uniform(size=50)
    for n in range(0, 15):
        basis = np.asarray(bezier.bernstein(n, s))
        assert basis.shape == (50, n + 1)
        assert np.all(basis >= 0.0)
        np.testing.assert_allclose(basis.sum(axis=1), 1.0, rtol=0, atol=1e-14)
        i = np.arange(n + 1)
        expected = np.array([comb(n, k) for k in i]) * s[:, None] ** i * (1 - s[:, None]) ** (n - i)
        np.testing.assert_allclose(basis, expected, rtol=1e-13, atol=1e-300)


def test_bernstein_gradient_is_finite_at_the_ends():
    for n in (1, 3, 6):
        jac = jax.jacfwd(lambda s, n=n: bezier.bernstein(n, s))(jnp.array([0.0, 1.0]))
        assert np.all(np.isfinite(np.asarray(jac)))


@pytest.mark.slow
def test_derivative_with_duration_is_time_derivative(rng):
    ctrl = random_curves(rng, 5, 3, 1, 100.0)[0]
    duration = 400.0
    tau = 123.0
    first = bezier.evaluate(bezier.derivative(ctrl, 1, duration), jnp.array([tau / duration]))
    second = bezier.evaluate(bezier.derivative(ctrl, 2, duration), jnp.array([tau / duration]))

    def position(t):
        return bezier.evaluate(ctrl, jnp.reshape(t / duration, (1,)))[0]

    np.testing.assert_allclose(first[0], jax.jacfwd(position)(tau), rtol=1e-12)
    np.testing.assert_allclose(second[0], jax.jacfwd(jax.jacfwd(position))(tau), rtol=1e-10)
    assert bezier.derivative(ctrl, 5).shape == (1, 3)
    np.testing.assert_array_equal(bezier.derivative(ctrl, 0), ctrl)


def test_derivative_per_curve_durations(rng):
    ctrl = random_curves(rng, 4, 2, 3)
    durations = jnp.array([1.0, 2.0, 5.0])
    batched = bezier.derivative(ctrl, 2, durations)
    for k in range(3):
        np.testing.assert_allclose(batched[k], bezier.derivative(ctrl[k], 2, durations[k]))


def test_subdivision_is_ordered_and_continuous(rng):
    ctrl = random_curves(rng, 5, 3, 2)
    depth = 4
    pieces = np.asarray(bezier.subdivide(ctrl, depth))
    np.testing.assert_allclose(pieces[:, 1:, 0], pieces[:, :-1, -1], atol=1e-13)
    edges = np.linspace(0.0, 1.0, 2**depth + 1)
    np.testing.assert_allclose(
        pieces[:, :, 0], np.asarray(bezier.evaluate(ctrl, edges[:-1])), atol=1e-13
    )
    assert bezier.subdivide(ctrl, 0).shape == (2, 1, 6, 3)
    np.testing.assert_allclose(bezier.subdivide(ctrl, 0)[:, 0], ctrl)


def test_elevate_many_times_keeps_the_curve(rng):
    ctrl = random_curves(rng, 3, 3, 5)
    s = rng.uniform(size=20)
    elevated = bezier.elevate(ctrl, times=6)
    assert elevated.shape == (5, 10, 3)
    np.testing.assert_allclose(
        bezier.evaluate(elevated, s), bezier.evaluate(ctrl, s), atol=1e-13 * scale_of(ctrl).max()
    )


def test_energy_matches_quadrature(rng):
    duration = 400.0
    for n in (1, 2, 5, 9):
        ctrl = random_curves(rng, n, 3, 1, 1000.0)[0]
        velocity_ctrl = np.asarray(bezier.derivative(ctrl, 1, duration))

        def speed_squared(tau, velocity_ctrl=velocity_ctrl, n=n):
            t = tau / duration
            basis = [comb(n - 1, i) * t**i * (1 - t) ** (n - 1 - i) for i in range(n)]
            v = np.dot(basis, velocity_ctrl)
            return v @ v

        expected, _ = scipy.integrate.quad(speed_squared, 0.0, duration, epsrel=1e-13, limit=200)
        np.testing.assert_allclose(bezier.energy(ctrl, duration), expected, rtol=1e-12)


def test_energy_of_uniform_line_is_length_squared_over_time():
    line = jnp.linspace(jnp.zeros(3), jnp.array([300.0, 400.0, 0.0]), 6)  # uniform speed
    np.testing.assert_allclose(bezier.energy(line, 10.0), 500.0**2 / 10.0, rtol=1e-14)


# -------------------------------------------------------------- property tests

unit = st.floats(0.0, 1.0, allow_nan=False)


def curve_strategy(max_degree=8, dims=(2, 3)):
    @st.composite
    def curves(draw):
        n = draw(st.integers(1, max_degree))
        d = draw(st.sampled_from(dims))
        scale = draw(st.sampled_from(SCALES))
        points = draw(
            hnp.arrays(np.float64, (n + 1, d), elements=st.floats(-1.0, 1.0, allow_nan=False))
        )
        return scale * points

    return curves()


S_GRID = np.linspace(0.0, 1.0, 17)


@pytest.mark.slow
@given(curve_strategy(), unit)
def test_split_halves_reproduce_the_curve(ctrl, s0):
    left, right = bezier.split(ctrl, s0)
    scale = max(float(np.max(np.abs(ctrl))), 1e-300)
    np.testing.assert_allclose(
        bezier.evaluate(left, S_GRID), bezier.evaluate(ctrl, s0 * S_GRID), atol=1e-13 * scale
    )
    np.testing.assert_allclose(
        bezier.evaluate(right, S_GRID),
        bezier.evaluate(ctrl, s0 + (1.0 - s0) * S_GRID),
        atol=1e-13 * scale,
    )


@given(curve_strategy(), curve_strategy())
def test_product_matches_pointwise_dot(a, b):
    d = min(a.shape[1], b.shape[1])
    a, b = a[:, :d], b[:, :d]
    coeffs = bezier.product(a, b)
    assert coeffs.shape == (a.shape[0] + b.shape[0] - 1,)
    values = bezier.evaluate(coeffs[:, None], S_GRID)[:, 0]
    expected = jnp.sum(bezier.evaluate(a, S_GRID) * bezier.evaluate(b, S_GRID), axis=-1)
    scale = float(np.max(np.abs(a)) * np.max(np.abs(b))) * d
    np.testing.assert_allclose(values, expected, atol=1e-13 * max(scale, 1e-300))


@pytest.mark.parametrize("n, order, depth", [(4, 1, 0), (5, 1, 2), (5, 2, 2), (9, 2, 1)])
def test_squared_derivative_forms_give_the_squared_derivative(rng, n, order, depth):
    ctrl = random_curves(rng, n, 3, 1, scale=100.0)[0]
    # Sample forms: |P^(r)(s)|^2 at equally spaced s; order 1 against the oracle's
    # hodograph, order 2 against evaluating the second hodograph.
    samples = bezier.squared_derivative_forms(n, order, num_samples=9)
    s = np.linspace(0.0, 1.0, 9)
    if order == 1:
        curve = oracle.Curve(np.asfortranarray(ctrl.T), degree=n)
        expected = np.array([np.sum(curve.evaluate_hodograph(x) ** 2) for x in s])
    else:
        expected = np.sum(np.asarray(bezier.evaluate(bezier.derivative(ctrl, order), s)) ** 2, -1)
    values = np.einsum("kij,id,jd->k", samples, ctrl, ctrl)
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12 * expected.max())
    # Coefficient forms: piece p's Bernstein polynomial, at local parameter u, is the
    # squared derivative at (p + u) / 2**depth; its coefficients bound it.
    forms = bezier.squared_derivative_forms(n, order, depth)
    pieces = 2**depth
    assert forms.shape == (pieces * (2 * (n - order) + 1), n + 1, n + 1)
    np.testing.assert_array_equal(forms, np.swapaxes(forms, 1, 2))
    coeffs = np.einsum("kij,id,jd->k", forms, ctrl, ctrl).reshape(pieces, -1)
    u = np.linspace(0.0, 1.0, 7)
    for p in range(pieces):
        local = np.asarray(bezier.evaluate(coeffs[p][:, None], u))[:, 0]
        at = np.asarray(bezier.evaluate(bezier.derivative(ctrl, order), (p + u) / pieces))
        truth = np.sum(at**2, -1)
        np.testing.assert_allclose(local, truth, rtol=1e-11, atol=1e-11 * truth.max())
        assert coeffs[p].min() <= truth.min() + 1e-9 * truth.max()
        assert coeffs[p].max() >= truth.max() - 1e-9 * truth.max()


@pytest.mark.parametrize(
    "n, orders, degree, depth", [(5, (1, 2), 8, 2), (5, (2,), 6, 1), (4, (1,), 5, 0)]
)
def test_derivative_forms_give_the_raised_subdivided_products(rng, n, orders, degree, depth):
    ctrl = random_curves(rng, n, 3, 1, scale=100.0)[0]
    u_coord, v_coord = ctrl[:, 0], ctrl[:, 1]
    forms = bezier.derivative_forms(n, orders, degree, depth)
    pieces = 2**depth
    assert forms.shape[0] == pieces * (degree + 1)
    if len(orders) == 2:
        coeffs = np.einsum("qij,i,j->q", forms, u_coord, v_coord)
    else:
        coeffs = forms @ u_coord
    coeffs = coeffs.reshape(pieces, degree + 1)
    # Each piece's polynomial at local u is the product at (p + u) / 2**depth.
    u = np.linspace(0.0, 1.0, 7)
    for p in range(pieces):
        s = (p + u) / pieces
        first = np.asarray(bezier.evaluate(bezier.derivative(ctrl, orders[0]), s))[:, 0]
        if len(orders) == 2:
            second = np.asarray(bezier.evaluate(bezier.derivative(ctrl, orders[1]), s))[:, 1]
            truth = first * second
        else:
            truth = first
        local = np.asarray(bezier.evaluate(coeffs[p][:, None], u))[:, 0]
        np.testing.assert_allclose(local, truth, atol=1e-11 * np.abs(truth).max())
    samples = bezier.derivative_forms(n, orders, degree, num_samples=5)
    assert samples.shape[0] == 5
    with pytest.raises(ValueError, match="degree"):
        bezier.derivative_forms(n, orders, sum(n - r for r in orders) - 1)


@pytest.mark.slow
@given(
    hnp.arrays(
        np.float64,
        st.integers(1, 12),
        elements=st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False),
    )
)
def test_bounds_enclose_dense_samples_and_tighten_with_depth(coeffs):
    s = np.linspace(0.0, 1.0, 1001)
    values = np.asarray(bezier.evaluate(coeffs[:, None], s)[:, 0]) if coeffs.size > 1 else coeffs
    scale = float(np.max(np.abs(coeffs)))
    previous = None
    for depth in range(6):
        lower, upper = (float(x) for x in bezier.bounds(coeffs, depth))
        assert lower <= values.min()
        assert upper >= values.max()
        if previous is not None:
            # Tighter up to the (depth-dependent) float64 rounding allowance.
            assert lower >= previous[0] - 1e-13 * scale
            assert upper <= previous[1] + 1e-13 * scale
        previous = (lower, upper)


def test_bounds_converge_to_the_true_range():
    coeffs = jnp.array([1.0, -1.0, 1.0])  # 1 - 4 s (1 - s): range [0, 1]
    gaps = [float(bezier.bounds(coeffs, depth)[0]) for depth in range(8)]
    assert gaps[0] == pytest.approx(-1.0, abs=1e-14)
    assert all(g <= 0.0 for g in gaps)
    assert abs(gaps[-1]) <= 4.0**-6  # quadratic convergence of the enclosure
    lower, upper = bezier.bounds(jnp.stack([coeffs, 2 * coeffs]), 3)
    assert lower.shape == upper.shape == (2,)


# ---------------------------------------------- batching, jit, gradients


def _functions():
    s = jnp.linspace(0.0, 1.0, 7)
    return {
        "evaluate": lambda c: bezier.evaluate(c, s),
        "split": lambda c: bezier.split(c, 0.3),
        "subdivide": lambda c: bezier.subdivide(c, 2),
        "derivative": lambda c: bezier.derivative(c, 2, 400.0),
        "elevate": lambda c: bezier.elevate(c, 2),
        "product": lambda c: bezier.product(c, bezier.derivative(c)),
        "bounds": lambda c: bezier.bounds(bezier.product(c, c), 2),
        "arc_length": bezier.arc_length,
        "energy": lambda c: bezier.energy(c, 400.0),
    }


@pytest.mark.parametrize("name", list(_functions()))
def test_batched_equals_loop_and_jit_equals_eager(rng, name):
    fn = _functions()[name]
    ctrl = jnp.asarray(random_curves(rng, 5, 3, 6, 100.0).reshape(2, 3, 6, 3))
    batched = fn(ctrl)
    looped = [[fn(ctrl[i, j]) for j in range(3)] for i in range(2)]
    stacked = jax.tree.map(
        lambda *x: jnp.stack(x), *[jax.tree.map(lambda *y: jnp.stack(y), *row) for row in looped]
    )
    jax.tree.map(
        lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-10), batched, stacked
    )
    jitted = jax.jit(fn)(ctrl)
    jax.tree.map(
        lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-10), jitted, batched
    )
    vmapped = jax.vmap(jax.vmap(fn))(ctrl)
    jax.tree.map(
        lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-10), vmapped, batched
    )


@pytest.mark.parametrize(
    "name",
    [
        "evaluate",
        "split",
        "subdivide",
        "product",
        "arc_length",
        "energy",
        "bounds",
        "elevate",
        "derivative",
    ],
)
def test_gradients_match_finite_differences(rng, name):
    fn = _functions()[name]
    ctrl = jnp.asarray(random_curves(rng, 5, 3, 1, 1.0)[0])
    check_grads(fn, (ctrl,), order=1, modes=("fwd", "rev"), eps=1e-6, atol=1e-6, rtol=1e-6)


@pytest.mark.slow
def test_gradients_with_respect_to_parameters(rng):
    ctrl = jnp.asarray(random_curves(rng, 6, 3, 1)[0])
    check_grads(
        lambda s: bezier.evaluate(ctrl, s),
        (jnp.array([0.1, 0.5, 0.9]),),
        order=2,
        modes=("fwd", "rev"),
        eps=1e-6,
        atol=1e-6,
        rtol=1e-6,
    )
    check_grads(lambda t: bezier.split(ctrl, t), (jnp.array(0.4),), order=1, eps=1e-6)
    check_grads(lambda t: bezier.energy(ctrl, t), (jnp.array(7.0),), order=1, eps=1e-6)


def test_arc_length_gradient_is_finite_for_degenerate_curve():
    point = jnp.ones((4, 3))
    grad = jax.grad(bezier.arc_length)(point)
    assert float(bezier.arc_length(point)) == 0.0
    assert np.all(np.isfinite(np.asarray(grad)))


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: bezier.evaluate(jnp.zeros((0, 3)), jnp.array([0.5])), "at least 1 control"),
        (lambda: bezier.arc_length(jnp.zeros((1, 3))), "at least 2 control"),
        (lambda: bezier.energy(jnp.zeros((1, 3))), "at least 2 control"),
        (lambda: bezier.evaluate(jnp.zeros(3), jnp.array([0.5])), r"shape \(\.\.\., n\+1, d\)"),
        (lambda: bezier.evaluate(jnp.zeros((3, 2)), jnp.array([1.5])), r"in \[0, 1\]"),
        (lambda: bezier.evaluate(jnp.zeros((3, 2)), jnp.array([np.nan])), "finite"),
        (lambda: bezier.evaluate(jnp.zeros((3, 2)), jnp.zeros((2, 2))), "1-D"),
        (lambda: bezier.evaluate(jnp.zeros((3, 2), complex), jnp.array([0.5])), "real"),
        (lambda: bezier.split(jnp.zeros((3, 2)), -0.1), r"s0 must lie in \[0, 1\]"),
        (lambda: bezier.subdivide(jnp.zeros((3, 2)), -1), "depth must be >= 0"),
        (lambda: bezier.subdivide(jnp.zeros((3, 2)), 2.5), "depth must be an int"),
        (lambda: bezier.derivative(jnp.zeros((3, 2)), 3), "order must be >= 0 and <= 2"),
        (lambda: bezier.derivative(jnp.zeros((3, 2)), 1, 0.0), "duration"),
        (lambda: bezier.energy(jnp.zeros((3, 2)), -1.0), "duration"),
        (lambda: bezier.product(jnp.zeros((3, 2)), jnp.zeros((3, 3))), "same dimension"),
        (lambda: bezier.bounds(jnp.zeros(0)), "at least one coefficient"),
        (lambda: bezier.bernstein(-1, jnp.array([0.5])), "n must be >= 0"),
        (lambda: bezier.elevate(jnp.zeros((3, 2)), times=-2), "times must be >= 0"),
        (lambda: bezier.arc_length(jnp.zeros((3, 2)), num_nodes=0), "num_nodes must be >= 1"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_shape_errors_are_raised_at_trace_time():
    with pytest.raises(ValueError, match="at least 2 control"):
        jax.jit(bezier.arc_length)(jnp.zeros((1, 2)))
    with pytest.raises(ValueError, match="same dimension"):
        jax.jit(bezier.product)(jnp.zeros((3, 2)), jnp.zeros((3, 3)))
