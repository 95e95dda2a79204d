"""The [`Scenario`][jaxbez.scenarios.Scenario] pytree: fields, validation, the fixed control
points."""

from __future__ import annotations

import dataclasses

import jax
import jax.export
import jax.numpy as jnp
import numpy as np

from jaxbez._checks import check_batch_index
from jaxbez._types import Array

_VEHICLE_FIELDS = ("start", "start_velocity", "final", "final_velocity")


_SCALAR_FIELDS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")


_DATA_FIELDS = (
    *_VEHICLE_FIELDS,
    "duration",
    "min_speed",
    "max_speed",
    "max_accel",
    "min_separation",
    "centre",
    "radius",
)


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
        _refuse_ambiguous_vehicles(self)
        _normalise_and_validate(self)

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
        """Indexes the batch axes (numpy indexing); the result is validated again.

        Raises:
            IndexError: an index out of range (JAX would clamp it), or a mask of
                another length.
        """
        if not self.batch_shape:
            raise IndexError("an unbatched Scenario cannot be indexed.")
        check_batch_index(index, self.batch_shape[0], "Scenario")
        return _built({name: getattr(self, name)[index] for name in _DATA_FIELDS}, self.degree)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed: validated, or traced under a transformation.

        Where a new value (or the scenario itself) is an abstract tracer, inside
        ``jax.grad``, ``jit`` or ``vmap``, the copy is built without validation (values
        are unknown there): each new value is broadcast to the field's shape, so that
        ``scenario.replace(min_separation=e)`` can be differentiated in ``e``.
        """
        traced = [name for name, value in changes.items() if isinstance(value, jax.core.Tracer)]
        if not traced and not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(self)):
            unknown = sorted(set(changes) - {*_DATA_FIELDS, "degree"})
            if unknown:
                raise TypeError(f"Scenario has no fields {unknown}.")
            fields = {name: changes.get(name, getattr(self, name)) for name in _DATA_FIELDS}
            return _built(fields, changes.get("degree", self.degree))
        unknown = sorted(set(changes) - set(_DATA_FIELDS))
        if unknown:
            raise ValueError(f"a traced replace changes data fields only; got {unknown}.")
        leaves = []
        for name in _DATA_FIELDS:
            old = getattr(self, name)
            if name not in changes:
                leaves.append(old)
                continue
            try:
                leaves.append(jnp.broadcast_to(jnp.asarray(changes[name], jnp.float64), old.shape))
            except ValueError as err:
                raise ValueError(
                    f"{name} must broadcast to {old.shape}; got {jnp.shape(changes[name])}."
                ) from err
        return _unflatten(self.degree, leaves)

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
# Compiled kernels that take scenarios can be stored on disk (jaxbez._cache.StoredProgram).
jax.export.register_pytree_node_serialization(
    Scenario,
    serialized_name="jaxbez.Scenario",
    serialize_auxdata=lambda degree: str(degree).encode(),
    deserialize_auxdata=lambda data: int(bytes(data).decode()),
)


def _built(fields: dict, degree) -> Scenario:
    """A Scenario of ``fields`` (an index or a replace of a validated one), validated."""
    scenario = object.__new__(Scenario)
    for name in _DATA_FIELDS:
        object.__setattr__(scenario, name, fields[name])
    object.__setattr__(scenario, "degree", degree)
    _normalise_and_validate(scenario)
    return scenario


def _normalise_and_validate(s: Scenario) -> None:
    for name, value in _normalise(s).items():
        object.__setattr__(s, name, value)
    validate(s)


def _refuse_ambiguous_vehicles(s: Scenario) -> None:
    """``start (m, d)`` with ``m > 1`` and every limit a scalar reads as one scenario of
    ``m`` vehicles or as ``m`` one-vehicle scenarios: the constructor asks which."""
    start = np.shape(s.start)
    if len(start) != 2 or start[0] < 2:
        return
    if all(np.ndim(getattr(s, name)) == 0 for name in _SCALAR_FIELDS) and np.ndim(s.centre) <= 1:
        m, d = start
        raise ValueError(
            f"start has shape {start} and every limit is a scalar: is it one scenario of {m} "
            f"vehicles or {m} scenarios of one vehicle? Give the batch axis: start (1, {m}, "
            f"{d}) for one scenario of {m} vehicles (limits of shape (1,) or scalars), or "
            f"({m}, 1, {d}) for {m} one-vehicle scenarios."
        )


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
        if jnp.iscomplexobj(value):  # before a conversion that would drop the imaginary part
            raise ValueError(f"{name} must be real; got complex values.")
        kind = np.asarray(value).dtype.kind if not isinstance(value, jax.Array) else "f"
        if kind not in "biuf":
            raise ValueError(f"{name} must be real numbers; got {np.asarray(value).dtype}.")
        array = np.asarray(value, dtype=np.float64) if not isinstance(value, jax.Array) else value
        out[name] = jnp.asarray(array, dtype=jnp.float64)
    start = out["start"]
    if start.ndim < 2:
        raise ValueError(f"start must have shape (..., m, d); got {start.shape}.")
    batch, (m, d) = start.shape[:-2], start.shape[-2:]
    if d not in (2, 3):
        raise ValueError(f"start must have d = 2 or 3 coordinates (axis -1); got {d}.")
    if m < 1:
        raise ValueError("start must describe at least one vehicle (axis -2).")
    shapes = {name: out[name].shape for name in _VEHICLE_FIELDS}
    if len(set(shapes.values())) > 1:
        listed = ", ".join(f"{k} {v}" for k, v in shapes.items())
        raise ValueError(
            f"start, start_velocity, final and final_velocity must have one shape (..., m, d); "
            f"got {listed}. A batch of one-vehicle scenarios needs its vehicle axis: (B, 1, d)."
        )
    durations = out["duration"].shape
    if len(durations) > len(batch):  # more batch axes than start has: a missing vehicle axis?
        raise ValueError(
            f"duration has shape {durations} but start {start.shape} gives the batch shape "
            f"{batch}: start must be (..., m, d) (a batch of one-vehicle scenarios is (B, 1, d))."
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
            where = _where(bad.any(-1) if name == "centre" else bad, batch)
            raise ValueError(f"{name} is not finite in {where}.")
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
    _check_precision(values, s.degree, batch)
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


def is_valid(s: Scenario) -> Array:
    """Whether each scenario meets the physical conditions of `validate`, traceable.

    The same conditions (finite values, positive duration, limits and radius,
    ``min_speed < max_speed``, boundary speeds within them, the fixed control points
    inside the airspace) as a ``batch_shape`` bool array instead of an error, for code
    that may meet a Scenario built without validation (by a JAX transformation, or from
    a pytree's leaves): the solver does not attempt an invalid scenario and its
    certified check never accepts one. The float64 precision check of the end
    velocities is not repeated.
    """
    finite = [jnp.isfinite(getattr(s, name)) for name in _DATA_FIELDS]
    ok = jnp.all(finite[_DATA_FIELDS.index("centre")], axis=-1)
    for name, f in zip(_DATA_FIELDS, finite, strict=True):
        if name in _VEHICLE_FIELDS:
            ok &= jnp.all(f, axis=(-2, -1))
        elif name != "centre":
            ok &= f
    for name in _SCALAR_FIELDS:
        ok &= getattr(s, name) > 0
    ok &= s.min_speed < s.max_speed
    lo, hi = s.min_speed[..., None], s.max_speed[..., None]
    for name in ("start_velocity", "final_velocity"):
        speed = jnp.linalg.norm(getattr(s, name), axis=-1)
        ok &= jnp.all((speed >= lo * (1 - 1e-12)) & (speed <= hi * (1 + 1e-12)), axis=-1)
    distance = jnp.linalg.norm(fixed_control_points(s) - s.centre[..., None, None, :], axis=-1)
    ok &= jnp.all(distance <= s.radius[..., None, None] * (1 + 1e-12), axis=(-2, -1))
    return ok


def _check_precision(values: dict, degree: int, batch: tuple[int, ...]) -> None:
    """The end velocities must survive ``P1 = p0 + (T/n) v0`` in float64.

    Positions far from the origin (1e15 m and more for a 20 m/s, 400 s path) leave
    too few bits for the velocity's offset: ``P1 - P0`` would no longer be ``(T/n) v0``.
    """
    step = (values["duration"] / degree)[..., None]
    for position, velocity in (("start", "start_velocity"), ("final", "final_velocity")):
        offset = step * np.linalg.norm(values[velocity], axis=-1)
        magnitude = np.max(np.abs(values[position]), axis=-1)
        lost = magnitude * 1e-10 > offset  # fewer than ~6 significant digits of the offset
        if lost.any():
            raise ValueError(
                f"{position} is too large for its velocity to be represented in float64 in "
                f"{_where(lost, batch)}: |{position}| = {magnitude[lost][0]:.3g} m against an "
                f"offset (T/n)|{velocity}| = {offset[lost][0]:.3g} m. Move the origin "
                "(centre) near the scenario."
            )


def check_batch(scenarios, name: str = "scenarios") -> Scenario:
    """Checks that ``scenarios`` is a [`Scenario`][jaxbez.scenarios.Scenario] with batch shape
    ``(B,)``.

    Raises:
        TypeError: it is not a Scenario.
        ValueError: its batch shape is not ``(B,)``.
    """
    if not isinstance(scenarios, Scenario):
        raise TypeError(f"{name} must be a jaxbez Scenario; got {type(scenarios).__name__}.")
    if len(scenarios.batch_shape) != 1:
        raise ValueError(
            f"{name} must have batch shape (B,); got {scenarios.batch_shape}. "
            "Index or reshape the batch first."
        )
    return scenarios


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


def concatenate(batches) -> Scenario:
    """Joins batches of scenarios along the batch axis, validated.

    Args:
        batches: a sequence of [`Scenario`][jaxbez.scenarios.Scenario], each with batch shape
            ``(B_i,)``, of one degree, vehicle count and dimension.

    Returns:
        A [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(sum B_i,)``, validated like
        any other.

    Raises:
        TypeError: an entry is not a Scenario.
        ValueError: no batches, a batch shape that is not ``(B_i,)``, or batches of
            different degree, vehicle count or dimension (named with the batch's index).

    Examples:
        >>> from jaxbez.scenarios import generate
        >>> both = concatenate([generate(0, 3, "paper"), generate(1, 2, "paper")])
        >>> both.batch_shape
        (5,)
    """
    batches = list(batches)
    if not batches:
        raise ValueError("concatenate needs at least one batch of scenarios.")
    for i, batch in enumerate(batches):
        check_batch(batch, f"batches[{i}]")
    first = batches[0]
    for i, batch in enumerate(batches[1:], start=1):
        for name in ("degree", "num_vehicles", "dim"):
            if getattr(batch, name) != getattr(first, name):
                raise ValueError(
                    f"batches[{i}] has {name} {getattr(batch, name)}, batches[0] has "
                    f"{getattr(first, name)}: only batches of one {name} concatenate."
                )
    fields = {
        name: np.concatenate([np.asarray(getattr(b, name)) for b in batches])
        for name in _DATA_FIELDS
    }
    return Scenario(**fields, degree=first.degree)
