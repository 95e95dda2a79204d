"""Host loops over pieces of a batch: padded chunks, on threads, and taking entries of a pytree;
batches padded to a few sizes, so that a kernel compiles once per size class."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._threads import Executor, worker_count


def padded_chunks(total: int, size: int) -> Iterator[tuple[int, np.ndarray]]:
    """``(begin, index)`` for each chunk of ``size`` positions of ``range(total)``.

    The last chunk is padded by repeating position ``total - 1``, so every ``index``
    has shape ``(size,)`` and a jitted function called on each chunk compiles once;
    keep the first ``total - begin`` results of each chunk.
    """
    for begin in range(0, total, size):
        yield begin, np.minimum(np.arange(begin, begin + size), total - 1)


def take(tree, index):
    """Every leaf of the pytree ``tree`` at ``index`` (its leading axis)."""
    return jax.tree.map(lambda x: x[index], tree)


def map_padded(
    fn: Callable,
    total: int,
    size: int,
    *trees,
    executor: Executor | None = None,
    kernel: str = "chunk",
):
    """``fn`` on every padded chunk of ``size`` rows of ``trees``, at once on threads.

    ``fn`` (a jitted function: one compilation for the chunk shape) gets each tree at
    the chunk's rows (`padded_chunks`) and returns a pytree of arrays with
    leading axis ``size``. XLA runs one call on about one core, so independent chunks
    run at once on the ``executor``'s threads (a solve's; a new one if ``None``), the
    wait watched (`jaxbez._threads.wait_all`, ``kernel`` names it); the results
    are the same as in a loop.

    Returns:
        The pytree of numpy arrays with leading axis ``total``: every chunk's real rows,
        in order.
    """

    def run(chunk):
        begin, index = chunk
        out = fn(*(take(tree, index) for tree in trees))
        return jax.tree.map(lambda x: np.asarray(x)[: total - begin], out)

    if total < 1:
        raise ValueError("map_padded needs at least one row.")
    chunks = list(padded_chunks(total, size))
    if executor is None:
        with Executor(min(len(chunks), worker_count())) as own:
            parts = own.map(run, chunks, kernel=kernel)
    else:
        parts = executor.map(run, chunks, kernel=kernel)
    return jax.tree.map(lambda *xs: np.concatenate(xs), *parts)


def padded_size(total: int) -> int:
    """The size a batch of ``total`` rows is padded to: the next power of two, at least
    8, so that every batch size in ``(size/2, size]`` shares one compilation."""
    return max(8, 1 << max(total - 1, 0).bit_length())


def padded_rows(batch, total: int):
    """Every leaf of ``batch`` with its leading axis ``total`` padded to
    `padded_size` by repeating row 0 (traced is fine: the padding is not
    differentiated into, and the result is sliced back to ``total`` rows)."""
    extra = padded_size(total) - total

    def pad(x):
        if not extra:
            return x
        if isinstance(x, jax.core.Tracer):  # differentiated: pad in the trace
            return jnp.concatenate([x, jnp.repeat(x[:1], extra, axis=0)])
        x = np.asarray(x)  # concrete: on the host, no operation compiled per batch size
        return np.concatenate([x, np.repeat(x[:1], extra, axis=0)])

    return jax.tree.map(pad, batch)


def unpadded_rows(x, total: int):
    """The first ``total`` rows (on the host when concrete: no slice compiled per size)."""
    if isinstance(x, jax.core.Tracer):
        return x[:total]
    return jnp.asarray(np.asarray(x)[:total])
