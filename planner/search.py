"""Orientation search over SO(3) (paper section 10 step 3, section 11; design section 6).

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
``a_j.w`` by at most ``delta |a_j| |w|`` (design section 6), so a cell of covering
radius ``r`` whose centre has upper value ``u`` holds nothing better than
``u + L r`` with ``L = max |a_j| max |w|``. For faces, ``u`` already bounds the whole
triangle, not only its sampled points: each ``a_j.w(p)`` is affine on the face, so
``max_p min_j <= min_j max_corners``. Cells that cannot beat the best value found are
dropped; the others are split, down to the requested covering radius and further
while the evaluation budget lasts. The result states the largest value any
orientation could still have: its optimality certificate.

With friction cones on the candidates and a frictional prototype (facet groups of tens
of facets) the dense product is wide and almost all of it only shows that candidates
are poor: :class:`FrictionScreen` bounds each candidate's cq with one dot product per
cone edge and evaluates exactly only the few it cannot rule out, and the search then
needs exact values only where it reads them (the best cells, the branch-and-bound
threshold, the certificate's maximum). The answers are those of the dense path, bit
for bit (``method="dense"`` forces it; tests compare the two).
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from planner import budget
from planner.boundary import FACE, BoundarySurface
from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.parallel import available_workers, fork_map, shares
from planner.so3 import (
    Cells,
    initial_cells,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
)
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
        self._facets = facets
        self._slot_index = inverse.reshape(self.size, self.n_groups)
        assert np.array_equal(facets[self._slot_index], slot_rows)
        self._loop_groups = int(self._slot_index.size) <= 64
        self._group_members = [
            [int(j) for j in np.unique(self._slot_index[:, q])] for q in range(self.n_groups)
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
            parts = []
            for lo in range(0, rotations.shape[0], self.batch_size()):
                budget.check("search")  # in the process that set the deadline only
                parts.append(self._evaluate(rotations[lo : lo + self.batch_size()], radius))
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

#: The search screens (:class:`FrictionScreen`) when the facet groups have more slots.
SCREEN_GROUP = 8
#: Dense levels with fewer cells are evaluated in this process (a fork costs ~10 ms).
PARALLEL_CELLS = 512
#: Batches of screened cells below which they are evaluated in this process.
PARALLEL_BATCHES = 8
#: Rounds of the screened ranking's floor before every cell is resolved (cells that
#: tie at the floor can otherwise take one round each).
RESOLVE_ROUNDS = 4
#: Cells per edge of the blocks of grid cells batched together (2: 8 cells).
BLOCK_EDGE = 2
#: Refinement: a new reference orientation beyond this angle [rad] from the last one.
REFINE_RESET = 0.2
#: Refinement: candidates within this of the best at a reference get fresh assignments.
REFINE_WINDOW = 0.1
#: Refinement: candidates evaluated exactly at a time, best bounds first.
REFINE_CHUNK = 8
#: Candidates per contact whose exact values bound the cell bound from below.
ALIVE_CANDIDATES = 8
#: Cells whose lower bounds are computed at a time (the branch and bound stops early).
ALIVE_CHUNK = 64
#: Score-matrix entries per chunk of an exact evaluation.
EXACT_ENTRIES = 1 << 21


class FrictionScreen:
    """Exact float32 objective values of orientations, without the dense product.

    With friction cones the dense product evaluates every facet of every group ``G_ik``
    for every primitive ``w'_mk'`` of every candidate, and at an orientation almost all
    of that work only shows that a candidate is poor. Here each candidate ``m`` keeps,
    per contact ``i``, an *assignment*: one group ``k*`` and, for each primitive ``k'``,
    one facet ``j(k') in G_ik*``. Then

        cq_i(m) = min_k max_k' min_{j in G_ik} a_j.w'_k' <= max_k' a_j(k').w'_k',

    one dot product per primitive. The assignment is the argmin structure of an exact
    evaluation at a nearby orientation and stays tight over some 10-20 degrees, so at an
    orientation nearly every candidate is shown to be below the threshold at the cost of
    one facet. The candidates that pass get their facets renewed at the batch's central
    orientation and are screened again; the few that still pass are evaluated exactly
    (all facets), which also renews their group. The primitives are sorted by assigned
    facet, so the screen is one small matrix product per facet.

    The values are bit-identical to :meth:`OrientationEvaluator.contact_values`: exact
    evaluations are the same float32 products (BLAS gemm computes every entry the same
    way whatever the shape; the products here always have at least ``k' >= 2`` columns,
    one column could go to gemv) and minima and maxima are exact; the screens only
    decide which candidates need them, with a margin ``eps`` for rounding.

    Args:
        ev: The dense evaluator (its layout and float32 data are shared).
        subset: Candidates (rows of the surface) to screen, all by default.
    """

    def __init__(self, ev: OrientationEvaluator, subset: NDArray[np.intp] | None = None) -> None:
        self.c = ev.n_contacts
        self.kp = ev.kp
        #: The candidates screened (indices into the surface), all by default.
        self.subset = np.arange(ev.m) if subset is None else np.asarray(subset, dtype=np.intp)
        self.m = int(self.subset.size)
        self.p = self.m * self.kp
        self.n_facets = ev._facets.shape[0]
        cols = (self.subset[None, :] + ev.m * np.arange(self.kp)[:, None]).reshape(-1)
        self._wt = ev._wt if subset is None else np.ascontiguousarray(ev._wt[:, cols])
        self._rows = np.ascontiguousarray(self._wt.T)  # (P, 6), row p = k' * m + local m
        gc = ev.slots.group_contact
        #: Per contact: the facets of each of its groups ``G_ik``, and the groups padded
        #: to one size by repeating a member (a minimum is unchanged by duplicates).
        self._members = [
            [np.unique(ev._slot_index[:, q]) for q in np.flatnonzero(gc == i)]
            for i in range(self.c)
        ]
        size = max(g.size for mem in self._members for g in mem)
        self._padded = [np.array([np.resize(g, size) for g in mem]) for mem in self._members]
        self._flat = [pad.reshape(-1) for pad in self._padded]
        self._kofs = self.m * np.arange(self.kp)
        self._assign: list[NDArray[np.int16]] = []
        self._group: list[NDArray[np.intp]] = []
        self._blocks: list[tuple[NDArray, ...] | None] = [None] * self.c
        scale = float(np.abs(ev._facets).sum(axis=1).max() * np.abs(self._rows).max())
        #: Rounding margin of the screens (float32 dot products of 6 terms).
        self.eps = 1e-5 * max(1.0, scale)
        self.order = list(range(self.c))
        #: Per contact, how often each candidate was the best of an orientation.
        self.winners: list[Counter[int]] = [Counter() for _ in range(self.c)]
        self.stats = {"screened": 0, "renewed": 0, "exact": 0}

    # ------------------------------------------------------------------ exact
    def exact(
        self,
        i: int,
        rows: NDArray[np.float32],
        b: NDArray[np.intp],
        ms: NDArray[np.intp],
        assign: bool = False,
    ) -> NDArray[np.float32]:
        """cq_i of candidates ``ms`` at orientations ``rows[b]`` (pairs, ``b`` sorted), as
        the dense evaluator computes it; with ``assign``, their assignments are renewed."""
        n = ms.shape[0]
        flat = self._flat[i]
        step = max(1, EXACT_ENTRIES // (flat.size * self.kp))
        if n > step:
            return np.concatenate(
                [
                    self.exact(i, rows, b[lo : lo + step], ms[lo : lo + step], assign)
                    for lo in range(0, n, step)
                ]
            )
        kp = self.kp
        pad = self._padded[i]  # (groups, g) facets, padded by repetition
        nq, g = pad.shape
        if not n:
            return np.empty(0, dtype=np.float32)
        self.stats["exact"] += n
        # Columns primitive-major (k', n); every product has >= kp >= 2 columns: a BLAS
        # gemm, which computes every entry as the dense product does.
        w = np.take(self._wt, (ms[None, :] + self._kofs[:, None]).reshape(-1), axis=1)
        if b[0] == b[-1]:
            sc = np.take(rows[b[0]], flat, axis=0) @ w
        else:
            sc = np.empty((flat.size, kp, n), dtype=np.float32)
            w3 = w.reshape(6, kp, n)
            cut = (np.flatnonzero(b[1:] != b[:-1]) + 1).tolist()
            for s0, e0 in zip([0, *cut], [*cut, n], strict=True):
                part = np.take(rows[b[s0]], flat, axis=0) @ w3[:, :, s0:e0].reshape(6, -1)
                sc[:, :, s0:e0] = part.reshape(flat.size, kp, e0 - s0)
        sc4 = sc.reshape(nq, g, kp, n)
        gq = np.maximum.reduce(np.minimum.reduce(sc4, axis=1), axis=1)  # (groups, n)
        k = gq.argmin(axis=0)  # the binding group
        cq = np.take_along_axis(gq, k[None], axis=0)[0]
        if assign:
            slot = sc4[k, :, :, np.arange(n)].argmin(axis=1)  # (n, k')
            self._assign[i][ms[:, None] + self._kofs[None, :]] = pad[k[:, None], slot]
            self._group[i][ms] = k
            self._blocks[i] = None
        return cq

    def exact_each(self, rows: NDArray[np.float32], ms: NDArray[np.intp]) -> NDArray:
        """cq_i of candidate ``ms[i]`` at contact ``i``, for every contact, at one
        orientation's rows ``(J, 6)`` (one product)."""
        kp = self.kp
        w = np.take(self._wt, (ms[:, None] + self._kofs[None, :]).reshape(-1), axis=1)
        sc = (rows @ w).reshape(self.n_facets, self.c, kp)
        out = np.empty(self.c, dtype=np.float32)
        for i in range(self.c):
            pad = self._padded[i]
            per = np.minimum.reduce(np.take(sc[:, i], pad, axis=0), axis=1)  # (groups, k')
            out[i] = per.max(axis=1).min()
        self.stats["exact"] += self.c
        return out

    def renew(self, i: int, centre: NDArray[np.float32], prims: NDArray[np.intp]) -> None:
        """Renew the facets of primitives ``prims`` (within their candidate's group) at the
        orientation ``centre`` ``(J, 6)``."""
        self.stats["renewed"] += prims.size
        g = self._group[i][prims % self.m]
        for q in range(len(self._members[i])):
            sel = prims[g == q]
            if not sel.size:
                continue
            mem = self._members[i][q]
            am = (np.take(self._rows, sel, axis=0) @ centre[mem].T).argmin(axis=1)
            self._assign[i][sel] = mem[am]
        self._blocks[i] = None

    def initialize(self, rows: NDArray[np.float32]) -> float:
        """Assignments from an exact evaluation of every candidate at the orientation
        ``rows`` ``(J, 6)``; returns the max-min contact quality there."""
        ms = np.arange(self.m)
        b = np.zeros(self.m, dtype=np.intp)
        self._assign = [np.zeros(self.p, dtype=np.int16) for _ in range(self.c)]
        self._group = [np.zeros(self.m, dtype=np.intp) for _ in range(self.c)]
        value = np.inf
        for i in range(self.c):
            value = min(value, float(self.exact(i, rows[None], b, ms, assign=True).max()))
        return value

    # ----------------------------------------------------------------- screen
    def _sorted(self, i: int) -> tuple[NDArray, ...]:
        blocks = self._blocks[i]
        if blocks is None:
            a = self._assign[i]
            perm = np.argsort(a, kind="stable")
            fs = a[perm]
            cut = np.flatnonzero(fs[1:] != fs[:-1]) + 1
            starts = np.concatenate([[0], cut])
            ends = np.concatenate([cut, [self.p]])
            blocks = (
                fs[starts].tolist(),
                starts.tolist(),
                ends.tolist(),
                np.take(self._wt, perm, axis=1),
                perm,
            )
            self._blocks[i] = blocks
        return blocks

    def screen(
        self,
        i: int,
        rows_t: NDArray[np.float32],
        offsets: NDArray[np.float32] | None,
        cap: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """Assigned scores of contact ``i`` at orientations ``rows_t`` ``(J, n, 6)``:
        ``(n, P)`` (plus the candidate's offset), and the primitive of each column."""
        facets, starts, ends, ws, perm = self._sorted(i)
        out = np.empty((rows_t.shape[1], self.p), dtype=np.float32)
        for j, lo, hi in zip(facets, starts, ends, strict=True):
            np.matmul(rows_t[j], ws[:, lo:hi], out=out[:, lo:hi])
        if cap is not None:  # a bound of cq at every orientation
            np.minimum(out, cap[i][perm % self.m][None, :], out=out)
        if offsets is not None:
            out += offsets[i][perm % self.m][None, :]
        self.stats["screened"] += rows_t.shape[1]
        return out, perm

    def values(
        self,
        rows: NDArray[np.float32],
        floor: NDArray[np.float64],
        offsets: NDArray[np.float32] | None = None,
        centre: NDArray[np.float32] | None = None,
        bound_offsets: NDArray[np.float32] | None = None,
        cap: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``F = min_i max_m (cq_i(m) + offsets_im)`` at orientations ``rows`` ``(n, J, 6)``.

        Args:
            rows: Rotated facet rows of nearby orientations (float32, as the dense path).
            floor: ``(n,)``; values at or below it are not needed exactly.
            offsets: ``(c, M)`` added to every cq (the upper bound's slack), or ``None``.
            centre: ``(J, 6)`` rows of an orientation central to ``rows``, where the
                facets of the candidates that pass the screen are renewed.
            bound_offsets: ``(c, M)`` offsets of a second objective (with ``offsets``
                ``None``), bounded from above on the way.
            cap: ``(c, M)`` upper bounds of every cq at every orientation, or ``None``.

        Returns:
            ``value``: ``F`` exactly where it is above ``floor``, else ``-inf``;
            ``upper``: an upper bound of ``F`` everywhere;
            ``bound``: an upper bound of the second objective (``inf`` without it).
        """
        n = rows.shape[0]
        if centre is None:
            centre = rows[n // 2]
        if not self._assign:
            self.initialize(centre)
        rows_t = np.ascontiguousarray(rows.transpose(1, 0, 2))  # (J, n, 6)
        eps = self.eps
        upper = np.full(n, np.inf)
        bound = np.full(n, np.inf)
        best = np.full(n, np.inf)  # min over the contacts seen of their exact value
        live = np.ones(n, dtype=bool)  # not yet shown to be <= floor
        proved = np.zeros(self.c)
        for i in self.order:
            sel = np.flatnonzero(live)
            if not sel.size:
                break
            rt = rows_t if sel.size == n else np.ascontiguousarray(rows_t[:, sel])
            out, perm = self.screen(i, rt, offsets, cap)
            colmax = out.max(axis=1).astype(np.float64)
            upper[sel] = np.minimum(upper[sel], colmax + eps)
            if bound_offsets is not None:
                shifted = out + bound_offsets[i][perm % self.m][None, :]
                bound[sel] = np.minimum(bound[sel], shifted.max(axis=1) + eps)
            f = floor[sel]
            hit = colmax > f - eps
            live[sel[~hit]] = False
            proved[i] += np.count_nonzero(~hit)
            cols = np.flatnonzero(hit)
            if not cols.size:
                continue
            rb = sel[cols]
            thr = (f[cols] - eps).astype(np.float32)
            hot, rest = [], np.empty(cols.size)  # passed; the largest of the others
            for r, (c, t) in enumerate(zip(cols.tolist(), thr.tolist(), strict=True)):
                mask = out[c] > t
                hot.append(np.flatnonzero(mask))
                rest[r] = np.max(out[c], where=~mask, initial=-np.inf)
            hr = np.repeat(np.arange(cols.size), [h.size for h in hot])  # orientation
            hp = perm[np.concatenate(hot)]  # the primitives that passed
            # Renew the facets of the primitives that passed, at the central orientation
            # (they then stay tight for the next batches too), and screen them again
            # there: the others were below the floor already. Only the candidates that
            # still pass are evaluated exactly.
            touched = np.zeros(self.p, dtype=bool)
            touched[hp] = True
            prims = np.flatnonzero(touched)
            self.renew(i, centre, prims)
            owner = prims % self.m
            sc = np.einsum(
                "npd,pd->np",
                rows[rb][:, np.take(self._assign[i], prims), :],
                np.take(self._rows, prims, axis=0),
            )
            if cap is not None:
                np.minimum(sc, cap[i, owner][None, :], out=sc)
            if offsets is not None:
                sc += offsets[i, owner][None, :]
            was = np.zeros((cols.size, self.m), dtype=bool)
            was[hr, hp % self.m] = True
            still = np.zeros((cols.size, self.m), dtype=bool)
            sr, sp = np.nonzero(sc > thr[:, None])
            still[sr, owner[sp]] = True
            pc, pm = np.nonzero(was & still)  # pairs, sorted by orientation
            # Every candidate not evaluated exactly is below one of these.
            rest = np.maximum(rest, np.max(sc, axis=1, where=sc <= thr[:, None], initial=-np.inf))
            b = rb[pc]
            val = self.exact(i, rows, b, pm, assign=True)
            if offsets is not None:
                val = val + offsets[i, pm]
            vmax = np.full(n, -np.inf, dtype=np.float32)
            if b.size:
                first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
                vmax[b[first]] = np.maximum.reduceat(val, first)
                # The best candidate of each orientation, for later lower bounds.
                winners = pm[val == vmax[b]]
                self.winners[i].update(self.subset[winners].tolist())
            v = vmax[rb].astype(np.float64)
            # The candidates not evaluated exactly are below ``rest`` (< the floor).
            upper[rb] = np.minimum(upper[rb], np.maximum(v, rest + eps))
            above = v > floor[rb]
            best[rb[above]] = np.minimum(best[rb[above]], v[above])
            live[rb[~above]] = False
            proved[i] += np.count_nonzero(~above)
        self.order = sorted(self.order, key=lambda i: -proved[i])
        value = np.where(live, best, -np.inf)
        return value, upper, bound


def _reach(normals: NDArray[np.float64]) -> float:
    """An upper bound of ``max_{|y| = 1} min_j a_j.y`` for rows ``a_j``: the length of a
    convex combination of them (weak duality; the shortest one is the optimum)."""
    from scipy.optimize import nnls

    big = 1e3 * max(1.0, float(np.abs(normals).max()))
    a = np.vstack([normals.T, np.full(normals.shape[0], big)])
    lam, _ = nnls(a, np.r_[np.zeros(normals.shape[1]), big])
    if not lam.sum() > 0:
        lam = np.full(normals.shape[0], 1.0)
    return float(np.linalg.norm(normals.T @ (lam / lam.sum())))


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


def _batches(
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


@dataclass(eq=False)
class _Level:
    """One level of the grid search: its cells and what is known of their values.

    ``lower`` is exact wherever it is finite (the dense path: everywhere), ``ubl`` and
    ``upper`` bound the max-min contact quality and the cell bound from above (the dense
    path: both exact).
    """

    cells: Cells
    rotations: NDArray[np.float64]
    radius: float
    lower: NDArray[np.float64]
    ubl: NDArray[np.float64]
    upper: NDArray[np.float64]
    #: The largest exact cell bound of the level.
    cert: float = np.nan
    quaternions: NDArray[np.float64] | None = None


class _DenseLevels:
    """The dense evaluation of every cell (frictionless candidates: the product is thin)."""

    def __init__(self, ev: OrientationEvaluator) -> None:
        self.ev = ev
        self.floor = -np.inf

    def level(self, cells: Cells) -> _Level:
        r = cells.rotations()
        radius = float(cells.radius().max())
        split = shares(len(r), available_workers() if len(r) >= PARALLEL_CELLS else 1)
        parts = fork_map(lambda lh: self.ev.evaluate(r[lh[0] : lh[1]], radius=radius), split)
        lower = np.concatenate([p.lower for p in parts])
        upper = np.concatenate([p.upper for p in parts])
        return _Level(cells, r, radius, lower, lower, upper, float(upper.max()))

    def alive(
        self, lv: _Level, idx: NDArray[np.intp], thr: float, limit: int
    ) -> NDArray[np.bool_] | None:
        """Which cells' bounds beat ``thr`` (``None``: more than ``limit`` of them)."""
        alive = lv.upper[idx] > thr
        return None if int(np.count_nonzero(alive)) > limit else alive

    def max_upper(self, lv: _Level, idx: NDArray[np.intp]) -> float:
        return float(lv.upper[idx].max())

    def resolve(self, levels: list[_Level], floor: float) -> None:
        raise AssertionError("dense levels are exact")

    def value(self, rotation: NDArray[np.float64]) -> float:
        values = self.ev.contact_values(rotation[None])[0]  # float32; redone in float64
        return float(values.max(axis=1).min())

    def lowers(self, rotations: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.ev.evaluate(rotations).lower


class _ScreenedLevels:
    """Exact values where the search needs them, through a :class:`FrictionScreen`.

    The grid search needs the max-min contact quality exactly only for the best cells
    (the pool of orientations to refine, ranked, and the best value), the cell bound only
    against the branch-and-bound threshold and at its maximum (the certificate). Cells
    are visited in batches of neighbours; a cell's value is resolved exactly if it is
    above a running floor, the ``keep``-th best exact value so far, and otherwise only
    shown to be at most the floor. The results are those of the dense path.
    """

    def __init__(self, ev: OrientationEvaluator, keep: int) -> None:
        self.ev = ev
        self.fs = FrictionScreen(ev)
        self.keep = keep
        #: Every cell of every level is exact above this, or shown to be below it.
        self.floor = -np.inf
        self._exact: list[NDArray[np.float64]] = []
        #: ``(c, M)``: cq_i(m) <= reach_i |w'_m| at every orientation.
        groups = [np.flatnonzero(ev.slots.group_contact == i) for i in range(ev.n_contacts)]
        reach = np.array(
            [min(_reach(ev._facets[np.unique(ev._slot_index[:, q])]) for q in g) for g in groups]
        )
        w_norm = np.linalg.norm(ev.surface.wrenches, axis=2).max(axis=1)
        self._cap = reach[:, None] * w_norm[None, :] + 1e-6 * (1.0 + w_norm[None, :])
        self._cap32 = self._cap.astype(np.float32) + np.float32(1e-6)
        #: Per contact, the candidate best at the last :meth:`value`.
        self._track = np.zeros(ev.n_contacts, dtype=np.intp)
        #: The refinement's reference orientation and every candidate's bound there.
        self._ref: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def _offsets(self, radius: float) -> NDArray[np.float32]:
        ev = self.ev
        return ev.face_slack + np.float32(radius) * ev.lipschitz  # as in the dense path

    def _centre(self, lv: _Level, idx: NDArray[np.intp]) -> NDArray[np.float32]:
        if lv.quaternions is None:
            lv.quaternions = lv.cells.quaternions()
        q = lv.quaternions[idx].mean(axis=0)  # one chart: one hemisphere
        return self.ev._rotated_rows(quaternion_to_matrix(q[None] / np.linalg.norm(q)))[0]

    def _run(
        self,
        lv: _Level,
        idx: NDArray[np.intp],
        floor: float,
        offsets: NDArray | None,
        rows: NDArray[np.float32] | None = None,
        centre: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        if centre is None:
            centre = self._centre(lv, idx)
        if rows is None:
            rows = self.ev._rotated_rows(lv.rotations[idx])
        bound = None if offsets is not None else self._offsets(lv.radius)
        return self.fs.values(rows, np.full(idx.size, floor), offsets, centre, bound)

    def _record(self, values: NDArray[np.float64]) -> None:
        exact = values[np.isfinite(values)]
        if exact.size:
            self._exact.append(exact)
            every = np.concatenate(self._exact)
            if every.size >= self.keep:
                kth = float(np.partition(every, every.size - self.keep)[every.size - self.keep])
                self.floor = max(self.floor, kth)
            self._exact = [every]

    def level(self, cells: Cells) -> _Level:
        """Evaluate a level: the max-min contact quality (exact above the floor) and, on
        the same sweep, the largest cell bound exactly (``lv.cert``)."""
        r = cells.rotations()
        n = len(cells)
        lv = _Level(
            cells,
            r,
            float(cells.radius().max()),
            np.full(n, -np.inf),
            np.full(n, np.inf),
            np.full(n, np.inf),
        )
        offsets = self._offsets(lv.radius)
        batches = _batches(cells)
        if self.floor == -np.inf:
            # The first ``keep`` cells of the sweep exactly (neighbours: the refinement's
            # evaluator is cheap on them), their lowest value a floor that no more than
            # ``keep`` cells are above.
            first = np.concatenate(batches)[: self.keep]
            lv.lower[first] = lv.ubl[first] = fork_map(self.value, list(lv.rotations[first]))
            self._record(lv.lower[first])
            self.floor = float(lv.lower[first].min()) if first.size < self.keep else self.floor
        # The sweeps over contiguous shares of the batches, on two cores when there are
        # two (each share's values are exact above its own floor, its cell bounds exact
        # at its own maximum: merged, the level is as one sweep leaves it).
        jobs = [
            [batches[k] for k in range(lo, hi)]
            for lo, hi in shares(len(batches), available_workers())
        ]
        here = os.getpid()
        for part in fork_map(lambda share: self._sweep(lv, share, offsets), jobs):
            pid, idx, lower, ubl, upper, floor, exact, cert, winners = part
            lv.cert = cert if np.isnan(lv.cert) else max(lv.cert, cert)
            if pid == here:  # this process's share: already in place
                continue
            lv.lower[idx], lv.ubl[idx], lv.upper[idx] = lower, ubl, upper
            self.floor = max(self.floor, floor)
            self._record(exact)
            for i, won in enumerate(winners):
                self.fs.winners[i].update(won)
        return lv

    def _sweep(
        self, lv: _Level, batches: list[NDArray[np.intp]], offsets: NDArray[np.float32]
    ) -> tuple[Any, ...]:
        """Both sweeps of :meth:`level` over some of its batches: the max-min contact
        quality (exact above the floor) and the largest cell bound of these cells, exact.
        Returns the cells' new values, the floor, the exact values found, that bound and
        the winners."""
        found: list[NDArray[np.float64]] = []
        for batch in batches:
            budget.check("search")  # in the process that set the deadline only
            if budget.out_of_time():  # a forked worker: stop, the parent raises
                break
            idx = batch[~np.isfinite(lv.lower[batch])]
            if not idx.size:
                continue
            rows = self.ev._rotated_rows(lv.rotations[idx])
            centre = self._centre(lv, idx)
            v, ub, up = self._run(lv, idx, self.floor, None, rows, centre)
            lv.lower[idx] = np.maximum(lv.lower[idx], v)
            lv.ubl[idx] = np.minimum(lv.ubl[idx], ub)
            lv.upper[idx] = np.minimum(lv.upper[idx], up)
            self._record(v)
            found.append(v[np.isfinite(v)])
        cells = lv.cells
        share = np.concatenate(batches)
        # The largest cell bound, on a second sweep in larger batches: only candidates
        # whose slack is large can reach it (``keep``: the others are below the bound of
        # the cell evaluated first), and cells already bounded below the best are skipped.
        start = int(share[np.argmax(lv.upper[share])])
        rows = self.ev._rotated_rows(lv.rotations[start : start + 1])
        cert = float(self.fs.values(rows, np.array([-np.inf]), offsets, rows[0])[0][0])
        lv.upper[start] = cert
        keep = np.flatnonzero((offsets + self._cap > cert - self.fs.eps).any(axis=0))
        high = FrictionScreen(self.ev, keep)
        h_off = np.ascontiguousarray(offsets[:, keep])
        h_cap = np.ascontiguousarray(self._cap32[:, keep])
        chart = -1
        for batch in _batches(cells, share, edge=2 * BLOCK_EDGE):
            budget.check("search")
            if budget.out_of_time():  # a forked worker: stop, the parent raises
                break
            idx = batch[lv.upper[batch] > cert]
            if not idx.size:
                continue
            centre = self._centre(lv, idx)
            if int(cells.chart[idx[0]]) != chart:
                high.initialize(centre)
                chart = int(cells.chart[idx[0]])
            rows = self.ev._rotated_rows(lv.rotations[idx])
            hv, _, _ = high.values(rows, np.full(idx.size, cert), h_off, centre, cap=h_cap)
            exact = np.isfinite(hv)
            lv.upper[idx] = np.where(exact, hv, np.minimum(lv.upper[idx], cert))
            if exact.any():
                cert = max(cert, float(hv[exact].max()))
        every = np.concatenate(found) if found else np.empty(0)
        return (
            os.getpid(),
            share,
            lv.lower[share],
            lv.ubl[share],
            lv.upper[share],
            self.floor,
            every,
            cert,
            self.fs.winners,
        )

    def _upper_values(self, lv: _Level, idx: NDArray[np.intp], floor: float) -> NDArray:
        """Exact cell bounds of cells ``idx`` above ``floor`` (``-inf`` below)."""
        out = np.full(idx.size, -np.inf)
        pos = {int(c): k for k, c in enumerate(idx)}
        offsets = self._offsets(lv.radius)
        for batch, v, _ in self._run_batches(lv, _batches(lv.cells, idx), floor, offsets):
            out[[pos[int(c)] for c in batch]] = v
            lv.upper[batch] = np.where(np.isfinite(v), v, np.minimum(lv.upper[batch], floor))
        return out

    def _run_batches(
        self,
        lv: _Level,
        batches: list[NDArray[np.intp]],
        floor: float,
        offsets: NDArray[np.float32] | None,
    ) -> list[tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]]:
        """:meth:`_run` on each batch (``(batch, value, upper)``), on two cores when there
        are two and enough batches."""

        def run(batch: NDArray[np.intp]) -> tuple[NDArray, NDArray, NDArray]:
            v, ub, _ = self._run(lv, batch, floor, offsets)
            return batch, v, ub

        return fork_map(run, batches, None if len(batches) >= PARALLEL_BATCHES else 1)

    def _upper_floor(self, lv: _Level) -> float:
        """A lower bound of the cell bound of every cell (rotation-independent)."""
        ev = self.ev
        return float((ev.cq_floor + self._offsets(lv.radius)).max(axis=1).min()) - self.fs.eps

    def _upper_lows(self, lv: _Level, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """Lower bounds of the cell bounds of cells ``idx``: per contact, the exact
        ``cq + offset`` of the few candidates with the largest offsets."""
        fs, kp = self.fs, self.fs.kp
        offsets = self._offsets(lv.radius)
        top = np.argsort(-offsets, axis=1, kind="stable")[:, :ALIVE_CANDIDATES]  # (c, K)
        # And the candidates that were best most often in the sweep (good cq somewhere).
        won = [[m for m, _ in fs.winners[i].most_common(3 * ALIVE_CANDIDATES)] for i in range(fs.c)]
        if any(won):
            extra = np.array(
                [np.resize(w or top[i].tolist(), 3 * ALIVE_CANDIDATES) for i, w in enumerate(won)]
            )
            top = np.concatenate([top, extra], axis=1)
        w = np.take(fs._wt, (top[:, :, None] + fs._kofs[None, None, :]).reshape(-1), axis=1)
        out = np.empty(idx.size)
        for lo in range(0, idx.size, 256):
            part = idx[lo : lo + 256]
            sc = self.ev._rotated_rows(lv.rotations[part]) @ w  # (n, J, c * K * k')
            sc = sc.reshape(part.size, fs.n_facets, fs.c, top.shape[1], kp)
            low = np.full(part.size, np.inf)
            for i in range(fs.c):
                g = np.take(sc[:, :, i], fs._padded[i], axis=1)  # (n, groups, g, K, k')
                cq = np.minimum.reduce(g, axis=2).max(axis=3).min(axis=1)  # (n, K)
                low = np.minimum(low, (cq + offsets[i, top[i]][None, :]).max(axis=1))
            out[lo : lo + 256] = low
        return out

    def alive(
        self, lv: _Level, idx: NDArray[np.intp], thr: float, limit: int
    ) -> NDArray[np.bool_] | None:
        """Which cells' bounds beat ``thr``, exactly; ``None`` as soon as more than
        ``limit`` are shown to (the exact cell bounds are the expensive part)."""
        if self._upper_floor(lv) > thr:
            return None if idx.size > limit else np.ones(idx.size, dtype=bool)
        alive = lv.upper[idx] > thr  # the others are shown to be below
        sure = np.zeros(idx.size, dtype=bool)
        # Lower bounds from a few candidates, the largest upper bounds first, in chunks:
        # once more than ``limit`` cells are sure, the rest need not be looked at.
        maybe = np.flatnonzero(alive)
        maybe = maybe[np.argsort(-lv.upper[idx[maybe]], kind="stable")]
        step = ALIVE_CHUNK * available_workers()
        for lo in range(0, maybe.size, step):
            part = maybe[lo : lo + step]
            pieces = [part[a:b] for a, b in shares(part.size, available_workers())]
            lows = fork_map(lambda p: self._upper_lows(lv, idx[p]), pieces)
            sure[part] = np.concatenate(lows) > thr
            if int(np.count_nonzero(sure)) > limit:
                return None
        todo = alive & ~sure
        if todo.any():
            alive[todo] = self._upper_values(lv, idx[todo], thr) > thr
        return alive

    def max_upper(self, lv: _Level, idx: NDArray[np.intp]) -> float:
        """The largest cell bound of cells ``idx`` (not empty, the cells kept by
        :meth:`alive`): the level's largest, which is always kept."""
        return float(lv.cert)

    def resolve(self, levels: list[_Level], floor: float) -> None:
        """Make every cell exact above ``floor`` (below the current floor)."""
        for lv in levels:
            todo = np.flatnonzero(~np.isfinite(lv.lower) & (lv.ubl > floor))
            for batch, v, ub in self._run_batches(lv, _batches(lv.cells, todo), floor, None):
                lv.lower[batch] = v
                lv.ubl[batch] = np.minimum(lv.ubl[batch], ub)
        self.floor = floor

    def _screen_one(self, i: int, row: NDArray[np.float32], ms: NDArray[np.intp] | None) -> NDArray:
        """Assigned upper bounds of cq_i of candidates ``ms`` (all: ``None``) at one
        orientation's rows ``(J, 6)``."""
        fs = self.fs
        if ms is None:
            s = np.einsum("pd,pd->p", np.take(row, fs._assign[i], axis=0), fs._rows)
            return s.reshape(fs.kp, fs.m).max(axis=0)
        prims = (ms[None, :] + fs._kofs[:, None]).reshape(-1)
        s = np.einsum(
            "pd,pd->p",
            np.take(row, np.take(fs._assign[i], prims), axis=0),
            np.take(fs._rows, prims, axis=0),
        )
        return s.reshape(fs.kp, ms.size).max(axis=0)

    def _reset(self, rotation: NDArray[np.float64], row: NDArray[np.float32], lb: NDArray) -> None:
        """A new reference orientation of the refinement: every candidate's assigned bound
        there (renewed for the candidates near the best)."""
        fs = self.fs
        ub = np.empty((fs.c, fs.m))
        for i in range(fs.c):
            ub[i] = self._screen_one(i, row, None)
            near = np.flatnonzero(ub[i] > lb[i] - REFINE_WINDOW)
            if near.size:
                fs.renew(i, row, (near[None, :] + fs._kofs[:, None]).reshape(-1))
                ub[i, near] = self._screen_one(i, row, near)
        self._ref = (rotation, ub + fs.eps)

    def value(self, rotation: NDArray[np.float64]) -> float:
        """The exact (float32) max-min contact quality at one orientation (the refinement's
        objective). Per contact, the candidate best at the last call bounds the maximum
        from below; the others are bounded by their assigned bound at a reference
        orientation plus its Lipschitz change (``angle * |a| |w|``), and only those that
        could beat it are screened and then evaluated exactly. Contacts whose lower bound
        is above the minimum already found are skipped."""
        fs = self.fs
        rows = self.ev._rotated_rows(rotation[None])
        row = rows[0]
        if not fs._assign:
            fs.initialize(row)
        lb = fs.exact_each(row, self._track).astype(np.float64)
        if self._ref is None or rotation_angle(rotation, self._ref[0]) > REFINE_RESET:
            self._reset(rotation, row, lb)
        assert self._ref is not None
        d = float(rotation_angle(rotation, self._ref[0]))
        lip = self.ev.lipschitz
        value = np.inf
        for i in np.argsort(lb, kind="stable").tolist():
            if lb[i] >= value:
                continue  # V_i >= lb_i >= the minimum already found
            cand = np.flatnonzero(self._ref[1][i] + (d * 1.000001) * lip[i] > lb[i] - fs.eps)
            if cand.size > fs.m // 3:  # too far from the reference: a new one here
                self._reset(rotation, row, lb)
                d = 0.0
                cand = np.flatnonzero(self._ref[1][i] > lb[i] - fs.eps)
            cand = cand[cand != self._track[i]]
            v = float(lb[i])
            if cand.size:
                ub = self._screen_one(i, row, cand)
                keep = ub > v - fs.eps
                cand, ub = cand[keep], ub[keep]
                order = np.argsort(-ub, kind="stable")
                cand, ub = cand[order], ub[order]
                # Best bounds first: the rest cannot beat the best exact value once
                # their bounds are below it.
                while cand.size and ub[0] > v - fs.eps:
                    take = cand[:REFINE_CHUNK]
                    ex = fs.exact(i, rows, np.zeros(take.size, dtype=np.intp), take, True)
                    k = int(np.argmax(ex))
                    if ex[k] > v:
                        v = float(ex[k])
                        self._track[i] = take[k]
                    cand, ub = cand[REFINE_CHUNK:], ub[REFINE_CHUNK:]
            value = min(value, v)
        return value

    def lowers(self, rotations: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([self.value(r) for r in rotations])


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
        cells_pruned: Cells the branch and bound dropped because their bound was below
            the best value (cells left when the budget ends it are not examined).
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
    value: Callable[[NDArray[np.float64]], float],
    start: NDArray[np.float64],
    radius: float,
    iterations: int,
) -> NDArray[np.float64]:
    """Continuous local refinement (Nelder-Mead on a rotation vector) of max-min cq,
    ``value`` of an orientation (float32, as the grid; the answer is redone in float64)."""
    from scipy.optimize import minimize
    from scipy.spatial.transform import Rotation

    def rot(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return start @ Rotation.from_rotvec(x).as_matrix()

    def cost(x: NDArray[np.float64]) -> float:
        return -value(rot(x))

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
    method: str = "auto",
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
    """
    if objective not in ("quality", "area"):
        raise InvalidInputError(f"objective must be 'quality' or 'area', got {objective!r}")
    if not 0 < threshold_fraction <= 1:
        raise InvalidInputError(f"threshold_fraction must be in (0, 1], got {threshold_fraction}")
    if top_k < 1:
        raise InvalidInputError(f"top_k must be >= 1, got {top_k}")
    if method not in ("auto", "dense", "screened"):
        raise InvalidInputError(f"method must be 'auto', 'dense' or 'screened', got {method!r}")
    from planner.so3 import divisions_for_radius

    timings: dict[str, float] = {}
    threshold = threshold_fraction * ggp.quality
    ev = OrientationEvaluator(ggp, surface, threshold, face_areas)
    ev.with_area = False
    # Friction cones on both sides (many primitives, large facet groups G_ik): the dense
    # product is wide and mostly wasted, so screen instead (same results).
    if method == "screened" and ev.kp < 2:
        raise InvalidInputError("the screened method needs candidates with friction cones")
    screened = method == "screened" or (method == "auto" and ev.kp > 1 and ev.size > SCREEN_GROUP)
    impl: _DenseLevels | _ScreenedLevels = (
        _ScreenedLevels(ev, keep=4 * refine_pool * top_k) if screened else _DenseLevels(ev)
    )

    with threadpool_limits(1, user_api="blas"):  # thin products: threads only contend
        t0 = time.perf_counter()
        divisions = 1 << int(np.ceil(np.log2(divisions_for_radius(np.radians(covering_deg)))))
        cells = initial_cells(divisions)
        grid = impl.level(cells)
        radius = grid.radius
        timings["grid"] = time.perf_counter() - t0

        # Branch and bound on the quality objective: split the cells whose bound beats
        # the best.
        t0 = time.perf_counter()
        best_value = float(grid.lower.max())
        levels = [grid]
        open_lv, open_idx = grid, np.arange(len(cells))
        evaluated, pruned = len(cells), 0
        while True:
            budget.check("search")
            # The cells whose bound beats the best are split in eight, while the budget
            # lasts; when more of them may beat it than the budget can split, they stand
            # as they are (their bounds make the certificate) and are not examined.
            limit = (bnb_budget + len(cells) - evaluated) // 8
            alive = impl.alive(open_lv, open_idx, best_value - SCREEN_MARGIN, limit)
            if alive is None or int(np.count_nonzero(alive)) > limit:
                break
            pruned += int(np.count_nonzero(~alive))
            open_idx = open_idx[alive]
            if not open_idx.size:
                break
            lv = impl.level(open_lv.cells.subset(open_idx).children())
            evaluated += len(lv.cells)
            levels.append(lv)
            best_value = max(best_value, float(lv.lower.max()))
            open_lv, open_idx = lv, np.arange(len(lv.cells))
        # Open cells were never split: their bounds stand.
        open_upper = impl.max_upper(open_lv, open_idx) if open_idx.size else -np.inf
        timings["bnb"] = time.perf_counter() - t0

        # Top-k distinct orientations, refined continuously, recomputed in float64.
        t0 = time.perf_counter()
        rot_all = np.concatenate([lv.rotations for lv in levels])
        # Grid values 5-10 degrees off an optimum can rank it low (the objective is
        # steep), so a wide pool of distinct orientations gets a short refinement of the
        # contact quality, and the best of it (by the chosen objective) a long one.
        k = refine_pool * top_k
        rounds = 0
        while True:
            lower_all = np.concatenate([lv.lower for lv in levels])
            order = np.argsort(-lower_all, kind="stable")
            pool = _distinct(rot_all, order[: 200 * top_k], k, 2.0 * radius)
            # The ranking is the dense one as far as it was read: every value above the
            # floor is exact, every other one below it.
            used = order[
                : (int(np.flatnonzero(np.isin(order, pool[-1:]))[0]) + 1)
                if len(pool) == k
                else 200 * top_k
            ]
            if impl.floor == -np.inf or bool(np.all(lower_all[used] > impl.floor)):
                break
            # Resolve more cells: a floor below which about twice the cells read lie by
            # their bounds, at least a quarter of the exact values' range lower (bounds
            # crowd just below a floor), and below the values read (ties included, as
            # the dense ranking orders equal values by index).
            bound = np.where(
                np.isfinite(lower_all), lower_all, np.concatenate([lv.ubl for lv in levels])
            )
            want = min(bound.size, 2 * used.size + 64)
            floor = float(np.partition(bound, bound.size - want)[bound.size - want])
            exact = lower_all[np.isfinite(lower_all)]
            floor = min(floor, impl.floor - max(0.25 * (float(exact.max()) - impl.floor), 1e-4))
            read = lower_all[used][np.isfinite(lower_all[used])]
            if read.size:
                floor = min(floor, float(np.nextafter(read.min(), -np.inf)))
            rounds += 1
            budget.check("search")
            if rounds > RESOLVE_ROUNDS:
                floor = -np.inf  # ties at the floor: the screen is not paying off, resolve all
            impl.resolve(levels, floor)

        # The refinements are independent (the values do not depend on the evaluator's
        # caches): on two cores when there are two.
        def quick_one(i: int) -> tuple[NDArray[np.float64], float]:
            r = _refine(impl.value, rot_all[i], radius, refine_iterations // 6)
            return r, (float(impl.lowers(r[None])[0]) if objective == "quality" else np.nan)

        budget.check("search")
        quick_values = fork_map(quick_one, pool)
        quick = [r for r, _ in quick_values]
        if objective == "area":
            ev.with_area = True
            s = ev.evaluate(np.asarray(quick))
            key2 = s.area + 1e-9 * s.lower
        else:
            key2 = np.array([v for _, v in quick_values])
        kept: list[NDArray[np.float64]] = []
        for i in np.argsort(-key2, kind="stable"):
            if all(rotation_angle(quick[i], r) > radius for r in kept):
                kept.append(quick[i])
            if len(kept) == top_k:
                break
        budget.check("search")
        if objective == "quality":
            kept = fork_map(lambda r: _refine(impl.value, r, radius / 4, refine_iterations), kept)
        ev.with_area = True
        areas = ev.evaluate(np.asarray(kept)).area
    top = [_candidate(ggp, surface, r, a) for r, a in zip(kept, areas, strict=True)]
    top.sort(key=lambda c: -(c.area if objective == "area" else c.objective))
    timings["refine"] = time.perf_counter() - t0

    best = top[0]
    best64 = max(c.objective for c in top)  # the certificate is of the quality objective
    # Widened for float32 rounding.
    upper = open_upper + SCREEN_MARGIN if open_idx.size else best64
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
