"""Tests of jaxbez.problem: variables, initial guesses, cost, constraints (both modes)."""

from math import comb

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from jax.test_util import check_grads

from jaxbez import bezier, distance, problem, scenarios

DENSE = np.linspace(0.0, 1.0, 2001)


@pytest.fixture(scope="module")
def paper():
    return scenarios.generate(0, 16, "paper")


def np_evaluate(ctrl, s):
    """Independent numpy evaluation of ``ctrl (..., n+1, d)`` at ``s (k,)``."""
    n = ctrl.shape[-2] - 1
    i = np.arange(n + 1)
    basis = np.array([comb(n, k) for k in i]) * s[:, None] ** i * (1 - s[:, None]) ** (n - i)
    return np.einsum("kj,...jd->...kd", basis, ctrl)


def dense_kinematics(ctrl, duration):
    """|v| and |a| (m/s, m/s^2) densely along each path, by numpy differences of ctrl."""
    n = ctrl.shape[-2] - 1
    d1 = n * np.diff(ctrl, axis=-2) / duration
    d2 = (n - 1) * np.diff(d1, axis=-2) / duration
    return (
        np.linalg.norm(np_evaluate(d1, DENSE), axis=-1),
        np.linalg.norm(np_evaluate(d2, DENSE), axis=-1),
    )


# ------------------------------------------------------------ variables, guesses


@pytest.mark.parametrize("kind", ["45deg", "line", "random"])
def test_initial_guess_meets_boundary_conditions_exactly(paper, kind):
    free = problem.initial_guess(paper, kind, key=jax.random.key(0))
    assert free.shape == (16, 3, 2, 3)
    ctrl = np.asarray(problem.control_points(free, paper))
    np.testing.assert_array_equal(problem.free_points(ctrl), free)
    np.testing.assert_allclose(ctrl[..., 0, :], paper.start, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ctrl[..., -1, :], paper.final, rtol=0, atol=1e-9)
    velocity = np.asarray(bezier.derivative(ctrl, 1, 400.0))
    np.testing.assert_allclose(velocity[..., 0, :], paper.start_velocity, atol=1e-11)
    np.testing.assert_allclose(velocity[..., -1, :], paper.final_velocity, atol=1e-11)


def test_45deg_guess_construction(paper):
    ctrl = np.asarray(problem.control_points(problem.initial_guess(paper), paper))
    p1, p2, p3, p4 = (ctrl[..., k, :] for k in (1, 2, 3, 4))
    chord = p4 - p1
    length = np.linalg.norm(chord, axis=-1, keepdims=True)
    unit = chord / length

    def angle(x, y):
        return np.degrees(
            np.arccos(np.sum(x * y, -1) / np.linalg.norm(x, axis=-1) / np.linalg.norm(y, axis=-1))
        )

    np.testing.assert_allclose(angle(p2 - p1, chord), 45.0, atol=1e-9)
    np.testing.assert_allclose(angle(p4 - p3, chord), 45.0, atol=1e-9)
    np.testing.assert_allclose(p3 - p2, chord / 3, atol=1e-9)  # parallel to the line
    offset = p2 - p1 - chord / 3
    np.testing.assert_allclose(np.linalg.norm(offset, axis=-1, keepdims=True), length / 3)
    np.testing.assert_allclose(offset[..., 2], 0.0, atol=1e-9)  # horizontal ...
    np.testing.assert_allclose(np.cross(unit, offset)[..., 2] > 0, True)  # ... to the left


def test_line_and_random_guesses(paper):
    line = np.asarray(problem.initial_guess(paper, "line"))
    fixed = np.asarray(scenarios.fixed_control_points(paper))
    np.testing.assert_allclose(
        line[..., 0, :], fixed[..., 1, :] + (fixed[..., 2, :] - fixed[..., 1, :]) / 3
    )
    many = scenarios.generate(0, 1000, "paper")
    noisy = problem.initial_guess(many, "random", key=jax.random.key(1), spread=500.0)
    noise = np.asarray(noisy - problem.initial_guess(many, "line"))
    assert abs(noise.mean()) < 10.0
    np.testing.assert_allclose(noise.std(), 500.0, rtol=0.02)
    with pytest.raises(ValueError, match=r"needs a jax\.random key"):
        problem.initial_guess(paper, "random")
    with pytest.raises(ValueError, match="kind must be"):
        problem.initial_guess(paper, "spiral")


# ------------------------------------------------------------------------ cost


@pytest.mark.slow
def test_objective_matches_bezier_and_gradient(paper):
    free = problem.initial_guess(paper)
    ctrl = problem.control_points(free, paper)
    np.testing.assert_allclose(
        problem.objective(free, paper), np.sum(bezier.energy(ctrl, 400.0), -1), rtol=1e-14
    )
    np.testing.assert_allclose(
        problem.objective(free, paper, "length"), np.sum(bezier.arc_length(ctrl), -1), rtol=1e-14
    )
    one = paper[3]
    scale = 1000.0
    check_grads(
        lambda x: problem.objective(scale * x, one) / 1e5,
        (free[3] / scale,),
        order=2,
        modes=("rev",),
        eps=1e-4,
        atol=1e-6,
        rtol=1e-6,
    )
    with pytest.raises(ValueError, match="kind must be"):
        problem.objective(free, paper, "time")


def test_energy_minimum_is_the_uniform_straight_line():
    # One vehicle, start and end velocities along the line at the mean speed: the
    # minimum-energy path is the straight line flown at constant speed.
    s = scenarios.Scenario(
        start=[[0.0, 0.0, 0.0]],
        start_velocity=[[20.0, 0.0, 0.0]],
        final=[[8000.0, 0.0, 0.0]],
        final_velocity=[[20.0, 0.0, 0.0]],
        duration=400.0,
        min_speed=10.0,
        max_speed=40.0,
        max_accel=0.8,
        min_separation=60.0,
        centre=[0.0, 0.0, 0.0],
        radius=9000.0,
    )
    line = problem.initial_guess(s, "line")
    grad = jax.grad(lambda x: problem.objective(x, s))(line)
    np.testing.assert_allclose(grad, 0.0, atol=1e-9)
    np.testing.assert_allclose(problem.objective(line, s), 8000.0**2 / 400.0, rtol=1e-13)


# ------------------------------------------------------------------ constraints


@pytest.mark.slow
def test_sampled_constraints_agree_with_dense_evaluation(paper):
    free = problem.initial_guess(paper)
    g = problem.constraints(free, paper, "sampled", num_samples=17)
    ctrl = np.asarray(problem.control_points(free, paper))
    s = np.linspace(0.0, 1.0, 17)
    d1 = 5 * np.diff(ctrl, axis=-2) / 400.0
    d2 = 4 * np.diff(d1, axis=-2) / 400.0
    speed2 = np.sum(np_evaluate(d1, s) ** 2, -1).reshape(16, -1)
    accel2 = np.sum(np_evaluate(d2, s) ** 2, -1).reshape(16, -1)
    np.testing.assert_allclose(g.speed_min, 1 - speed2 / 100.0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g.speed_max, speed2 / 1600.0 - 1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g.accel, accel2 / 0.64 - 1, rtol=1e-12, atol=1e-12)
    radius2 = np.sum(ctrl[..., 2:4, :] ** 2, -1).reshape(16, -1) / 8000.0**2
    np.testing.assert_allclose(g.airspace, radius2 - 1, rtol=1e-12, atol=1e-12)
    sep, _ = distance.pairwise_separation(ctrl, depth=3)
    np.testing.assert_allclose(g.separation, 1 - sep / 60.0, rtol=1e-12)
    assert g.flat().shape == (16, 3 * 17 * 3 + 6 + 3)
    assert list(g.slices()) == list(problem.BLOCKS)


@pytest.mark.slow
def test_certified_constraints_enclose_the_continuous_quantities(paper):
    free = problem.initial_guess(paper, "random", key=jax.random.key(2), spread=300.0)
    ctrl = np.asarray(problem.control_points(free, paper))
    speed, accel = dense_kinematics(ctrl, 400.0)
    certified_lower = distance.pairwise_min_distance(ctrl).lower
    previous = None
    for depth in (0, 1, 2, 3):
        worst = problem.constraints(free, paper, "certified", bound_depth=depth).worst()
        assert np.all(worst["speed_max"] >= (speed.max(-1) ** 2 / 1600 - 1).max(-1) - 1e-12)
        assert np.all(worst["speed_min"] >= (1 - speed.min(-1) ** 2 / 100).max(-1) - 1e-12)
        assert np.all(worst["accel"] >= (accel.max(-1) ** 2 / 0.64 - 1).max(-1) - 1e-12)
        # Deeper subdivision is less conservative.
        if previous is not None:
            for name in ("speed_min", "speed_max", "accel"):
                assert np.all(worst[name] <= previous[name] + 1e-12)
        previous = worst
    sep = problem.constraints(free, paper, "certified").separation
    assert np.all(np.asarray(1 - sep) * 60.0 <= np.asarray(certified_lower) + 1e-6)


@st.composite
def perturbed_path(draw):
    index = draw(st.integers(0, 15))
    offsets = draw(st.lists(st.floats(-800.0, 800.0), min_size=18, max_size=18))
    return index, np.array(offsets).reshape(3, 2, 3)


@pytest.mark.slow
@settings(max_examples=25)
@given(perturbed_path())
def test_certified_feasible_implies_feasible_everywhere(paper, case):
    """Limits set so that each certified constraint is exactly tight (near-boundary
    paths): the continuous quantity must then satisfy it at every dense sample."""
    index, offsets = case
    one = paper[index]
    free = problem.initial_guess(one, "line") + offsets
    ctrl = np.asarray(problem.control_points(free, one))
    velocity = bezier.derivative(ctrl, 1, 400.0)
    accel = bezier.derivative(ctrl, 2, 400.0)
    pieces = lambda c: np.asarray(bezier.subdivide(c[..., None], 2))[..., 0]  # noqa: E731
    speed2 = pieces(bezier.product(velocity, velocity))
    accel2 = pieces(bezier.product(accel, accel))
    e_min = float(np.min(distance.pairwise_certified_separation(ctrl, depth=3)))
    if e_min <= 0:  # certified separation cannot be made tight with E_min > 0
        e_min = 1.0
    tight = one.replace(
        # A negative coefficient (possible though |v|^2 >= 0) leaves the certified
        # minimum-speed constraint infeasible for any f_min > 0: conservative.
        min_speed=float(np.sqrt(max(speed2.min(), 1e-6))),
        max_speed=float(np.sqrt(speed2.max())),
        max_accel=float(np.sqrt(accel2.max())),
        min_separation=e_min,
        radius=float(np.max(np.linalg.norm(ctrl, axis=-1))),
    )
    g = problem.constraints(free, tight, "certified")
    feasible = {name: float(w) <= 1e-12 for name, w in g.worst().items()}
    speed, acc = dense_kinematics(ctrl, 400.0)
    if feasible["speed_max"]:
        assert speed.max() <= float(tight.max_speed) * (1 + 1e-12)
    if feasible["speed_min"]:
        assert speed.min() >= float(tight.min_speed) * (1 - 1e-12)
    if feasible["accel"]:
        assert acc.max() <= float(tight.max_accel) * (1 + 1e-12)
    if feasible["airspace"]:
        points = np_evaluate(ctrl, DENSE)
        assert np.linalg.norm(points, axis=-1).max() <= float(tight.radius) * (1 + 1e-12)
    if feasible["separation"]:
        certified = distance.pairwise_min_distance(ctrl, tol=1e-6)
        assert float(np.min(certified.upper)) >= float(tight.min_separation) - 1e-6
    assert feasible["speed_max"] and feasible["accel"] and feasible["airspace"]


@pytest.mark.slow
def test_batched_constraints_equal_a_loop_and_are_differentiable(paper):
    free = problem.initial_guess(paper)
    batched = problem.constraints(free, paper).flat()
    for k in (0, 5, 11):
        single = problem.constraints(free[k], paper[k]).flat()
        np.testing.assert_allclose(batched[k], single, rtol=1e-13, atol=1e-13)
    jitted = jax.jit(lambda x, s: problem.constraints(x, s).flat())(free, paper)
    np.testing.assert_allclose(jitted, batched, rtol=1e-13, atol=1e-13)
    vmapped = jax.vmap(lambda x, s: problem.constraints(x, s).flat())(free, paper)
    np.testing.assert_allclose(vmapped, batched, rtol=1e-13, atol=1e-13)
    one, x0 = paper[2], free[2] / 1000.0

    def smooth(x):  # speed, accel and airspace rows (separation has kinks)
        g = problem.constraints(1000.0 * x, one)
        return jnp.concatenate([g.speed_min, g.speed_max, g.accel, g.airspace])

    check_grads(smooth, (x0,), order=1, modes=("fwd", "rev"), eps=1e-5, atol=1e-5, rtol=1e-5)


def test_single_vehicle_has_empty_separation_block():
    s = scenarios.generate(0, 2, "paper", num_vehicles=1)
    g = problem.constraints(problem.initial_guess(s), s)
    assert g.separation.shape == (2, 0)
    assert np.all(np.asarray(g.worst()["separation"]) == -np.inf)


def test_bad_input(paper):
    with pytest.raises(ValueError, match=r"free must have shape \(\.\.\., m, n-3, d\)"):
        problem.constraints(jnp.zeros((16, 3, 3, 3)), paper)
    with pytest.raises(ValueError, match="mode must be"):
        problem.constraints(problem.initial_guess(paper), paper, "exact")
    with pytest.raises(ValueError, match="n >= 4"):
        problem.free_points(jnp.zeros((3, 4, 3)))


@pytest.mark.slow
def test_pruned_separation_option_is_certified(paper):
    free = problem.initial_guess(paper, "line")
    ctrl = problem.control_points(free, paper)
    pruned = problem.constraints(free, paper, separation_depth=5, separation_keep=16)
    full = problem.constraints(free, paper, separation_depth=3)
    assert pruned.separation.shape == full.separation.shape == (16, 3)
    lower = 60.0 * (1.0 - np.asarray(pruned.separation))
    certified = np.asarray(distance.pairwise_min_distance(ctrl, tol=1e-6).upper)
    assert np.all(lower <= certified + 1e-6)
    # Depth 5 charges far less deviation than depth 3 on these paths.
    assert np.median(np.asarray(full.separation - pruned.separation)) > 0.2


@pytest.mark.slow
def test_traced_replace_differentiates_and_vmaps_scenario_fields(paper):
    scen = paper[:2]
    free = problem.initial_guess(scen, "line")
    separation = jnp.asarray(scen.min_separation)

    def rows(e):
        return problem.constraints(free, scen.replace(min_separation=e)).separation.sum()

    # Rows are 1 - sep / E: d/dE of their sum is sum(sep) / E**2 = sum(1 - row) / E.
    ratio = 1.0 - problem.constraints(free, scen).separation
    expected = ratio.sum(axis=-1) / separation
    np.testing.assert_allclose(jax.grad(rows)(separation), expected, rtol=1e-12)
    durations = jnp.array([300.0, 400.0, 500.0])
    mapped = jax.vmap(lambda t: problem.objective(free, scen.replace(duration=t)))(durations)
    looped = [problem.objective(free, scen.replace(duration=jnp.full(2, t))) for t in durations]
    np.testing.assert_allclose(mapped, np.stack(looped), rtol=1e-14)
    with pytest.raises(ValueError, match="duration must broadcast"):
        jax.grad(lambda t: problem.objective(free, scen.replace(duration=t)).sum())(jnp.ones(3))


def _dense_temporal(ctrl, samples=100_001):
    """``(P,)`` brute force: the smallest distance of each vehicle pair at one instant."""
    i, j = distance.pair_indices(ctrl.shape[0])
    s = np.linspace(0.0, 1.0, samples)
    points = np.asarray(bezier.evaluate(ctrl, s))  # (m, S, d)
    return np.min(np.linalg.norm(points[i] - points[j], axis=-1), axis=-1)


def test_temporal_separation_rows_against_brute_force():
    scen = scenarios.generate(2, 3, "paper", separation="temporal")
    free = problem.initial_guess(scen, "random", key=jax.random.key(4))
    ctrl = problem.control_points(free, scen)
    e_min = np.asarray(scen.min_separation)[:, None]
    certified = np.asarray(problem.constraints(free, scen, separation_depth=12).separation)
    sampled = np.asarray(problem.constraints(free, scen, "sampled", num_samples=65).separation)
    spatial = problem.constraints(free, scen.replace(separation="spatial")).separation
    for k in range(3):
        dense = _dense_temporal(np.asarray(ctrl[k]))
        lower, estimate = (1.0 - certified[k]) * e_min[k], (1.0 - sampled[k]) * e_min[k]
        # certified lower bound <= the true closest approach <= the sampled minimum
        assert np.all(lower <= dense + 1e-9)
        assert np.all(dense <= estimate + 1e-6)
        np.testing.assert_allclose(lower, dense, atol=1e-2)
        # The paths' (spatial) distance is never larger: its row never smaller.
        assert np.all(np.asarray(spatial[k]) >= certified[k] - 1e-3)
    with pytest.raises(ValueError, match="separation_keep is for spatial"):
        problem.constraints(free, scen, "certified", separation_keep=4)


def test_temporal_separation_rows_are_differentiable():
    scen = scenarios.generate(2, 1, "paper", separation="temporal")[0]
    free = problem.initial_guess(scen, "random", key=jax.random.key(4))

    def rows(x):
        return problem.constraints(x, scen, "certified", separation_depth=6).separation

    check_grads(rows, (free,), order=1, modes=["rev"], atol=1e-5, rtol=1e-5, eps=1e-3)


def _flight_quantities(ctrl, duration, s, gravity=9.80665):
    """Climb angle (rad), turn rate (rad/s) and load factor along ``ctrl (m, n+1, 3)`` at
    ``s``, from central differences of the positions (independent of the hodographs)."""
    h = 1e-4
    at = [np_evaluate(np.asarray(ctrl), np.clip(s + k * h, -1.0, 2.0)) for k in (-1, 0, 1)]
    velocity = (at[2] - at[0]) / (2 * h * duration)
    accel = (at[2] - 2 * at[1] + at[0]) / (h * duration) ** 2
    horizontal2 = velocity[..., 0] ** 2 + velocity[..., 1] ** 2
    climb = np.arctan2(np.abs(velocity[..., 2]), np.sqrt(horizontal2))
    turn = (velocity[..., 0] * accel[..., 1] - velocity[..., 1] * accel[..., 0]) / horizontal2
    load = np.linalg.norm(accel + np.array([0.0, 0.0, gravity]), axis=-1) / gravity
    return climb, np.abs(turn), load


LIMITS = dict(max_climb_angle=0.2, max_turn_rate=0.02, max_load_factor=1.01)


def test_airframe_rows_against_flight_quantities_on_dense_samples(paper):
    scen = paper[3].replace(**LIMITS)
    free = problem.initial_guess(scen, "random", key=jax.random.key(3), spread=1000.0)
    ctrl = np.asarray(problem.control_points(free, scen))
    T = float(scen.duration)
    climb, turn, load = _flight_quantities(ctrl, T, DENSE)
    sampled = problem.constraints(free, scen, "sampled", num_samples=len(DENSE))
    k = len(DENSE)
    # Each row is <= 0 exactly where its limit holds, and reads as the limit's formula.
    rows = dict(
        climb=np.asarray(sampled.climb).reshape(3, k),
        turn_rate=np.asarray(sampled.turn_rate).reshape(3, 2, k).max(1),
        load_factor=np.asarray(sampled.load_factor).reshape(3, k),
    )
    quantity = dict(climb=climb, turn_rate=turn, load_factor=load)
    limit = dict(climb=0.2, turn_rate=0.02, load_factor=1.01)
    for name, row in rows.items():
        clear = np.abs(quantity[name] / limit[name] - 1.0) > 1e-4  # away from the limit
        np.testing.assert_array_equal((row <= 0)[clear], (quantity[name] <= limit[name])[clear])
        assert np.any(row > 0) and np.any(row < 0), name  # the case tests both sides
    speed2 = np.sum(np.asarray(bezier.evaluate(bezier.derivative(ctrl, 1, T), DENSE)) ** 2, -1)
    f_max2 = float(scen.max_speed) ** 2
    np.testing.assert_allclose(
        rows["load_factor"], (load / 1.01) ** 2 - 1.0, atol=1e-6
    )  # the load factor's row is exact: (n / n_max)^2 - 1
    # The climb row: speed^2 (cos^2 g_max sin^2 g - sin^2 g_max cos^2 g) / f_max^2.
    np.testing.assert_allclose(
        rows["climb"],
        speed2 * np.sin(climb - 0.2) * np.sin(climb + 0.2) / f_max2,
        atol=1e-6,
    )
    # Certified rows bound the dense values from above, tightly at depth 6.
    for depth, slack in ((2, np.inf), (6, 1e-2)):
        certified = problem.constraints(free, scen, bound_depth=depth)
        dense = dict(
            climb=rows["climb"].max(),
            turn_rate=rows["turn_rate"].max(),
            load_factor=rows["load_factor"].max(),
        )
        for name, top in dense.items():
            bound = float(np.max(getattr(certified, name)))
            assert top - 1e-9 <= bound <= top + slack, (name, depth, bound, top)


def test_airframe_blocks_are_empty_without_limits_and_minus_one_where_nan(paper):
    free = problem.initial_guess(paper)
    plain = problem.constraints(free, paper)
    for name in ("climb", "turn_rate", "load_factor"):
        assert getattr(plain, name).shape == (16, 0)
    nan = np.where(np.arange(16) % 2, np.nan, 0.02)
    limited = problem.constraints(free, paper.replace(max_turn_rate=nan))
    assert limited.turn_rate.shape == (16, 2 * 3 * 4 * 9)  # 2 signs, m 2**depth (2n-1)
    np.testing.assert_array_equal(limited.turn_rate[1::2], -1.0)
    assert np.all(np.max(limited.turn_rate[::2], axis=-1) > -1.0)
    # The other blocks do not change.
    for name in ("speed_min", "speed_max", "accel", "airspace", "separation"):
        np.testing.assert_array_equal(getattr(limited, name), getattr(plain, name))


def test_zone_rows_against_dense_distances(paper):
    scen = paper[3]
    free = problem.initial_guess(scen, "random", key=jax.random.key(3), spread=1000.0)
    ctrl = np.asarray(problem.control_points(free, scen))
    dense = np_evaluate(ctrl, DENSE)  # (3, K, 3)
    # A sphere and a tower where vehicle 1 passes, and a padded slot.
    mid = dense[1, 1000]
    zones = dict(
        zone_centre=np.array(
            [mid + np.array([80.0, 0.0, 30.0]), mid + np.array([0.0, 150.0, 900.0]), mid]
        ),
        zone_radius=np.array([120.0, 200.0, np.nan]),
        zone_floor=np.array([np.nan, -np.inf, np.nan]),
        zone_ceiling=np.array([np.nan, np.inf, np.nan]),
    )
    limited = scen.replace(**zones)
    sampled = np.asarray(
        problem.constraints(free, limited, "sampled", num_samples=len(DENSE)).zones
    )
    sampled = sampled.reshape(3, 3, len(DENSE))  # (vehicle, zone, sample)
    sphere = 1.0 - np.sum((dense - zones["zone_centre"][0]) ** 2, -1) / 120.0**2
    tower = 1.0 - np.sum((dense - zones["zone_centre"][1])[..., :2] ** 2, -1) / 200.0**2
    np.testing.assert_allclose(sampled[:, 0], sphere, atol=1e-9)
    np.testing.assert_allclose(sampled[:, 1], tower, atol=1e-9)  # the column: no height
    np.testing.assert_array_equal(sampled[:, 2], -1.0)
    assert sphere.max() > 0 and tower.max() > 0  # vehicle 1 flies through both
    # Certified rows bound the dense values from above; the excess shrinks like 4**-depth.
    excess = {}
    for depth in (2, 6):
        certified = np.asarray(problem.constraints(free, limited, bound_depth=depth).zones)
        certified = certified.reshape(3, 3, -1)
        for k, rows in enumerate((sphere, tower)):
            excess[depth, k] = certified[:, k].max(-1) - rows.max(-1)  # per vehicle
            assert np.all(excess[depth, k] >= -1e-9), (k, depth)
    for k in (0, 1):
        assert np.all(excess[6, k] <= excess[2, k] / 16 + 1e-9), k
