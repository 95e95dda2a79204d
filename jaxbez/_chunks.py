"""Padded chunks: host loops that call one compiled function on fixed-size pieces."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np


def padded_chunks(total: int, size: int) -> Iterator[tuple[int, np.ndarray]]:
    """``(begin, index)`` for each chunk of ``size`` positions of ``range(total)``.

    The last chunk is padded by repeating position ``total - 1``, so every ``index``
    has shape ``(size,)`` and a jitted function called on each chunk compiles once;
    keep the first ``total - begin`` results of each chunk.
    """
    for begin in range(0, total, size):
        yield begin, np.minimum(np.arange(begin, begin + size), total - 1)
