"""The friction screen: exact objective values without the dense product.

With friction cones on the candidates and a frictional prototype (facet groups of tens
or hundreds of facets) the dense product is wide and almost all of it only shows that
candidates are poor. :class:`FrictionScreen` bounds each candidate's cq with one dot
product per cone edge and evaluates exactly only the few it cannot rule out; the values
it reports are those of the dense evaluator, bit for bit.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from numpy.typing import NDArray

from planner.search.evaluator import OrientationEvaluator
from planner.search.pairs import EXACT_ENTRIES, PairValues


class FrictionScreen(PairValues):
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
        self.n_facets = ev.facets.shape[0]
        cols = (self.subset[None, :] + ev.m * np.arange(self.kp)[:, None]).reshape(-1)
        self._wt = ev.wt if subset is None else np.ascontiguousarray(ev.wt[:, cols])
        self._rows = np.ascontiguousarray(self._wt.T)  # (P, 6), row p = k' * m + local m
        gc = ev.slots.group_contact
        #: Per contact: the facets of each of its groups ``G_ik``, and the groups padded
        #: to one size by repeating a member (a minimum is unchanged by duplicates).
        self._members = [
            [np.unique(ev.slot_index[:, q]) for q in np.flatnonzero(gc == i)] for i in range(self.c)
        ]
        size = max(g.size for mem in self._members for g in mem)
        self._padded = [np.array([np.resize(g, size) for g in mem]) for mem in self._members]
        self._flat = [pad.reshape(-1) for pad in self._padded]
        self._kofs = self.m * np.arange(self.kp)
        self._assign: list[NDArray[np.int16]] = []
        #: Per contact ``(groups, P)``: a facet of each group for every primitive (the
        #: argmin where the pair was last evaluated), for a bound over every group.
        self._gassign: list[NDArray[np.int16]] = []
        self._group: list[NDArray[np.intp]] = []
        self._blocks: list[tuple[NDArray, ...] | None] = [None] * self.c
        scale = float(np.abs(ev.facets).sum(axis=1).max() * np.abs(self._rows).max())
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
            slots = sc4.argmin(axis=1)  # (groups, k', n)
            facets = pad[np.arange(nq)[:, None, None], slots]
            cols = ms[None, :] + self._kofs[:, None]  # (k', n)
            self._gassign[i][:, cols] = facets
            self._assign[i][cols] = facets[k, :, np.arange(n)].T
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
            self._gassign[i][q, sel] = mem[am]
        self._blocks[i] = None

    def initialize(self, rows: NDArray[np.float32]) -> float:
        """Assignments from an exact evaluation of every candidate at the orientation
        ``rows`` ``(J, 6)``; returns the max-min contact quality there."""
        ms = np.arange(self.m)
        b = np.zeros(self.m, dtype=np.intp)
        self._assign = [np.zeros(self.p, dtype=np.int16) for _ in range(self.c)]
        self._gassign = [
            np.repeat(np.array([g[0] for g in mem], dtype=np.int16)[:, None], self.p, axis=1)
            for mem in self._members
        ]
        self._group = [np.zeros(self.m, dtype=np.intp) for _ in range(self.c)]
        value = np.inf
        for i in range(self.c):
            value = min(value, float(self.exact(i, rows[None], b, ms, assign=True).max()))
        return value

    def adopt(self, other: FrictionScreen) -> None:
        """Start from the assignments of ``other`` (a screen of all the candidates, or
        of more), restricted to this screen's candidates."""
        full = np.arange(other.m)
        pos = np.full(int(other.subset.max()) + 1, -1)
        pos[other.subset] = full
        local = pos[self.subset]
        assert np.all(local >= 0), "adopt from a screen of more candidates"
        cols = (local[None, :] + other.m * np.arange(self.kp)[:, None]).reshape(-1)
        self._assign = [a[cols] for a in other._assign]
        self._gassign = [g[:, cols] for g in other._gassign]
        self._group = [g[local] for g in other._group]
        self._blocks = [None] * self.c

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
        *,
        witness: bool = False,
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
            witness: Only decide: ``value`` is then a lower bound of ``F`` (some
                candidate's exact value at each contact) where ``F`` may be above
                ``floor``, and ``-inf`` where it is shown not to be.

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
        live = np.ones(n, dtype=bool)  # not yet shown to be <= floor
        upper, bound = np.full(n, np.inf), np.full(n, np.inf)
        proved = np.zeros(self.c)
        extra = (offsets, cap, bound_offsets, centre)
        # First every contact decides, with one witness above the floor (not the
        # maximum): most orientations are below it at some contact, and the exact
        # maxima of the others' contacts are never read.
        low = np.full(n, np.inf)  # min over the contacts of their witness
        for i in self.order:
            self._contact(i, rows, rows_t, floor, (live, upper, bound, proved, low), extra, False)
        if witness:
            return np.where(live, low, -np.inf), upper, bound
        # Then the exact maxima of the orientations above the floor at every contact.
        best = np.full(n, np.inf)  # min over the contacts of their exact value
        for i in self.order:
            self._contact(i, rows, rows_t, floor, (live, upper, bound, proved, best), extra, True)
        self.order = sorted(self.order, key=lambda i: -proved[i])
        return np.where(live, best, -np.inf), upper, bound

    def _contact(
        self,
        i: int,
        rows: NDArray[np.float32],
        rows_t: NDArray[np.float32],
        floor: NDArray[np.float64],
        state: tuple[NDArray, ...],
        extra: tuple[NDArray[np.float32] | None, ...],
        exact: bool,
    ) -> None:
        """Contact ``i`` at the orientations still live: those shown to be at most
        ``floor`` there die; the others' maxima (``exact``), or else a witness (some
        candidate's exact value above the floor), are folded into ``acc`` (``min``). The
        ``state`` ``(live, upper, bound, proved, acc)`` is updated in place."""
        live, upper, bound, proved, acc = state
        offsets, cap, bound_offsets, centre = extra
        eps = self.eps
        sel = np.flatnonzero(live)
        if not sel.size:
            return
        n = rows.shape[0]
        rt = rows_t if sel.size == n else np.ascontiguousarray(rows_t[:, sel])
        out, perm = self.screen(i, rt, offsets, cap)
        colmax = out.max(axis=1).astype(np.float64)
        upper[sel] = np.minimum(upper[sel], colmax + eps)
        if bound_offsets is not None and not exact:
            shifted = out + bound_offsets[i][perm % self.m][None, :]
            bound[sel] = np.minimum(bound[sel], shifted.max(axis=1) + eps)
        f = floor[sel]
        hit = colmax > f - eps
        live[sel[~hit]] = False
        proved[i] += np.count_nonzero(~hit)
        cols = np.flatnonzero(hit)
        if not cols.size:
            return
        rb = sel[cols]
        thr = (f[cols] - eps).astype(np.float32)
        v, rest = self._passed(
            i, rows, out, perm, cols, rb, thr, centre, offsets, cap, None if exact else floor
        )
        above = v > floor[rb]
        # The candidates not evaluated exactly are below ``rest`` (< the floor); with a
        # witness, the others may not have been evaluated at all.
        below = rb[~above] if not exact else rb
        vb = v[~above] if not exact else v
        rb_rest = rest[~above] if not exact else rest
        upper[below] = np.minimum(upper[below], np.maximum(vb, rb_rest + eps))
        acc[rb[above]] = np.minimum(acc[rb[above]], v[above])
        live[rb[~above]] = False
        proved[i] += np.count_nonzero(~above)

    def _passed(
        self,
        i: int,
        rows: NDArray[np.float32],
        out: NDArray[np.float32],
        perm: NDArray[np.intp],
        cols: NDArray[np.intp],
        rb: NDArray[np.intp],
        thr: NDArray[np.float32],
        centre: NDArray[np.float32],
        offsets: NDArray[np.float32] | None,
        cap: NDArray[np.float32] | None,
        witness: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Contact ``i`` at the orientations ``rb`` (rows ``cols`` of the screen ``out``)
        whose screen passed ``thr``: the max over the candidates, exact where above
        ``thr`` (else ``-inf``), and a bound of the candidates not evaluated exactly.
        With ``witness`` (the floor of every orientation): where the max is above it,
        only some candidate's exact value above it (candidates best bounds first)."""
        n = rows.shape[0]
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
        if np.isfinite(thr).any():  # (every primitive passes a floor of -inf)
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
        if witness is not None:
            vmax = self._witnesses(i, rows, rb, pc, pm, owner, sc, thr, offsets, witness)
            return vmax[rb].astype(np.float64), rest
        b = rb[pc]
        val = self._exact_above(i, rows, b, pm, thr[pc], offsets)
        vmax = np.full(n, -np.inf, dtype=np.float32)
        if b.size:
            first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
            vmax[b[first]] = np.maximum.reduceat(val, first)
            # The best candidate of each orientation, for later lower bounds.
            winners = pm[val == vmax[b]]
            self.winners[i].update(self.subset[winners].tolist())
        return vmax[rb].astype(np.float64), rest
