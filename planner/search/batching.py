"""Batches of neighbouring grid cells, ordered along a Hilbert curve in each chart.

The friction screen keeps per-candidate state (an assignment of facets) that stays
tight over nearby orientations, so cells are visited in blocks of neighbours.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.so3 import Cells

#: Cells per edge of the blocks of grid cells batched together (2: 8 cells).
BLOCK_EDGE = 2


def _hilbert_index(x: NDArray[np.int64], bits: int) -> NDArray[np.int64]:
    """Index along a 3-D Hilbert curve of integer points ``x`` ``(n, 3)`` in
    ``[0, 2**bits)``: consecutive indices are adjacent cells (Skilling's algorithm)."""
    c = [x[:, a].copy() for a in range(3)]
    q = 1 << (bits - 1)
    while q > 1:  # inverse undo excess work
        p = q - 1
        for a in range(3):
            hit = (c[a] & q) > 0
            c[0] = np.where(hit, c[0] ^ p, c[0])
            t = (c[0] ^ c[a]) & p
            c[0] = np.where(hit, c[0], c[0] ^ t)
            c[a] = np.where(hit, c[a], c[a] ^ t)
        q >>= 1
    for a in range(1, 3):  # Gray encode
        c[a] ^= c[a - 1]
    t = np.zeros_like(c[0])
    q = 1 << (bits - 1)
    while q > 1:
        t = np.where((c[2] & q) > 0, t ^ (q - 1), t)
        q >>= 1
    h = np.zeros_like(c[0])
    for b in range(bits - 1, -1, -1):
        for a in range(3):
            h = (h << 1) | (((c[a] ^ t) >> b) & 1)
    return h


def batches(
    cells: Cells, index: NDArray[np.intp] | None = None, edge: int = BLOCK_EDGE
) -> list[NDArray[np.intp]]:
    """Cells (all, or ``index``) in batches of neighbours, the batches along a Hilbert curve
    in each chart: blocks of ``edge**3`` cells."""
    idx = np.arange(len(cells)) if index is None else np.asarray(index, dtype=np.intp)
    if not idx.size:
        return []
    cell = np.clip(np.floor((cells.centre[idx] + 1.0) / (2.0 * cells.half)), 0, None)
    block = (cell // edge).astype(np.int64)
    bits = max(1, int(block.max()).bit_length())
    key = cells.chart[idx].astype(np.int64) << (3 * bits) | _hilbert_index(block, bits)
    order = np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0], key))
    key = key[order]
    cut = np.flatnonzero(key[1:] != key[:-1]) + 1
    return np.split(idx[order], cut)
