"""Tests of the augmented Lagrangian's own rules (jaxbez.solver._al): its options, the
initial penalty, and ALGENCAN's outer update."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import crossing_pair

from jaxbez import problem
from jaxbez.solver import AugmentedLagrangian, GaussNewton, SolverConfig, _al, _core
from jaxbez.solver._linearization import Linearization


def test_initial_penalty_balances_the_cost_against_the_infeasibility():
    config = SolverConfig()
    scen = crossing_pair()[0]
    x0 = problem.initial_guess(scen, "45deg")
    state = jax.jit(_core.init, static_argnames="config")(x0, scen, config=config)
    start = _core.Start(rows=jnp.array([0.5, -1.0, 2.0]), cost=jnp.asarray(3.0), hess_cost=None)
    own = config.method.init(state.lane, start, config)
    # ALGENCAN: 10 max(1, |f|) / max(1, sum(max(g, 0)^2) / 2) = 30 / max(1, 2.125).
    assert float(own.penalty) == pytest.approx(30.0 / 2.125)
    assert float(own.measure) == np.inf and int(own.since_update) == 0
    tiny = config.method.init(state.lane, start._replace(rows=jnp.zeros(3)), config)
    assert float(tiny.penalty) == pytest.approx(30.0)


def _evaluation(values, grad):
    lin = Linearization(
        values=jnp.asarray(values),
        kinematic=jnp.eye(2)[None],
        separation=jnp.zeros((0, 1, 2, 2)),
        pairs=jnp.zeros((0, 2), int),
    )
    return _core.Evaluation(None, None, lin, jnp.asarray(1.0), jnp.asarray(grad), None, None, None)


def _state(*, multipliers, penalty, measure, since_update):
    lane = _core.Lane(
        z=jnp.zeros(2),
        multipliers=jnp.asarray(multipliers),
        stationarity=jnp.asarray(1.0),
        status=jnp.asarray(-1),
        outer=jnp.asarray(0),
        steps=jnp.asarray(0),
        evaluations=jnp.asarray(0),
        trackers=jnp.zeros((0, 3, 2)),
        pairs=jnp.zeros((0, 2), jnp.int32),
    )
    own = _al.AugmentedLagrangianState(
        penalty=jnp.asarray(penalty),
        measure=jnp.asarray(measure),
        since_update=jnp.asarray(since_update),
        hess_cost=jnp.eye(2),
        damping=jnp.asarray(1e-2),
    )
    return lane, own


def test_outer_update_raises_the_penalty_only_when_the_measure_stalls():
    method, config = AugmentedLagrangian(inner_steps=5), SolverConfig()
    here = _evaluation([0.2, -0.5], [1.0, 1.0])
    # The inner problem has had its steps: multipliers are updated, and the penalty
    # grows tenfold because the measure (0.2) did not fall below half the last (0.3).
    lane, own = _state(multipliers=[0.0, 0.0], penalty=2.0, measure=0.3, since_update=5)
    out = _al._outer(method, lane, own, here, config)
    assert bool(out.inner_done) and not bool(out.converged)
    np.testing.assert_allclose(out.multipliers, [0.4, 0.0])  # max(0, lambda + rho g)
    assert float(out.measure) == pytest.approx(0.2)
    assert float(out.penalty) == pytest.approx(20.0)
    # A measure that fell enough keeps the penalty.
    lane, own = _state(multipliers=[0.0, 0.0], penalty=2.0, measure=1.0, since_update=5)
    assert float(_al._outer(method, lane, own, here, config).penalty) == pytest.approx(2.0)
    # Mid-subproblem: the multipliers and the penalty stay.
    lane, own = _state(multipliers=[0.1, 0.0], penalty=2.0, measure=0.3, since_update=1)
    out = _al._outer(method, lane, own, here, config)
    assert not bool(out.inner_done)
    np.testing.assert_allclose(out.multipliers, [0.1, 0.0])
    assert float(out.penalty) == pytest.approx(2.0)
    # At the penalty's cap with a measure that does not fall, the run has stalled.
    lane, own = _state(
        multipliers=[0.0, 0.0], penalty=method.penalty_max, measure=0.1, since_update=5
    )
    assert bool(_al._outer(method, lane, own, here, config).stalled)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(max_outer=0), "max_outer"),
        (dict(inner_steps=10**6), "inner_steps"),
        (dict(penalty_growth=1.0), "penalty_growth"),
        (dict(decrease_ratio=1.0), "decrease_ratio"),
        (dict(penalty_max=float("inf")), "penalty_max"),
        (dict(multiplier_max=-1.0), "multiplier_max"),
        (dict(inner="newton"), "inner"),
    ],
)
def test_bad_options_raise_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        AugmentedLagrangian(**changes)


def test_the_method_is_hashable_and_keyword_only():
    assert hash(AugmentedLagrangian()) == hash(AugmentedLagrangian(inner=GaussNewton()))
    assert AugmentedLagrangian(max_outer=3) != AugmentedLagrangian()
    with pytest.raises(TypeError):
        AugmentedLagrangian(GaussNewton())
    with pytest.raises(ValueError, match="max_backtracking"):
        GaussNewton(max_backtracking=61)
