"""Tests of jaxbez.airframe: the certified margins against dense numpy samples and closed
forms, soundness at the limit, batching, bad input."""

import numpy as np
import pytest
from distance_cases import np_evaluate, np_hodograph

from jaxbez import airframe

G = airframe.GRAVITY


def sampled_quantities(ctrl, duration, num=4001):
    """Flight-path angle's tangent, heading rate (rad/s) and load factor at dense samples,
    from numpy's own Bernstein evaluation (time derivatives, z up)."""
    s = np.linspace(0.0, 1.0, num)
    velocity = np_evaluate(np_hodograph(ctrl), s) / duration
    accel = np_evaluate(np_hodograph(np_hodograph(ctrl)), s) / duration**2
    horizontal2 = velocity[:, 0] ** 2 + velocity[:, 1] ** 2
    tan_gamma = np.abs(velocity[:, 2]) / np.sqrt(horizontal2)
    heading_rate = (velocity[:, 0] * accel[:, 1] - velocity[:, 1] * accel[:, 0]) / horizontal2
    load = np.linalg.norm(accel + np.array([0.0, 0.0, G]), axis=-1) / G
    return tan_gamma.max(), np.abs(heading_rate).max(), load.max()


def random_path(rng, n):
    """A flyable-looking path: ~4 km long, wiggles of a few hundred metres."""
    line = np.linspace([0.0, 0.0, 0.0], [4000.0, 0.0, 0.0], n + 1)
    return line + rng.normal(scale=[150.0, 400.0, 60.0], size=(n + 1, 3))


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_each_margin_holds_above_the_sampled_extreme_and_fails_below_it(rng, n):
    """Soundness: a limit the dense samples break is never certified; tightness: one 2 %
    above the samples' extreme is certified at depth 8."""
    for _ in range(6):
        ctrl = random_path(rng, n)
        duration = rng.uniform(150.0, 400.0)
        tan_gamma, heading_rate, load = sampled_quantities(ctrl, duration)
        limits = dict(
            max_climb_angle=np.arctan(tan_gamma),
            max_turn_rate=heading_rate,
            max_load_factor=load,
        )
        below = airframe.airframe_margins(
            ctrl, duration, **{k: v * 0.999 for k, v in limits.items()}, depth=2
        )
        above = airframe.airframe_margins(
            ctrl, duration, **{k: v * 1.02 for k, v in limits.items()}, depth=8
        )
        for name in airframe.AirframeMargins._fields:
            assert float(getattr(below, name)) < 0.0, name
            assert float(getattr(above, name)) >= 0.0, name


def sampled_margins(ctrl, duration, limits, num=4001):
    """The margins' definitions evaluated at dense samples (the scales too), in numpy."""
    s = np.linspace(0.0, 1.0, num)
    v = np_evaluate(np_hodograph(ctrl), s)  # s-derivatives
    a = np_evaluate(np_hodograph(np_hodograph(ctrl)), s)
    h2 = v[:, 0] ** 2 + v[:, 1] ** 2
    tan2 = np.tan(limits["max_climb_angle"]) ** 2
    climb = -np.max(v[:, 2] ** 2 - tan2 * h2) / (tan2 * h2.max())
    omega = limits["max_turn_rate"]
    cross = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / duration
    turn = -np.max(cross - omega * h2) / (omega * h2.max())
    load = np.linalg.norm(a / duration**2 + np.array([0.0, 0.0, G]), axis=-1).max() / G
    return dict(
        climb=climb, turn_rate=turn, load_factor=1.0 - (load / limits["max_load_factor"]) ** 2
    )


def test_margins_tighten_with_depth_towards_the_sampled_margin(rng):
    """Positive margins are at most their definition's value, and reach it with depth."""
    limits = dict(max_climb_angle=0.3, max_turn_rate=0.05, max_load_factor=1.2)
    for n in (3, 6):
        ctrl = random_path(rng, n)
        expected = sampled_margins(ctrl, 300.0, limits)
        margins = [airframe.airframe_margins(ctrl, 300.0, **limits, depth=d) for d in (0, 3, 10)]
        for name, value in expected.items():
            assert value > 0.0, name  # these limits hold on these paths
            shallow, middle, deep = (float(getattr(m, name)) for m in margins)
            assert shallow <= middle + 1e-12 and middle <= deep + 1e-12, name
            assert deep <= value + 1e-9, name
            np.testing.assert_allclose(deep, value, rtol=2e-3, err_msg=name)


def test_closed_forms_of_a_straight_climb():
    """On a straight line flown at constant speed: no turn, no acceleration."""
    line = np.linspace([0.0, 0.0, 0.0], [3000.0, 4000.0, 500.0], 6)  # tan(gamma) = 0.1
    m = airframe.airframe_margins(
        line, 250.0, max_climb_angle=np.deg2rad(15.0), max_turn_rate=0.1, max_load_factor=2.0
    )
    np.testing.assert_allclose(float(m.climb), 1.0 - 0.01 / np.tan(np.deg2rad(15.0)) ** 2)
    np.testing.assert_allclose(float(m.turn_rate), 1.0, rtol=1e-12)
    np.testing.assert_allclose(float(m.load_factor), 1.0 - 1.0 / 4.0, rtol=1e-12)


def test_batched_margins_equal_one_path_at_a_time(rng):
    ctrl = np.stack([random_path(rng, 5) for _ in range(6)]).reshape(2, 3, 6, 3)
    duration = rng.uniform(200.0, 400.0, size=(2, 3))
    turn = rng.uniform(0.02, 0.08, size=(2, 3))
    batched = airframe.airframe_margins(ctrl, duration, max_turn_rate=turn, max_load_factor=1.1)
    assert batched.turn_rate.shape == (2, 3)
    assert np.all(np.isposinf(batched.climb))  # no climb limit given
    for i in range(2):
        for j in range(3):
            one = airframe.airframe_margins(
                ctrl[i, j], duration[i, j], max_turn_rate=turn[i, j], max_load_factor=1.1
            )
            np.testing.assert_allclose(batched.turn_rate[i, j], one.turn_rate, rtol=1e-13)
            np.testing.assert_allclose(batched.load_factor[i, j], one.load_factor, rtol=1e-13)


def test_non_finite_paths_never_pass_and_bad_limits_are_named(rng):
    ctrl = random_path(rng, 5)
    broken = ctrl.copy()
    broken[2, 1] = np.nan
    m = airframe.airframe_margins(broken, 300.0, max_climb_angle=0.2, max_turn_rate=0.1)
    assert float(m.climb) == -np.inf and float(m.turn_rate) == -np.inf
    for kwargs, name in [
        (dict(max_climb_angle=np.pi / 2), "max_climb_angle"),
        (dict(max_climb_angle=-0.1), "max_climb_angle"),
        (dict(max_turn_rate=0.0), "max_turn_rate"),
        (dict(max_load_factor=np.nan), "max_load_factor"),
    ]:
        with pytest.raises(ValueError, match=name):
            airframe.airframe_margins(ctrl, 300.0, **kwargs)
    with pytest.raises(ValueError, match="3-D"):
        airframe.airframe_margins(ctrl[:, :2], 300.0, max_turn_rate=0.1)
    with pytest.raises(ValueError, match="duration"):
        airframe.airframe_margins(ctrl, -1.0, max_turn_rate=0.1)
    batch = np.stack([ctrl] * 3).reshape(1, 3, *ctrl.shape)  # (B = 1, m = 3, n+1, 3)
    with pytest.raises(ValueError, match=r"max_turn_rate has shape \(2,\)"):
        airframe.airframe_margins(batch, 300.0, max_turn_rate=np.array([0.1, 0.2]))


def test_margins_are_differentiable_in_the_limits_and_the_path(rng):
    """The margins' derivatives against central differences (one piece of the bound
    binds: a smooth function there)."""
    import jax

    ctrl = random_path(rng, 5)

    def turn(omega, ctrl):
        return airframe.airframe_margins(ctrl, 300.0, max_turn_rate=omega).turn_rate

    grad_omega, grad_ctrl = jax.grad(turn, argnums=(0, 1))(0.05, ctrl)
    step = 1e-7
    central = (turn(0.05 + step, ctrl) - turn(0.05 - step, ctrl)) / (2 * step)
    np.testing.assert_allclose(grad_omega, central, rtol=1e-6)
    direction = rng.normal(size=ctrl.shape)
    h = 1e-4
    central = (turn(0.05, ctrl + h * direction) - turn(0.05, ctrl - h * direction)) / (2 * h)
    np.testing.assert_allclose(np.sum(grad_ctrl * direction), central, rtol=1e-5)
