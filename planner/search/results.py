"""What the orientation search returns: orientations with their contacts, the certificate."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner.boundary import BoundarySurface
from planner.generalized_prototype import GeneralizedPrototype
from planner.search.best64 import best_per_contact
from planner.so3 import matrix_to_quaternion
from planner.wrench import rotation_block


@dataclass(frozen=True)
class Certificate:
    """How far from the global optimum the search's answer can be at most.

    Attributes:
        best: The objective value of the answer (float64, max-min contact quality).
        upper_bound: No orientation of the object has a larger objective (over the
            continuous faces and the sampled edge and vertex contacts).
        gap: ``upper_bound - best`` (>= 0).
        covering_radius_deg: Largest covering radius of the finest complete grid level.
        cells_evaluated: Cells evaluated: the grid search's, and those the certificate
            gave the pair-wise bound (``cells_tightened``, counted once each).
        cells_pruned: Cells dropped because their bound was below the best value: by the
            branch and bound (cells left when its budget ends it are not examined) and,
            after the refinement, by the pair-wise bound.
        prototype_quality: ``Q_proto`` of the prototype searched with.
        gap_over_q_proto: ``gap / Q_proto``.
        pruned_share: ``cells_pruned / cells_evaluated``.
        cells_tightened: Cells given the pair-wise bound
            (:class:`planner.search.cellbound.CellBound`, :func:`planner.search.bnb.tighten`)
            after the refinement: the cells the branch and bound left open, then the
            children of those above the best value, a round while the budget lasts.
        curve: The gap against time: ``(seconds since the search began, cells
            evaluated, best value so far, upper bound so far)`` after the grid, after
            each level of the branch and bound (the upper bound is the newest level's
            largest cell bound, or the best when larger), after each round of the
            pair-wise bounds and at the end (the certificate's own figures). Not
            compared by ``==``.
    """

    best: float
    upper_bound: float
    gap: float
    covering_radius_deg: float
    cells_evaluated: int
    cells_pruned: int
    prototype_quality: float = float("nan")
    gap_over_q_proto: float = float("nan")
    pruned_share: float = 0.0
    cells_tightened: int = 0
    curve: tuple[tuple[float, int, float, float], ...] = field(default=(), compare=False)

    def summary(self) -> dict[str, float | int]:
        """The certificate's figures without the curve (what a benchmark prints)."""
        return {k: v for k, v in self.__dict__.items() if k != "curve"}


@dataclass(frozen=True, eq=False)
class OrientationCandidate:
    """One orientation of the object with its best contacts.

    Attributes:
        rotation: ``(3, 3)`` object orientation relative to the prototype frame.
        quaternion: ``(4,)`` the same, wxyz.
        objective: Max-min contact quality (float64) of the contacts below.
        area: Screened min-over-contacts region area [m^2] at the threshold.
        rows: ``(c,)`` candidate row (of the boundary surface) chosen for each contact.
        contact_quality: ``(c,)`` cq_i of each chosen contact (eq. 6).
    """

    rotation: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    objective: float
    area: float
    rows: NDArray[np.intp]
    contact_quality: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The result of :func:`search_orientations`.

    Attributes:
        best: The best orientation found (by the chosen objective).
        top: The top-k distinct orientations, best first (``top[0] is best``).
        certificate: Optimality certificate of the quality objective.
        objective: ``"quality"`` or ``"area"``.
        threshold: The absolute threshold ``Q_t`` of the area objective.
        timings_s: Seconds spent per phase (``grid``, ``bnb``: with the certificate's
            pair-wise bounds after the refinement, ``refine``).
    """

    best: OrientationCandidate
    top: tuple[OrientationCandidate, ...]
    certificate: Certificate
    objective: str
    threshold: float
    timings_s: dict[str, float] = field(default_factory=dict)


def contact_values64(
    ggp: GeneralizedPrototype, surface: BoundarySurface, rotation: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact (float64) cq of every candidate at every contact at one orientation: ``(M, c)``."""
    b = rotation_block(rotation)
    return ggp.contact_qualities(surface.wrenches @ b.T)


def candidate_at(
    ggp: GeneralizedPrototype, surface: BoundarySurface, rotation: NDArray[np.float64], area: float
) -> OrientationCandidate:
    b = rotation_block(rotation)
    found = best_per_contact(ggp.slots, surface.wrenches @ b.T, ggp.n_contacts)
    if found is None:  # a contact without facet groups: the dense values
        values = contact_values64(ggp, surface, rotation)
        rows = values.argmax(axis=0)
        cq = values[rows, np.arange(values.shape[1])]
    else:
        rows, cq = found
    return OrientationCandidate(
        rotation=rotation,
        quaternion=matrix_to_quaternion(rotation),
        objective=float(cq.min()),
        area=float(area),
        rows=rows,
        contact_quality=cq,
    )
