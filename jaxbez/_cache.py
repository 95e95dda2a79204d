"""The opt-in persistent compilation cache (:func:`jaxbez.enable_compilation_cache`)."""

from __future__ import annotations

import os
import pathlib

import jax

__all__ = ["ENVIRONMENT_VARIABLE", "enable_compilation_cache"]

ENVIRONMENT_VARIABLE = "JAXBEZ_COMPILATION_CACHE"


def _default_directory() -> pathlib.Path:
    base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    return pathlib.Path(base) / "jaxbez" / f"jax-{jax.__version__}"


def enable_compilation_cache(directory=None, *, min_compile_seconds: float = 0.5) -> pathlib.Path:
    """Keeps JAX's compiled programs on disk, so that a new process skips compiling.

    The solver's kernels take tens of seconds to compile on a laptop CPU; with the
    cache, a later process (a script run again, a test worker, a sweep worker)
    loads them in seconds. Programs are keyed by JAX's own fingerprint (code, shapes,
    flags, JAX version), so a stale entry is never used. Setting the environment
    variable ``JAXBEZ_COMPILATION_CACHE`` to a directory (or to ``1`` for the default
    one) before ``import jaxbez`` does the same.

    Args:
        directory: where to keep it; default ``$XDG_CACHE_HOME/jaxbez/jax-<version>``
            (``~/.cache/...``).
        min_compile_seconds: only programs that took at least this long to compile
            are written (small ones are faster to compile than to load).

    Returns:
        The cache directory.

    Examples:
        >>> import jaxbez
        >>> jaxbez.enable_compilation_cache()  # doctest: +SKIP
        PosixPath('/home/me/.cache/jaxbez/jax-0.10.2')
    """
    path = _default_directory() if directory is None else pathlib.Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_seconds))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def enable_from_environment() -> None:
    """:func:`enable_compilation_cache` when ``JAXBEZ_COMPILATION_CACHE`` is set."""
    value = os.environ.get(ENVIRONMENT_VARIABLE, "").strip()
    if value and value.lower() not in ("0", "false", "no"):
        enable_compilation_cache(None if value.lower() in ("1", "true", "yes") else value)
