"""Tests of jaxbez.linesearch: the parallel backtracking is optax's sequential one."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxbez.linesearch import scale_by_parallel_backtracking


def rosenbrock(w):
    return jnp.sum(100.0 * (w[1:] - w[:-1] ** 2) ** 2 + (1.0 - w[:-1]) ** 2)


def barrier(w):  # NaN outside the unit ball: the search must step back from it
    return jnp.sum(w**2) - jnp.log(1.0 - jnp.sum(w**2))


@functools.partial(jax.jit, static_argnums=(0, 3, 4))
def both(fn, w, direction, steps, factor):
    value, grad = jax.value_and_grad(fn)(w)
    sequential = optax.scale_by_backtracking_linesearch(
        steps, decrease_factor=factor, slope_rtol=1e-4
    )
    parallel = scale_by_parallel_backtracking(steps, decrease_factor=factor, slope_rtol=1e-4)
    out = []
    for search in (sequential, parallel):
        updates, state = search.update(
            direction, search.init(w), w, value=value, grad=grad, value_fn=fn
        )
        out.append((updates, state))
    return out


@pytest.mark.parametrize("fn", [rosenbrock, barrier])
@pytest.mark.parametrize("factor", [0.5, 0.8])
def test_parallel_backtracking_chooses_the_sequential_step(fn, factor):
    rng = np.random.default_rng(0)
    checked = {"full": 0, "backtracked": 0, "failed": 0}
    for _ in range(40):
        w = jnp.asarray(rng.uniform(-0.6, 0.6, size=4))
        grad = jax.grad(fn)(w)
        length = 10.0 ** rng.uniform(-4.0, 0.5)  # of the step, in units of w
        direction = -length * grad / jnp.linalg.norm(grad) * rng.uniform(0.2, 1.0, size=4)
        if rng.uniform() < 0.2:
            direction = -direction  # ascent: no step meets the condition
        (seq_updates, seq), (par_updates, par) = both(fn, w, direction, 6, factor)
        # The same trial is chosen; its step size is decrease_factor**k, which the
        # sequential search reaches by repeated products (round-off for 0.8).
        assert int(par.num_linesearch_steps) == int(seq.info.num_linesearch_steps)
        np.testing.assert_allclose(par.learning_rate, seq.learning_rate, rtol=1e-14, atol=0)
        np.testing.assert_allclose(par_updates, seq_updates, rtol=1e-14, atol=0)
        # The trial values agree to round-off (a vmapped evaluation may round differently).
        np.testing.assert_allclose(par.value, seq.value, rtol=1e-14)
        # The decrease error is a difference of values: round-off relative to them.
        np.testing.assert_allclose(
            par.decrease_error, seq.info.decrease_error, rtol=0, atol=1e-13 * abs(float(seq.value))
        )
        steps = int(par.num_linesearch_steps)
        if float(par.decrease_error) > 0:
            checked["failed"] += 1
        else:
            checked["full" if steps == 1 else "backtracked"] += 1
    assert all(count > 0 for count in checked.values()), checked


def test_line_value_fn_replaces_the_trials():
    w = jnp.array([0.3, -0.2, 0.1])
    direction = -3.0 * jax.grad(rosenbrock)(w)
    value, grad = jax.value_and_grad(rosenbrock)(w)
    search = scale_by_parallel_backtracking(10, decrease_factor=0.5)
    calls = []

    def line_value_fn(rates):
        calls.append(rates.shape)
        return jax.vmap(lambda r: rosenbrock(w + r * direction))(rates)

    expected, _ = search.update(
        direction, search.init(w), w, value=value, grad=grad, value_fn=rosenbrock
    )
    updates, state = search.update(
        direction,
        search.init(w),
        w,
        value=value,
        grad=grad,
        value_fn=None,
        line_value_fn=line_value_fn,
    )
    assert calls == [(11,)]
    np.testing.assert_allclose(updates, expected, rtol=1e-15)
    assert 0 < float(state.learning_rate) < 1


def test_non_finite_values_give_a_zero_step():
    w = jnp.array([0.5, 0.5])
    direction = jnp.array([10.0, 10.0])  # every trial leaves the barrier's domain
    value, grad = jax.value_and_grad(barrier)(w)
    search = scale_by_parallel_backtracking(3, decrease_factor=0.5)
    updates, state = search.update(
        direction, search.init(w), w, value=value, grad=grad, value_fn=barrier
    )
    assert float(state.learning_rate) == 0.0
    np.testing.assert_array_equal(updates, 0.0)
    assert int(state.num_linesearch_steps) == 4


def test_under_jit_and_vmap():
    search = scale_by_parallel_backtracking(8, decrease_factor=0.5)

    def one(w):
        value, grad = jax.value_and_grad(rosenbrock)(w)
        updates, state = search.update(
            -grad, search.init(w), w, value=value, grad=grad, value_fn=rosenbrock
        )
        return updates, state.learning_rate

    ws = jnp.asarray(np.random.default_rng(1).uniform(-1, 1, size=(5, 3)))
    batched, rates = jax.jit(jax.vmap(one))(ws)
    for k in range(5):
        alone, rate = one(ws[k])
        np.testing.assert_allclose(batched[k], alone, rtol=1e-14)
        assert float(rates[k]) == float(rate)


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        (dict(max_backtracking_steps=-1), ValueError),
        (dict(max_backtracking_steps=2.0), TypeError),
        (dict(max_backtracking_steps=3, decrease_factor=1.0), ValueError),
        (dict(max_backtracking_steps=3, slope_rtol=-1.0), ValueError),
    ],
)
def test_bad_arguments_raise(kwargs, error):
    with pytest.raises(error):
        scale_by_parallel_backtracking(**kwargs)
