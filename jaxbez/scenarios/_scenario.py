"""The [`Scenario`][jaxbez.scenarios.Scenario] pytree: construction, indexing, batches."""

from __future__ import annotations

import dataclasses

import jax
import jax.export
import jax.numpy as jnp
import numpy as np

from jaxbez._checks import check_batch_index
from jaxbez._types import Array
from jaxbez.scenarios._fields import (
    _DATA_FIELDS,
    _LIMIT_FIELDS,
    _OPTIONAL_FIELDS,
    _SCALAR_FIELDS,
    _VEHICLE_FIELDS,
    _ZONE_FIELDS,
    data_fields,
)
from jaxbez.scenarios._validation import validate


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
    separation: str = "spatial"
    max_climb_angle: Array | None = None
    max_turn_rate: Array | None = None
    max_load_factor: Array | None = None
    zone_centre: Array | None = None
    zone_radius: Array | None = None
    zone_floor: Array | None = None
    zone_ceiling: Array | None = None

    def __post_init__(self):
        _refuse_ambiguous_vehicles(self)
        _normalise_and_validate(self)

    # -- shape helpers -----------------------------------------------------------
    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The batch shape ``(...)``."""
        return tuple(self.duration.shape)

    @property
    def limits(self) -> tuple[str, ...]:
        """The airframe limits present (``max_climb_angle``, ``max_turn_rate``,
        ``max_load_factor``, in that order); ``()`` for the paper's problem."""
        return tuple(name for name in _LIMIT_FIELDS if getattr(self, name) is not None)

    @property
    def optional(self) -> tuple[str, ...]:
        """The optional fields present: airframe limits, then the four zone fields."""
        return tuple(name for name in _OPTIONAL_FIELDS if getattr(self, name) is not None)

    @property
    def num_zones(self) -> int:
        """``Z``, the zones per scenario (padding included); 0 without zone fields."""
        return 0 if self.zone_radius is None else int(self.zone_radius.shape[-1])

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
        fields = {name: getattr(self, name)[index] for name in data_fields(self)}
        return _built(fields, self.degree, self.separation)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed: validated, or traced under a transformation.

        Where a new value (or the scenario itself) is an abstract tracer, inside
        ``jax.grad``, ``jit`` or ``vmap``, the copy is built without validation (values
        are unknown there): each new value is broadcast to the field's shape, so that
        ``scenario.replace(min_separation=e)`` can be differentiated in ``e``.
        """
        traced = [name for name, value in changes.items() if isinstance(value, jax.core.Tracer)]
        if not traced and not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(self)):
            unknown = sorted(set(changes) - {*_DATA_FIELDS, *_OPTIONAL_FIELDS, *_STATIC_FIELDS})
            if unknown:
                raise TypeError(f"Scenario has no fields {unknown}.")
            names = (*_DATA_FIELDS, *_OPTIONAL_FIELDS)
            fields = {name: changes.get(name, getattr(self, name)) for name in names}
            return _built(
                fields,
                changes.get("degree", self.degree),
                changes.get("separation", self.separation),
            )
        unknown = sorted(set(changes) - set(data_fields(self)))
        if unknown:
            raise ValueError(f"a traced replace changes present data fields only; got {unknown}.")
        leaves = []
        for name in data_fields(self):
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
        return _unflatten((self.degree, self.separation, self.optional), leaves)

    def as_numpy(self) -> dict[str, np.ndarray]:
        """Fields as numpy arrays (plus ``degree`` and ``separation``), e.g. for saving.

        The optional fields present (limits, zones) are included; absent ones are not."""
        out = {name: np.asarray(getattr(self, name)) for name in data_fields(self)}
        out["degree"] = np.asarray(self.degree)
        out["separation"] = np.asarray(self.separation)
        return out


# The static (non-array) fields: part of the pytree's structure, not its leaves.
_STATIC_FIELDS = ("degree", "separation")
SEPARATIONS = ("spatial", "temporal")


def _flatten(scenario: Scenario):
    leaves = tuple(getattr(scenario, name) for name in data_fields(scenario))
    return leaves, (scenario.degree, scenario.separation, scenario.optional)


def _unflatten(static, children) -> Scenario:
    # Built without __init__: transformations pass tracers or placeholders here.
    scenario = object.__new__(Scenario)
    degree, separation, optional = static
    for name, value in zip((*_DATA_FIELDS, *optional), children, strict=True):
        object.__setattr__(scenario, name, value)
    for name in _OPTIONAL_FIELDS:
        if name not in optional:
            object.__setattr__(scenario, name, None)
    object.__setattr__(scenario, "degree", degree)
    object.__setattr__(scenario, "separation", separation)
    return scenario


def _serialized_static(static) -> bytes:
    degree, separation, optional = static
    text = f"{degree},{separation}"  # the paper's problem: as before optional fields existed
    return (text + "," + "+".join(optional) if optional else text).encode()


def _deserialized_static(data) -> tuple[int, str, tuple[str, ...]]:
    degree, separation, *optional = bytes(data).decode().split(",")
    return int(degree), separation, tuple(optional[0].split("+")) if optional else ()


jax.tree_util.register_pytree_node(Scenario, _flatten, _unflatten)
# Compiled kernels that take scenarios can be stored on disk (jaxbez._cache.StoredProgram).
jax.export.register_pytree_node_serialization(
    Scenario,
    serialized_name="jaxbez.Scenario",
    serialize_auxdata=_serialized_static,
    deserialize_auxdata=_deserialized_static,
)


def _built(fields: dict, degree, separation) -> Scenario:
    """A Scenario of ``fields`` (an index or a replace of a validated one), validated."""
    scenario = object.__new__(Scenario)
    for name in (*_DATA_FIELDS, *_OPTIONAL_FIELDS):
        object.__setattr__(scenario, name, fields.get(name))
    object.__setattr__(scenario, "degree", degree)
    object.__setattr__(scenario, "separation", separation)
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
    if isinstance(s.degree, np.ndarray) and s.degree.shape == () and s.degree.dtype.kind in "iu":
        object.__setattr__(s, "degree", int(s.degree))  # as `Scenario.as_numpy` gives it
    if isinstance(s.degree, bool) or not isinstance(s.degree, int | np.integer):
        raise ValueError(f"degree must be an int; got {s.degree!r}.")
    if int(s.degree) < 4:
        raise ValueError(
            f"degree must be >= 4 so that at least one control point (P2) is free; got {s.degree}."
        )
    object.__setattr__(s, "degree", int(s.degree))
    object.__setattr__(s, "separation", _separation_kind(s.separation))
    out = {}
    for name in data_fields(s):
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
    for name in s.limits:
        if d != 3:
            raise ValueError(
                f"{name} needs 3-D scenarios (z up: climb, turn and load are measured "
                f"against the vertical); these have d = {d}."
            )
        try:
            out[name] = jnp.broadcast_to(out[name], batch)
        except ValueError as err:
            raise ValueError(
                f"{name} must broadcast to the batch shape {batch}; got {out[name].shape}."
            ) from err
    out.update(_normalised_zones(s, out, batch, d))
    try:
        out["centre"] = jnp.broadcast_to(out["centre"], (*batch, d))
    except ValueError as err:
        raise ValueError(
            f"centre must broadcast to {(*batch, d)}; got {out['centre'].shape}."
        ) from err
    return out


def _normalised_zones(s: Scenario, out: dict, batch: tuple, d: int) -> dict:
    """The zone fields broadcast to ``(*batch, Z, 3)`` and ``(*batch, Z)``."""
    present = [name for name in _ZONE_FIELDS if getattr(s, name) is not None]
    if not present:
        return {}
    if len(present) < len(_ZONE_FIELDS):
        missing = sorted(set(_ZONE_FIELDS) - set(present))
        raise ValueError(
            f"zones need all of {list(_ZONE_FIELDS)}; {missing} missing (a sphere has NaN "
            "floor and ceiling)."
        )
    if d != 3:
        raise ValueError(f"zones need 3-D scenarios; these have d = {d}.")
    centre = out["zone_centre"]
    if centre.ndim < 2 or centre.shape[-1] != 3:
        raise ValueError(f"zone_centre must have shape (..., Z, 3); got {centre.shape}.")
    zones = centre.shape[-2]
    result = {}
    for name, shape in (
        ("zone_centre", (*batch, zones, 3)),
        ("zone_radius", (*batch, zones)),
        ("zone_floor", (*batch, zones)),
        ("zone_ceiling", (*batch, zones)),
    ):
        try:
            result[name] = jnp.broadcast_to(out[name], shape)
        except ValueError as err:
            raise ValueError(
                f"{name} must broadcast to {shape} (batch, Z zones); got {out[name].shape}."
            ) from err
    return result


def _separation_kind(value) -> str:
    """``"spatial"`` or ``"temporal"`` (a 0-d string array, as `Scenario.as_numpy` gives, works)."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind == "U":
        value = str(value)
    if not isinstance(value, str) or value not in SEPARATIONS:
        raise ValueError(f"separation must be one of {SEPARATIONS}; got {value!r}.")
    return value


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


def concatenate_fields(parts: list[dict]) -> dict[str, np.ndarray]:
    """The fields of batches ``parts`` joined along the batch axis, in numpy: what
    [`concatenate`][jaxbez.scenarios.concatenate] does, for code that gathers fields without
    building a Scenario per part (``Scenario(**concatenate_fields(parts), degree=...)``).

    Args:
        parts: ``{field: (B_i, ...) array}`` each, with every required field and the
            optional ones the part has.

    Returns:
        ``{field: (sum B_i, ...) array}``: a limit that a part lacks is NaN in its
        scenarios; zones are padded with NaN (no zone) to the most any part has.
    """
    fields = {name: np.concatenate([np.asarray(p[name]) for p in parts]) for name in _DATA_FIELDS}
    sizes = [len(np.asarray(p["duration"])) for p in parts]
    for name in _LIMIT_FIELDS:
        if any(name in p for p in parts):
            fields[name] = np.concatenate(
                [
                    np.asarray(p[name]) if name in p else np.full(size, np.nan)
                    for p, size in zip(parts, sizes, strict=True)
                ]
            )
    zones = max((np.shape(p["zone_radius"])[-1] for p in parts if "zone_radius" in p), default=0)
    if any("zone_radius" in p for p in parts):  # padded with NaN (no zone)
        for name in _ZONE_FIELDS:
            padded = []
            for p, size in zip(parts, sizes, strict=True):
                shape = (size, zones, 3) if name == "zone_centre" else (size, zones)
                block = np.full(shape, np.nan)
                if name in p:
                    value = np.asarray(p[name])
                    block[:, : value.shape[1]] = value
                padded.append(block)
            fields[name] = np.concatenate(padded)
    return fields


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
        for name in ("degree", "separation", "num_vehicles", "dim"):
            if getattr(batch, name) != getattr(first, name):
                raise ValueError(
                    f"batches[{i}] has {name} {getattr(batch, name)}, batches[0] has "
                    f"{getattr(first, name)}: only batches of one {name} concatenate."
                )
    parts = [{name: getattr(b, name) for name in data_fields(b)} for b in batches]
    fields = concatenate_fields(parts)
    return Scenario(**fields, degree=first.degree, separation=first.separation)
