"""Contact targets inside the independent contact regions, and rigid fits of the hand.

At an orientation R of the target object (relative to the prototype frame), contact
i's region is the set of candidate rows of the boundary surface whose contact quality
cq_i (eq. 6) reaches a threshold. The hand stage picks, per contact, the region row
nearest to where the hand's link currently is (position plus a weighted normal
mismatch), so the targets stay within the IK's reach; later attempts exclude rows
already tried and may draw among the nearest few.

Frames: everything here is in the target object's frame (origin at its COM).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.boundary import BoundarySurface
from planner.rotations import align, kabsch  # noqa: F401  (placer imports them here)

#: Metres of position that one radian of normal mismatch costs when ranking rows.
NORMAL_WEIGHT = 0.01
#: Rows whose normal is farther than this from the link's [rad] are never targets.
MAX_NORMAL_ANGLE = np.radians(60.0)


@dataclass(frozen=True)
class RegionRows:
    """Independent contact regions at one orientation, as candidate rows.

    A region is `{m : cq_i(m) >= t_i}`. `t_i` is the common threshold, lowered for a
    contact whose region would have fewer than `min_rows` rows to the value of its
    `min_rows`-th best row: the hand needs room to move, and a prototype with a small
    Q_proto has regions of a few candidates only.

    Attributes:
        values: (c, M) cq_i of every candidate row at every contact.
        thresholds: (c,) the region threshold t_i of each contact (quality, eq. 6).
        members: (c, M) bool, row m is in contact i's region.
    """

    values: NDArray[np.float64]
    thresholds: NDArray[np.float64]
    members: NDArray[np.bool_]

    @classmethod
    def at(cls, values: NDArray[np.float64], threshold: float, min_rows: int = 1) -> RegionRows:
        k = int(np.clip(min_rows, 1, values.shape[1]))
        kth = -np.partition(-values, k - 1, axis=1)[:, k - 1]
        t = np.minimum(float(threshold), kth)
        return cls(values, t, values >= t[:, None])

    def sizes(self) -> NDArray[np.int_]:
        """(c,) rows per region."""
        return self.members.sum(axis=1)


def nearest_row(
    surface: BoundarySurface,
    regions: RegionRows,
    contact: int,
    point: NDArray[np.float64],
    object_normal: NDArray[np.float64],
    *,
    exclude: set[int] | frozenset[int] = frozenset(),
    rng: np.random.Generator | None = None,
    pool: int = 1,
    max_angle: float = MAX_NORMAL_ANGLE,
) -> int | None:
    """The region row of `contact` nearest to `point` with a normal near `object_normal`.

    Rows outside the region, in `exclude`, or with normals more than `max_angle` [rad]
    away are skipped. With `rng` and `pool` > 1, one of the `pool` nearest is drawn.
    Returns None when no row qualifies.
    """
    ok = regions.members[contact].copy()
    if exclude:
        ok[list(exclude)] = False
    cos = np.clip(surface.normals @ object_normal, -1.0, 1.0)
    angle = np.arccos(cos)
    ok &= angle <= max_angle
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return None
    cost = np.linalg.norm(surface.points[rows] - point, axis=1) + NORMAL_WEIGHT * angle[rows]
    order = rows[np.argsort(cost, kind="stable")]
    if rng is not None and pool > 1:
        return int(order[rng.integers(min(pool, order.size))])
    return int(order[0])
