"""The opt-in persistent compilation cache (`jaxbez.enable_compilation_cache`)."""

from __future__ import annotations

import functools
import hashlib
import os
import pathlib
import threading
import warnings
from concurrent.futures import Future, ThreadPoolExecutor, wait

import jax
import jax.export
import numpy as np

__all__ = [
    "ENVIRONMENT_VARIABLE",
    "StoredProgram",
    "compilation_cache_directory",
    "enable_by_default",
    "enable_compilation_cache",
    "kernel_jit",
]

ENVIRONMENT_VARIABLE = "JAXBEZ_COMPILATION_CACHE"


def _default_directory() -> pathlib.Path:
    base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    return pathlib.Path(base) / "jaxbez" / f"jax-{jax.__version__}"


def enable_compilation_cache(
    directory=None, *, min_compile_seconds: float = 0.5, max_bytes: int = 4 * 2**30
) -> pathlib.Path:
    """Keeps JAX's compiled programs on disk, so that a new process skips compiling.

    The solver's kernels take tens of seconds to compile on a laptop CPU; with the
    cache, a later process (a script run again, a test worker, a sweep worker)
    loads them in seconds. Programs are keyed by JAX's own fingerprint (code, shapes,
    flags, JAX version), so a stale entry is never used. The solver's kernels also
    keep their traced programs there (`StoredProgram`), so that a later
    process does not trace them either. Setting the environment
    variable ``JAXBEZ_COMPILATION_CACHE`` to a directory (or to ``1`` for the default
    one) before ``import jaxbez`` does the same.

    Args:
        directory: where to keep it; default ``$XDG_CACHE_HOME/jaxbez/jax-<version>``
            (``~/.cache/...``).
        min_compile_seconds: only programs that took at least this long to compile
            are written (small ones are faster to compile than to load).
        max_bytes: the cache's size limit; the least recently used entries go first.
            Writes then take a file lock, so processes that share the directory (a
            sweep's workers, pytest-xdist's) never read a half-written entry.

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
    jax.config.update("jax_compilation_cache_max_size", int(max_bytes))
    return path


def compilation_cache_directory() -> pathlib.Path | None:
    """The directory of this process's persistent compilation cache (``None``: off).

    Set by `enable_compilation_cache`, ``JAXBEZ_COMPILATION_CACHE`` or JAX's own
    ``JAX_COMPILATION_CACHE_DIR``.
    """
    directory = jax.config.jax_compilation_cache_dir
    return pathlib.Path(directory) if directory else None


def enable_by_default(off: bool = False) -> pathlib.Path | None:
    """The cache of the command line and of a sweep's workers: on by default.

    Off with ``off`` (``--no-cache``) or ``JAXBEZ_COMPILATION_CACHE=0``; the directory
    of ``JAXBEZ_COMPILATION_CACHE`` if it names one, else the default; a cache this
    process already has (``JAX_COMPILATION_CACHE_DIR``, an earlier call) is kept.

    Returns:
        The cache directory, or ``None`` when off.
    """
    value = os.environ.get(ENVIRONMENT_VARIABLE, "").strip()
    if off or value.lower() in ("0", "false", "no"):
        return None
    current = compilation_cache_directory()
    if current is not None:
        return current
    return enable_compilation_cache(None if value.lower() in ("", "1", "true", "yes") else value)


def enable_from_environment() -> None:
    """`enable_compilation_cache` when ``JAXBEZ_COMPILATION_CACHE`` is set."""
    value = os.environ.get(ENVIRONMENT_VARIABLE, "").strip()
    if value and value.lower() not in ("0", "false", "no"):
        enable_compilation_cache(None if value.lower() in ("1", "true", "yes") else value)


# ------------------------------------------------------------- compiler options

# XLA:CPU's MLIR fusion emitters (its default in this JAX) take longer to compile
# the solver's kernels than its classic elemental emitters, and their code is no faster
# on the paper preset (docs/benchmarks.md, "Compile time"): the kernels are compiled with
# the classic ones.
_CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


@functools.lru_cache(maxsize=1)
def kernel_compiler_options() -> dict:
    """XLA options of the solver's kernels: `_CPU_OPTIONS` on CPU, else none.

    An XLA that no longer knows an option gets none (checked once, on a one-line
    program), so that a newer jaxlib costs speed, never a failure.
    """
    if jax.default_backend() != "cpu":
        return {}
    try:
        jax.jit(lambda x: x + 1, compiler_options=_CPU_OPTIONS)(np.zeros(1))
    except Exception:  # an XLA without the option: its defaults
        return {}
    return dict(_CPU_OPTIONS)


def kernel_jit(fn):
    """``jax.jit(fn)`` with the kernels' compiler options (`kernel_compiler_options`)."""
    return jax.jit(fn, compiler_options=kernel_compiler_options())


# ------------------------------------------------------------- stored programs

_PROGRAMS = "jaxbez-programs"  # subdirectory of the compilation cache


def _dtype(x):
    return x.dtype if hasattr(x, "dtype") else np.result_type(x)


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    """A hash of every source file of the package: a changed line is another program."""
    root = pathlib.Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


# Stored programs kept per kernel name: the most recently used. Every edit of the
# package's source (or a new config or shape) makes new entries of 50-300 kB each.
KEEP_PER_NAME = 16


def _touch(path: pathlib.Path) -> None:
    try:
        os.utime(path)
    except OSError:
        pass  # a read-only cache


def _prune(directory: pathlib.Path, name: str) -> None:
    """Deletes the entries of kernel ``name`` beyond the `KEEP_PER_NAME` most
    recently used (modification time, renewed at each load)."""
    entries = []
    for path in directory.glob(f"{name}-{'?' * 32}.bin"):
        try:
            entries.append((path.stat().st_mtime, path))
        except FileNotFoundError:
            pass  # pruned by another process meanwhile
    for _, path in sorted(entries, reverse=True)[KEEP_PER_NAME:]:
        path.unlink(missing_ok=True)


def _signature(args) -> tuple:
    """What one compiled program serves: the argument tree, shapes and dtypes."""
    leaves, tree = jax.tree.flatten(args)
    return str(tree), tuple((np.shape(x), str(_dtype(x))) for x in leaves)


# One background thread compiles prepared programs (the caller's thread is the other
# stream of work on a two-core machine; more would only share the same cores).
_BACKGROUND = ThreadPoolExecutor(max_workers=1, thread_name_prefix="jaxbez-compile")
_DONE = Future()
_DONE.set_result(None)


class StoredProgram:
    """A function, jitted, whose traced program is kept beside the compilation cache.

    With the persistent cache on (`enable_compilation_cache`, or JAX's
    ``jax_compilation_cache_dir``), a new process would still trace and lower every
    kernel before the cache can give it the compiled code: seconds per kernel (the
    lane group's segment: most of its first call on a warm cache). A
    ``StoredProgram`` exports its function once per argument signature
    (`jax.export.export`, the lowered StableHLO), writes it to
    ``<cache>/jaxbez-programs/``, and a later process loads it and calls it through
    `jax.export.Exported.call`, which needs no tracing of the original Python;
    the compiled code then comes from the cache as before. Without the cache, or
    where the arguments cannot be serialised (a pytree type without a registered
    serialisation), it is the jitted function itself. Either way it is compiled with
    `kernel_compiler_options`.

    The file name hashes the program's ``name``, its ``key`` (e.g. the config), the
    argument signature (tree, shapes, dtypes), a hash of the package's source files,
    the JAX and jaxlib versions and the default backend (an exported program runs on
    the platform it was lowered for), so that an entry is never reused for other code.
    """

    def __init__(self, name: str, fn, key: str = ""):
        self._name, self._jitted, self._key = name, kernel_jit(fn), key
        self._calls: dict = {}
        self._lock = threading.Lock()
        self._prepared: dict = {}  # signature -> Future of a background compilation

    def prepare(self, *args) -> None:
        """Compiles the program for ``args``' signature on a background thread.

        Only the shapes and dtypes of ``args`` matter (placeholders will do). A later
        call with that signature waits for it instead of compiling again, so that a
        caller can have the kernels it needs later compiled while it traces, compiles
        or runs others: a cold first solve overlaps its kernels' compilations on two
        cores (XLA compiles one program on most of the two, tracing is one Python thread).
        Once prepared (or called), preparing again does nothing.
        """
        signature = _signature(args)
        with self._lock:
            if signature not in self._prepared:
                self._prepared[signature] = _BACKGROUND.submit(self._compile, args)

    def _compile(self, args):
        program = self._program(args)
        (self._jitted if program is None else program[1]).lower(*args).compile()

    def __call__(self, *args):
        signature = _signature(args)
        pending = self._prepared.get(signature)
        if pending is None:
            with self._lock:
                self._prepared.setdefault(signature, _DONE)
        elif not pending.done():
            wait([pending])  # its errors, if any, come again from the call below
        program = self._program(args, signature)
        if program is None:
            return self._jitted(*args)
        return program[1](*args)

    def shapes(self, *args):
        """The output's shapes and dtypes (``jax.ShapeDtypeStruct`` leaves) for ``args``.

        From the stored program where there is one (no tracing), else
        `jax.eval_shape`.
        """
        program = self._program(args)
        if program is None or program[0] is None:
            return jax.eval_shape(self._jitted, *args)
        exported = program[0]
        structs = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals]
        return jax.tree.unflatten(exported.out_tree, structs)

    def _program(self, args, signature=None):
        """``(exported or None, callable)`` for ``args``' signature; ``None`` without a cache."""
        directory = jax.config.jax_compilation_cache_dir
        if not directory:
            return None
        signature = _signature(args) if signature is None else signature
        program = self._calls.get(signature)
        if program is None:
            with self._lock:
                program = self._calls.get(signature)
                if program is None:
                    program = self._calls[signature] = self._load(args, signature, directory)
        return program

    def _load(self, args, signature, directory):
        import jaxlib

        text = repr(
            (
                self._name,
                self._key,
                signature,
                _source_digest(),
                jax.__version__,
                jaxlib.__version__,
                jax.default_backend(),
            )
        )
        digest = hashlib.sha256(text.encode()).hexdigest()[:32]
        path = pathlib.Path(directory) / _PROGRAMS / f"{self._name}-{digest}.bin"
        if path.exists():
            try:
                program = jax.export.deserialize(bytearray(path.read_bytes()))
                _touch(path)  # in use: the newest are kept (_prune)
                return program, kernel_jit(program.call)
            except FileNotFoundError:
                pass  # pruned by another process meanwhile: export it again
            except Exception as error:  # a damaged entry must not stop a solve
                message = f"jaxbez: ignoring the unreadable stored program {path}"
                warnings.warn(
                    f"{message} ({type(error).__name__}); tracing it again.", stacklevel=3
                )
        try:
            program = jax.export.export(self._jitted)(*args)
            blob = program.serialize()
        except (ValueError, TypeError, ImportError):
            return None, self._jitted  # not serialisable (e.g. a pytree type): trace as usual
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
            partial.write_bytes(blob)
            os.replace(partial, path)  # atomic: concurrent writers write the same bytes
            _prune(path.parent, self._name)
        except OSError:
            pass  # a read-only cache: use the program without keeping it
        return program, kernel_jit(program.call)
