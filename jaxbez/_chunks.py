"""Host loops over pieces of a batch: padded chunks, and taking entries of a pytree."""

from __future__ import annotations

from collections.abc import Iterator

import jax
import numpy as np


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
