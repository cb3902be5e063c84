"""Boolean grids packed as bits along x, and the few operations the solver needs.

A mask of shape ``(n_theta, n_y, n_x)`` is stored as ``(n_theta, n_y, n_words)``
``uint64`` with bit ``b`` of word ``w`` holding x index ``64 w + b``. Bits at
x indices ``>= n_x`` are always zero; the operations keep it so. With 64
cells per machine word, one level of the reach-avoid fixed point is a handful
of whole-array operations.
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


def shift_amounts(offset: NDArray[np.int64]) -> tuple[NDArray[np.uint64], NDArray[np.uint64]]:
    """Split x offsets into the right and left shift amounts that :func:`shift_x` uses."""
    off = np.asarray(offset, dtype=np.int64)
    return np.maximum(off, 0).astype(_U64), np.maximum(-off, 0).astype(_U64)


def shift_x(
    words: NDArray[np.uint64],
    offset: NDArray[np.int64] | None = None,
    *,
    amounts: tuple[NDArray[np.uint64], NDArray[np.uint64]] | None = None,
) -> NDArray[np.uint64]:
    """``S[..., i] = W[..., i + offset]`` along x, zero where ``i + offset`` leaves the row.

    Bits may be shifted into the padding beyond ``n_x`` (for negative
    offsets); callers mask with :func:`valid_bits` where that matters.

    Args:
        words: ``(..., n_words)`` packed rows.
        offset: integer offsets broadcastable to ``words.shape[:-1]`` (one per row
            or per batch entry), each with ``|offset| < 64``.
        amounts: precomputed ``shift_amounts(offset)`` (saves work in loops).

    Returns:
        The shifted rows, same shape as ``words``.
    """
    sp, sn = amounts if amounts is not None else shift_amounts(np.asarray(offset))
    sp, sn = sp[..., None], sn[..., None]
    out = words >> sp
    out <<= sn
    if words.shape[-1] > 1:
        nxt = np.zeros_like(words)
        nxt[..., :-1] = words[..., 1:]
        prv = np.zeros_like(words)
        prv[..., 1:] = words[..., :-1]
        # numpy's shifts by >= 64 give 0, which is exactly the zero fill at word ends.
        out |= nxt << (_U64(WORD) - sp)
        out |= prv >> (_U64(WORD) - sn)
    return out


def count(words: NDArray[np.uint64]) -> int:
    """Number of set bits."""
    return int(np.bitwise_count(words).sum(dtype=np.int64))
