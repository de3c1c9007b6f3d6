"""Exact values of (orientation, candidate) pairs at one contact, for the friction screen.

The screen (:class:`planner.search.screen.FrictionScreen`) leaves a few pairs it cannot
rule out; here they are bounded over every facet group with one assigned facet per group
and primitive, then evaluated in their assigned group and, if still above the threshold,
over every group, stopping as soon as one group shows a pair to be below. Exact values
are the dense evaluator's float32 products (the same BLAS gemm), minima and maxima exact.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from numpy.typing import NDArray

#: Score-matrix entries per chunk of an exact evaluation.
EXACT_ENTRIES = 1 << 21
#: Ranks (by bound) of the candidates evaluated in each round of a witness search.
WITNESS_ROUNDS = ((0, 2), (2, 8), (8, 32), (32, 128), (128, 1 << 62))
#: Pairs bounded at a time over every group.
BOUND_PAIRS = 4096


class PairValues:
    """The pair evaluations of :class:`planner.search.screen.FrictionScreen` (a base
    class: the screen sets these attributes).

    Attributes:
        m: Candidates screened; ``kp``: primitives per candidate.
        eps: Rounding margin of a 6-term float32 dot product.
    """

    m: int
    kp: int
    eps: float
    subset: NDArray[np.intp]
    stats: dict[str, int]
    winners: list[Counter[int]]
    _wt: NDArray[np.float32]
    _rows: NDArray[np.float32]
    _kofs: NDArray[np.intp]
    _padded: list[NDArray[np.intp]]
    _assign: list[NDArray[np.int16]]
    _gassign: list[NDArray[np.int16]]
    _group: list[NDArray[np.intp]]
    _blocks: list[tuple[NDArray, ...] | None]

    def _witnesses(
        self,
        i: int,
        rows: NDArray[np.float32],
        rb: NDArray[np.intp],
        pc: NDArray[np.intp],
        pm: NDArray[np.intp],
        owner: NDArray[np.intp],
        sc: NDArray[np.float32],
        thr: NDArray[np.float32],
        offsets: NDArray[np.float32] | None,
        floor: NDArray[np.float64],
    ) -> NDArray[np.float32]:
        """Per orientation (``(n,)``, at ``rb``): an exact ``cq_i + offset`` above
        ``floor`` of one of the candidates ``pm`` (pairs ``(pc, pm)``, ``pc`` indexing
        ``rb``), or else the largest of their bounds (all at most ``thr``). Candidates are
        evaluated in rounds, best bounds (``sc``, the primitives ``owner``'s) first; an
        orientation stops at its first witness."""
        vmax = np.full(rows.shape[0], -np.inf, dtype=np.float32)
        if not pc.size:
            return vmax
        # Each candidate's bound: the largest of its primitives'.
        by = np.argsort(owner, kind="stable")
        ow = owner[by]
        starts = np.flatnonzero(np.r_[True, ow[1:] != ow[:-1]])
        cand = np.full((rb.size, self.m), -np.inf, dtype=np.float32)
        cand[:, ow[starts]] = np.maximum.reduceat(sc[:, by], starts, axis=1)
        key = cand[pc, pm]
        order = np.lexsort((-key, pc))
        pc, pm = pc[order], pm[order]
        first = np.flatnonzero(np.r_[True, pc[1:] != pc[:-1]])
        rank = np.arange(pc.size) - np.repeat(first, np.diff(np.r_[first, pc.size]))
        open_ = np.ones(rb.size, dtype=bool)
        for lo, hi in WITNESS_ROUNDS:
            take = np.flatnonzero((rank >= lo) & (rank < hi) & open_[pc])
            if not take.size:
                if not open_.any() or lo > rank.max():
                    break
                continue
            b = rb[pc[take]]
            val = self._exact_above(i, rows, b, pm[take], thr[pc[take]], offsets)
            np.maximum.at(vmax, b, val)
            open_[pc[take]] &= ~(vmax[b] > floor[b])
        return vmax

    def _assigned_group(
        self, i: int, rows: NDArray[np.float32], b: NDArray[np.intp], ms: NDArray[np.intp]
    ) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """Each candidate's value in its assigned group at its orientation,
        ``max_k' min_{j in G_ik} a_j.w'_k'`` (>= cq_i), and each primitive's facet
        there ``(n, k')``: one group's facets instead of all of them. Pairs ``(b, ms)``
        sorted by orientation ``b``; one product per group and orientation."""
        pad = self._padded[i]
        kp, n = self.kp, ms.size
        k = self._group[i][ms]
        value = np.empty(n, dtype=np.float32)
        facet = np.empty((n, kp), dtype=np.intp)
        cut = np.flatnonzero(np.r_[True, b[1:] != b[:-1], True])
        for s0, e0 in zip(cut[:-1].tolist(), cut[1:].tolist(), strict=True):
            ks = k[s0:e0]
            for q in np.unique(ks).tolist():
                sel = s0 + np.flatnonzero(ks == q)
                cols = (ms[sel][None, :] + self._kofs[:, None]).reshape(-1)  # k'-major
                sc = np.take(rows[b[s0]], pad[q], axis=0) @ np.take(self._wt, cols, axis=1)
                sc = sc.reshape(pad.shape[1], kp, sel.size)
                value[sel] = sc.min(axis=0).max(axis=0)
                facet[sel] = pad[q][sc.argmin(axis=0)].T
                self._gassign[i][q, cols.reshape(kp, -1).T] = facet[sel]
        return value, facet

    def _exact_above(
        self,
        i: int,
        rows: NDArray[np.float32],
        b: NDArray[np.intp],
        ms: NDArray[np.intp],
        thr: NDArray[np.float32],
        offsets: NDArray[np.float32] | None,
    ) -> NDArray[np.float32]:
        """``cq_i + offset`` of the pairs ``(b, ms)`` where it is above ``thr``, exactly;
        elsewhere an upper bound of it that is at most ``thr``. The assigned group alone
        shows most pairs to be below (their assignment is renewed there); the others are
        evaluated exactly over every group."""
        off = offsets[i, ms] if offsets is not None else np.float32(0.0)
        # A bound over every group, one facet per group and primitive: most pairs are
        # shown below by it (with the rounding margin, so the bound returned is <= thr).
        coarse = self._groups_bound(i, rows, b, ms) + off + np.float32(self.eps)
        out = coarse.copy()
        todo = np.flatnonzero(coarse > thr)
        if todo.size:
            out[todo] = self._exact_assigned(
                i, rows, b[todo], ms[todo], thr[todo], off[todo] if offsets is not None else off
            )
        return out

    def _groups_bound(
        self, i: int, rows: NDArray[np.float32], b: NDArray[np.intp], ms: NDArray[np.intp]
    ) -> NDArray[np.float32]:
        """``min_q max_k' a_j(q,k').w'_k'`` of the pairs ``(b, ms)``, each primitive's
        facet ``j(q, k')`` of every group ``q`` its last argmin: ``>= cq_i`` up to the
        rounding of a 6-term dot product (``eps``)."""
        out = np.empty(ms.size, dtype=np.float32)
        for lo in range(0, ms.size, BOUND_PAIRS):
            cols = ms[lo : lo + BOUND_PAIRS, None] + self._kofs[None, :]  # (n, k')
            fac = self._gassign[i][:, cols]  # (groups, n, k')
            a = rows[b[None, lo : lo + BOUND_PAIRS, None], fac]  # (groups, n, k', 6)
            s = np.einsum("qnkd,nkd->qnk", a, self._rows[cols])
            out[lo : lo + BOUND_PAIRS] = s.max(axis=2).min(axis=0)
        return out

    def _exact_assigned(
        self,
        i: int,
        rows: NDArray[np.float32],
        b: NDArray[np.intp],
        ms: NDArray[np.intp],
        thr: NDArray[np.float32],
        off: NDArray[np.float32] | np.float32,
    ) -> NDArray[np.float32]:
        """:meth:`_exact_above` past the bound over every group: the assigned group, then
        every group."""
        value, facet = self._assigned_group(i, rows, b, ms)
        value = value + off
        below = value <= thr
        shown = ms[below]
        if shown.size:
            self._assign[i][shown[:, None] + self._kofs[None, :]] = facet[below]
            self._blocks[i] = None
        rest = np.flatnonzero(~below)
        if rest.size:
            value[rest] = self._groups_above(
                i, rows, b[rest], ms[rest], thr[rest], off_at(off, rest)
            )
        return value

    def _groups_above(
        self,
        i: int,
        rows: NDArray[np.float32],
        b: NDArray[np.intp],
        ms: NDArray[np.intp],
        thr: NDArray[np.float32],
        off: NDArray[np.float32] | np.float32,
    ) -> NDArray[np.float32]:
        """``cq_i + off`` of the pairs ``(b, ms)`` (sorted by ``b``) over every group,
        group by group: exact where above ``thr``; a pair is dropped as soon as one group
        shows it to be at most ``thr`` (then that group's value, an upper bound). The
        assignments are renewed: the binding group (its first minimum, as :meth:`exact`),
        or the group that showed the pair to be below."""
        n, kp = ms.size, self.kp
        value = np.full(n, np.inf, dtype=np.float32)
        group = np.zeros(n, dtype=np.intp)
        facet = np.zeros((n, kp), dtype=np.intp)
        live = np.arange(n)
        for q in range(self._padded[i].shape[0]):
            gv, gf = self._group_values(i, q, rows, b[live], ms[live])
            self._gassign[i][q, ms[live][:, None] + self._kofs[None, :]] = gf
            better = gv < value[live]
            up = live[better]
            value[up], group[up], facet[up] = gv[better], q, gf[better]
            live = live[~(value[live] + off_at(off, live) <= thr[live])]
            if not live.size:
                break
        self.stats["exact"] += n
        self._assign[i][ms[:, None] + self._kofs[None, :]] = facet
        self._group[i][ms] = group
        self._blocks[i] = None
        return value + off

    def _group_values(
        self, i: int, q: int, rows: NDArray[np.float32], b: NDArray[np.intp], ms: NDArray[np.intp]
    ) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """``max_k' min_{j in G_iq} a_j.w'_k'`` of the pairs ``(b, ms)`` (sorted by
        ``b``) and each primitive's facet of the minimum ``(n, k')``."""
        pad = self._padded[i][q]
        kp, n = self.kp, ms.size
        value = np.empty(n, dtype=np.float32)
        facet = np.empty((n, kp), dtype=np.intp)
        step = max(1, EXACT_ENTRIES // (pad.size * kp))
        cut = np.flatnonzero(np.r_[True, b[1:] != b[:-1], True]).tolist() if n else [0]
        for s0, e0 in zip(cut[:-1], cut[1:], strict=True):
            a = np.take(rows[b[s0]], pad, axis=0)
            for lo in range(s0, e0, step):
                hi = min(e0, lo + step)
                cols = (ms[lo:hi][None, :] + self._kofs[:, None]).reshape(-1)  # k'-major
                sc = (a @ np.take(self._wt, cols, axis=1)).reshape(pad.size, kp, hi - lo)
                value[lo:hi] = np.maximum.reduce(np.minimum.reduce(sc, axis=0), axis=0)
                facet[lo:hi] = pad[sc.argmin(axis=0)].T
        return value, facet


def off_at(off: NDArray[np.float32] | np.float32, at: NDArray[np.intp]) -> NDArray | np.float32:
    """``off[at]`` for per-pair offsets, ``off`` for one."""
    return off[at] if isinstance(off, np.ndarray) and off.ndim else off
