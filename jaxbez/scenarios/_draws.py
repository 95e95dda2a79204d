"""Random draws shared by the presets' samplers: disks, balls, headings, per-scenario values."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp


def _uniform_disk(key, shape, radius):
    k1, k2 = jax.random.split(key)
    r = radius * jnp.sqrt(jax.random.uniform(k1, shape))
    theta = jax.random.uniform(k2, shape, maxval=2 * math.pi)
    return jnp.stack([r * jnp.cos(theta), r * jnp.sin(theta)], -1)


def _uniform_ball(key, shape, radius):
    k1, k2 = jax.random.split(key)
    r = radius * jax.random.uniform(k1, shape) ** (1.0 / 3.0)
    direction = jax.random.normal(k2, (*shape, 3))
    direction = direction / jnp.linalg.norm(direction, axis=-1, keepdims=True)
    return r[..., None] * direction


def _heading(angle, speed):
    """Horizontal velocity ``(..., 3)`` of the given heading angle (rad) and speed."""
    return speed * jnp.stack([jnp.cos(angle), jnp.sin(angle), jnp.zeros_like(angle)], -1)


def _per(value, ndim: int):
    """A per-scenario ``(num,)`` parameter reshaped to broadcast against ``ndim`` axes."""
    return jnp.reshape(value, jnp.shape(value) + (1,) * (ndim - 1)) if jnp.ndim(value) else value


def _angles(key, shape, heading, spread):
    """Heading angles (rad) of ``shape`` (``(num,)`` or ``(num, m)``): see ``_HEADINGS``."""
    if heading is None:
        return jax.random.uniform(key, shape, maxval=2 * math.pi)
    centre = _per(jnp.deg2rad(heading), len(shape))
    width = _per(jnp.deg2rad(spread), len(shape))
    return centre + width * (jax.random.uniform(key, shape) - 0.5)
