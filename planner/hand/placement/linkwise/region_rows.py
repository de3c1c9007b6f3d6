"""Independent contact regions at one orientation, with ONE threshold t > 0 (paper Sec. 11).

At an orientation R of the target (relative to the prototype frame) the region of
prototype contact i is the set of the target's surface points whose contact quality
cq_i (eq. 6) reaches ``t``. Every region uses the same threshold

    t = fraction * bound(R),    0 < fraction < 1,

where bound(R) = min_i max_m cq_i(m) is the orientation's search bound (every region
then holds at least the search's own contact). The threshold is never lowered: an
orientation with bound(R) <= 0 has no regions at t > 0 and is rejected, with the reason.
Any grasp whose contacts all lie in their regions has GGP bound >= t > 0, hence
Q >= t > 0 (eq. 6): that is what "in its region" guarantees.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.boundary import BoundarySurface
from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.wrench import rotation_block

#: Default fraction of the orientation's bound used as the region threshold.
DEFAULT_FRACTION = 0.5


@dataclass(frozen=True)
class RegionRows:
    """The regions of one orientation, on the candidate rows of the boundary surface.

    Attributes:
        values: (c, M) cq_i of every candidate row m at every contact i.
        bound: The orientation's bound min_i max_m values[i, m].
        threshold: The one threshold t = fraction * bound > 0.
        members: (c, M) bool, row m is in contact i's region (values >= t).
    """

    values: NDArray[np.float64]
    bound: float
    threshold: float
    members: NDArray[np.bool_]

    def sizes(self) -> NDArray[np.int_]:
        """(c,) candidate rows per region (each >= 1)."""
        return self.members.sum(axis=1)

    @property
    def thresholds(self) -> NDArray[np.float64]:
        """(c,) the threshold of each contact (all equal to `threshold`)."""
        return np.full(self.values.shape[0], self.threshold)


def regions_at(values: NDArray[np.float64], fraction: float = DEFAULT_FRACTION) -> RegionRows | str:
    """The regions of an orientation from its candidates' cq values (c, M).

    Returns the `RegionRows`, or the reason there are none (bound <= 0) as a str.

    Raises:
        InvalidInputError: `fraction` not in (0, 1), or `values` not (c, M) with M >= 1.
    """
    if not 0.0 < fraction < 1.0:
        raise InvalidInputError(f"the region fraction must be in (0, 1), got {fraction}")
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[1] < 1:
        raise InvalidInputError(f"values must be (contacts, candidates), got {v.shape}")
    bound = float(v.max(axis=1).min())
    if not bound > 0.0:
        return (
            f"bound {bound:.4f} <= 0 at this orientation: no region at a threshold t > 0 "
            "(some prototype contact has no candidate with cq > 0)"
        )
    t = float(fraction * bound)
    return RegionRows(v, bound, t, v >= t)


class LazyRegionRows:
    """`RegionRows` computed contact by contact, when first asked for (same fields).

    The orientation's bound is given (the search's, exact on the same candidates), so
    the threshold is known before any cq is computed; `members[i]` evaluates cq_i of
    every candidate once (the palm's first: an orientation without a clear palm pose
    then costs one contact's values instead of all of them).
    """

    def __init__(
        self,
        quality: Callable[[int], NDArray[np.float64]],
        n_contacts: int,
        bound: float,
        fraction: float,
    ) -> None:
        if not 0.0 < fraction < 1.0:
            raise InvalidInputError(f"the region fraction must be in (0, 1), got {fraction}")
        if not bound > 0.0:
            raise InvalidInputError(f"lazy regions need a bound > 0, got {bound}")
        self.bound = float(bound)
        self.threshold = float(fraction * bound)
        self._quality = quality
        self._n = n_contacts
        self.members = _Members(self)

    @property
    def thresholds(self) -> NDArray[np.float64]:
        """(c,) the threshold of each contact (all equal to `threshold`)."""
        return np.full(self._n, self.threshold)

    def sizes(self) -> NDArray[np.int_]:
        """(c,) candidate rows per region."""
        return np.array([int(self.members[i].sum()) for i in range(self._n)])


class _Members:
    """`LazyRegionRows.members`: row i is contact i's region (bool over the candidates)."""

    def __init__(self, owner: LazyRegionRows) -> None:
        self._owner = owner
        self._rows: dict[int, NDArray[np.bool_]] = {}

    def __getitem__(self, i: int) -> NDArray[np.bool_]:
        if i not in self._rows:
            self._rows[i] = self._owner._quality(i) >= self._owner.threshold
        return self._rows[i]


def lazy_regions(
    ggp: GeneralizedPrototype,
    candidates: BoundarySurface,
    rotation: NDArray[np.float64],
    bound: float,
    fraction: float = DEFAULT_FRACTION,
) -> LazyRegionRows | str:
    """The regions of an orientation whose bound (min_i max_m cq_i) is known, each
    contact's computed when first used; or the reason there are none (bound <= 0)."""
    if not bound > 0.0:
        return (
            f"bound {bound:.4f} <= 0 at this orientation: no region at a threshold t > 0 "
            "(some prototype contact has no candidate with cq > 0)"
        )
    rotated: list[NDArray[np.float64]] = []

    def quality(i: int) -> NDArray[np.float64]:
        if not rotated:
            rotated.append(candidates.wrenches @ rotation_block(rotation).T)
        return np.asarray(ggp.contact_quality(i, rotated[0]), dtype=float)

    return LazyRegionRows(quality, ggp.n_contacts, bound, fraction)


AnyRegionRows = RegionRows | LazyRegionRows
"""Either kind of regions (the strategies read `bound`, `threshold`, `members[i]`)."""
