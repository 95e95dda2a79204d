"""Tests of jaxbez._cache: stored programs beside the persistent compilation cache."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbez import scenarios
from jaxbez._cache import StoredProgram, kernel_compiler_options, kernel_jit


@pytest.fixture
def cache_dir(tmp_path):
    """The compilation cache directory set to a fresh one for the test, then restored."""
    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    yield tmp_path
    jax.config.update("jax_compilation_cache_dir", before)


def _counted():
    """A jitted function that counts how often Python traces it."""
    traces = []

    def f(x, scenario):
        traces.append(1)
        return {"sum": jnp.sum(x) * scenario.duration, "twice": 2.0 * x}

    return jax.jit(f), traces


def _files(directory):
    return sorted(p.name for p in (directory / "jaxbez-programs").glob("*.bin"))


def test_a_stored_program_is_loaded_without_tracing_again(cache_dir):
    x = np.arange(6.0).reshape(2, 3)
    scen = scenarios.generate(0, 1, "paper")[0]
    jitted, traces = _counted()
    first = StoredProgram("demo", jitted, key="k")(x, scen)
    expected = jitted(x, scen)
    assert _files(cache_dir) and _files(cache_dir)[0].startswith("demo-")
    jax.tree.map(np.testing.assert_array_equal, first, expected)
    count = len(traces)
    # A new instance (as in a new process) reads the file: the function is not traced.
    again = StoredProgram("demo", jitted, key="k")
    out = again(x, scen)
    assert len(traces) == count
    jax.tree.map(np.testing.assert_array_equal, out, expected)
    shapes = again.shapes(x, scen)
    assert shapes["twice"].shape == (2, 3) and shapes["sum"].dtype == jnp.float64
    assert len(traces) == count
    # Another key or another shape is another program.
    StoredProgram("demo", jitted, key="other")(x, scen)
    StoredProgram("demo", jitted, key="k")(np.ones((4, 3)), scen)
    assert len(_files(cache_dir)) == 3


def test_without_a_cache_or_a_serialisable_type_it_is_the_jitted_function(cache_dir):
    class Box:  # a pytree type without a registered serialisation
        def __init__(self, value):
            self.value = value

    jax.tree_util.register_pytree_node(Box, lambda b: ((b.value,), None), lambda _, c: Box(*c))
    program = StoredProgram("box", jax.jit(lambda b: b.value + 1.0))
    np.testing.assert_array_equal(program(Box(np.ones(3))), np.full(3, 2.0))
    assert not list(cache_dir.glob("jaxbez-programs/box-*"))
    jax.config.update("jax_compilation_cache_dir", None)
    jitted, _ = _counted()
    plain = StoredProgram("plain", jitted)
    scen = scenarios.generate(0, 1, "paper")[0]
    out = plain(np.ones(2), scen)
    assert float(out["sum"]) == pytest.approx(2.0 * float(scen.duration))
    np.testing.assert_allclose(plain.shapes(np.ones(2), scen)["twice"].shape, (2,))
    assert not list(cache_dir.glob("jaxbez-programs/plain-*"))


def test_a_damaged_entry_is_traced_again_with_a_warning(cache_dir):
    jitted, traces = _counted()
    scen = scenarios.generate(0, 1, "paper")[0]
    StoredProgram("demo", jitted)(np.ones(3), scen)
    (entry,) = (cache_dir / "jaxbez-programs").glob("demo-*.bin")
    entry.write_bytes(b"not a program")
    with pytest.warns(UserWarning, match="unreadable stored program"):
        out = StoredProgram("demo", jitted)(np.ones(3), scen)
    assert entry.read_bytes() != b"not a program"  # exported again and rewritten
    assert traces  # the function was traced (here by the jit's own cache, once)
    np.testing.assert_array_equal(out["twice"], np.full(3, 2.0))
    fresh = StoredProgram("demo", jitted)
    np.testing.assert_array_equal(fresh(np.ones(3), scen)["twice"], np.full(3, 2.0))


@pytest.mark.parametrize("with_cache", [False, True])
def test_a_prepared_program_is_compiled_once_and_the_call_waits_for_it(tmp_path, with_cache):
    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path) if with_cache else None)
    try:
        traces = []

        def f(x):
            traces.append(1)
            return jnp.cumsum(jnp.sin(x)) * 3.0

        program = StoredProgram(f"prepared-{with_cache}", f)
        placeholder = np.zeros((5, 2))
        program.prepare(placeholder)
        program.prepare(placeholder)  # already prepared: nothing more
        x = np.arange(10.0).reshape(5, 2)
        out = program(x)  # waits for the background compilation, then runs it
        np.testing.assert_allclose(out, np.cumsum(np.sin(x)) * 3.0, rtol=1e-14)
        count = len(traces)
        assert count == 1  # traced (or exported) once: in the background
        program.prepare(placeholder)
        program(x + 1.0)
        assert len(traces) == count
        assert bool(list(tmp_path.glob("jaxbez-programs/prepared-*"))) == with_cache
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_a_failed_preparation_raises_at_the_call():
    program = StoredProgram("broken", lambda x: x @ np.ones((3, 3)))
    program.prepare(np.ones((2, 2)))  # the wrong inner dimension: fails in the background
    with pytest.raises(TypeError, match="dot_general"):
        program(np.ones((2, 2)))


def test_kernels_compile_with_the_cpu_options_and_agree_with_plain_jit():
    assert kernel_compiler_options() == (
        {"xla_cpu_use_fusion_emitters": False} if jax.default_backend() == "cpu" else {}
    )

    def f(x):
        return jnp.exp(jnp.sin(x) * x[::-1]) @ x

    x = np.linspace(-2.0, 3.0, 64).reshape(8, 8)
    np.testing.assert_allclose(kernel_jit(f)(x), jax.jit(f)(x), rtol=1e-14)


def test_old_entries_of_a_kernel_are_pruned_and_used_ones_kept(cache_dir):
    from jaxbez import _cache

    store = cache_dir / "jaxbez-programs"
    store.mkdir()
    old = [store / f"demo-{k:032x}.bin" for k in range(_cache.KEEP_PER_NAME + 4)]
    other = store / f"demos-{0:032x}.bin"  # another kernel's entry
    for k, path in enumerate([*old, other]):
        path.write_bytes(b"old")
        os.utime(path, (1e9 + k, 1e9 + k))  # 2001, the older the smaller k
    jitted, _ = _counted()
    scen = scenarios.generate(0, 1, "paper")[0]
    StoredProgram("demo", jitted)(np.ones(3), scen)  # writes a new entry, then prunes
    kept = {p.name for p in store.glob("demo-*.bin")}
    assert len(kept) == _cache.KEEP_PER_NAME
    assert {p.name for p in old[-(_cache.KEEP_PER_NAME - 1) :]} <= kept  # the newest old ones
    assert not {p.name for p in old[:5]} & kept
    assert other.exists()


def _default_cache_in_a_new_process(tmp_path, **env) -> str:
    """What ``enable_by_default`` gives in a fresh process without a configured cache."""
    environment = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    environment.pop("JAXBEZ_COMPILATION_CACHE", None)
    environment.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), **env)
    code = (
        "import jax; from jaxbez import _cache; print(_cache.enable_by_default()); "
        "print(jax.config.jax_compilation_cache_max_size)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=environment, capture_output=True, text=True, check=True
    )
    return done.stdout.split()


def test_the_command_lines_cache_is_on_by_default_bounded_and_can_be_turned_off(tmp_path):
    directory, limit = _default_cache_in_a_new_process(tmp_path)
    assert directory == str(tmp_path / "xdg" / "jaxbez" / f"jax-{jax.__version__}")
    assert int(limit) == 4 * 2**30  # bounded: LRU eviction, writes under a file lock
    assert _default_cache_in_a_new_process(tmp_path, JAXBEZ_COMPILATION_CACHE="0")[0] == "None"
    named = str(tmp_path / "mine")
    assert _default_cache_in_a_new_process(tmp_path, JAXBEZ_COMPILATION_CACHE=named)[0] == named
    # A cache the process has (here the test run's) is kept; --no-cache turns it off.
    from jaxbez import _cache, cli

    assert _cache.enable_by_default() == _cache.compilation_cache_directory() is not None
    assert _cache.enable_by_default(off=True) is None
    assert cli.build_parser().parse_args(["sweep", "--out", "x", "--no-cache"]).no_cache
