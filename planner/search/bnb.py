"""Branch and bound over the orientation grid, and what it certifies.

Cells whose bound cannot beat the best value found are dropped; the others are split in
eight, down to the grid's covering radius and further while the evaluation budget
lasts. The cells left open keep their bounds: the largest of them is the certificate's
upper bound (no orientation has a larger objective).

The search's branch and bound uses the level evaluator's cheap cell bound (one
Lipschitz constant per candidate). Once the answer is refined, :func:`tighten` takes the
cells left open with the pair-wise bound of :class:`planner.search.cellbound.CellBound`
(at most the cheap one, often far below) against the refined best value: it prunes
cells, splits the others while its budget lasts, and its largest bound left bounds the
objective too. It only reads the cells, so every level evaluator certifies the same.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.search.cellbound import CellBound
from planner.search.evaluator import SCREEN_MARGIN
from planner.search.levels import Level, LevelEvaluator
from planner.so3 import Cells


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
        open_cells: The cells left open: indices into the last level.
    """

    levels: tuple[Level, ...]
    evaluated: int
    pruned: int
    open_upper: float
    history: tuple[tuple[float, int, float, float], ...]
    open_cells: NDArray[np.intp]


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
    return BranchAndBound(tuple(levels), evaluated, pruned, open_upper, tuple(history), open_idx)


@dataclass(frozen=True, eq=False)
class Tightened:
    """The outcome of :func:`tighten`.

    Attributes:
        upper: The largest pair-wise bound of the cells left, or the best value when
            none is left (``inf``: the budget did not cover the open cells).
        bounded: Cells given the pair-wise bound (the open cells, then their children).
        pruned: Of them, cells whose bound was below the best value.
        history: ``(seconds since ``start``, cells bounded, best value, ``upper`` so far)``
            after each round.
    """

    upper: float
    bounded: int
    pruned: int
    history: tuple[tuple[float, int, float, float], ...]


def tighten(
    bound: CellBound,
    cells: Cells,
    best: float,
    budget_cells: int,
    start: float | None = None,
) -> Tightened:
    """The pair-wise bounds of ``cells`` (the cells the branch and bound left open)
    against ``best`` (the refined answer's float64 value): cells bounded below it are
    pruned, the others split in eight while ``budget_cells`` lasts (a round is done
    whole or not at all: its largest bound is then the certificate's). In a round that
    cannot be followed by another, cells below the round's running maximum are not
    examined further, so some cells below the best value may not be counted pruned.

    Args:
        bound: The pair-wise bound.
        cells: The open cells (they cover every orientation not pruned before).
        best: The value to beat.
        budget_cells: Cells that may be bounded in all.
        start: ``time.perf_counter()`` the history's seconds count from (now: None).
    """
    t0 = time.perf_counter() if start is None else start
    thr = best - SCREEN_MARGIN
    upper, bounded, pruned = np.inf, 0, 0
    history: list[tuple[float, int, float, float]] = []
    while len(cells) and bounded + len(cells) <= budget_cells:
        radius = float(cells.radius().max())
        # The last round possible (no child would fit): only its largest bound counts.
        last = bounded + 9 * len(cells) > budget_cells
        b = bound.bounds_above(cells.rotations(), radius, thr, running=last)
        bounded += len(cells)
        alive = b > thr
        pruned += int(np.count_nonzero(~alive))
        upper = float(b[alive].max()) if alive.any() else best
        history.append((time.perf_counter() - t0, bounded, best, upper))
        if not alive.any():
            break
        cells = cells.subset(np.flatnonzero(alive)).children()
    return Tightened(upper, bounded, pruned, tuple(history))


def concatenated(levels: tuple[Level, ...], name: str) -> NDArray[np.float64]:
    """One field (``lower``, ``ubl``, ``rotations``) of every level, concatenated."""
    return np.concatenate([getattr(lv, name) for lv in levels])
