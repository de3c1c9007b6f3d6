"""Orientation search over SO(3) (paper section 10 step 3, section 11; DESIGN.md section 6).

For every orientation ``R`` of the object relative to the prototype frame, the
objective is either

- ``"quality"``: the max-min contact quality ``min_i max_m cq_i(B(R) w_m)`` over the
  candidate contacts ``m`` of the boundary surface (eq. 6), or
- ``"area"``: the max-min independent-region size ``min_i area_i(Q_t)`` at a threshold
  ``Q_t = fraction * Q_proto``, screened from the face samples (each stands for its
  share of its face). The region size is piecewise constant in the orientation, so it
  is maximized over the refined pool of the contact-quality search rather than on the
  raw grid; exact region polygons are :mod:`planner.regions`' job.

The facet normals are rotated (``n_j.(B w) = (B' n_j).w``), never the mesh, and each
batch of orientations is one float32 matrix product with the candidate wrenches.

Branch and bound (quality objective): rotating by an angle ``delta`` changes every
``a_j.w`` by at most ``delta |a_j| |w|`` (DESIGN.md section 6), so a cell of covering
radius ``r`` whose centre has upper value ``u`` holds nothing better than
``u + L r`` with ``L = max |a_j| max |w|``. For faces, ``u`` already bounds the whole
triangle, not only its sampled points: each ``a_j.w(p)`` is affine on the face, so
``max_p min_j <= min_j max_corners``. Cells that cannot beat the best value found are
dropped; the others are split, down to the requested covering radius and further
while the evaluation budget lasts. The result states the largest value any
orientation could still have: its optimality certificate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from planner.boundary import FACE, BoundarySurface
from planner.exceptions import InvalidInputError
from planner.prototype import GeneralizedPrototype
from planner.so3 import initial_cells, matrix_to_quaternion, rotation_angle
from planner.wrench import rotation_block

#: Margin for float32 rounding in the screen (values are O(1); float32 error ~1e-6).
SCREEN_MARGIN = 1e-4
#: Entries of the float32 score matrix per batch of orientations.
BATCH_ENTRIES = 1 << 17


@dataclass(frozen=True, eq=False)
class Scores:
    """Objective values of a batch of orientations (float32 screen).

    Attributes:
        lower: ``(B,)`` the max-min contact quality achieved by the candidates.
        upper: ``(B,)`` an upper bound of it over every face point (and the sampled edge
            and vertex contacts), at the same orientation; with ``radius`` > 0, over
            every orientation within that radius too.
        area: ``(B,)`` screened min-over-contacts region area [m^2] at the threshold.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    area: NDArray[np.float64]


class OrientationEvaluator:
    """Evaluates the objectives for batches of orientations: the hot path.

    Args:
        ggp: The generalized prototype.
        surface: Candidate contacts of the target object.
        threshold: Absolute quality threshold ``Q_t`` for the area objective.
        face_areas: ``(F,)`` face areas [m^2] of the target mesh.
    """

    def __init__(
        self,
        ggp: GeneralizedPrototype,
        surface: BoundarySurface,
        threshold: float,
        face_areas: NDArray[np.float64],
    ) -> None:
        self.ggp = ggp
        self.surface = surface
        self.threshold = float(threshold)
        #: Whether :meth:`evaluate` computes the screened region areas.
        self.with_area = True
        slots = ggp.slots
        self.slots = slots
        self.n_contacts = ggp.n_contacts
        self.size = slots.size
        self.n_groups = slots.n_groups
        present, starts = np.unique(slots.group_contact, return_index=True)
        if present.size != ggp.n_contacts:
            raise InvalidInputError("every prototype contact must lie on a facet of GS")
        self._starts = starts
        self._single = slots.n_groups == present.size
        w = surface.wrenches  # (M, k', 6)
        self.kp = w.shape[1]
        self.m = w.shape[0]
        # Primitive-major, transposed: (6, k' * M), each primitive's block contiguous.
        self._wt64 = np.ascontiguousarray(w.transpose(1, 0, 2).reshape(-1, 6).T)
        self._wt = self._wt64.astype(np.float32)
        # Per contact: the largest |a_j| and |a_j torque part| over its facets.
        norms = np.linalg.norm(slots.rows, axis=1).reshape(self.size, self.n_groups)
        tnorms = np.linalg.norm(slots.rows[:, 3:], axis=1).reshape(self.size, self.n_groups)
        a_max = np.maximum.reduceat(norms.max(axis=0), starts)
        a_tau = np.maximum.reduceat(tnorms.max(axis=0), starts)
        w_norm = np.linalg.norm(w, axis=2).max(axis=1)  # (M,)
        #: ``(c, M)``: face-piece slack in quality units: lam * slack * |a_tau|.
        self.face_slack = (a_tau[:, None] * surface.torque_scale * surface.slack[None, :]).astype(
            np.float32
        )
        #: ``(c, M)``: Lipschitz constant of each candidate's quality in the rotation angle.
        self.lipschitz = (a_max[:, None] * w_norm[None, :]).astype(np.float32)
        # Distinct facets used by the groups, and each slot's index into them: the
        # product is taken once per facet, then gathered (a facet of the prototype's
        # hull belongs to several G_i: 6 of the 7 contacts of a 7-contact simplex).
        slot_rows = slots.rows.reshape(self.size, self.n_groups, 6)
        facets, inverse = np.unique(slots.rows, axis=0, return_inverse=True)
        self._facets = facets
        self._slot_index = inverse.reshape(self.size, self.n_groups)
        assert np.array_equal(facets[self._slot_index], slot_rows)
        self._loop_groups = int(self._slot_index.size) <= 64
        self._group_members = [
            [int(j) for j in np.unique(self._slot_index[:, q])] for q in range(self.n_groups)
        ]
        face = surface.kind == FACE
        self._face_weights = np.zeros(self.m, dtype=np.float32)
        if face.any():
            # Each face sample stands for an equal share of its face's area.
            ids = surface.feature[face]
            counts = np.bincount(ids, minlength=face_areas.shape[0])
            self._face_weights[face] = face_areas[ids] / counts[ids]

    def _rotated_rows(self, rotations: NDArray[np.float64], exact: bool = False) -> NDArray:
        """Facet rows ``a_j^T B(R)`` for each rotation: ``(B, J, 6)``."""
        rows = self._facets
        out = np.empty((rotations.shape[0], rows.shape[0], 6))
        out[:, :, :3] = rows[None, :, :3] @ rotations
        out[:, :, 3:] = rows[None, :, 3:] @ rotations
        return out if exact else out.astype(np.float32)

    def batch_size(self) -> int:
        per = max(self._facets.shape[0], self.n_groups) * self.kp * self.m
        return max(1, BATCH_ENTRIES // per)

    def contact_values(self, rotations: NDArray[np.float64], exact: bool = False) -> NDArray:
        """cq of every candidate at every contact, ``(B, c, M)``: a float32 screen, or
        float64 with ``exact``."""
        b = rotations.shape[0]
        wt = self._wt64 if exact else self._wt
        scores = (self._rotated_rows(rotations, exact).reshape(-1, 6) @ wt).reshape(
            b, self._facets.shape[0], self.kp, self.m
        )
        if self._loop_groups:  # few members: basic-index views, no gathers
            per = np.empty((b, self.n_groups, self.kp, self.m), dtype=wt.dtype)
            for q, members in enumerate(self._group_members):
                out = per[:, q]
                np.copyto(out, scores[:, members[0]])
                for j in members[1:]:
                    np.minimum(out, scores[:, j], out=out)
        else:  # many members (friction cones): one gather per slot
            per = scores[:, self._slot_index[0]]
            for s in range(1, self.size):
                np.minimum(per, scores[:, self._slot_index[s]], out=per)
        if self.kp > 1:
            per = np.maximum.reduce(per, axis=2)
        else:
            per = per[:, :, 0, :]
        if not self._single:
            per = np.minimum.reduceat(per, self._starts, axis=1)
        return per

    def evaluate(self, rotations: NDArray[np.float64], radius: float = 0.0) -> Scores:
        """Objective values for rotations ``(B, 3, 3)``.

        Args:
            rotations: Object orientations relative to the prototype frame.
            radius: Covering radius [rad] of the cells the rotations stand for: the upper
                bound then holds for every rotation within it.
        """
        with threadpool_limits(1, user_api="blas"):  # thin products: threads only contend
            parts = [
                self._evaluate(rotations[lo : lo + self.batch_size()], radius)
                for lo in range(0, rotations.shape[0], self.batch_size())
            ]
        return Scores(*(np.concatenate([getattr(p, name) for p in parts]) for name in _FIELDS))

    def _evaluate(self, rotations: NDArray[np.float64], radius: float) -> Scores:
        per = self.contact_values(rotations)  # (B, c, M)
        lower = per.max(axis=2).min(axis=1)
        if self.with_area:
            area = ((per >= self.threshold) * self._face_weights).sum(axis=2).min(axis=1)
        else:
            area = np.zeros(per.shape[0], dtype=np.float32)
        per += self.face_slack + np.float32(radius) * self.lipschitz
        upper = per.max(axis=2).min(axis=1)
        return Scores(lower.astype(np.float64), upper.astype(np.float64), area.astype(np.float64))


_FIELDS = tuple(Scores.__dataclass_fields__)


@dataclass(frozen=True)
class Certificate:
    """How far from the global optimum the search's answer can be at most.

    Attributes:
        best: The objective value of the answer (float64, max-min contact quality).
        upper_bound: No orientation of the object has a larger objective (over the
            continuous faces and the sampled edge and vertex contacts).
        gap: ``upper_bound - best`` (>= 0).
        covering_radius_deg: Largest covering radius of the finest complete grid level.
        cells_evaluated: Orientations evaluated in the grid search.
        cells_pruned: Cells dropped because their bound was below the best value.
    """

    best: float
    upper_bound: float
    gap: float
    covering_radius_deg: float
    cells_evaluated: int
    cells_pruned: int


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
        timings_s: Seconds spent per phase (``grid``, ``bnb``, ``refine``).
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


def _candidate(
    ggp: GeneralizedPrototype, surface: BoundarySurface, rotation: NDArray[np.float64], area: float
) -> OrientationCandidate:
    values = contact_values64(ggp, surface, rotation)
    rows = values.argmax(axis=0)
    cq = values[rows, np.arange(values.shape[1])]
    return OrientationCandidate(
        rotation=rotation,
        quaternion=matrix_to_quaternion(rotation),
        objective=float(cq.min()),
        area=float(area),
        rows=rows,
        contact_quality=cq,
    )


def _refine(
    ev: OrientationEvaluator,
    start: NDArray[np.float64],
    radius: float,
    iterations: int,
) -> NDArray[np.float64]:
    """Continuous local refinement (Nelder-Mead on a rotation vector) of max-min cq."""
    from scipy.optimize import minimize
    from scipy.spatial.transform import Rotation

    def rot(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return start @ Rotation.from_rotvec(x).as_matrix()

    def cost(x: NDArray[np.float64]) -> float:
        values = ev.contact_values(rot(x)[None])[0]  # float32; the answer is redone in float64
        return -float(values.max(axis=1).min())

    x = np.zeros(3)
    best = cost(x)
    size = 0.5 * radius
    for _ in range(4):  # restarts with a shrinking simplex: the objective has kinks
        res = minimize(
            cost,
            x,
            method="Nelder-Mead",
            options={
                "initial_simplex": np.vstack([x, x + size * np.eye(3)]),
                "maxfev": iterations // 4,
                "xatol": 1e-6,
                "fatol": 1e-10,
            },
        )
        if res.fun < best:
            x, best = res.x, float(res.fun)
        size *= 0.3
    return rot(x)


def _distinct(
    rotations: NDArray[np.float64], order: NDArray[np.intp], k: int, separation: float
) -> list[int]:
    chosen: list[int] = []
    for idx in order:
        if all(rotation_angle(rotations[idx], rotations[j]) > separation for j in chosen):
            chosen.append(int(idx))
            if len(chosen) == k:
                break
    return chosen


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
    """
    if objective not in ("quality", "area"):
        raise InvalidInputError(f"objective must be 'quality' or 'area', got {objective!r}")
    if not 0 < threshold_fraction <= 1:
        raise InvalidInputError(f"threshold_fraction must be in (0, 1], got {threshold_fraction}")
    if top_k < 1:
        raise InvalidInputError(f"top_k must be >= 1, got {top_k}")
    from planner.so3 import divisions_for_radius

    timings: dict[str, float] = {}
    threshold = threshold_fraction * ggp.quality
    ev = OrientationEvaluator(ggp, surface, threshold, face_areas)
    ev.with_area = False

    t0 = time.perf_counter()
    divisions = 1 << int(np.ceil(np.log2(divisions_for_radius(np.radians(covering_deg)))))
    cells = initial_cells(divisions)
    rotations = cells.rotations()
    radius = float(cells.radius().max())
    scores = ev.evaluate(rotations, radius=radius)
    timings["grid"] = time.perf_counter() - t0

    # Branch and bound on the quality objective: split the cells whose bound beats the best.
    t0 = time.perf_counter()
    best_value = float(scores.lower.max())
    open_cells, open_bound = cells, scores.upper
    all_rot, all_lower = [rotations], [scores.lower]
    evaluated, pruned = len(cells), 0
    while True:
        alive = open_bound > best_value - SCREEN_MARGIN
        pruned += int(np.count_nonzero(~alive))
        open_cells, open_bound = open_cells.subset(alive), open_bound[alive]
        if not len(open_cells) or evaluated + 8 * len(open_cells) > bnb_budget + len(cells):
            break
        children = open_cells.children()
        r = children.rotations()
        s = ev.evaluate(r, radius=float(children.radius().max()))
        evaluated += len(children)
        all_rot.append(r)
        all_lower.append(s.lower)
        best_value = max(best_value, float(s.lower.max()))
        open_cells, open_bound = children, s.upper
    timings["bnb"] = time.perf_counter() - t0

    # Top-k distinct orientations, refined continuously, recomputed in float64.
    t0 = time.perf_counter()
    rot_all = np.concatenate(all_rot)
    order = np.argsort(-np.concatenate(all_lower), kind="stable")
    # Grid values 5-10 degrees off an optimum can rank it low (the objective is
    # steep), so a wide pool of distinct orientations gets a short refinement of the
    # contact quality, and the best of it (by the chosen objective) a long one.
    ev.with_area = True
    pool = _distinct(rot_all, order[: 200 * top_k], refine_pool * top_k, 2.0 * radius)
    with threadpool_limits(1, user_api="blas"):
        quick = [_refine(ev, rot_all[i], radius, refine_iterations // 6) for i in pool]
        s = ev.evaluate(np.asarray(quick))
        key2 = s.area + 1e-9 * s.lower if objective == "area" else s.lower
        kept: list[NDArray[np.float64]] = []
        for i in np.argsort(-key2, kind="stable"):
            if all(rotation_angle(quick[i], r) > radius for r in kept):
                kept.append(quick[i])
            if len(kept) == top_k:
                break
        if objective == "quality":
            kept = [_refine(ev, r, radius / 4, refine_iterations) for r in kept]
        areas = ev.evaluate(np.asarray(kept)).area
    top = [_candidate(ggp, surface, r, a) for r, a in zip(kept, areas, strict=True)]
    top.sort(key=lambda c: -(c.area if objective == "area" else c.objective))
    timings["refine"] = time.perf_counter() - t0

    best = top[0]
    best64 = max(c.objective for c in top)  # the certificate is of the quality objective
    # Open cells were never split: their bounds stand, widened for float32 rounding.
    upper = float(open_bound.max()) + SCREEN_MARGIN if len(open_bound) else best64
    upper = max(upper, best64)
    cert = Certificate(
        best=best64,
        upper_bound=upper,
        gap=upper - best64,
        covering_radius_deg=float(np.degrees(radius)),
        cells_evaluated=evaluated,
        cells_pruned=pruned,
    )
    return SearchResult(best, tuple(top), cert, objective, threshold, timings)
