"""Tests of jaxbez.solver._qp: the elastic QP against scipy and its KKT conditions."""

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from solver_checks import random_block_qp

from jaxbez.solver import _qp as elastic


def _elastic_objective(d, hess, grad, lin, weight):
    jac = np.asarray(lin.dense())
    return grad @ d + 0.5 * d @ hess @ d + weight * np.sum(np.maximum(0.0, lin.values + jac @ d))


def _scipy_elastic(hess, grad, lin, weight):
    """The same QP in its smooth form ``(d, t)``, solved by scipy's trust-constr."""
    jac, values = np.asarray(lin.dense()), np.asarray(lin.values)
    rows, num = jac.shape
    big = np.zeros((num + rows, num + rows))
    big[:num, :num] = hess
    linear = np.concatenate([grad, weight * np.ones(rows)])
    # g + J d - t <= 0 and t >= 0.
    constraint = scipy.optimize.LinearConstraint(
        np.block([[jac, -np.eye(rows)], [np.zeros((rows, num)), np.eye(rows)]]),
        np.concatenate([np.full(rows, -np.inf), np.zeros(rows)]),
        np.concatenate([-values, np.full(rows, np.inf)]),
    )
    start = np.concatenate([np.zeros(num), np.maximum(values, 0.0) + 1.0])
    out = scipy.optimize.minimize(
        lambda x: linear @ x + 0.5 * x @ big @ x,
        start,
        jac=lambda x: linear + big @ x,
        hess=lambda x: big,
        constraints=[constraint],
        method="trust-constr",
        options=dict(gtol=1e-12, xtol=1e-14, maxiter=5000),
    )
    return out.fun


@pytest.mark.parametrize("feasible", [True, False])
def test_elastic_qp_matches_scipy_and_its_kkt_conditions(rng, feasible):
    """With d = 0 feasible and a large weight, the hard QP's solution (no elastic
    term left); with violated rows and a small weight, some rows stay elastic."""
    for _ in range(4):
        hess, grad, lin = random_block_qp(rng, offset=0.6)
        if feasible:
            lin = lin._replace(values=-jnp.abs(lin.values) - 0.05)
        weight = 1e3 if feasible else 3.0
        got = elastic.elastic_qp(hess, grad, lin, jnp.asarray(weight), iterations=20)
        best = _scipy_elastic(np.asarray(hess), np.asarray(grad), lin, weight)
        value = _elastic_objective(
            np.asarray(got.direction), np.asarray(hess), np.asarray(grad), lin, weight
        )
        assert value <= best + 1e-9 * (1.0 + abs(best))
        mu = np.asarray(got.multipliers)
        assert np.all((mu >= 0.0) & (mu <= weight))
        # The KKT conditions, which make d the minimum of this convex problem:
        # stationarity of the QP's Lagrangian; a row below its bound has no
        # multiplier, one above it (elastic) the weight.
        dual = hess @ got.direction + grad + lin.transpose_times(got.multipliers)
        assert float(jnp.max(jnp.abs(dual))) <= 1e-8
        linear = np.asarray(lin.values + lin.times(got.direction))
        np.testing.assert_allclose(np.asarray(got.violation), np.maximum(linear, 0.0))
        assert np.all(mu[linear < -1e-7] <= 1e-7)
        assert np.all(mu[linear > 1e-7] >= weight - 1e-7)
        if feasible:
            assert float(jnp.max(got.violation)) <= 1e-9
        else:
            assert np.any(mu >= weight - 1e-7)


def test_elastic_qp_with_a_warm_start_reaches_the_same_solution(rng):
    hess, grad, lin = random_block_qp(rng, offset=-0.3)
    cold = elastic.elastic_qp(hess, grad, lin, jnp.asarray(3.0), iterations=20)
    # Warm from the solution of a nearby QP (the rows moved a little).
    moved = lin._replace(values=lin.values + 0.01)
    nearby = elastic.elastic_qp(hess, grad, moved, jnp.asarray(3.0), iterations=20)
    warm = elastic.elastic_qp(hess, grad, lin, jnp.asarray(3.0), iterations=20, warm=nearby.iterate)
    np.testing.assert_allclose(warm.direction, cold.direction, atol=1e-8)


def test_the_correction_meets_the_active_rows_at_their_new_values(rng):
    """The second-order correction: the rows active in the QP, with new values, are met
    by the corrected direction to first order; with unchanged values it changes nothing."""
    hess, grad, lin = random_block_qp(rng, offset=0.0, local=4)
    lin = lin._replace(values=-jnp.abs(lin.values) - 0.2)
    weight = jnp.asarray(1e3)
    qp = elastic.elastic_qp(hess, grad, lin, weight, iterations=25)
    active = np.asarray(qp.multipliers) > 1e-6
    assert 0 < active.sum() < hess.shape[0]
    same = elastic.corrected_direction(hess, grad, lin, weight, qp, lin.values)
    np.testing.assert_allclose(same.direction, qp.direction, atol=1e-8)
    shifted = lin.values + 0.01 * jnp.asarray(rng.normal(size=lin.values.shape))
    corrected = elastic.corrected_direction(hess, grad, lin, weight, qp, shifted)
    rows = np.asarray(shifted + lin.times(corrected.direction))
    assert np.max(np.abs(rows[active])) <= 1e-6  # still on the active rows
    assert np.max(np.abs(rows[active])) < np.max(
        np.abs(np.asarray(shifted + lin.times(qp.direction))[active])
    )
