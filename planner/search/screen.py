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
    way whatever the shape or which operand is transposed; the products here always have
    at least two rows and two columns, a single one could go to gemv) and minima and
    maxima are exact; the screens only decide which candidates need them, with a margin
    ``eps`` for rounding.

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
        # Rows primitive-major (k' n, 6) against the facets' columns (6, groups g): the
        # minima over a group's facets run along the contiguous axis. Every product has
        # at least two rows and columns: a BLAS gemm, which computes every entry as the
        # dense product does.
        w = np.take(self._rows, (ms[None, :] + self._kofs[:, None]).reshape(-1), axis=0)
        if b[0] == b[-1]:
            sc = w @ np.take(rows[b[0]], flat, axis=0).T
        else:
            sc = np.empty((kp, n, flat.size), dtype=np.float32)
            w3 = w.reshape(kp, n, 6)
            cut = (np.flatnonzero(b[1:] != b[:-1]) + 1).tolist()
            for s0, e0 in zip([0, *cut], [*cut, n], strict=True):
                part = w3[:, s0:e0].reshape(-1, 6) @ np.take(rows[b[s0]], flat, axis=0).T
                sc[:, s0:e0] = part.reshape(kp, e0 - s0, flat.size)
        sc4 = sc.reshape(kp, n, nq, g)
        gq = np.maximum.reduce(np.minimum.reduce(sc4, axis=3), axis=0)  # (n, groups)
        k = gq.argmin(axis=1)  # the binding group
        cq = gq[np.arange(n), k]
        if assign:
            slot = sc4[:, np.arange(n), k, :].argmin(axis=2).T  # (n, k')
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
            v, rest = self._passed(i, rows, out, perm, cols, rb, thr, centre, offsets, cap)
            # The candidates not evaluated exactly are below ``rest`` (< the floor).
            upper[rb] = np.minimum(upper[rb], np.maximum(v, rest + eps))
            above = v > floor[rb]
            best[rb[above]] = np.minimum(best[rb[above]], v[above])
            live[rb[~above]] = False
            proved[i] += np.count_nonzero(~above)
        self.order = sorted(self.order, key=lambda i: -proved[i])
        value = np.where(live, best, -np.inf)
        return value, upper, bound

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
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Contact ``i`` at the orientations ``rb`` (rows ``cols`` of the screen ``out``)
        whose screen passed ``thr``: the max over the candidates, exact where above
        ``thr`` (else ``-inf``), and a bound of the candidates not evaluated exactly."""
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
        val = self._exact_above(i, rows, b, pm, thr[pc], offsets)
        vmax = np.full(n, -np.inf, dtype=np.float32)
        if b.size:
            first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
            vmax[b[first]] = np.maximum.reduceat(val, first)
            # The best candidate of each orientation, for later lower bounds.
            winners = pm[val == vmax[b]]
            self.winners[i].update(self.subset[winners].tolist())
        return vmax[rb].astype(np.float64), rest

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
                at = np.take(rows[b[s0]], pad[q], axis=0).T  # (6, g)
                v, f = _min_over_facets(np.take(self._rows, cols, axis=0) @ at, kp)
                value[sel] = v
                facet[sel] = pad[q][f]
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
                i, rows, b[rest], ms[rest], thr[rest], off[rest] if offsets is not None else off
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
            at = np.take(rows[b[s0]], pad, axis=0).T  # (6, g)
            for lo in range(s0, e0, step):
                hi = min(e0, lo + step)
                cols = (ms[lo:hi][None, :] + self._kofs[:, None]).reshape(-1)  # k'-major
                v, f = _min_over_facets(np.take(self._rows, cols, axis=0) @ at, kp)
                value[lo:hi] = v
                facet[lo:hi] = pad[f]
        return value, facet


def _min_over_facets(
    sc: NDArray[np.float32], kp: int
) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
    """``max_k' min_j`` of scores ``(k' * n, g)`` (rows primitive-major, one facet per
    column) and each primitive's facet of the minimum ``(n, k')``, its first as
    ``argmin`` gives. The facets lie along the contiguous axis: a reduction there is
    several times faster than over the first axis of the ``(g, k' * n)`` product (the
    same entries, computed by BLAS as the same dot products)."""
    first = sc.argmin(axis=1)
    low = sc.reshape(-1)[first + sc.shape[1] * np.arange(sc.shape[0])].reshape(kp, -1)
    return np.maximum.reduce(low, axis=0), first.reshape(kp, -1).T


def off_at(off: NDArray[np.float32] | np.float32, at: NDArray[np.intp]) -> NDArray | np.float32:
    """``off[at]`` for per-pair offsets, ``off`` for one."""
    return off[at] if isinstance(off, np.ndarray) and off.ndim else off
