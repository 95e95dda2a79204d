"""Input checks shared by every module of jaxbez (private: the names are not API).

Each check converts what it accepts to the library's form (float64 arrays, Python
ints) and raises ``ValueError`` with the argument's name and the reason. Values are
checked only where they are known: under ``jit``, ``vmap`` or ``grad`` an input is an
abstract tracer, and only its shape can be checked.
"""

from __future__ import annotations

import pathlib
import tempfile

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array, ArrayLike


def is_concrete(x) -> bool:
    """True when ``x`` holds values (not an abstract tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def as_ctrl(ctrl: ArrayLike, name: str = "ctrl", min_points: int = 1) -> Array:
    """Converts control points to float64 and checks the ``(..., n+1, d)`` shape."""
    if jnp.iscomplexobj(ctrl):
        raise ValueError(f"{name} must be real, got a complex array.")
    ctrl = jnp.asarray(ctrl, dtype=jnp.float64)
    if ctrl.ndim < 2:
        raise ValueError(
            f"{name} must have shape (..., n+1, d) with one row per control point; "
            f"got shape {ctrl.shape}."
        )
    if ctrl.shape[-2] < min_points:
        raise ValueError(
            f"{name} needs at least {min_points} control point(s) (axis -2); "
            f"got shape {ctrl.shape}."
        )
    if ctrl.shape[-1] < 1:
        raise ValueError(f"{name} needs at least one coordinate (axis -1); got {ctrl.shape}.")
    return ctrl


def as_coeffs(coeffs: ArrayLike, name: str = "coeffs") -> Array:
    """Converts scalar Bernstein coefficients ``(..., n+1)`` to float64."""
    if jnp.iscomplexobj(coeffs):
        raise ValueError(f"{name} must be real, got a complex array.")
    coeffs = jnp.asarray(coeffs, dtype=jnp.float64)
    if coeffs.ndim < 1 or coeffs.shape[-1] < 1:
        raise ValueError(
            f"{name} must have shape (..., n+1) with at least one coefficient; "
            f"got shape {coeffs.shape}."
        )
    return coeffs


def check_unit_interval(x, name: str) -> None:
    """Raises if concrete values of ``x`` are not finite numbers in ``[0, 1]``."""
    if not is_concrete(x):
        return
    values = np.asarray(x, dtype=np.float64)
    if values.size == 0:
        return
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be finite; got {values[~np.isfinite(values)][:3]}.")
    if values.min() < 0.0 or values.max() > 1.0:
        raise ValueError(
            f"{name} must lie in [0, 1]; got values in [{values.min()}, {values.max()}]."
        )


def as_params(s: ArrayLike, name: str = "s", *, ndim: int | None = 1) -> Array:
    """Checks and converts curve parameters in ``[0, 1]`` to float64.

    ``ndim=1`` (default) asks for a ``(k,)`` array; ``None`` accepts any shape.
    """
    check_unit_interval(s, name)
    s = jnp.asarray(s, dtype=jnp.float64)
    if ndim is not None and s.ndim != ndim:
        raise ValueError(f"{name} must be a 1-D array of parameters (k,); got shape {s.shape}.")
    return s


def as_count(value, name: str, minimum: int, maximum: int | None = None) -> int:
    """Checks a static integer argument (degree, order, depth, ...)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an int; got {value!r}.")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        upper = "" if maximum is None else f" and <= {maximum}"
        raise ValueError(f"{name} must be >= {minimum}{upper}; got {value}.")
    return value


def as_duration(duration: ArrayLike) -> Array:
    """Checks that a duration (seconds) is finite and positive where it is concrete."""
    if is_concrete(duration):
        values = np.asarray(duration, dtype=np.float64)
        if not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise ValueError(f"duration must be finite and > 0 seconds; got {values}.")
    return jnp.asarray(duration, dtype=jnp.float64)


def check_positive(value, name: str) -> None:
    """Raises if a concrete ``value`` is not a finite scalar ``> 0``."""
    if is_concrete(value):
        v = np.asarray(value, dtype=np.float64)
        if v.shape != () or not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite scalar > 0; got {value!r}.")


def check_pair(a: ArrayLike, b: ArrayLike) -> tuple[Array, Array, tuple[int, ...]]:
    """Two batches of curves ``a (..., n+1, d)``, ``b (..., m+1, d)``, broadcast.

    Returns:
        ``(a, b, batch)``: both broadcast to the common batch shape ``batch``.
    """
    a, b = as_ctrl(a, "a"), as_ctrl(b, "b")
    if a.shape[-1] != b.shape[-1]:
        raise ValueError(
            f"a and b must have the same dimension d (axis -1); got {a.shape[-1]} and "
            f"{b.shape[-1]}."
        )
    try:
        batch = jnp.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    except ValueError as err:
        raise ValueError(
            f"batch shapes of a {a.shape[:-2]} and b {b.shape[:-2]} do not broadcast."
        ) from err
    a = jnp.broadcast_to(a, batch + a.shape[-2:])
    b = jnp.broadcast_to(b, batch + b.shape[-2:])
    return a, b, batch


def check_free(free: ArrayLike, scenario) -> Array:
    """Free control points ``(..., m, n-3, d)`` of ``scenario``, as float64."""
    free = jnp.asarray(free, dtype=jnp.float64)
    expected = (scenario.num_vehicles, scenario.degree - 3, scenario.dim)
    if free.shape[-3:] != expected:
        raise ValueError(
            f"free must have shape (..., m, n-3, d) = (..., {', '.join(map(str, expected))}) "
            f"for this scenario; got {free.shape}."
        )
    return free


def check_batch_index(index, length: int, name: str):
    """``index`` for the leading (batch) axis of ``length``, checked like a numpy index.

    JAX arrays clamp out-of-range indices (``x[8]`` of 8 rows is row 7); a batch is
    indexed as numpy would: an int, an int array or a bool mask, a slice, or a tuple
    whose first entry is one of those.

    Raises:
        IndexError: an index out of ``[-length, length)`` or a mask of another length,
            naming ``name``.
        TypeError: a float, string or other non-index.
    """
    first = index[0] if isinstance(index, tuple) and index else index
    if first is None or first is Ellipsis or isinstance(first, slice):
        return index
    if isinstance(first, str | float | complex):
        raise TypeError(f"{name} indices must be ints, slices or masks; got {first!r}.")
    values = np.asarray(first)
    if values.dtype == bool:
        if values.ndim and values.shape[0] != length:
            raise IndexError(f"{name}: a mask of length {values.shape[0]} for {length} rows.")
        return index
    if values.dtype.kind not in "iu":
        raise TypeError(f"{name} indices must be ints, slices or masks; got dtype {values.dtype}.")
    bad = (values < -length) | (values >= length)
    if np.any(bad):
        raise IndexError(
            f"{name} index {int(values[bad].flat[0])} is out of range for {length} rows."
        )
    return index


def check_output_directory(out) -> pathlib.Path:
    """``out`` as a directory this process can write into, created; checked before any
    work, so that minutes of computing are not lost at the first write.

    Raises:
        ValueError: ``out`` is a file, or it (or the parent that would hold it) cannot
            be written.
    """
    path = pathlib.Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {path} is a file, not a directory.")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out {path} cannot be created: {error.strerror}.") from None
    try:  # a trial file: permissions, a read-only mount, a full disk alike
        with tempfile.NamedTemporaryFile(dir=path, prefix=".jaxbez-write-test-"):
            pass
    except OSError as error:
        raise ValueError(f"--out {path} is not writable: {error.strerror}.") from None
    return path
