"""Random scenario presets (``PRESETS``) and :func:`generate`."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez.scenarios._scenario import Scenario

_PAPER = dict(
    num_vehicles=3, degree=5, duration=400.0, min_speed=10.0, max_speed=40.0, max_accel=0.8,
    min_separation=60.0, radius=8000.0, region_radius=5000.0, altitude=100.0, speed=20.0,
    formation_spacing=150.0,
)  # fmt: skip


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


def _paper_like(key, num, p, *, region="disk", formation="trail"):
    """The paper's Table I set-up; ``formation`` 'trail' (+x offsets) or 'abreast'."""
    m = p["num_vehicles"]
    keys = jax.random.split(key, 6)
    if region == "disk":
        xy = _uniform_disk(keys[0], (num, m), p["region_radius"])
        z = jax.random.uniform(keys[1], (num, m, 1), minval=-p["altitude"], maxval=p["altitude"])
        start = jnp.concatenate([xy, z], -1)
        xy_f = _uniform_disk(keys[2], (num,), p["region_radius"])
        z_f = jax.random.uniform(keys[3], (num, 1), minval=-p["altitude"], maxval=p["altitude"])
        lead = jnp.concatenate([xy_f, z_f], -1)
    else:
        start = _uniform_ball(keys[0], (num, m), p["region_radius"])
        lead = _uniform_ball(keys[2], (num,), p["region_radius"])
    start_heading = jax.random.uniform(keys[4], (num, m), maxval=2 * math.pi)
    final_heading = jax.random.uniform(keys[5], (num,), maxval=2 * math.pi)
    slots = p["formation_spacing"] * jnp.arange(m)
    if formation == "trail":  # +150 m, +300 m, ... in world x
        offsets = slots[:, None] * jnp.array([1.0, 0.0, 0.0])
        final = lead[:, None, :] + offsets
    else:  # line abreast: offsets along the left normal of the final heading
        normal = jnp.stack(
            [-jnp.sin(final_heading), jnp.cos(final_heading), jnp.zeros_like(final_heading)], -1
        )
        final = lead[:, None, :] + slots[None, :, None] * normal[:, None, :]
    return dict(
        start=start,
        start_velocity=_heading(start_heading, p["speed"]),
        final=final,
        final_velocity=jnp.broadcast_to(_heading(final_heading, p["speed"])[:, None], final.shape),
    )


def _crossing(key, num, p):
    """``m`` vehicles on a circle heading through the centre to the opposite side."""
    m = p["num_vehicles"]
    k1, k2, k3 = jax.random.split(key, 3)
    base = 2 * math.pi * jnp.arange(m) / m
    angle = base + jax.random.uniform(k1, (num, 1), maxval=2 * math.pi)
    angle = angle + jax.random.normal(k2, (num, m)) * p["angle_jitter"]
    ring = p["ring_radius"] * jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1)
    z = jax.random.uniform(k3, (num, m, 1), minval=-p["altitude"], maxval=p["altitude"])
    start = jnp.concatenate([ring, z], -1)
    final = jnp.concatenate([-ring, z], -1)
    inward = _heading(angle + math.pi, p["speed"])
    return dict(start=start, start_velocity=inward, final=final, final_velocity=inward)


def _swarm(key, num, p):
    """Random starts in a disk; a stepped grid formation, ``row_size`` abreast, at the end.

    Each row is ``formation_spacing`` behind and above the one ahead. Rows at one
    altitude would put every follower in trail behind a leader: the leader's path
    passes within reach of the follower's end point, and the acceleration bound then
    proves the scenario infeasible (:func:`jaxbez.analysis.clearance_bound`).
    """
    m = p["num_vehicles"]
    keys = jax.random.split(key, 5)
    xy = _uniform_disk(keys[0], (num, m), p["region_radius"])
    z = jax.random.uniform(keys[1], (num, m, 1), minval=-p["altitude"], maxval=p["altitude"])
    start = jnp.concatenate([xy, z], -1)
    lead = jnp.concatenate(
        [_uniform_disk(keys[2], (num,), p["region_radius"] - 1000.0), jnp.zeros((num, 1))], -1
    )
    start_heading = jax.random.uniform(keys[3], (num, m), maxval=2 * math.pi)
    heading = jax.random.uniform(keys[4], (num,), maxval=2 * math.pi)
    row, col = np.divmod(np.arange(m), p["row_size"])
    forward = jnp.stack([jnp.cos(heading), jnp.sin(heading), jnp.zeros_like(heading)], -1)
    left = jnp.stack([-jnp.sin(heading), jnp.cos(heading), jnp.zeros_like(heading)], -1)
    up = jnp.array([0.0, 0.0, 1.0])
    spacing = p["formation_spacing"]
    final = (
        lead[:, None, :]
        - (spacing * row)[None, :, None] * forward[:, None, :]
        + (spacing * col)[None, :, None] * left[:, None, :]
        + (spacing * row)[None, :, None] * up
    )
    return dict(
        start=start,
        start_velocity=_heading(start_heading, p["speed"]),
        final=final,
        final_velocity=jnp.broadcast_to(_heading(heading, p["speed"])[:, None], final.shape),
    )


PRESETS: dict[str, dict] = {
    # Exactly shared/DESIGN.md: the paper's Table I.
    "paper": dict(_PAPER, sampler="paper"),
    # As paper, but start and final positions uniform in a 5 km ball.
    "paper-ball": dict(_PAPER, sampler="paper-ball"),
    # As paper, but the +150/+300 m formation offsets along the left normal of the
    # final heading (line abreast) instead of world x.
    "abreast": dict(_PAPER, sampler="abreast"),
    # m vehicles (default 4) on a 4 km ring at equal angles (random rotation, 0.05 rad
    # jitter), flying through the centre to the opposite point at 20 m/s.
    "crossing": dict(
        _PAPER, sampler="crossing", num_vehicles=4, ring_radius=4000.0, angle_jitter=0.05
    ),
    # m = 8 (up to 16 by override) random starts, final grid formation 4 abreast with
    # 150 m spacing, each row 150 m behind and 150 m above the one ahead, lead uniform
    # in a 4 km disk at altitude 0.
    "swarm": dict(_PAPER, sampler="swarm", num_vehicles=8, row_size=4),
}


_SAMPLERS = {
    "paper": lambda key, num, p: _paper_like(key, num, p),
    "paper-ball": lambda key, num, p: _paper_like(key, num, p, region="ball"),
    "abreast": lambda key, num, p: _paper_like(key, num, p, formation="abreast"),
    "crossing": _crossing,
    "swarm": _swarm,
}


def generate(seed_or_key, num: int, preset: str = "paper", **overrides) -> Scenario:
    """Draws ``num`` random scenarios from a preset.

    Args:
        seed_or_key: an int seed or a ``jax.random`` key. The same seed gives the
            same scenarios on every machine (JAX's counter-based threefry generator).
        num: number of scenarios (batch shape ``(num,)``).
        preset: a name in :data:`PRESETS` (see their comments there and in
            ``docs/problem.md``).
        **overrides: preset parameters to change (e.g. ``num_vehicles=5``,
            ``duration=500.0``, ``min_separation=100.0``, ``radius=9000.0``).

    Returns:
        A validated :class:`Scenario` with batch shape ``(num,)``, ``d = 3``.

    Raises:
        ValueError: unknown preset or override, or a draw that violates
            :func:`validate` (e.g. an override that puts fixed points outside).

    Examples:
        >>> scenarios = generate(0, 252, "paper")
        >>> scenarios.start.shape
        (252, 3, 3)
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}.")
    params = dict(PRESETS[preset])
    unknown = (set(overrides) - set(params)) | ({"sampler"} & set(overrides))
    if unknown:
        raise ValueError(
            f"unknown override(s) {sorted(unknown)} for preset {preset!r}; "
            f"known: {sorted(set(params) - {'sampler'})}."
        )
    params.update(overrides)
    if isinstance(num, bool) or not isinstance(num, int | np.integer) or num < 1:
        raise ValueError(f"num must be an int >= 1; got {num!r}.")
    if preset == "swarm" and not 2 <= params["num_vehicles"] <= 16:
        raise ValueError(f"swarm takes 2 to 16 vehicles; got {params['num_vehicles']}.")
    key = jax.random.key(seed_or_key) if isinstance(seed_or_key, int | np.integer) else seed_or_key
    fields = _SAMPLERS[params["sampler"]](key, int(num), params)
    return Scenario(
        **fields,
        duration=params["duration"],
        min_speed=params["min_speed"],
        max_speed=params["max_speed"],
        max_accel=params["max_accel"],
        min_separation=params["min_separation"],
        centre=np.zeros(3),
        radius=params["radius"],
        degree=int(params["degree"]),
    )
