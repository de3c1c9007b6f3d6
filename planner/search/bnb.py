"""Branch and bound over the orientation grid, and what it certifies.

Cells whose bound cannot beat the best value found are dropped; the others are split in
eight, down to the grid's covering radius and further while the evaluation budget
lasts. The cells left open keep their bounds: the largest of them is the certificate's
upper bound (no orientation has a larger objective).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.search.evaluator import SCREEN_MARGIN
from planner.search.levels import Level, LevelEvaluator


@dataclass(frozen=True, eq=False)
class BranchAndBound:
    """The outcome of :func:`branch_and_bound`.

    Attributes:
        levels: The grid, then each level of split cells.
        evaluated: Cells evaluated in all.
        pruned: Cells dropped because their bound was below the best value.
        open_upper: The largest bound of the cells left open (``-inf``: none).
        history: ``(seconds since ``start``, cells evaluated, best value, largest bound
            of the newest level)`` after the grid and after each level.
    """

    levels: tuple[Level, ...]
    evaluated: int
    pruned: int
    open_upper: float
    history: tuple[tuple[float, int, float, float], ...]


def branch_and_bound(
    impl: LevelEvaluator, grid: Level, extra: int, start: float | None = None
) -> BranchAndBound:
    """Split the cells of the evaluated ``grid`` whose bound beats the best value.

    Args:
        impl: How levels are evaluated.
        grid: The initial grid, evaluated.
        extra: Cells that may be evaluated beyond the grid.
        start: ``time.perf_counter()`` the history's seconds count from (now: None).
    """
    t0 = time.perf_counter() if start is None else start
    cells = grid.cells
    best = float(grid.lower.max())
    levels = [grid]
    open_lv, open_idx = grid, np.arange(len(cells))
    evaluated, pruned = len(cells), 0
    history = [(time.perf_counter() - t0, evaluated, best, float(grid.cert))]
    while True:
        budget.check("search")
        # The cells whose bound beats the best are split in eight, while the budget
        # lasts; when more of them may beat it than the budget can split, they stand
        # as they are (their bounds make the certificate) and are not examined.
        limit = (extra + len(cells) - evaluated) // 8
        alive = impl.alive(open_lv, open_idx, best - SCREEN_MARGIN, limit)
        if alive is None or int(np.count_nonzero(alive)) > limit:
            break
        pruned += int(np.count_nonzero(~alive))
        open_idx = open_idx[alive]
        if not open_idx.size:
            break
        lv = impl.level(open_lv.cells.subset(open_idx).children())
        evaluated += len(lv.cells)
        levels.append(lv)
        best = max(best, float(lv.lower.max()))
        open_lv, open_idx = lv, np.arange(len(lv.cells))
        history.append((time.perf_counter() - t0, evaluated, best, float(lv.cert)))
    # Open cells were never split: their bounds stand.
    open_upper = impl.max_upper(open_lv, open_idx) if open_idx.size else -np.inf
    return BranchAndBound(tuple(levels), evaluated, pruned, open_upper, tuple(history))


def concatenated(levels: tuple[Level, ...], name: str) -> NDArray[np.float64]:
    """One field (``lower``, ``ubl``, ``rotations``) of every level, concatenated."""
    return np.concatenate([getattr(lv, name) for lv in levels])
