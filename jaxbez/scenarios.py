"""Scenarios: boundary conditions, limits and airspace of multi-UAV path problems.

A :class:`Scenario` holds a batch of problems (batch shape ``(...)``, usually ``(B,)``)
of ``m`` vehicles in ``d`` dimensions, in SI units (``shared/DESIGN.md``):

=====================  ================  ==========================================
field                  shape             meaning
=====================  ================  ==========================================
``start``              ``(..., m, d)``   start positions ``p0`` (m)
``start_velocity``     ``(..., m, d)``   start velocities ``v0`` (m/s)
``final``              ``(..., m, d)``   final positions ``pf`` (m)
``final_velocity``     ``(..., m, d)``   final velocities ``vf`` (m/s)
``duration``           ``(...)``         common flight time ``T`` (s)
``min_speed``          ``(...)``         ``f_min`` (m/s)
``max_speed``          ``(...)``         ``f_max`` (m/s)
``max_accel``          ``(...)``         ``s_max`` (m/s^2)
``min_separation``     ``(...)``         ``E_min`` (m)
``centre``             ``(..., d)``      airspace sphere centre (m)
``radius``             ``(...)``         airspace sphere radius (m)
``degree``             static int        Bézier degree ``n`` (>= 4)
=====================  ================  ==========================================

Building a ``Scenario`` validates it on the host (``ValueError`` naming the field and
the scenario index). JAX transformations rebuild scenarios without validation, so a
``Scenario`` can be passed through ``jit`` and ``vmap`` like any pytree.

:func:`generate` draws random scenarios from a preset (``PRESETS``), deterministically
for a seed on every machine.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array

__all__ = ["PRESETS", "Scenario", "fixed_control_points", "generate", "load", "save"]

_VEHICLE_FIELDS = ("start", "start_velocity", "final", "final_velocity")
_SCALAR_FIELDS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")
_DATA_FIELDS = (*_VEHICLE_FIELDS, "duration", "min_speed", "max_speed", "max_accel",
                "min_separation", "centre", "radius")  # fmt: skip


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A batch of multi-UAV path problems (see the module docstring for fields)."""

    start: Array
    start_velocity: Array
    final: Array
    final_velocity: Array
    duration: Array
    min_speed: Array
    max_speed: Array
    max_accel: Array
    min_separation: Array
    centre: Array
    radius: Array
    degree: int = 5

    def __post_init__(self):
        fields = _normalise(self)
        for name, value in fields.items():
            object.__setattr__(self, name, value)
        validate(self)

    # -- shape helpers -----------------------------------------------------------
    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The batch shape ``(...)``."""
        return tuple(self.duration.shape)

    @property
    def num_vehicles(self) -> int:
        """``m``."""
        return int(self.start.shape[-2])

    @property
    def dim(self) -> int:
        """``d``."""
        return int(self.start.shape[-1])

    def __len__(self) -> int:
        if not self.batch_shape:
            raise TypeError("an unbatched Scenario has no length")
        return self.batch_shape[0]

    def __getitem__(self, index) -> Scenario:
        """Indexes the batch axes (numpy indexing); the result is validated again."""
        return Scenario(
            **{name: getattr(self, name)[index] for name in _DATA_FIELDS}, degree=self.degree
        )

    def replace(self, **changes) -> Scenario:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def as_numpy(self) -> dict[str, np.ndarray]:
        """Fields as numpy arrays (plus ``degree``), e.g. for saving."""
        out = {name: np.asarray(getattr(self, name)) for name in _DATA_FIELDS}
        out["degree"] = np.asarray(self.degree)
        return out


def _flatten(scenario: Scenario):
    return tuple(getattr(scenario, name) for name in _DATA_FIELDS), scenario.degree


def _unflatten(degree, children) -> Scenario:
    # Built without __init__: transformations pass tracers or placeholders here.
    scenario = object.__new__(Scenario)
    for name, value in zip(_DATA_FIELDS, children, strict=True):
        object.__setattr__(scenario, name, value)
    object.__setattr__(scenario, "degree", degree)
    return scenario


jax.tree_util.register_pytree_node(Scenario, _flatten, _unflatten)


# ------------------------------------------------------------------- validation


def _normalise(s: Scenario) -> dict[str, Array]:
    """float64 arrays, scalar fields broadcast to the batch shape; shape checks."""
    if isinstance(s.degree, bool) or not isinstance(s.degree, int | np.integer):
        raise ValueError(f"degree must be an int; got {s.degree!r}.")
    if int(s.degree) < 4:
        raise ValueError(
            f"degree must be >= 4 so that at least one control point (P2) is free; got {s.degree}."
        )
    object.__setattr__(s, "degree", int(s.degree))
    out = {}
    for name in _DATA_FIELDS:
        value = getattr(s, name)
        if isinstance(value, jax.core.Tracer):
            raise ValueError(f"build Scenario outside jit: field {name} is a tracer.")
        array = np.asarray(value, dtype=np.float64) if not isinstance(value, jax.Array) else value
        if jnp.iscomplexobj(array):
            raise ValueError(f"{name} must be real.")
        out[name] = jnp.asarray(array, dtype=jnp.float64)
    start = out["start"]
    if start.ndim < 2:
        raise ValueError(f"start must have shape (..., m, d); got {start.shape}.")
    batch, (m, d) = start.shape[:-2], start.shape[-2:]
    if d not in (2, 3):
        raise ValueError(f"start must have d = 2 or 3 coordinates (axis -1); got {d}.")
    if m < 1:
        raise ValueError("start must describe at least one vehicle (axis -2).")
    for name in _VEHICLE_FIELDS:
        if out[name].shape != (*batch, m, d):
            raise ValueError(
                f"{name} must have shape {(*batch, m, d)} like start; got {out[name].shape}."
            )
    for name in _SCALAR_FIELDS:
        try:
            out[name] = jnp.broadcast_to(out[name], batch)
        except ValueError as err:
            raise ValueError(
                f"{name} must broadcast to the batch shape {batch}; got {out[name].shape}."
            ) from err
    try:
        out["centre"] = jnp.broadcast_to(out["centre"], (*batch, d))
    except ValueError as err:
        raise ValueError(
            f"centre must broadcast to {(*batch, d)}; got {out['centre'].shape}."
        ) from err
    return out


def _where(mask: np.ndarray, batch: tuple[int, ...]) -> str:
    """'scenario (i, j)' for the first True entry of a batch-shaped (or longer) mask."""
    flat = int(np.flatnonzero(mask.reshape(-1))[0])
    index = np.unravel_index(flat, mask.shape)
    scenario = index[: len(batch)]
    rest = index[len(batch) :]
    label = f"scenario {scenario[0] if len(scenario) == 1 else tuple(int(i) for i in scenario)}"
    if len(batch) == 0:
        label = "the scenario"
    if rest:
        label += f", vehicle {int(rest[0])}"
    return label


def validate(s: Scenario) -> None:
    """Checks every physical condition of a scenario on the host.

    Raises:
        ValueError: naming the field and the first offending scenario (and vehicle):
            non-finite values; non-positive duration, limits or radius;
            ``min_speed >= max_speed``; boundary speeds outside
            ``[min_speed, max_speed]``; fixed control points outside the airspace.
    """
    batch = tuple(s.duration.shape)
    values = {name: np.asarray(getattr(s, name)) for name in _DATA_FIELDS}
    for name, value in values.items():
        bad = ~np.isfinite(value)
        if bad.any():
            raise ValueError(f"{name} is not finite in {_where(bad, batch)}.")
    for name in _SCALAR_FIELDS:
        bad = values[name] <= 0
        if bad.any():
            raise ValueError(
                f"{name} must be > 0; {_where(bad, batch)} has {values[name][bad][0]}."
            )
    bad = values["min_speed"] >= values["max_speed"]
    if bad.any():
        raise ValueError(
            f"min_speed must be < max_speed; {_where(bad, batch)} has "
            f"{values['min_speed'][bad][0]} >= {values['max_speed'][bad][0]} m/s."
        )
    lo, hi = values["min_speed"][..., None], values["max_speed"][..., None]
    for name in ("start_velocity", "final_velocity"):
        speed = np.linalg.norm(values[name], axis=-1)
        bad = (speed < lo * (1 - 1e-12)) | (speed > hi * (1 + 1e-12))
        if bad.any():
            raise ValueError(
                f"{name} speed must lie in [min_speed, max_speed]; {_where(bad, batch)} "
                f"flies at {speed[bad][0]:.6g} m/s."
            )
    fixed = np.asarray(fixed_control_points(s))  # (..., m, 4, d)
    distance = np.linalg.norm(fixed - values["centre"][..., None, None, :], axis=-1)
    outside = distance > values["radius"][..., None, None] * (1 + 1e-12)
    if outside.any():
        where = _where(outside.any(-1), batch)
        first = np.unravel_index(int(np.flatnonzero(outside.reshape(-1))[0]), outside.shape)
        k = int(first[-1])
        label = ("P0", "P1", f"P{s.degree - 1}", f"P{s.degree}")[k]
        raise ValueError(
            f"fixed control point {label} lies outside the airspace (radius "
            f"{values['radius'][first[:-2]]:.6g} m) in {where}: start/final positions and "
            f"velocities put it {distance[first]:.6g} m from the centre."
        )


def fixed_control_points(s: Scenario) -> Array:
    """The four fixed control points ``P0, P1, P(n-1), Pn`` of every path.

    ``P1 = p0 + (T/n) v0`` and ``P(n-1) = pf - (T/n) vf`` make the hodograph at the
    ends equal the given velocities exactly.

    Returns:
        ``(..., m, 4, d)`` control points in metres.
    """
    step = (s.duration / s.degree)[..., None, None]
    return jnp.stack(
        [s.start, s.start + step * s.start_velocity, s.final - step * s.final_velocity, s.final],
        axis=-2,
    )


# ---------------------------------------------------------------------- presets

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


# ------------------------------------------------------------------------ files


def save(path, scenario: Scenario) -> None:
    """Writes a scenario batch to ``.npz`` (SI units, one array per field)."""
    np.savez(pathlib.Path(path), **scenario.as_numpy())


def load(path) -> Scenario:
    """Reads a scenario batch written by :func:`save` (validated)."""
    with np.load(pathlib.Path(path)) as data:
        missing = {*_DATA_FIELDS, "degree"} - set(data.files)
        if missing:
            raise ValueError(f"{path} lacks scenario field(s) {sorted(missing)}.")
        fields = {name: data[name] for name in _DATA_FIELDS}
        return Scenario(**fields, degree=int(data["degree"]))
