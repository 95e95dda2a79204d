"""Tests of jaxbez.solver.newton: the model direction against a closed form and scipy."""

import jax.numpy as jnp
import numpy as np
import scipy.optimize
from solver_checks import dense_check

from jaxbez import scenarios
from jaxbez.solver import SolverConfig, Status, inner, newton, solve
from jaxbez.solver.linearization import Linearization


def _problem(rng, num_vehicles=2, rows_per_vehicle=5, local=3, separation=2):
    """A random convex model: cost Hessian, gradient, rows and their Jacobian."""
    size = num_vehicles * local
    a = rng.normal(size=(size, size))
    hess_f = a @ a.T / size + 0.5 * np.eye(size)
    grad_f = rng.normal(size=size)
    lin = Linearization(
        values=rng.normal(size=num_vehicles * rows_per_vehicle + separation),
        kinematic=rng.normal(size=(num_vehicles, rows_per_vehicle, local)),
        separation=rng.normal(size=(separation, size)),
    )
    return jnp.asarray(hess_f), jnp.asarray(grad_f), lin


def _model(d, grad_f, hess, lin, shifted, penalty):
    """q(d): the merit's model minimised by the Newton direction."""
    pred = np.maximum(0.0, shifted + np.asarray(lin.dense()) @ d)
    return grad_f @ d + 0.5 * d @ hess @ d + 0.5 * penalty * np.sum(pred**2)


def test_times_is_the_dense_jacobian_product(rng):
    _, _, lin = _problem(rng)
    d = rng.normal(size=lin.dense().shape[1])
    np.testing.assert_allclose(lin.times(jnp.asarray(d)), np.asarray(lin.dense()) @ d,
                               rtol=1e-12)  # fmt: skip


def test_no_passes_and_no_curvature_is_the_gauss_newton_direction(rng):
    hess_f, grad_f, lin = _problem(rng)
    shifted, penalty, damping = lin.values, 3.0, 1e-3
    active = (shifted > 0).astype(float)
    grad = grad_f + lin.transpose_times(penalty * active * shifted)
    expected = inner.damped_newton_direction(
        hess_f + penalty * lin.gram(active), grad, damping, "energy"
    )
    got = newton.model_direction(
        grad_f=grad_f, hess_f=hess_f, curvature=jnp.zeros_like(hess_f), lin=lin,
        shifted=shifted, penalty=penalty, damping=damping, passes=0,
    )  # fmt: skip
    np.testing.assert_allclose(got, expected, rtol=1e-10)


def test_passes_minimise_the_piecewise_quadratic_model(rng):
    """The active-set passes reach scipy's minimiser of q (convex, piecewise quadratic)."""
    for _ in range(5):
        hess_f, grad_f, lin = _problem(rng)
        size = hess_f.shape[0]
        b = rng.normal(size=(size, size))
        curv = jnp.asarray(0.1 * (b @ b.T) / size)
        shifted, penalty = lin.values, 4.0
        got = newton.model_direction(
            grad_f=grad_f, hess_f=hess_f, curvature=curv, lin=lin, shifted=shifted,
            penalty=penalty, damping=0.0, passes=20,
        )  # fmt: skip
        hess = np.asarray(hess_f + curv)
        args = (np.asarray(grad_f), hess, lin, np.asarray(shifted), penalty)
        best = scipy.optimize.minimize(_model, np.zeros(size), args=args, method="BFGS",
                                       options=dict(gtol=1e-11))  # fmt: skip
        assert _model(np.asarray(got), *args) <= best.fun + 1e-9
        np.testing.assert_allclose(got, best.x, atol=1e-5)
        # And it is a descent direction of the merit at d = 0.
        slope = grad_f + lin.transpose_times(penalty * jnp.maximum(shifted, 0.0))
        assert float(slope @ got) < 0


def test_an_indefinite_curvature_falls_back_to_the_gauss_newton_model(rng):
    hess_f, grad_f, lin = _problem(rng)
    size = hess_f.shape[0]
    indefinite = -10.0 * jnp.eye(size)  # H_f + C has no Cholesky factor
    kwargs = dict(grad_f=grad_f, hess_f=hess_f, lin=lin, shifted=lin.values, penalty=2.0,
                  damping=1e-6, passes=3)  # fmt: skip
    got = newton.model_direction(curvature=indefinite, **kwargs)
    expected = newton.model_direction(curvature=jnp.zeros_like(hess_f), **kwargs)
    assert bool(jnp.all(jnp.isfinite(got)))
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_newton_solves_paper_scenarios_as_gauss_newton_does_in_fewer_iterations():
    """The same optima (where both succeed) as the Gauss-Newton inner method, every
    success passes the independent dense check, and fewer inner iterations in all."""
    scen = scenarios.generate(0, 24, "paper")
    gauss = solve(scen)
    new = solve(scen, config=SolverConfig(inner="newton"))
    dense_check(new, scen)
    attempted = np.asarray(new.status) != int(Status.INFEASIBLE)
    assert int(np.sum(new.success)) >= int(np.sum(gauss.success)) - 1
    both = np.asarray(gauss.success & new.success)
    assert both.sum() >= 15
    rel = (np.asarray(new.cost) - np.asarray(gauss.cost))[both] / np.asarray(gauss.cost)[both]
    assert float(np.median(np.abs(rel))) <= 1e-5
    assert np.sum(np.asarray(new.inner_iterations)[attempted]) < np.sum(
        np.asarray(gauss.inner_iterations)[attempted]
    )
