"""Tests of jaxbez.scenarios: presets against DESIGN.md, validation, files."""

import jax
import numpy as np
import pytest
import scipy.stats

from jaxbez import feasibility, scenarios
from jaxbez.scenarios import Scenario

NUM = 3000  # draws for the statistical checks (seeded: deterministic)


@pytest.fixture(scope="module")
def paper():
    return scenarios.generate(0, NUM, "paper")


def _ks_uniform(values, low, high):
    return scipy.stats.kstest(values, scipy.stats.uniform(low, high - low).cdf).pvalue


def test_paper_preset_constants(paper):
    assert paper.batch_shape == (NUM,)
    assert paper.num_vehicles == 3 and paper.dim == 3 and paper.degree == 5
    for name, value in [
        ("duration", 400.0),
        ("min_speed", 10.0),
        ("max_speed", 40.0),
        ("max_accel", 0.8),
        ("min_separation", 60.0),
        ("radius", 8000.0),
    ]:
        np.testing.assert_array_equal(getattr(paper, name), value)
    np.testing.assert_array_equal(paper.centre, 0.0)


def test_paper_preset_distributions(paper):
    start = np.asarray(paper.start).reshape(-1, 3)
    # Uniform in a 5 km disk: r^2 / R^2 and the polar angle are uniform.
    r2 = (start[:, 0] ** 2 + start[:, 1] ** 2) / 5000.0**2
    assert r2.max() <= 1.0
    assert _ks_uniform(r2, 0.0, 1.0) > 1e-3
    angle = np.arctan2(start[:, 1], start[:, 0])
    assert _ks_uniform(angle, -np.pi, np.pi) > 1e-3
    assert _ks_uniform(start[:, 2], -100.0, 100.0) > 1e-3
    # Start: horizontal heading, uniform, 20 m/s.
    v0 = np.asarray(paper.start_velocity).reshape(-1, 3)
    np.testing.assert_allclose(np.linalg.norm(v0, axis=-1), 20.0, rtol=1e-14)
    np.testing.assert_array_equal(v0[:, 2], 0.0)
    assert _ks_uniform(np.arctan2(v0[:, 1], v0[:, 0]), -np.pi, np.pi) > 1e-3
    # Final: UAV1 uniform in the same region, UAV2/3 at +150/+300 m in world x.
    final = np.asarray(paper.final)
    lead = final[:, 0]
    assert _ks_uniform((lead[:, 0] ** 2 + lead[:, 1] ** 2) / 5000.0**2, 0.0, 1.0) > 1e-3
    assert _ks_uniform(lead[:, 2], -100.0, 100.0) > 1e-3
    np.testing.assert_allclose(final[:, 1] - lead, [[150.0, 0.0, 0.0]] * NUM, atol=1e-9)
    np.testing.assert_allclose(final[:, 2] - lead, [[300.0, 0.0, 0.0]] * NUM, atol=1e-9)
    # One final heading for all three, uniform, 20 m/s.
    vf = np.asarray(paper.final_velocity)
    np.testing.assert_array_equal(vf[:, 1], vf[:, 0])
    np.testing.assert_array_equal(vf[:, 2], vf[:, 0])
    np.testing.assert_allclose(np.linalg.norm(vf, axis=-1), 20.0, rtol=1e-14)
    assert _ks_uniform(np.arctan2(vf[:, 0, 1], vf[:, 0, 0]), -np.pi, np.pi) > 1e-3
    # Independent draws: start heading does not follow final heading.
    h0 = np.arctan2(v0.reshape(NUM, 3, 3)[:, 0, 1], v0.reshape(NUM, 3, 3)[:, 0, 0])
    hf = np.arctan2(vf[:, 0, 1], vf[:, 0, 0])
    assert abs(np.corrcoef(np.cos(h0), np.cos(hf))[0, 1]) < 0.1


def test_same_seed_same_scenarios_and_keys_work():
    a = scenarios.generate(7, 5, "paper")
    b = scenarios.generate(7, 5, "paper")
    c = scenarios.generate(8, 5, "paper")
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(np.asarray(a.start), np.asarray(c.start))
    d = scenarios.generate(jax.random.key(7), 5, "paper")
    np.testing.assert_array_equal(a.start, d.start)


@pytest.mark.slow
def test_other_presets():
    ball = scenarios.generate(1, NUM, "paper-ball")
    r3 = (np.linalg.norm(np.asarray(ball.start).reshape(-1, 3), axis=-1) / 5000.0) ** 3
    assert _ks_uniform(r3, 0.0, 1.0) > 1e-3  # uniform in the ball: r^3 uniform

    abreast = scenarios.generate(1, 200, "abreast")
    final, vf = np.asarray(abreast.final), np.asarray(abreast.final_velocity)
    offset = final[:, 2] - final[:, 0]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=-1), 300.0, rtol=1e-12)
    np.testing.assert_allclose(np.sum(offset * vf[:, 0], -1), 0.0, atol=1e-9)  # perpendicular
    np.testing.assert_allclose(np.cross(vf[:, 0], offset)[:, 2], 20.0 * 300.0, rtol=1e-12)

    crossing = scenarios.generate(1, 200, "crossing")
    assert crossing.num_vehicles == 4
    start, final = np.asarray(crossing.start), np.asarray(crossing.final)
    np.testing.assert_allclose(np.linalg.norm(start[..., :2], axis=-1), 4000.0, rtol=1e-12)
    np.testing.assert_allclose(final[..., :2], -start[..., :2])
    # Straight lines from start to final pass through the centre (x-y).
    midpoint = 0.5 * (start + final)
    np.testing.assert_allclose(midpoint[..., :2], 0.0, atol=1e-9)

    swarm = scenarios.generate(1, 20, "swarm", num_vehicles=16)
    assert swarm.num_vehicles == 16
    final, vf = np.asarray(swarm.final), np.asarray(swarm.final_velocity)
    gaps = np.linalg.norm(final[:, :, None] - final[:, None, :], axis=-1)
    gaps[:, np.arange(16), np.arange(16)] = np.inf
    np.testing.assert_allclose(gaps.min(axis=(1, 2)), 150.0, rtol=1e-12)
    # Row r (vehicles 4r..4r+3) is 150 m behind and 150 m above row r - 1.
    heading = vf[:, 0] / np.linalg.norm(vf[:, 0], axis=-1, keepdims=True)
    behind = final[:, 4:] - final[:, :-4]
    np.testing.assert_allclose(np.sum(behind * heading[:, None], -1), -150.0, rtol=1e-12)
    np.testing.assert_allclose(behind[..., 2], 150.0, rtol=1e-12)


@pytest.mark.slow
def test_swarm_is_not_infeasible_by_construction():
    # With its rows at one altitude every follower was in trail behind a leader, and the
    # clearance bound proved all draws infeasible; stepped rows leave a few proven so
    # by their random starts only.
    for m in (8, 16):
        bound = feasibility.clearance_bound(scenarios.generate(1, 256, "swarm", num_vehicles=m))
        assert np.mean(bound.bound < 60.0) < 0.05, m
        # The end formation alone is never the cause: the bound comes from a start.
        ends = (bound.first_end == 1) & (bound.second_end == 1) & (bound.bound < 60.0)
        assert not ends.any(), m


def test_overrides_and_unknown_names():
    s = scenarios.generate(0, 4, "paper", num_vehicles=5, duration=500.0, min_separation=80.0)
    assert s.num_vehicles == 5
    np.testing.assert_array_equal(s.duration, 500.0)
    with pytest.raises(ValueError, match="unknown override"):
        scenarios.generate(0, 4, "paper", bogus=1)
    with pytest.raises(ValueError, match="unknown preset"):
        scenarios.generate(0, 4, "nope")
    with pytest.raises(ValueError, match="num must be"):
        scenarios.generate(0, 0, "paper")
    with pytest.raises(ValueError, match="swarm takes 2 to 100"):
        scenarios.generate(0, 2, "swarm", num_vehicles=1)


def test_save_load_round_trip(tmp_path):
    s = scenarios.generate(3, 6, "crossing")
    scenarios.save(tmp_path / "s.npz", s)
    back = scenarios.load(tmp_path / "s.npz")
    assert back.degree == s.degree
    for name in ("start", "final_velocity", "centre", "radius"):
        np.testing.assert_array_equal(getattr(back, name), getattr(s, name))
    np.savez(tmp_path / "bad.npz", start=np.zeros((1, 1, 3)))
    with pytest.raises(ValueError, match="lacks scenario field"):
        scenarios.load(tmp_path / "bad.npz")


def test_to_arrays_renames_and_shares_fields_and_from_arrays_inverts_it():
    s = scenarios.generate(3, 5, "paper")
    names = {"start": "p0", "min_speed": "f_min", "centre": "c"}
    arrays = scenarios.to_arrays(s, names, shared=("min_speed", "centre", "start"))
    assert {"p0", "f_min", "c", "final", "degree"} <= set(arrays)
    assert arrays["f_min"].shape == () and arrays["c"].shape == (3,)  # shared: written once
    assert arrays["p0"].shape == (5, 3, 3)  # listed as shared, but the runs differ
    back = scenarios.from_arrays(arrays, names)
    for name in scenarios.FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(s, name))
    assert back.degree == s.degree
    with pytest.raises(ValueError, match=r"somewhere lacks scenario field\(s\) \['p0'\]"):
        scenarios.from_arrays(
            {k: v for k, v in arrays.items() if k != "p0"}, names, source="somewhere"
        )


def test_scenario_is_a_pytree_through_jit_and_vmap():
    s = scenarios.generate(0, 4, "paper")
    leaves, _ = jax.tree.flatten(s)
    assert len(leaves) == 11
    speed = jax.jit(lambda sc: sc.max_speed * sc.degree)(s)
    np.testing.assert_array_equal(speed, 200.0)
    per = jax.vmap(lambda sc: sc.start.sum() + sc.radius)(s)
    assert per.shape == (4,)
    assert s[1:3].batch_shape == (2,)


# ---------------------------------------------------------------- validation


def _valid(**changes):
    s = scenarios.generate(0, 3, "paper").as_numpy()
    s.update(changes)
    degree = int(s.pop("degree"))
    return dict(s, degree=changes.get("degree", degree))


def _with(field, index, value):
    fields = _valid()
    array = np.array(fields[field], dtype=float)
    array[index] = value
    fields[field] = array
    return fields


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        (_with("start", (1, 2, 0), np.nan), r"start is not finite in scenario 1, vehicle 2"),
        (_with("duration", 2, -1.0), r"duration must be > 0; scenario 2"),
        (_with("max_accel", 0, 0.0), r"max_accel must be > 0; scenario 0"),
        (_with("min_separation", 1, -5.0), r"min_separation must be > 0; scenario 1"),
        (_with("radius", 1, 0.0), r"radius must be > 0; scenario 1"),
        (_with("min_speed", 1, 45.0), r"min_speed must be < max_speed; scenario 1"),
        (_with("start_velocity", (2, 0, 0), 60.0), r"start_velocity speed .* scenario 2, vehic"),
        (_with("final_velocity", (0, 1), [1.0, 0.0, 0.0]), r"final_velocity speed .* scenario 0"),
        (_valid(degree=3), r"degree must be >= 4"),
        (_with("start", (2, 1, 0), 7990.0), r"P0 lies outside the airspace .* scenario 2, veh"),
        (_with("radius", 0, 2000.0), r"outside the airspace .* scenario 0"),
        (dict(_valid(), final=np.zeros((3, 2, 3))), r"one shape .* final \(3, 2, 3\)"),
        (dict(_valid(), start=np.zeros((3, 3, 4))), r"d = 2 or 3"),
        (dict(_valid(), duration=np.ones(2)), r"duration must broadcast"),
        (dict(_valid(), centre=np.zeros(2)), r"centre must broadcast"),
    ],
)
def test_validation_errors_name_field_and_scenario(fields, message):
    with pytest.raises(ValueError, match=message):
        Scenario(**fields)


def test_fixed_points_outside_detected_for_velocity_push():
    # P1 = p0 + (T/n) v0: a start near the edge flying outwards leaves the sphere.
    fields = _valid()
    fields["start"] = np.array(fields["start"])
    fields["start"][0, 0] = [7000.0, 0.0, 0.0]
    fields["start_velocity"] = np.array(fields["start_velocity"])
    fields["start_velocity"][0, 0] = [20.0, 0.0, 0.0]  # P1 at 8600 m
    with pytest.raises(ValueError, match=r"P1 lies outside .* scenario 0, vehicle 0"):
        Scenario(**fields)


def test_unbatched_scenario_and_broadcast_scalars():
    two = dict(
        start=[[0.0, 0.0, 0.0], [500.0, 0.0, 0.0]],
        start_velocity=[[20.0, 0.0, 0.0]] * 2,
        final=[[4000.0, 0.0, 0.0], [4000.0, 500.0, 0.0]],
        final_velocity=[[20.0, 0.0, 0.0]] * 2,
    )
    limits = dict(
        duration=300.0,
        min_speed=10.0,
        max_speed=40.0,
        max_accel=0.8,
        min_separation=60.0,
        centre=[0.0, 0.0, 0.0],
        radius=8000.0,
    )
    # A batch of one scenario with scalar limits (broadcast), and its unbatched element.
    batch = Scenario(**{k: [v] for k, v in two.items()}, **limits)
    assert batch.batch_shape == (1,) and batch.num_vehicles == 2
    np.testing.assert_array_equal(batch.duration, [300.0])
    s = batch[0]
    assert s.batch_shape == ()
    assert s.num_vehicles == 2
    assert s.replace(duration=250.0).batch_shape == ()
    with pytest.raises(ValueError, match="not finite in the scenario"):
        s.replace(duration=np.inf)
    with pytest.raises(TypeError, match=r"no fields \['speed'\]"):
        s.replace(speed=1.0)


def test_check_batch_names_the_argument_and_the_shape():
    batch = scenarios.generate(0, 4, "paper")
    assert scenarios.check_batch(batch) is batch
    with pytest.raises(TypeError, match="config must be a jaxbez Scenario; got dict"):
        scenarios.check_batch({}, "config")
    with pytest.raises(ValueError, match=r"batch shape \(B,\); got \(\)"):
        scenarios.check_batch(batch[0])


def _headings(velocity):
    return np.mod(np.rad2deg(np.arctan2(velocity[..., 1], velocity[..., 0])), 360.0)


@pytest.mark.slow
def test_heading_overrides_fix_the_headings_and_keep_the_other_draws():
    base = scenarios.generate(5, 400, "paper")
    fixed = scenarios.generate(5, 400, "paper", final_heading=30.0, start_heading=200.0)
    np.testing.assert_allclose(_headings(np.asarray(fixed.final_velocity)), 30.0, atol=1e-9)
    np.testing.assert_allclose(_headings(np.asarray(fixed.start_velocity)), 200.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(fixed.final_velocity, axis=-1), 20.0, rtol=1e-14)
    # Common random numbers: positions are the same draws as without the override.
    np.testing.assert_array_equal(fixed.start, base.start)
    np.testing.assert_array_equal(fixed.final, base.final)
    # A spread draws uniformly in [heading - spread/2, heading + spread/2].
    spread = scenarios.generate(5, 3000, "paper", final_heading=90.0, final_heading_spread=20.0)
    h = _headings(np.asarray(spread.final_velocity)[:, 0])
    assert 80.0 <= h.min() and h.max() <= 100.0
    assert _ks_uniform(h, 80.0, 100.0) > 1e-3
    v0 = np.asarray(
        scenarios.generate(
            5, 1000, "swarm", start_heading=10.0, start_heading_spread=6.0
        ).start_velocity
    )
    h0 = _headings(v0)
    assert 7.0 <= h0.min() and h0.max() <= 13.0 and h0.std() > 1.0  # each vehicle its own
    abreast = scenarios.generate(5, 10, "abreast", final_heading=0.0)
    offset = np.asarray(abreast.final[:, 1] - abreast.final[:, 0])
    np.testing.assert_allclose(offset, [[0.0, 150.0, 0.0]] * 10, atol=1e-9)  # left of +x


def test_array_overrides_give_one_value_per_scenario():
    accel = np.linspace(0.4, 1.2, 6)
    heading = np.array([0.0, 45.0, 90.0, 135.0, 180.0, 270.0])
    spacing = np.array([100.0, 150.0, 200.0, 250.0, 300.0, 350.0])
    s = scenarios.generate(
        2, 6, "paper", max_accel=accel, final_heading=heading, formation_spacing=spacing
    )
    np.testing.assert_array_equal(s.max_accel, accel)
    np.testing.assert_allclose(_headings(np.asarray(s.final_velocity)[:, 0]), heading, atol=1e-9)
    gaps = np.asarray(s.final[:, 1, 0] - s.final[:, 0, 0])
    np.testing.assert_allclose(gaps, spacing, rtol=1e-12)
    for k in (0, 3, 5):  # each scenario as if drawn with its scalar values
        one = scenarios.generate(
            2,
            6,
            "paper",
            max_accel=float(accel[k]),
            final_heading=float(heading[k]),
            formation_spacing=float(spacing[k]),
        )
        for name in scenarios.FIELDS:
            np.testing.assert_allclose(getattr(s, name)[k], getattr(one, name)[k], rtol=1e-15)


@pytest.mark.parametrize(
    ("preset", "overrides", "message"),
    [
        ("crossing", dict(formation_spacing=100.0), r"'crossing': the preset does not use"),
        ("crossing", dict(final_heading=10.0), r"\['final_heading'\] for preset 'crossing'"),
        ("paper-ball", dict(altitude=50.0), r"\['altitude'\] for preset 'paper-ball'"),
        ("paper", dict(degree=5.5), "degree must be an int"),
        ("paper", dict(num_vehicles=0), "num_vehicles must be >= 1"),
        ("paper", dict(max_accel=np.ones(3)), r"max_accel must .* shape \(4,\); got shape \(3,\)"),
        ("paper", dict(max_accel=-0.5), "max_accel must be finite and > 0; got -0.5"),
        ("paper", dict(altitude=np.array([1.0, 2.0, np.nan, 4.0])), r"altitude .* \(scenario 2\)"),
        ("paper", dict(final_heading="north"), "final_heading must be a number"),
        ("paper", dict(final_heading_spread=5.0), "final_heading_spread needs final_heading"),
        ("paper", dict(speed=np.array([1 + 1j] * 4)), "speed must be real numbers"),
    ],
)
def test_bad_overrides_name_the_parameter(preset, overrides, message):
    with pytest.raises(ValueError, match=message):
        scenarios.generate(0, 4, preset, **overrides)


@pytest.mark.parametrize(
    ("seed", "message"),
    [
        (0.5, "seed must be an int"),
        (2**70, r"seed must be an int in \[0, 2\*\*63\)"),
        (True, "seed must be an int"),
    ],
)
def test_bad_seeds_name_the_seed(seed, message):
    with pytest.raises(ValueError, match=message):
        scenarios.generate(seed, 4, "paper")


def test_concatenate_joins_validated_batches():
    a, b = scenarios.generate(0, 3, "paper"), scenarios.generate(1, 2, "paper")
    both = scenarios.concatenate([a, b])
    assert both.batch_shape == (5,)
    for name in scenarios.FIELDS:
        np.testing.assert_array_equal(getattr(both, name)[:3], getattr(a, name))
        np.testing.assert_array_equal(getattr(both, name)[3:], getattr(b, name))
    with pytest.raises(ValueError, match="at least one batch"):
        scenarios.concatenate([])
    with pytest.raises(TypeError, match=r"batches\[1\] must be a jaxbez Scenario"):
        scenarios.concatenate([a, {"start": 1}])
    with pytest.raises(ValueError, match=r"batches\[1\] has num_vehicles 5"):
        scenarios.concatenate([a, scenarios.generate(0, 2, "paper", num_vehicles=5)])
    with pytest.raises(ValueError, match=r"batches\[0\] must have batch shape \(B,\)"):
        scenarios.concatenate([a[0], b])


def _leaves_changed(batch, **changes):
    leaves = [np.asarray(changes.get(n, getattr(batch, n))) for n in scenarios.FIELDS]
    return jax.tree.unflatten(jax.tree.structure(batch), leaves)


def test_is_valid_agrees_with_validate_per_condition():
    batch = scenarios.generate(3, 6, "paper")
    assert np.asarray(scenarios.is_valid(batch)).all()
    f = {n: np.asarray(getattr(batch, n)).copy() for n in scenarios.FIELDS}
    cases = {
        "duration": dict(duration=np.where(np.arange(6) == 1, 0.0, f["duration"])),
        "nan": dict(final=np.where(np.arange(6)[:, None, None] == 2, np.nan, f["final"])),
        "speeds": dict(min_speed=np.where(np.arange(6) == 3, f["max_speed"], f["min_speed"])),
        "boundary speed": dict(start_velocity=f["start_velocity"] * 3.0),
        "outside": dict(radius=f["radius"] * 0.05),
    }
    for label, change in cases.items():
        bad = _leaves_changed(batch, **change)
        valid = np.asarray(scenarios.is_valid(bad))
        with pytest.raises(ValueError):
            scenarios.validate(bad)
        assert not valid.all(), label
        for k in range(6):  # scenario by scenario, as validate sees it
            one = jax.tree.map(lambda x, k=k: x[k : k + 1], bad)
            try:
                scenarios.validate(one)
                refused = False
            except ValueError:
                refused = True
            assert refused == (not valid[k]), (label, k)


def test_separation_is_a_static_field_kept_by_every_operation(tmp_path):
    spatial = scenarios.generate(0, 4, "paper")
    temporal = scenarios.generate(0, 4, "paper", separation="temporal")
    assert spatial.separation == "spatial"  # the paper's, every preset's default
    assert temporal.separation == "temporal"
    for name in scenarios.FIELDS:  # the kind changes no draw
        np.testing.assert_array_equal(getattr(temporal, name), getattr(spatial, name))
    assert temporal[1:3].separation == "temporal"
    assert temporal.replace(duration=500.0).separation == "temporal"
    assert spatial.replace(separation="temporal").separation == "temporal"
    assert scenarios.concatenate([temporal, temporal]).separation == "temporal"
    with pytest.raises(ValueError, match=r"batches\[1\] has separation spatial"):
        scenarios.concatenate([temporal, spatial])
    # Part of the pytree's structure: through jit and vmap, and two kinds compile apart.
    assert jax.jit(lambda s: s)(temporal).separation == "temporal"
    assert jax.tree.structure(temporal) != jax.tree.structure(spatial)
    # Files: save/load, to_arrays/from_arrays and as_numpy keep it; older files
    # without the key are spatial.
    scenarios.save(tmp_path / "t.npz", temporal)
    assert scenarios.load(tmp_path / "t.npz").separation == "temporal"
    arrays = scenarios.to_arrays(temporal)
    assert scenarios.from_arrays(arrays).separation == "temporal"
    del arrays["separation"]
    assert scenarios.from_arrays(arrays).separation == "spatial"
    assert Scenario(**temporal.as_numpy()).separation == "temporal"


@pytest.mark.parametrize("bad", ["time", 1, None, "Temporal"])
def test_a_bad_separation_is_refused_by_name(bad):
    fields = scenarios.generate(0, 2, "paper").as_numpy()
    with pytest.raises(ValueError, match="separation must be one of"):
        Scenario(**{**fields, "separation": bad})
    with pytest.raises(ValueError, match="separation must be one of"):
        scenarios.generate(0, 2, "paper", separation=bad)


def test_fleet_defaults_keep_the_smaller_draws_and_space_a_hundred_vehicles():
    # The count-dependent defaults equal the old fixed ones where those applied, so the
    # draws are the same bit for bit: crossing up to 20 vehicles, swarm up to 16.
    for m in (4, 16, 20):
        default = scenarios.generate(3, 8, "crossing", num_vehicles=m)
        fixed = scenarios.generate(3, 8, "crossing", num_vehicles=m, angle_jitter=0.05)
        for name in scenarios.FIELDS:
            np.testing.assert_array_equal(getattr(default, name), getattr(fixed, name))
    for m in (2, 8, 16):
        default = scenarios.generate(3, 8, "swarm", num_vehicles=m)
        fixed = scenarios.generate(3, 8, "swarm", num_vehicles=m, row_size=4)
        for name in scenarios.FIELDS:
            np.testing.assert_array_equal(getattr(default, name), getattr(fixed, name))
    assert scenarios.parameters("crossing", 1, num_vehicles=100)["angle_jitter"] < 0.05
    assert scenarios.parameters("swarm", 1, num_vehicles=100)["row_size"] == 10
    # A hundred on the ring: the jitter shrinks with the spacing, so neighbours start
    # apart (here no pair within E_min on 64 draws: none proven infeasible by its start).
    ring = scenarios.generate(0, 64, "crossing", num_vehicles=100, separation="temporal")
    start = np.asarray(ring.start)
    gaps = np.linalg.norm(start[:, :, None] - start[:, None, :], axis=-1)
    gaps[:, np.arange(100), np.arange(100)] = np.inf
    assert np.mean(gaps.min(axis=(1, 2)) < 60.0) < 0.1
    swarm = scenarios.generate(0, 4, "swarm", num_vehicles=100)  # validated: in the airspace
    final = np.asarray(swarm.final)
    gaps = np.linalg.norm(final[:, :, None] - final[:, None, :], axis=-1)
    gaps[:, np.arange(100), np.arange(100)] = np.inf
    np.testing.assert_allclose(gaps.min(axis=(1, 2)), 150.0, rtol=1e-12)  # a 10 x 10 grid
    with pytest.raises(ValueError, match="swarm takes 2 to 100 vehicles"):
        scenarios.generate(0, 1, "swarm", num_vehicles=101)


@pytest.mark.parametrize("m", [5, 32, 100])
def test_letters_fly_a_grid_into_uav_with_room_at_the_end(m):
    scen = scenarios.generate(0, 8, "letters", num_vehicles=m, separation="temporal")
    final = np.asarray(scen.final)
    assert np.all(final == final[:1])  # one formation for every draw
    gaps = np.linalg.norm(final[0][:, None] - final[0][None, :], axis=-1)
    gaps[np.arange(m), np.arange(m)] = np.inf
    assert gaps.min() >= 60.0  # E_min: the letters leave room for every vehicle
    # The letters' box: 8 units wide (3.2 km up to 32 vehicles), around (0, 2 km).
    width = np.ptp(final[0, :, 0])
    size = 400.0 * np.sqrt(max(m, 32) / 32)
    assert width <= 8.0 * size + 1e-6 and (m < 12 or width == pytest.approx(8.0 * size))
    assert np.allclose(np.asarray(scen.final_velocity), [0.0, 20.0, 0.0], atol=1e-12)  # north
    bound = feasibility.clearance_bound(scen).bound
    assert np.all(bound >= 60.0)  # never proven infeasible in time


def test_airframe_limits_are_optional_fields_kept_by_every_operation(tmp_path):
    plain = scenarios.generate(0, 4, "paper")
    assert plain.limits == () and plain.max_turn_rate is None
    assert len(jax.tree.leaves(plain)) == len(scenarios.FIELDS)  # as before limits existed
    limited = plain.replace(max_climb_angle=0.25, max_turn_rate=np.array([0.1, np.nan, 0.1, 0.2]))
    assert limited.limits == ("max_climb_angle", "max_turn_rate")  # in LIMIT_FIELDS order
    assert limited.max_climb_angle.shape == (4,)  # broadcast to the batch
    assert np.isnan(limited[1].max_turn_rate)  # NaN: no limit in that scenario
    np.testing.assert_array_equal(limited[2:].max_turn_rate, [0.1, 0.2])
    for name in scenarios.FIELDS:  # the limits change no other field
        np.testing.assert_array_equal(getattr(limited, name), getattr(plain, name))
    # Leaves of the pytree where present, and part of its structure.
    assert len(jax.tree.leaves(limited)) == len(scenarios.FIELDS) + 2
    assert jax.jit(lambda s: s)(limited).limits == limited.limits
    doubled = jax.vmap(lambda s: s.replace(max_turn_rate=2.0 * s.max_turn_rate))(limited)
    np.testing.assert_array_equal(doubled.max_turn_rate, 2.0 * limited.max_turn_rate)
    assert jax.tree.structure(limited) != jax.tree.structure(plain)
    # Joined with a batch without them: NaN there.
    joined = scenarios.concatenate([plain, limited])
    assert joined.limits == limited.limits
    assert np.all(np.isnan(joined.max_climb_angle[:4])) and np.all(
        joined.max_climb_angle[4:] == 0.25
    )
    # Files keep them; files without their keys have none.
    scenarios.save(tmp_path / "l.npz", limited)
    loaded = scenarios.load(tmp_path / "l.npz")
    assert loaded.limits == limited.limits
    np.testing.assert_array_equal(loaded.max_turn_rate, limited.max_turn_rate)
    assert Scenario(**limited.as_numpy()).limits == limited.limits
    assert scenarios.from_arrays(scenarios.to_arrays(plain)).limits == ()
    # Removed again by replacing with None.
    assert limited.replace(max_climb_angle=None, max_turn_rate=None).limits == ()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            dict(max_climb_angle=0.0),
            r"max_climb_angle must be in \(0, 1.5708\) or NaN .*scenario 0",
        ),
        (dict(max_climb_angle=np.array([0.2, 0.2, 2.0])), r"max_climb_angle .*scenario 2 has 2.0"),
        (dict(max_turn_rate=-0.1), "max_turn_rate must be finite and > 0"),
        (dict(max_turn_rate=np.inf), "max_turn_rate must be finite and > 0"),
        (dict(max_load_factor=1.0), "max_load_factor must be finite and > 1"),
        (dict(max_load_factor=np.ones(2)), "max_load_factor must broadcast to the batch shape"),
    ],
)
def test_bad_airframe_limits_are_named_with_the_scenario(change, message):
    with pytest.raises(ValueError, match=message):
        scenarios.generate(0, 3, "paper").replace(**change)


def test_airframe_limits_need_three_dimensions_and_is_valid_checks_their_range():
    fields = scenarios.generate(0, 2, "paper").as_numpy()
    for name in ("start", "start_velocity", "final", "final_velocity", "centre"):
        fields[name] = fields[name][..., :2]
    with pytest.raises(ValueError, match="max_turn_rate needs 3-D scenarios"):
        Scenario(**fields, max_turn_rate=0.1)
    limited = scenarios.generate(0, 3, "paper").replace(max_load_factor=np.array([1.5, np.nan, 2]))
    np.testing.assert_array_equal(scenarios.is_valid(limited), [True, True, True])
    leaves, tree = jax.tree.flatten(limited)  # a Scenario built without validation
    broken = jax.tree.unflatten(tree, [*leaves[:-1], np.array([1.5, 0.5, np.nan])])
    np.testing.assert_array_equal(scenarios.is_valid(broken), [True, False, True])


def _zones(num, **changes):
    """Two zones per scenario: a sphere near the origin, a tower 2 km east; padding third."""
    fields = dict(
        zone_centre=np.array([[0.0, 0.0, 0.0], [2000.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        zone_radius=np.array([300.0, 200.0, np.nan]),
        zone_floor=np.array([np.nan, -np.inf, np.nan]),
        zone_ceiling=np.array([np.nan, np.inf, np.nan]),
    )
    fields.update(changes)
    return {name: np.broadcast_to(value, (num, *np.shape(value))) for name, value in fields.items()}


def test_zones_are_optional_padded_fields_kept_by_every_operation(tmp_path):
    plain = scenarios.generate(0, 3, "paper")
    assert plain.num_zones == 0 and plain.zone_radius is None
    zoned = plain.replace(**_zones(3))
    assert zoned.num_zones == 3 and zoned.zone_centre.shape == (3, 3, 3)
    assert zoned.optional == scenarios.ZONE_FIELDS
    assert len(jax.tree.leaves(zoned)) == len(scenarios.FIELDS) + 4
    assert jax.jit(lambda s: s)(zoned).num_zones == 3
    np.testing.assert_array_equal(zoned[1:].zone_radius[:, :2], [[300, 200], [300, 200]])
    # Joined with fewer zones, or none: padded with NaN radii.
    joined = scenarios.concatenate([plain, zoned[:1].replace(**_zones(1)), zoned])
    assert joined.num_zones == 3
    assert np.all(np.isnan(joined.zone_radius[:3])) and joined.zone_radius[3, 0] == 300.0
    scenarios.save(tmp_path / "z.npz", zoned)
    loaded = scenarios.load(tmp_path / "z.npz")
    for name in scenarios.ZONE_FIELDS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(zoned, name))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(zone_radius=np.array([-1.0, 200.0, np.nan])), "zone_radius must be NaN .*zone 0"),
        (dict(zone_floor=np.array([0.0, -np.inf, np.nan])), "floor < ceiling.*zone 0"),
        (
            dict(
                zone_floor=np.array([np.nan, 50.0, np.nan]),
                zone_ceiling=np.array([np.nan, 50.0, np.nan]),
            ),
            "floor < ceiling",
        ),
        (
            dict(zone_centre=np.array([[0, 0, 9000.0], [2000, 0, 0], [0, 0, 0]])),
            "reach into the airspace.*zone 0",
        ),
        (
            dict(zone_centre=np.array([[0, 0, np.inf], [2000, 0, 0], [0, 0, 0]])),
            "zone_centre must be finite",
        ),
        (dict(zone_radius=np.ones(5)), "zone_radius must broadcast"),
    ],
)
def test_bad_zones_are_named_with_the_scenario_and_zone(change, message):
    with pytest.raises(ValueError, match=message):
        scenarios.generate(0, 2, "paper").replace(**_zones(2, **change))


def test_zones_need_all_four_fields():
    fields = _zones(2)
    del fields["zone_floor"]
    with pytest.raises(ValueError, match=r"zones need all of .*zone_floor"):
        scenarios.generate(0, 2, "paper").replace(**fields)


def test_the_zones_preset_keeps_the_papers_draws_and_its_zones_clear_of_the_ends():
    paper = scenarios.generate(3, 64, "paper")
    zoned = scenarios.generate(3, 64, "zones")
    for name in scenarios.FIELDS:
        np.testing.assert_array_equal(getattr(zoned, name), getattr(paper, name))
    assert zoned.limits == scenarios.LIMIT_FIELDS  # a small fixed-wing UAV's
    np.testing.assert_allclose(np.rad2deg(zoned.max_climb_angle), 25.0)
    present = ~np.isnan(np.asarray(zoned.zone_radius))
    assert present.sum(1).min() < present.sum(1).max() <= 4  # the number varies
    assert 2.0 < present.sum(1).mean() < 3.5  # 3 of 4 slots drawn, a few dropped
    assert np.all(np.asarray(zoned.zone_radius)[present] >= 150.0)
    assert np.all(np.asarray(zoned.zone_radius)[present] <= 600.0)
    assert np.all(feasibility.zone_end_margin(zoned) >= 120.0 - 1e-9)
    none = scenarios.generate(3, 4, "zones", max_turn_rate=None, zone_probability=0.0)
    assert "max_turn_rate" not in none.limits and np.all(np.isnan(none.zone_radius))
