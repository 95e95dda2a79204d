"""Tests of jaxbez.solver._gauss_newton: the damped direction and the Gauss-Newton step."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbez.solver import GaussNewton
from jaxbez.solver import _gauss_newton as inner


def test_damped_direction_cholesky_equals_the_eigen_form_for_a_convex_model():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    hess, grad = jnp.asarray(a @ a.T + 0.1 * np.eye(6)), jnp.asarray(rng.normal(size=6))
    for damping in (1e-8, 1e-2, 10.0):
        fast = inner.damped_newton_direction(hess, grad, damping, "energy")
        general = inner.damped_newton_direction(hess, grad, damping, "length")
        np.testing.assert_allclose(fast, general, rtol=1e-9)
        np.testing.assert_allclose(
            fast, -np.linalg.solve(np.asarray(hess) + damping * np.eye(6), grad), rtol=1e-9
        )
    # An indefinite model (arc length): |H| keeps the direction a descent direction.
    indefinite = jnp.diag(jnp.array([2.0, -1.0, 0.5]))
    g = jnp.array([1.0, 1.0, -1.0])
    direction = inner.damped_newton_direction(indefinite, g, 1e-6, "length")
    assert float(direction @ g) < 0
    np.testing.assert_allclose(direction, -g / jnp.array([2.0, 1.0, 0.5]), rtol=1e-5)


def quadratic(z):
    return 0.5 * jnp.sum(jnp.array([1.0, 4.0, 9.0]) * (z - 1.0) ** 2)


def test_gauss_newton_step_on_a_quadratic_takes_the_full_newton_step():
    method = GaussNewton()
    z = jnp.zeros(3)
    value, grad = jax.value_and_grad(quadratic)(z)
    hess = jax.hessian(quadratic)(z)

    def along(direction):
        return jax.vmap(lambda r: quadratic(z + r * direction))

    def take(z, damping):
        return inner.gauss_newton_step(
            z,
            value=value,
            grad=grad,
            hess=hess,
            damping=damping,
            line_value_fn=along,
            objective="energy",
            max_backtracking=method.max_backtracking,
        )

    step = jax.jit(take)(z, jnp.asarray(3e-6))
    # The damped Newton step on a quadratic: the minimiser, up to the damping.
    np.testing.assert_allclose(step.z, 1.0, rtol=1e-5)
    np.testing.assert_allclose(step.z, 1.0 / (1.0 + 3e-6 / jnp.array([1.0, 4.0, 9.0])), rtol=1e-12)
    assert float(step.damping) == pytest.approx(1e-6)  # a full step lowers the damping
    assert int(step.trials) == method.max_backtracking + 1  # every trial is evaluated


def test_a_step_that_cannot_lower_the_merit_is_rejected_and_damped_more():
    method = GaussNewton()
    z = jnp.ones(3)  # the minimum: no step lowers the value
    value, grad = jax.value_and_grad(quadratic)(z)
    grad = grad + 1e-3  # a wrong gradient: the direction is not a descent one

    def along(direction):
        return jax.vmap(lambda r: quadratic(z + r * direction))

    step = inner.gauss_newton_step(
        z,
        value=value,
        grad=grad,
        hess=jax.hessian(quadratic)(z),
        damping=jnp.asarray(1.0),
        line_value_fn=along,
        objective="energy",
        max_backtracking=method.max_backtracking,
    )
    np.testing.assert_array_equal(step.z, z)
    assert float(step.damping) == 10.0


def test_options_are_checked_and_hashable():
    assert hash(GaussNewton()) == hash(GaussNewton(max_backtracking=10))
    assert GaussNewton(max_backtracking=3) != GaussNewton()
    with pytest.raises(ValueError, match="max_backtracking"):
        GaussNewton(max_backtracking=-1)
    with pytest.raises(TypeError):
        GaussNewton(5)  # keyword-only
