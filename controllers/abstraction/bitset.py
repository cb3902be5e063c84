"""Boolean grids packed as bits along x, and the few operations the solver needs.

A mask of shape ``(n_theta, n_y, n_x)`` is stored as ``(n_theta, n_y, n_words)``
``uint64`` with bit ``b`` of word ``w`` holding x index ``64 w + b``. Bits at
x indices ``>= n_x`` are always zero. With 64 cells per machine word, the
reach-avoid fixed point (:mod:`controllers.abstraction.synthesis_kernels`)
tests 64 cells with one AND.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

WORD = 64
_U64 = np.uint64


def n_words(nx: int) -> int:
    """Words needed for ``nx`` bits."""
    return (nx + WORD - 1) // WORD


def pack(mask: NDArray[np.bool_]) -> NDArray[np.uint64]:
    """Pack a boolean array ``(..., n_x)`` along its last axis into ``(..., n_words)`` uint64."""
    nx = mask.shape[-1]
    nw = n_words(nx)
    pad = nw * WORD - nx
    if pad:
        mask = np.concatenate([mask, np.zeros((*mask.shape[:-1], pad), dtype=bool)], axis=-1)
    packed = np.packbits(mask, axis=-1, bitorder="little")  # (..., nw * 8) uint8
    return np.ascontiguousarray(packed).view(np.uint64).reshape((*mask.shape[:-1], nw))


def unpack(words: NDArray[np.uint64], nx: int) -> NDArray[np.bool_]:
    """Inverse of :func:`pack`: ``(..., n_words)`` uint64 to ``(..., nx)`` bool."""
    as_bytes = np.ascontiguousarray(words).view(np.uint8)
    bits = np.unpackbits(as_bytes, axis=-1, bitorder="little", count=nx)
    return bits.astype(bool)


def valid_bits(nx: int) -> NDArray[np.uint64]:
    """``(n_words,)`` words with the bits of x indices ``< nx`` set."""
    return pack(np.ones(nx, dtype=bool))
