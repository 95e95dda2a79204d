"""Random scenario presets (``PRESETS``) and [`generate`][jaxbez.scenarios.generate]."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez.scenarios._draws import _angles, _heading, _per, _uniform_ball, _uniform_disk
from jaxbez.scenarios._fields import _LIMIT_FIELDS
from jaxbez.scenarios._fleets import SWARM_MAX, _crossing, _fleet_defaults, _letters, _swarm
from jaxbez.scenarios._scenario import SEPARATIONS, Scenario

# What every preset has: the Scenario's limits and the paper's values (Table I).
_LIMITS = dict(
    num_vehicles=3,
    degree=5,
    duration=400.0,
    min_speed=10.0,
    max_speed=40.0,
    max_accel=0.8,
    min_separation=60.0,
    radius=8000.0,
    separation="spatial",
)

# The random start/final region, the boundary speed and the final formation.
_REGION = dict(region_radius=5000.0, altitude=100.0, speed=20.0, formation_spacing=150.0)
_BALL_REGION = {name: value for name, value in _REGION.items() if name != "altitude"}

# Headings in degrees (counter-clockwise from +x, horizontal): None draws them uniformly
# (the paper); a value fixes them, and the spread (degrees, full width) draws each one
# uniformly in [heading - spread/2, heading + spread/2]. The start heading is one value
# for all vehicles of a scenario (each vehicle draws its own offset in the spread).
_HEADINGS = dict(
    start_heading=None, start_heading_spread=0.0, final_heading=None, final_heading_spread=0.0
)

# Parameters that fix array shapes: one int for the whole batch.
_STRUCTURAL = ("num_vehicles", "degree", "row_size", "num_zones")

# The airframe limits of the "zones" preset, from ArduPilot's frame parameters for the
# Parrot Disco, a small fixed-wing UAV (Tools/Frame_params/Parrot_Disco/
# Parrot_Disco.param: PTCH_LIM_MAX_DEG 30, PTCH_LIM_MIN_DEG -25, ROLL_LIMIT_DEG 55):
# the climb and dive angle at the smaller pitch limit (25 deg; the flight-path angle of
# a steady climb is the pitch less the angle of attack), the load factor of a level
# turn at the bank limit (1 / cos 55 deg = 1.74) and that turn's rate at the preset's
# top speed (g tan 55 deg / 40 m/s = 0.35 rad/s, 20 deg/s: slower at every lower speed).
_DISCO = dict(
    max_climb_angle=float(np.deg2rad(25.0)),
    max_turn_rate=float(9.80665 * np.tan(np.deg2rad(55.0)) / 40.0),
    max_load_factor=float(1.0 / np.cos(np.deg2rad(55.0))),
)

# The no-fly zones of the "zones" preset: num_zones slots, each a zone with probability
# zone_probability (the others padding); even slots spheres (centre altitude uniform in
# [-altitude, altitude]), odd slots towers (vertical cylinders without floor or
# ceiling); centres uniform in the start/final disk, radii uniform in [zone_radius / 2,
# zone_radius], shrunk to keep zone_clearance from every fixed control point (a zone
# left below zone_radius / 4 is dropped).
_ZONES = dict(num_zones=4, zone_probability=0.75, zone_radius=600.0, zone_clearance=120.0)
# Parameters that must be > 0 (the others, spreads, altitude, spacing, jitter: >= 0;
# headings: any finite value).
_POSITIVE = (
    "duration",
    "min_speed",
    "max_speed",
    "max_accel",
    "min_separation",
    "radius",
    "region_radius",
    "speed",
    "ring_radius",
    "grid_spacing",
    "letter_size",
    "zone_radius",
)


def _paper_like(key, num, p, *, region="disk", formation="trail"):
    """The paper's Table I set-up; ``formation`` 'trail' (+x offsets) or 'abreast'."""
    m = p["num_vehicles"]
    keys = jax.random.split(key, 6)
    radius = p["region_radius"]
    if region == "disk":
        altitude = p["altitude"]
        xy = _uniform_disk(keys[0], (num, m), _per(radius, 2))
        z = jax.random.uniform(
            keys[1], (num, m, 1), minval=-_per(altitude, 3), maxval=_per(altitude, 3)
        )
        start = jnp.concatenate([xy, z], -1)
        xy_f = _uniform_disk(keys[2], (num,), radius)
        z_f = jax.random.uniform(
            keys[3], (num, 1), minval=-_per(altitude, 2), maxval=_per(altitude, 2)
        )
        lead = jnp.concatenate([xy_f, z_f], -1)
    else:
        start = _uniform_ball(keys[0], (num, m), _per(radius, 2))
        lead = _uniform_ball(keys[2], (num,), radius)
    start_heading = _angles(keys[4], (num, m), p["start_heading"], p["start_heading_spread"])
    final_heading = _angles(keys[5], (num,), p["final_heading"], p["final_heading_spread"])
    slots = _per(p["formation_spacing"], 2) * jnp.arange(m)
    if formation == "trail":  # +150 m, +300 m, ... in world x
        final = lead[:, None, :] + slots[..., None] * jnp.array([1.0, 0.0, 0.0])
    else:  # line abreast: offsets along the left normal of the final heading
        normal = jnp.stack(
            [-jnp.sin(final_heading), jnp.cos(final_heading), jnp.zeros_like(final_heading)], -1
        )
        final = lead[:, None, :] + slots[..., None] * normal[:, None, :]
    speed = p["speed"]
    return dict(
        start=start,
        start_velocity=_heading(start_heading, _per(speed, 3)),
        final=final,
        final_velocity=jnp.broadcast_to(
            _heading(final_heading, _per(speed, 2))[:, None], final.shape
        ),
    )


def _with_zones(key, num, p):
    """The paper's draws (the same as ``"paper"`` for a key) plus `_ZONES`' zones."""
    fields = _paper_like(key, num, p)
    slots = p["num_zones"]
    keys = jax.random.split(jax.random.fold_in(key, 1), 4)
    xy = _uniform_disk(keys[0], (num, slots), p["region_radius"])
    altitude = _per(p["altitude"], 2)
    z = jax.random.uniform(keys[1], (num, slots), minval=-altitude, maxval=altitude)
    sphere = (jnp.arange(slots) % 2 == 0)[None, :]
    centre = jnp.concatenate([xy, jnp.where(sphere, z, 0.0)[..., None]], -1)
    largest = _per(p["zone_radius"], 2)
    radius = largest * jax.random.uniform(keys[2], (num, slots), minval=0.5, maxval=1.0)
    step = _per(p["duration"], 3) / p["degree"]
    fixed = jnp.concatenate(
        [
            fields["start"],
            fields["start"] + step * fields["start_velocity"],
            fields["final"] - step * fields["final_velocity"],
            fields["final"],
        ],
        axis=-2,
    )  # (num, 4 m, 3)
    gap = fixed[:, None] - centre[:, :, None]  # (num, Z, 4 m, 3)
    weights = jnp.where(sphere[..., None], jnp.ones(3), jnp.array([1.0, 1.0, 0.0]))
    nearest = jnp.min(jnp.sqrt(jnp.sum(weights[:, :, None] * gap**2, -1)), axis=-1)
    radius = jnp.minimum(radius, nearest - _per(p["zone_clearance"], 2))
    present = jax.random.uniform(keys[3], (num, slots)) < _per(p["zone_probability"], 2)
    present &= radius >= largest / 4
    nan = jnp.full((num, slots), jnp.nan)
    return dict(
        fields,
        zone_centre=jnp.where(present[..., None], centre, jnp.nan),
        zone_radius=jnp.where(present, radius, jnp.nan),
        zone_floor=jnp.where(sphere & present, nan, -jnp.inf),
        zone_ceiling=jnp.where(sphere & present, nan, jnp.inf),
    )


PRESETS: dict[str, dict] = {
    # Exactly shared/DESIGN.md: the paper's Table I.
    "paper": dict(_LIMITS, **_REGION, **_HEADINGS, sampler="paper"),
    # As paper, but start and final positions uniform in a 5 km ball (no altitude band).
    "paper-ball": dict(_LIMITS, **_BALL_REGION, **_HEADINGS, sampler="paper-ball"),
    # As paper, but the +150/+300 m formation offsets along the left normal of the
    # final heading (line abreast) instead of world x.
    "abreast": dict(_LIMITS, **_REGION, **_HEADINGS, sampler="abreast"),
    # m vehicles (default 4) on a 4 km ring at equal angles (random rotation, 0.05 rad
    # jitter, at most a sixth of the angle between neighbours: less above 20 vehicles),
    # flying through the centre to the opposite point at 20 m/s.
    "crossing": dict(
        _LIMITS,
        num_vehicles=4,
        ring_radius=4000.0,
        angle_jitter=None,
        altitude=100.0,
        speed=20.0,
        sampler="crossing",
    ),
    # m = 8 (2 to 100 by override) random starts, final grid formation row_size abreast
    # (4 up to 16 vehicles, ceil(sqrt(m)) above) with 150 m spacing, each row 150 m
    # behind and 150 m above the one ahead, lead uniform in a 4 km disk at altitude 0.
    "swarm": dict(_LIMITS, **_REGION, **_HEADINGS, num_vehicles=8, row_size=None, sampler="swarm"),
    # The paper's draws (the same as "paper" for a seed) among up to 4 no-fly zones
    # (_ZONES: spheres and towers of up to 600 m radius in the start/final disk, clear
    # of the fixed control points), flown by a small fixed-wing UAV's airframe limits
    # (_DISCO: climb 25 deg, turn rate 20 deg/s, load factor 1.74).
    "zones": dict(_LIMITS, **_REGION, **_HEADINGS, **_ZONES, **_DISCO, sampler="zones"),
    # m = 32 (2 to 100) vehicles on a grid (300 m spacing, 30 m jitter, altitude in
    # [-100, 100] m) around (0, -3 km), flying north at 20 m/s into the letters "UAV"
    # (evenly spaced along their strokes; 400 m per letter unit, 3.2 km wide and 1.2 km
    # high, up to 32 vehicles, 400 sqrt(m / 32) m above; around (0, 2 km), altitude 0),
    # arriving northbound: a formation for temporal separation, where vehicles end close
    # ahead of others' approach lines.
    "letters": dict(
        _LIMITS,
        num_vehicles=32,
        grid_spacing=300.0,
        start_jitter=30.0,
        letter_size=None,
        altitude=100.0,
        speed=20.0,
        sampler="letters",
    ),
}


_SAMPLERS = {
    "paper": lambda key, num, p: _paper_like(key, num, p),
    "paper-ball": lambda key, num, p: _paper_like(key, num, p, region="ball"),
    "abreast": lambda key, num, p: _paper_like(key, num, p, formation="abreast"),
    "crossing": _crossing,
    "swarm": _swarm,
    "letters": _letters,
    "zones": _with_zones,
}


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _check_override(name: str, value, num: int):
    """An override as the samplers take it: an int, a float, or a ``(num,)`` float array
    (``separation``: ``"spatial"`` or ``"temporal"``)."""
    if name == "separation":
        if not isinstance(value, str) or value not in SEPARATIONS:
            raise ValueError(f"separation must be one of {SEPARATIONS}; got {value!r}.")
        return str(value)
    if name in _STRUCTURAL:
        if not _is_int(value):
            raise ValueError(f"{name} must be an int (one value for the batch); got {value!r}.")
        return int(value)
    if value is None and name.endswith("_heading"):
        return None
    if isinstance(value, bool | str) or value is None:
        raise ValueError(f"{name} must be a number or an array of shape ({num},); got {value!r}.")
    array = np.asarray(value)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be real numbers; got dtype {array.dtype}.")
    if array.ndim and array.shape != (num,):
        raise ValueError(
            f"{name} must be a number or have one value per scenario, shape ({num},); "
            f"got shape {array.shape}."
        )
    array = array.astype(np.float64)
    bad = ~np.isfinite(array) | (array <= 0 if name in _POSITIVE else array < 0)
    if name.endswith("_heading"):
        bad = ~np.isfinite(array)
    if bad.any():
        where = f" (scenario {int(np.flatnonzero(bad)[0])})" if array.ndim else ""
        rule = (
            "finite"
            if name.endswith("_heading")
            else ("finite and > 0" if name in _POSITIVE else "finite and >= 0")
        )
        raise ValueError(f"{name} must be {rule}; got {float(array[bad].flat[0])!r}{where}.")
    return float(array) if array.ndim == 0 else jnp.asarray(array)


def parameters(preset: str, num: int, **overrides) -> dict:
    """The preset's parameters with ``overrides`` applied and checked (no draw).

    Raises:
        ValueError: unknown preset; an override the preset does not use; a value of
            the wrong type, shape (not scalar or ``(num,)``) or sign; a heading's
            spread without its heading.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}.")
    if isinstance(num, bool) or not isinstance(num, int | np.integer) or num < 1:
        raise ValueError(f"num must be an int >= 1; got {num!r}.")
    params = dict(PRESETS[preset])
    known = sorted(set(params) - {"sampler"})
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise ValueError(
            f"unknown override(s) {unknown} for preset {preset!r}: the preset does not use "
            f"them; its parameters: {known}."
        )
    params.update({name: _check_override(name, v, int(num)) for name, v in overrides.items()})
    for heading in ("start_heading", "final_heading"):
        if heading in params and params[heading] is None and overrides.get(f"{heading}_spread"):
            raise ValueError(f"{heading}_spread needs {heading} (None draws it uniformly).")
    if params["num_vehicles"] < 1:
        raise ValueError(f"num_vehicles must be >= 1; got {params['num_vehicles']}.")
    if params["degree"] < 4:
        raise ValueError(f"degree must be >= 4 (P2 free); got {params['degree']}.")
    if preset in ("swarm", "letters") and not 2 <= params["num_vehicles"] <= SWARM_MAX:
        raise ValueError(f"{preset} takes 2 to {SWARM_MAX} vehicles; got {params['num_vehicles']}.")
    _fleet_defaults(params)
    if params.get("row_size", 1) < 1:
        raise ValueError(f"row_size must be >= 1; got {params['row_size']}.")
    return params


def generate(seed_or_key, num: int, preset: str = "paper", **overrides) -> Scenario:
    """Draws ``num`` random scenarios from a preset.

    Args:
        seed_or_key: an int seed (``0 <= seed < 2**63``) or a ``jax.random`` key. The
            same seed gives the same scenarios on every machine (JAX's counter-based
            threefry generator). Overrides change values, not the random draws: two
            calls with one seed and different ``max_accel`` or ``final_heading`` share
            their start points (common random numbers).
        num: number of scenarios (batch shape ``(num,)``).
        preset: a name in `PRESETS` (see their comments there and in
            ``docs/problem.md``).
        **overrides: preset parameters to change, a number for every scenario or an
            array of shape ``(num,)``, one value per scenario (``num_vehicles``,
            ``degree`` and ``row_size`` take one int): e.g. ``num_vehicles=5``,
            ``duration=500.0``, ``max_accel=np.linspace(0.4, 1.2, num)``,
            ``final_heading=90.0`` (degrees; ``None``, the default, draws it
            uniformly), ``final_heading_spread=10.0``, ``start_heading``;
            ``separation="temporal"`` asks for the vehicles to stay apart at every
            instant instead of their paths (every preset's default is ``"spatial"``,
            the paper's). The airframe limits ``max_climb_angle`` (rad),
            ``max_turn_rate`` (rad/s) and ``max_load_factor`` are taken by every
            preset (none by default) and change no draw.

    Returns:
        A validated [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(num,)``, ``d = 3``.

    Raises:
        ValueError: unknown preset, an override the preset does not use or with a
            bad value (named), or a draw that violates [`validate`][jaxbez.scenarios.validate] (e.g.
            an override that puts fixed points outside).

    Examples:
        >>> scenarios = generate(0, 252, "paper")
        >>> scenarios.start.shape
        (252, 3, 3)
        >>> generate(0, 2, "paper", final_heading=90.0).final_velocity[0, 0]
        Array([1.2246468e-15, 2.0000000e+01, 0.0000000e+00], dtype=float64)
    """
    limits = {name: overrides.pop(name) for name in _LIMIT_FIELDS if name in overrides}
    params = parameters(preset, num, **overrides)
    limits = {name: params.pop(name) for name in _LIMIT_FIELDS if name in params} | limits
    if isinstance(seed_or_key, int | np.integer) and not isinstance(seed_or_key, bool):
        if not 0 <= int(seed_or_key) < 2**63:
            raise ValueError(f"seed must be an int in [0, 2**63); got {seed_or_key}.")
        key = jax.random.key(int(seed_or_key))
    elif isinstance(seed_or_key, float | bool | str | complex) or seed_or_key is None:
        raise ValueError(f"seed must be an int or a jax.random key; got {seed_or_key!r}.")
    else:
        key = seed_or_key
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
        degree=params["degree"],
        separation=params["separation"],
        **limits,
    )
