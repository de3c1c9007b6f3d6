"""The orientation search's driver (paper section 10 step 3, section 11; design section 6).

For every orientation ``R`` of the object relative to the prototype frame, the
objective is either

- ``"quality"``: the max-min contact quality ``min_i max_m cq_i(B(R) w_m)`` over the
  candidate contacts ``m`` of the boundary surface (eq. 6), or
- ``"area"``: the max-min independent-region size ``min_i area_i(Q_t)`` at a threshold
  ``Q_t = fraction * Q_proto``, screened from the face samples (each stands for its
  share of its face). The region size is piecewise constant in the orientation, so it
  is maximized over the refined pool of the contact-quality search rather than on the
  raw grid; exact region polygons are :mod:`planner.regions`' job.

Stages: a grid of cells over SO(3) (:mod:`planner.so3`), evaluated by a
:class:`~planner.search.levels.LevelEvaluator` (dense, or screened with friction
cones); branch and bound (:mod:`planner.search.bnb`); a pool of distinct orientations
refined continuously (:mod:`planner.search.refine`); the answer recomputed in float64
(:mod:`planner.search.results`) with its certificate.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from planner.boundary import BoundarySurface
from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.search.bnb import BranchAndBound, Tightened, branch_and_bound, concatenated, tighten
from planner.search.cellbound import CellBound, cell_work
from planner.search.evaluator import SCREEN_MARGIN, OrientationEvaluator
from planner.search.levels import DenseLevels, LevelEvaluator
from planner.search.refine import POOL_DEPTH, select_pool
from planner.search.refine import refine_pool as refine_starts
from planner.search.results import Certificate, SearchResult, candidate_at
from planner.search.screened import ScreenedLevels
from planner.so3 import divisions_for_radius, initial_cells

#: The search screens (:class:`FrictionScreen`) when the facet groups have more slots.
SCREEN_GROUP = 8
#: The certificate's pair-wise bounds (:func:`planner.search.bnb.tighten`) may take
#: about this long by default (about 1 s) [ns of this machine, :meth:`CellBound.work`]:
#: a model of the problem's size, not a clock, so that every level evaluator certifies
#: the same. A 20-degree grid of a whole object exceeds it: pass ``tight_cells``.
TIGHT_WORK = 1e9


def _check(objective: str, threshold_fraction: float, top_k: int, method: str) -> None:
    if objective not in ("quality", "area"):
        raise InvalidInputError(f"objective must be 'quality' or 'area', got {objective!r}")
    if not 0 < threshold_fraction <= 1:
        raise InvalidInputError(f"threshold_fraction must be in (0, 1], got {threshold_fraction}")
    if top_k < 1:
        raise InvalidInputError(f"top_k must be >= 1, got {top_k}")
    if method not in ("auto", "dense", "screened"):
        raise InvalidInputError(f"method must be 'auto', 'dense' or 'screened', got {method!r}")


def level_evaluator(ev: OrientationEvaluator, method: str, keep: int) -> LevelEvaluator:
    """Dense levels, or screened ones when both the prototype's facet groups and the
    candidates' friction cones are large (the dense product is then wide and mostly
    wasted; the answers are the same)."""
    if method == "screened" and ev.kp < 2:
        raise InvalidInputError("the screened method needs candidates with friction cones")
    screened = method == "screened" or (method == "auto" and ev.kp > 1 and ev.size > SCREEN_GROUP)
    return ScreenedLevels(ev, keep=keep) if screened else DenseLevels(ev)


def certificate(
    bnb: BranchAndBound,
    best: float,
    radius: float,
    q_proto: float,
    seconds: float,
    tight: Tightened | None = None,
) -> Certificate:
    """The certificate of a search whose best float64 objective is ``best``, found
    ``seconds`` after the search began: the smaller of the branch and bound's upper
    bound and, when it covered the open cells, the pair-wise one of ``tight``."""
    # Widened for float32 rounding.
    upper = cheap = bnb.open_upper + SCREEN_MARGIN if np.isfinite(bnb.open_upper) else best
    curve = [
        (float(t), int(n), float(b), float(max(u + SCREEN_MARGIN, b))) for t, n, b, u in bnb.history
    ]
    bounded = pruned = 0
    if tight is not None:
        bounded, pruned = tight.bounded, tight.pruned
        upper = min(upper, tight.upper)  # both bound the objective
        curve += [
            (float(t), bnb.evaluated + n, float(b), float(max(min(cheap, u), b)))
            for t, n, b, u in tight.history
        ]
    upper = max(upper, best)
    curve.append((float(seconds), int(bnb.evaluated + bounded), float(best), float(upper)))
    evaluated = bnb.evaluated + bounded
    return Certificate(
        best=best,
        upper_bound=upper,
        gap=upper - best,
        covering_radius_deg=float(np.degrees(radius)),
        cells_evaluated=evaluated,
        cells_pruned=bnb.pruned + pruned,
        prototype_quality=float(q_proto),
        gap_over_q_proto=float((upper - best) / q_proto),
        pruned_share=float((bnb.pruned + pruned) / evaluated),
        cells_tightened=bounded,
        curve=tuple(curve),
    )


def search_orientations(
    ggp: GeneralizedPrototype,
    surface: BoundarySurface,
    face_areas: NDArray[np.float64],
    *,
    objective: str = "quality",
    threshold_fraction: float = 0.25,
    covering_deg: float = 10.0,
    top_k: int = 5,
    bnb_budget: int = 4096,
    refine_iterations: int = 360,
    refine_pool: int = 4,
    method: str = "auto",
    tight_cells: int | None = None,
) -> SearchResult:
    """Search the object's orientations for the best match to the prototype (paper Sec. 10).

    Args:
        ggp: The generalized prototype.
        surface: The target's candidate contacts (:func:`planner.boundary.boundary_surface`
            with the prototype's ``lam``).
        face_areas: ``(F,)`` the target's face areas [m^2] (for the area objective).
        objective: ``"quality"`` (max-min contact quality) or ``"area"`` (max-min region
            size at ``threshold_fraction * Q_proto``).
        threshold_fraction: Threshold of the area objective, as a fraction of Q_proto.
        covering_deg: Every orientation is evaluated on a grid at least this fine [deg].
        top_k: How many distinct orientations to return (for the hand stage).
        bnb_budget: Extra cells the branch and bound may split beyond the grid.
        refine_iterations: Function evaluations of each continuous refinement.
        refine_pool: ``refine_pool * top_k`` distinct grid orientations get a short
            refinement; the best ``top_k`` of them a full one.
        method: How orientations are evaluated: ``"dense"`` (every facet of every
            candidate), ``"screened"`` (:class:`FrictionScreen`; candidates with friction
            cones) or ``"auto"``: screened when both the prototype's facet groups and the
            candidates' cones are large. All give the same results.
        tight_cells: Cells the certificate may give the pair-wise bound
            (:func:`planner.search.bnb.tighten`; 0: none), a round at a time: the cells
            the branch and bound left open, then the children of those not pruned
            (``None``: as many as :data:`TIGHT_WORK` allows). A cell costs about one
            dense evaluation; only the certificate changes.
    """
    _check(objective, threshold_fraction, top_k, method)
    if tight_cells is not None and tight_cells < 0:
        raise InvalidInputError(f"tight_cells must be >= 0 or None, got {tight_cells}")
    timings: dict[str, float] = {}
    threshold = threshold_fraction * ggp.quality
    ev = OrientationEvaluator(ggp, surface, threshold, face_areas)
    impl = level_evaluator(ev, method, keep=4 * refine_pool * top_k)
    with threadpool_limits(1, user_api="blas"):  # thin products: threads only contend
        t0 = start = time.perf_counter()
        divisions = 1 << int(np.ceil(np.log2(divisions_for_radius(np.radians(covering_deg)))))
        grid = impl.level(initial_cells(divisions))
        radius = grid.radius
        timings["grid"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        bnb = branch_and_bound(impl, grid, bnb_budget, start)
        timings["bnb"] = time.perf_counter() - t0
        # Top-k distinct orientations, refined continuously, recomputed in float64.
        t0 = time.perf_counter()
        pool = select_pool(impl, bnb.levels, refine_pool * top_k, POOL_DEPTH * top_k, 2 * radius)
        rotations = concatenated(bnb.levels, "rotations")
        kept, areas = refine_starts(
            impl,
            [rotations[i] for i in pool],
            objective=objective,
            top_k=top_k,
            radius=radius,
            iterations=refine_iterations,
        )
    top = [candidate_at(ggp, surface, r, a) for r, a in zip(kept, areas, strict=True)]
    top.sort(key=lambda c: -(c.area if objective == "area" else c.objective))
    timings["refine"] = time.perf_counter() - t0
    # The certificate is of the quality objective; its curve ends with the refined best.
    best = max(c.objective for c in top)
    t0 = time.perf_counter()
    tight = None
    if tight_cells is None:
        tight_cells = int(TIGHT_WORK // cell_work(ev))
    if tight_cells > 0 and bnb.open_cells.size:
        with threadpool_limits(1, user_api="blas"):
            leaves = bnb.levels[-1].cells.subset(bnb.open_cells)
            tight = tighten(CellBound(ev), leaves, best, tight_cells, start)
    timings["bnb"] += time.perf_counter() - t0  # the certificate's part of it
    cert = certificate(bnb, best, radius, ggp.quality, time.perf_counter() - start, tight)
    return SearchResult(top[0], tuple(top), cert, objective, threshold, timings)
