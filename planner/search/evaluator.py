"""The dense evaluator of the orientation search: every facet of every candidate.

For orientations ``R`` (object relative to the prototype frame) it computes each
candidate's contact quality at every prototype contact, ``cq_i(B(R) w_m)`` (eq. 6), as
one float32 product of the rotated facet rows ``a_j^T B(R)`` with the fixed candidate
wrenches (the facet normals are rotated, never the mesh), and from it the max-min
contact quality, a cell upper bound and the screened region area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from planner import budget
from planner.boundary import FACE, BoundarySurface
from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype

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
        slots = ggp.slots
        self.slots = slots
        self.n_contacts = ggp.n_contacts
        self.size = slots.size
        self.n_groups = slots.n_groups
        present, starts = np.unique(slots.group_contact, return_index=True)
        if present.size != ggp.n_contacts:
            raise InvalidInputError("every prototype contact must lie on a facet of GS")
        self._starts = starts
        #: First group of each contact (groups are contact-major).
        self.group_starts = starts
        self._single = slots.n_groups == present.size
        w = surface.wrenches  # (M, k', 6)
        self.kp = w.shape[1]
        self.m = w.shape[0]
        # Primitive-major, transposed: (6, k' * M), each primitive's block contiguous.
        self.wt64 = np.ascontiguousarray(w.transpose(1, 0, 2).reshape(-1, 6).T)
        self.wt = self.wt64.astype(np.float32)
        # Per contact: the largest |a_j| and |a_j torque part| over its facets.
        norms = np.linalg.norm(slots.rows, axis=1).reshape(self.size, self.n_groups)
        tnorms = np.linalg.norm(slots.rows[:, 3:], axis=1).reshape(self.size, self.n_groups)
        a_max = np.maximum.reduceat(norms.max(axis=0), starts)
        a_tau = np.maximum.reduceat(tnorms.max(axis=0), starts)
        w_norm = np.linalg.norm(w, axis=2).max(axis=1)  # (M,)
        #: ``(c, M)``: a lower bound of every cq_i(m) at every orientation (float64):
        #: each primitive's score is at least ``-|a_j| |w'_k'|``.
        self.cq_floor = -(a_max[:, None] * np.linalg.norm(w, axis=2).min(axis=1)[None, :])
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
        self.facets = facets
        self.slot_index = inverse.reshape(self.size, self.n_groups)
        assert np.array_equal(facets[self.slot_index], slot_rows)
        self._loop_groups = int(self.slot_index.size) <= 64
        self._group_members = [
            [int(j) for j in np.unique(self.slot_index[:, q])] for q in range(self.n_groups)
        ]
        # A simplex hull (d + 1 primitive wrenches: 7 frictionless contacts in 3-D): each
        # group is every facet but one, and its minimum is that of a prefix and a suffix.
        n_facets = facets.shape[0]
        missing = [sorted(set(range(n_facets)) - set(mem)) for mem in self._group_members]
        self._excluded: list[int] | None = None
        if self._loop_groups and n_facets >= 3 and all(len(x) == 1 for x in missing):
            if len({x[0] for x in missing}) == len(missing):  # (a prefix is used once)
                self._excluded = [x[0] for x in missing]
        face = surface.kind == FACE
        self._face_weights = np.zeros(self.m, dtype=np.float32)
        if face.any():
            # Each face sample stands for an equal share of its face's area.
            ids = surface.feature[face]
            counts = np.bincount(ids, minlength=face_areas.shape[0])
            self._face_weights[face] = face_areas[ids] / counts[ids]

    def rotated_rows(self, rotations: NDArray[np.float64], exact: bool = False) -> NDArray:
        """Facet rows ``a_j^T B(R)`` for each rotation: ``(B, J, 6)``."""
        rows = self.facets
        out = np.empty((rotations.shape[0], rows.shape[0], 6))
        out[:, :, :3] = rows[None, :, :3] @ rotations
        out[:, :, 3:] = rows[None, :, 3:] @ rotations
        return out if exact else out.astype(np.float32)

    def batch_size(self) -> int:
        per = max(self.facets.shape[0], self.n_groups) * self.kp * self.m
        return max(1, BATCH_ENTRIES // per)

    def contact_values(self, rotations: NDArray[np.float64], exact: bool = False) -> NDArray:
        """cq of every candidate at every contact, ``(B, c, M)``: a float32 screen, or
        float64 with ``exact``."""
        b = rotations.shape[0]
        wt = self.wt64 if exact else self.wt
        scores = (self.rotated_rows(rotations, exact).reshape(-1, 6) @ wt).reshape(
            b, self.facets.shape[0], self.kp, self.m
        )
        if self._excluded is not None:  # all but one facet: prefix and suffix minima
            last = scores.shape[1] - 1
            pre = np.empty((b, last, self.kp, self.m), dtype=wt.dtype)  # min s_0..s_j
            suf = np.empty_like(pre)  # suf[:, j] = min s_{j+1}..s_last
            pre[:, 0] = scores[:, 0]
            for j in range(1, last):
                np.minimum(pre[:, j - 1], scores[:, j], out=pre[:, j])
            suf[:, last - 1] = scores[:, last]
            for j in range(last - 2, -1, -1):
                np.minimum(suf[:, j + 1], scores[:, j + 1], out=suf[:, j])
            # Each group's minimum, reduced over the cone right away (no copies).
            per3 = np.empty((b, self.n_groups, self.m), dtype=wt.dtype)
            for q, f in enumerate(self._excluded):
                if f == 0:
                    part = suf[:, 0]
                elif f == last:
                    part = pre[:, last - 1]
                else:
                    part = np.minimum(pre[:, f - 1], suf[:, f], out=pre[:, f - 1])
                np.maximum.reduce(part, axis=1, out=per3[:, q])
            if not self._single:
                per3 = np.minimum.reduceat(per3, self._starts, axis=1)
            return per3
        elif self._loop_groups:  # few members: basic-index views, no gathers
            per = np.empty((b, self.n_groups, self.kp, self.m), dtype=wt.dtype)
            for q, members in enumerate(self._group_members):
                out = per[:, q]
                np.copyto(out, scores[:, members[0]])
                for j in members[1:]:
                    np.minimum(out, scores[:, j], out=out)
        else:  # many members (friction cones): one gather per slot
            per = scores[:, self.slot_index[0]]
            for s in range(1, self.size):
                np.minimum(per, scores[:, self.slot_index[s]], out=per)
        if self.kp > 1:
            per = np.maximum.reduce(per, axis=2)
        else:
            per = per[:, :, 0, :]
        if not self._single:
            per = np.minimum.reduceat(per, self._starts, axis=1)
        return per

    def evaluate(
        self, rotations: NDArray[np.float64], radius: float = 0.0, *, area: bool = True
    ) -> Scores:
        """Objective values for rotations ``(B, 3, 3)``.

        Args:
            rotations: Object orientations relative to the prototype frame.
            radius: Covering radius [rad] of the cells the rotations stand for: the upper
                bound then holds for every rotation within it.
            area: Also compute the screened region areas (else they are 0).
        """
        with threadpool_limits(1, user_api="blas"):  # thin products: threads only contend
            parts = []
            for lo in range(0, rotations.shape[0], self.batch_size()):
                budget.check("search")  # in the process that set the deadline only
                parts.append(self._evaluate(rotations[lo : lo + self.batch_size()], radius, area))
        return Scores(*(np.concatenate([getattr(p, name) for p in parts]) for name in _FIELDS))

    def _evaluate(self, rotations: NDArray[np.float64], radius: float, area: bool) -> Scores:
        per = self.contact_values(rotations)  # (B, c, M)
        lower = per.max(axis=2).min(axis=1)
        if area:
            areas = ((per >= self.threshold) * self._face_weights).sum(axis=2).min(axis=1)
        else:
            areas = np.zeros(per.shape[0], dtype=np.float32)
        per += self.face_slack + np.float32(radius) * self.lipschitz
        upper = per.max(axis=2).min(axis=1)
        return Scores(lower.astype(np.float64), upper.astype(np.float64), areas.astype(np.float64))


_FIELDS = tuple(Scores.__dataclass_fields__)
