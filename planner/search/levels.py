"""Levels of the grid search and the protocol every way of evaluating them follows.

A :class:`Level` is one set of grid cells with what is known of their values. The
branch and bound, the pool selection and the refinement only talk to a
:class:`LevelEvaluator`: :class:`DenseLevels` here (every value exact) or
:class:`planner.search.screened.ScreenedLevels` (exact where the search reads them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner.parallel import available_workers, fork_map, shares
from planner.search.evaluator import OrientationEvaluator
from planner.so3 import Cells

#: Dense levels with fewer cells are evaluated in this process (a fork costs ~10 ms).
PARALLEL_CELLS = 512


@dataclass(eq=False)
class Level:
    """One level of the grid search: its cells and what is known of their values.

    ``lower`` is exact wherever it is finite (the dense path: everywhere), ``ubl`` and
    ``upper`` bound the max-min contact quality and the cell bound from above (the dense
    path: both exact).

    Attributes:
        cells: The cells.
        rotations: ``(n, 3, 3)`` their centres' rotations.
        radius: The largest covering radius of the cells [rad].
        lower: ``(n,)`` max-min contact quality at the centres (exact where finite).
        ubl: ``(n,)`` an upper bound of it.
        upper: ``(n,)`` the cell bound, or an upper bound of it.
        cert: The largest exact cell bound of the level.
        quaternions: ``(n, 4)`` the centres' quaternions, once computed.
    """

    cells: Cells
    rotations: NDArray[np.float64]
    radius: float
    lower: NDArray[np.float64]
    ubl: NDArray[np.float64]
    upper: NDArray[np.float64]
    cert: float = np.nan
    quaternions: NDArray[np.float64] | None = None


class LevelEvaluator(Protocol):
    """How the search evaluates levels of cells and single orientations.

    Attributes:
        ev: The dense evaluator (layout, data, the area objective).
        floor: Every cell of every level is exact above it, or shown to be below it
            (``-inf``: every value is exact).
    """

    ev: OrientationEvaluator
    floor: float

    def level(self, cells: Cells) -> Level:
        """Evaluate a level of cells (its ``cert`` the largest cell bound, exact)."""
        ...

    def alive(
        self, lv: Level, idx: NDArray[np.intp], thr: float, limit: int
    ) -> NDArray[np.bool_] | None:
        """Which cells ``idx`` have bounds above ``thr`` (``None``: more than ``limit``)."""
        ...

    def max_upper(self, lv: Level, idx: NDArray[np.intp]) -> float:
        """The largest cell bound of the cells ``idx`` (those :meth:`alive` kept)."""
        ...

    def resolve(self, levels: list[Level], floor: float) -> None:
        """Make every cell exact above ``floor`` (lower than :attr:`floor`)."""
        ...

    def value(self, rotation: NDArray[np.float64]) -> float:
        """The max-min contact quality at one orientation (float32, as the grid)."""
        ...

    def lowers(self, rotations: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`value` of each of the rotations ``(n, 3, 3)``."""
        ...


class DenseLevels:
    """The dense evaluation of every cell (frictionless candidates: the product is thin)."""

    def __init__(self, ev: OrientationEvaluator) -> None:
        self.ev = ev
        self.floor = -np.inf

    def level(self, cells: Cells) -> Level:
        r = cells.rotations()
        radius = float(cells.radius().max())
        split = shares(len(r), available_workers() if len(r) >= PARALLEL_CELLS else 1)
        parts = fork_map(
            lambda lh: self.ev.evaluate(r[lh[0] : lh[1]], radius=radius, area=False), split
        )
        lower = np.concatenate([p.lower for p in parts])
        upper = np.concatenate([p.upper for p in parts])
        return Level(cells, r, radius, lower, lower, upper, float(upper.max()))

    def alive(
        self, lv: Level, idx: NDArray[np.intp], thr: float, limit: int
    ) -> NDArray[np.bool_] | None:
        alive = lv.upper[idx] > thr
        return None if int(np.count_nonzero(alive)) > limit else alive

    def max_upper(self, lv: Level, idx: NDArray[np.intp]) -> float:
        return float(lv.upper[idx].max())

    def resolve(self, levels: list[Level], floor: float) -> None:
        raise AssertionError("dense levels are exact")

    def value(self, rotation: NDArray[np.float64]) -> float:
        values = self.ev.contact_values(rotation[None])[0]  # float32; redone in float64
        return float(values.max(axis=1).min())

    def lowers(self, rotations: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.ev.evaluate(rotations, area=False).lower
