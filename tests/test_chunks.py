"""Tests of jaxbez._chunks against hand-written chunkings."""

import jax
import numpy as np

from jaxbez._chunks import padded_chunks, padded_rows, padded_size, unpadded_rows


def test_padded_chunks_repeat_the_last_position():
    chunks = [(begin, index.tolist()) for begin, index in padded_chunks(5, 2)]
    assert chunks == [(0, [0, 1]), (2, [2, 3]), (4, [4, 4])]
    assert [index.tolist() for _, index in padded_chunks(4, 4)] == [[0, 1, 2, 3]]
    assert list(padded_chunks(0, 3)) == []
    # Every position is covered once by the kept part of its chunk.
    kept = np.concatenate([index[: 7 - begin] for begin, index in padded_chunks(7, 3)])
    np.testing.assert_array_equal(kept, np.arange(7))


def test_map_padded_equals_a_loop_over_chunks_on_threads():
    import jax
    import jax.numpy as jnp

    from jaxbez._chunks import map_padded

    calls = []

    @jax.jit
    def fn(x, tree):
        return {"sum": x + tree["y"], "rows": jnp.stack([x, 2 * x], -1)}

    def counted(x, tree):
        calls.append(x.shape)
        return fn(x, tree)

    x, y = np.arange(10.0), np.arange(10.0) ** 2
    out = map_padded(counted, 10, 4, x, {"y": y})
    assert calls == [(4,)] * 3  # three chunks of one shape: one compilation
    np.testing.assert_array_equal(out["sum"], x + y)
    np.testing.assert_array_equal(out["rows"], np.stack([x, 2 * x], -1))


def test_padded_rows_repeat_row_zero_to_a_power_of_two_and_come_back():
    assert [padded_size(n) for n in (0, 1, 8, 9, 16, 17, 100)] == [8, 8, 8, 16, 16, 32, 128]
    batch = {"a": np.arange(5.0), "b": np.arange(10.0).reshape(5, 2)}
    padded = padded_rows(batch, 5)
    assert padded["a"].shape == (8,) and padded["b"].shape == (8, 2)
    np.testing.assert_array_equal(padded["a"], [0, 1, 2, 3, 4, 0, 0, 0])
    np.testing.assert_array_equal(padded["b"][5:], np.repeat(batch["b"][:1], 3, 0))
    np.testing.assert_array_equal(unpadded_rows(padded["b"], 5), batch["b"])
    # Traced (as under differentiation): the same rows, padded in the trace.
    traced = jax.jit(lambda x: unpadded_rows(padded_rows(x, 5) * 2.0, 5))(batch["a"])
    np.testing.assert_array_equal(traced, 2.0 * batch["a"])
    assert padded_rows(np.arange(8.0), 8).shape == (8,)  # already a size: no copy needed
