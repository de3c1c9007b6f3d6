"""Evaluating the contact quality measure (paper eq. 6) fast, and exactly.

Two evaluators, both exact:

- Dense, for screening many candidate wrenches at every contact (the orientation
  search): one matrix product of candidates ``(n, d)`` with all facet groups laid out
  slot-major, then elementwise minima over contiguous blocks (:class:`FacetSlots`).
- Pruned, for the grasp bound ``Q_min`` of batches of grasps with large ``G_ik`` sets
  (friction cones give thousands of facets): facets of each group ``G_ik`` are sorted
  by ``c_j = n_j.w_ik / gamma_j`` and evaluated in growing blocks. Writing a candidate
  primitive as ``w' = w_ik + delta``, every facet ``j`` not yet evaluated has

      n_j.w' / gamma_j = c_j + a_j.delta >= c_s - R_s |delta|,

  ``a_j = n_j / gamma_j``, ``c_s`` the smallest remaining ``c_j`` and ``R_s`` the largest
  remaining ``|a_j|``. Once the running minimum is below that, it is the exact minimum.
  A grasp whose group value is already bounded below by the best ``Q_min`` found so far
  (from other groups) is dropped, and so is a primitive ``k'`` that another primitive of
  the same contact already beats. The primitive nearest ``w_ik`` nearly always attains
  the max over ``k'``, so it is solved first, and the others are screened against it
  with upper bounds from a few facets. Nothing is approximated: the result equals the
  dense one (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Score-matrix entries per block in the dense evaluators: keeps the block in cache.
CHUNK_ENTRIES = 1 << 20
#: First block of facets in the pruned evaluator; blocks then double.
FIRST_BLOCK = 24
#: Facets of the cheap first screen of the non-nearest cone edges.
SCREEN_FACETS = 6


@dataclass(frozen=True)
class FacetSlots:
    """Facet groups laid out for a fast "min over the group" after one matmul.

    Every non-empty ``G_ik`` is a *group*; groups are padded to a common size ``g`` by
    repeating a member (a min is unchanged by duplicates). ``rows`` is slot-major: row
    ``s * n_groups + q`` is slot ``s`` of group ``q``. Scores are computed as
    ``rows @ candidates.T`` ``(g * n_groups, n)``, so the minimum over a group is an
    elementwise ``np.minimum`` of ``g`` contiguous ``(n_groups, n)`` blocks: a reduction
    over a short last axis would be several times slower.

    Attributes:
        rows: Scaled normals ``n_j / gamma_j`` in slot-major order ``(g * n_groups, d)``.
        group_contact: Contact index ``i`` of each group ``(n_groups,)``, non-decreasing.
        group_primitive: Primitive index ``k`` of each group ``(n_groups,)``.
        size: Slots per group ``g``.
    """

    rows: NDArray[np.float64]
    group_contact: NDArray[np.intp]
    group_primitive: NDArray[np.intp]
    size: int

    @property
    def n_groups(self) -> int:
        return int(self.group_contact.shape[0])

    def group_minima(self, candidates: NDArray[np.floating]) -> NDArray[np.floating]:
        """``min_{j in G_q} n_j.w / gamma_j`` for candidates ``(n, d)`` -> ``(n_groups, n)``."""
        scores = self.rows.astype(candidates.dtype, copy=False) @ candidates.T
        return np.minimum.reduce(scores.reshape(self.size, self.n_groups, -1), axis=0)


@dataclass(frozen=True)
class SortedGroup:
    """One facet group ``G_ik`` sorted for the pruned evaluator.

    Attributes:
        contact: Contact index ``i``.
        vertex: The prototype primitive wrench ``w_ik`` ``(d,)``.
        normals: Scaled normals ``a_j = n_j / gamma_j`` of the group ``(m, d)``, sorted by
            ``c_j`` ascending.
        c: ``c_j = a_j.w_ik = b_j / gamma_j`` ``(m,)``, ascending.
        suffix_norm: ``max_{t >= s} |a_t|`` for each position ``s`` ``(m,)``.
    """

    contact: int
    vertex: NDArray[np.float64]
    normals: NDArray[np.float64]
    c: NDArray[np.float64]
    suffix_norm: NDArray[np.float64]

    @classmethod
    def build(
        cls, contact: int, vertex: NDArray[np.float64], scaled: NDArray[np.float64]
    ) -> SortedGroup:
        c = scaled @ vertex
        order = np.argsort(c, kind="stable")
        normals = scaled[order]
        norms = np.linalg.norm(normals, axis=1)
        suffix = np.maximum.accumulate(norms[::-1])[::-1]
        return cls(contact, vertex, np.ascontiguousarray(normals), c[order], suffix)

    def head(self, columns: NDArray[np.float64]) -> NDArray[np.float64]:
        """Minimum over the first block of facets for candidate columns ``(d, r)``: an
        upper bound of each row's minimum over the whole group."""
        return np.minimum.reduce(self.normals[:FIRST_BLOCK] @ columns, axis=0)

    def value(
        self,
        flat: NDArray[np.float64],
        squares: NDArray[np.float64],
        n: int,
        cutoff: NDArray[np.float64],
        head: NDArray[np.float64],
        floor: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``max_k' min_{j in G} a_j.w'_k'`` for ``N`` candidate contacts.

        Args:
            flat: Their primitives, primitive-major ``(k' * N, d)`` (maxima over ``k'``
                are then over a leading axis).
            squares: ``|w|^2`` of those rows ``(k' * N,)``.
            n: ``N``.
            cutoff: ``(N,)``; values at or above it are not needed exactly.
            head: :meth:`head` of the rows ``(k' * N,)``.
            floor: ``(N,)`` or ``None``: a row whose value is at most ``floor`` is not
                needed exactly (another primitive is known to do at least as well).

        Returns:
            ``(N,)``: exact wherever below ``cutoff`` and above ``floor``; at or above
            ``cutoff``, some value >= cutoff; at or below ``floor``, some value <= it.
        """
        kp = flat.shape[0] // n
        owner = np.tile(np.arange(n), kp)
        # |w - w_ik| from |w|^2 - 2 w.w_ik + |w_ik|^2: one matrix-vector product.
        dist2 = squares - 2.0 * (flat @ self.vertex) + float(self.vertex @ self.vertex)
        dist = np.sqrt(np.maximum(dist2, 0.0))
        run = head.copy()
        lower = np.full(n * kp, -np.inf)  # lower bound of each row's exact value
        dropped = np.zeros(n, dtype=bool)  # grasps whose group value is >= cutoff
        rows = np.arange(n * kp)
        pos, size, m = min(FIRST_BLOCK, self.c.shape[0]), 2 * FIRST_BLOCK, self.c.shape[0]
        while True:
            if pos >= m:
                lower[rows] = run[rows]
                break
            lb = np.minimum(run[rows], self.c[pos] - self.suffix_norm[pos] * dist[rows])
            lower[rows] = lb
            best_lower = np.maximum.reduce(lower.reshape(kp, n), axis=0)  # value >= this
            dropped |= best_lower >= cutoff
            own = owner[rows]
            keep = (run[rows] > lb) & ~dropped[own] & (run[rows] > best_lower[own])
            if floor is not None:
                keep &= run[rows] > floor[own]
            rows = rows[keep]
            if not rows.size:
                break
            hi = min(m, pos + size)
            # (block, rows): the min over the block is elementwise over contiguous rows.
            scores = self.normals[pos:hi] @ flat[rows].T
            run[rows] = np.minimum(run[rows], np.minimum.reduce(scores, axis=0))
            pos, size = hi, size * 2
        out = np.maximum.reduce(run.reshape(kp, n), axis=0)
        out[dropped] = np.inf
        return out


def sorted_groups(
    scaled: NDArray[np.float64], membership: NDArray[np.bool_], wrenches: NDArray[np.float64]
) -> list[SortedGroup]:
    """Every non-empty ``G_ik`` as a :class:`SortedGroup`, most binding first."""
    c, k, _ = membership.shape
    groups = [
        SortedGroup.build(i, wrenches[i, kk], scaled[membership[i, kk]])
        for i in range(c)
        for kk in range(k)
        if membership[i, kk].any()
    ]
    return sorted(groups, key=lambda g: float(g.c[0]))


def pruned_lower_bounds(
    groups: list[SortedGroup], grasps: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact ``Q_min`` of grasps ``(N, c, k', d)`` by the pruned evaluator."""
    n, c, kp, d = grasps.shape
    best = np.full(n, np.inf)
    # Per contact, once: primitive-major rows and their squared norms.
    flats = [np.ascontiguousarray(_primitive_major(grasps[:, i])) for i in range(c)]
    squares = [np.einsum("rd,rd->r", f, f) for f in flats]
    grasp_ids = np.arange(n)
    for g in groups:  # most binding first, so ``best`` falls fast
        flat, sq = flats[g.contact], squares[g.contact]
        # The primitive nearest to w_ik nearly always attains the max over k': solve it
        # first (exactly below ``best``), then only the other primitives that can beat it.
        dist2 = (sq - 2.0 * (flat @ g.vertex)).reshape(kp, n)
        near = np.argmin(dist2, axis=0) * n + grasp_ids
        sub = flat[near]
        f_near = g.value(sub, sq[near], n, best, g.head(np.ascontiguousarray(sub.T)))
        value = f_near
        if kp > 1:
            alive = np.flatnonzero(np.isfinite(f_near))  # inf: cannot lower Q_min
            rows = (np.arange(kp)[:, None] * n + alive[None, :]).reshape(-1)
            owner = np.tile(alive, kp)
            keep = rows != np.tile(near[alive], kp)
            rows, owner = rows[keep], owner[keep]
            if rows.size:  # upper bounds from a few facets first: most rows stop here
                sub = flat[rows]
                ub = np.minimum.reduce(g.normals[:SCREEN_FACETS] @ sub.T, axis=0)
                keep = ub > f_near[owner]
                rows, owner, sub = rows[keep], owner[keep], sub[keep]
            if rows.size:
                head = g.head(np.ascontiguousarray(sub.T))
                keep = head > f_near[owner]
                rows, owner, sub, head = rows[keep], owner[keep], sub[keep], head[keep]
            if rows.size:
                f_far = g.value(sub, sq[rows], rows.size, best[owner], head, floor=f_near[owner])
                value = f_near.copy()
                np.maximum.at(value, owner, f_far)
        np.minimum(best, value, out=best)
    return best


def make_slots(
    scaled: NDArray[np.float64], membership: NDArray[np.bool_], contact_offset: int = 0
) -> FacetSlots:
    """The groups ``G_ik`` of ``membership`` ``(c, k, J)`` in the :class:`FacetSlots` layout."""
    c, k, _ = membership.shape
    groups = [
        (i + contact_offset, kk, np.flatnonzero(membership[i, kk]))
        for i in range(c)
        for kk in range(k)
        if membership[i, kk].any()
    ]
    d = scaled.shape[1]
    if not groups:  # no wrench of these contacts lies on a facet: unconstrained
        return FacetSlots(np.zeros((0, d)), np.zeros(0, np.intp), np.zeros(0, np.intp), 0)
    size = max(g[2].size for g in groups)
    index = np.array([np.resize(g[2], size) for g in groups])  # (n_groups, g), padded
    return FacetSlots(
        rows=np.ascontiguousarray(scaled[index.T.reshape(-1)]),
        group_contact=np.array([g[0] for g in groups], dtype=np.intp),
        group_primitive=np.array([g[1] for g in groups], dtype=np.intp),
        size=size,
    )


def _chunk(slots: FacetSlots, kp: int) -> int:
    """Candidates per block so that a block's score matrix has ~``CHUNK_ENTRIES`` entries."""
    return max(256, CHUNK_ENTRIES // max(1, slots.rows.shape[0] * kp))


def _primitive_major(cand: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, k', d)`` -> ``(k' * n, d)`` so that per-primitive blocks are contiguous."""
    return cand.transpose(1, 0, 2).reshape(-1, cand.shape[2])


def best_over_groups(slots: FacetSlots, cand: NDArray[np.float64]) -> NDArray[np.float64]:
    """``min_groups max_k' min_{j in group}`` for one contact's candidates ``(n, k', d)``."""
    n, kp, _ = cand.shape
    out = np.full(n, np.inf)
    if slots.n_groups == 0:
        return out
    step = _chunk(slots, kp)
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        minima = slots.group_minima(_primitive_major(cand[lo:hi]))  # (groups, k' * rows)
        best = np.maximum.reduce(minima.reshape(slots.n_groups, kp, hi - lo), axis=1)
        out[lo:hi] = np.minimum.reduce(best, axis=0)
    return out


def qualities_from_slots(
    slots: FacetSlots, cand: NDArray[np.float64], n_contacts: int
) -> NDArray[np.float64]:
    """cq of candidates ``(n, k', d)`` at every contact -> ``(n, c)``.

    Groups are stored contact-major, so the min over a contact's groups is one
    ``np.minimum.reduceat`` over contiguous rows (skipped when every contact has a
    single group, as for frictionless prototypes). The result is the transpose of a
    contact-major ``(c, n)`` array, so no copy is made to return it.
    """
    n, kp, _ = cand.shape
    out = np.full((n_contacts, n), np.inf)
    present, starts = np.unique(slots.group_contact, return_index=True)
    single = slots.n_groups == present.size
    every = single and present.size == n_contacts
    step = _chunk(slots, kp)
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        minima = slots.group_minima(_primitive_major(cand[lo:hi]))  # (groups, k' * rows)
        if kp > 1:
            minima = np.maximum.reduce(minima.reshape(slots.n_groups, kp, hi - lo), axis=1)
        if not single:
            minima = np.minimum.reduceat(minima, starts, axis=0)
        if every:
            out[:, lo:hi] = minima
        elif present.size:
            out[present, lo:hi] = minima
    return out.T
