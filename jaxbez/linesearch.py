"""A backtracking line search that tries all its step sizes at once (an optax transform).

``optax.scale_by_backtracking_linesearch`` tries the step sizes ``1, c, c**2, ...``
one after the other in a ``lax.while_loop`` and stops at the first that meets the
Armijo condition. Under ``jax.vmap`` that loop runs as many trials as the slowest
instance of the batch needs, for every instance, one small evaluation at a time;
in the solver's pooled loop some lane nearly always needs the full ladder, so every
iteration paid ``max_backtracking_steps + 1`` sequential evaluations
(``docs/solver.md``).

`scale_by_parallel_backtracking` evaluates the whole ladder in one vectorised
call and returns the step the sequential search would have returned: the largest
step of the ladder that meets the condition, else the smallest one (or zero if its
value is not finite). Same API (``optax.GradientTransformationExtraArgs`` with
``value``, ``grad`` and ``value_fn`` extra arguments), same result, more
evaluations but no loop.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from jaxbez._types import Array

__all__ = ["ParallelBacktrackingState", "scale_by_parallel_backtracking"]


class ParallelBacktrackingState(NamedTuple):
    """State of `scale_by_parallel_backtracking` (what its last update chose).

    Attributes:
        learning_rate: ``()`` the chosen step size (0 if no finite value).
        value: ``()`` the objective at the chosen step.
        num_linesearch_steps: ``()`` int, the trials a sequential search would have
            made (1 for a full step; ``max_backtracking_steps + 1`` at most).
        decrease_error: ``()`` how far the chosen step misses the Armijo condition
            (0 when it meets it).
    """

    learning_rate: Array
    value: Array
    num_linesearch_steps: Array
    decrease_error: Array


def scale_by_parallel_backtracking(
    max_backtracking_steps: int,
    *,
    slope_rtol: float = 1e-4,
    decrease_factor: float = 0.8,
) -> optax.GradientTransformationExtraArgs:
    """Armijo backtracking over the ladder ``decrease_factor**k``, all trials at once.

    The update scales the incoming direction ``u`` by the largest
    ``eta = decrease_factor**k``, ``k = 0 .. max_backtracking_steps``, such that
    ``f(w + eta u) <= f(w) + slope_rtol * eta * <u, grad f(w)>``; if none does, by
    the smallest (zero if ``f`` is not finite there). This is the step
    ``optax.scale_by_backtracking_linesearch(max_backtracking_steps, slope_rtol=...,
    decrease_factor=..., max_learning_rate=1.0)`` returns from a fresh state; the
    ``max_backtracking_steps + 1`` values are computed by one ``jax.vmap`` of
    ``value_fn`` instead of a loop whose length varies per instance.

    Args:
        max_backtracking_steps: halvings (or ``decrease_factor`` reductions) after the
            full step: ``max_backtracking_steps + 1`` trials.
        slope_rtol: Armijo constant ``c`` (fraction of the linear decrease).
        decrease_factor: ratio of consecutive step sizes, in ``(0, 1)``.

    Returns:
        An ``optax.GradientTransformationExtraArgs``; its ``update(updates, state,
        params, *, value, grad, value_fn, line_value_fn=None)`` takes pytrees of
        arrays and a scalar ``value_fn(params)``. ``line_value_fn(rates)``, if
        given, returns the ``(T,)`` values ``f(params + rate * updates)`` for the
        ``(T,)`` step sizes at once and is used instead of ``value_fn`` (for
        objectives whose values along a line have a cheap closed form).

    Examples:
        >>> import jax.numpy as jnp
        >>> import optax
        >>> def fn(w):
        ...     return jnp.sum(w**2)
        >>> w = jnp.array([1.0, 2.0])
        >>> search = scale_by_parallel_backtracking(10, decrease_factor=0.5)
        >>> updates, state = search.update(
        ...     -4.0 * w, search.init(w), w, value=fn(w), grad=2.0 * w, value_fn=fn
        ... )
        >>> float(state.learning_rate)
        0.25
    """
    if isinstance(max_backtracking_steps, bool) or not isinstance(max_backtracking_steps, int):
        raise TypeError(f"max_backtracking_steps must be an int; got {max_backtracking_steps!r}.")
    if max_backtracking_steps < 0:
        raise ValueError(f"max_backtracking_steps must be >= 0; got {max_backtracking_steps}.")
    if not 0.0 < decrease_factor < 1.0:
        raise ValueError(f"decrease_factor must be in (0, 1); got {decrease_factor}.")
    if not slope_rtol >= 0.0:
        raise ValueError(f"slope_rtol must be >= 0; got {slope_rtol}.")

    def init_fn(params) -> ParallelBacktrackingState:
        dtype = jax.tree.leaves(params)[0].dtype
        return ParallelBacktrackingState(
            learning_rate=jnp.array(1.0, dtype),
            value=jnp.array(jnp.inf, dtype),
            num_linesearch_steps=jnp.array(0),
            decrease_error=jnp.array(jnp.inf, dtype),
        )

    def update_fn(
        updates, state, params, *, value, grad, value_fn, line_value_fn=None, **extra_args
    ):
        del state
        if extra_args:
            raise TypeError(f"unexpected keyword arguments: {sorted(extra_args)}.")
        dtype = jnp.asarray(value).dtype
        rates = decrease_factor ** jnp.arange(max_backtracking_steps + 1, dtype=dtype)
        slope = optax.tree.vdot(updates, grad)

        def trial(rate):
            return value_fn(optax.tree.add_scale(params, rate, updates))

        values = jax.vmap(trial)(rates) if line_value_fn is None else line_value_fn(rates)
        error = values - value - rates * slope_rtol * slope
        error = jnp.where(jnp.isnan(error), jnp.inf, jnp.maximum(error, 0.0))
        met = error <= 0.0
        # The first trial that meets the condition, else the last one.
        index = jnp.where(jnp.any(met), jnp.argmax(met), max_backtracking_steps)
        chosen_error = error[index]
        rate = jnp.where(jnp.isinf(chosen_error), 0.0, rates[index])
        new_state = ParallelBacktrackingState(
            learning_rate=rate,
            value=values[index],
            num_linesearch_steps=index + 1,
            decrease_error=chosen_error,
        )
        return optax.tree.scale(rate, updates), new_state

    return optax.GradientTransformationExtraArgs(init_fn, update_fn)
