"""Screened levels: exact values only where the search reads them (friction cones).

The grid search needs the max-min contact quality exactly only for the best cells, and
the cell bound only against the branch-and-bound threshold and at its maximum (the
certificate). :class:`ScreenedLevels` follows :class:`planner.search.levels.LevelEvaluator`
through a :class:`planner.search.screen.FrictionScreen`; its answers are the dense ones.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.parallel import available_workers, fork_map, shares
from planner.search.batching import BLOCK_EDGE
from planner.search.batching import batches as neighbour_batches
from planner.search.evaluator import OrientationEvaluator
from planner.search.levels import Level
from planner.search.screen import FrictionScreen
from planner.so3 import Cells, quaternion_to_matrix

#: Batches of screened cells below which they are evaluated in this process.
PARALLEL_BATCHES = 8
#: Refinement: candidates evaluated exactly at a time, best bounds first.
REFINE_CHUNK = 8
#: Candidates per contact whose exact values bound the cell bound from below.
ALIVE_CANDIDATES = 8
#: Cells whose lower bounds are computed at a time (the branch and bound stops early).
ALIVE_CHUNK = 64


def reach(normals: NDArray[np.float64]) -> float:
    """An upper bound of ``max_{|y| = 1} min_j a_j.y`` for rows ``a_j``: the length of a
    convex combination of them (weak duality; the shortest one is the optimum)."""
    from scipy.optimize import nnls

    big = 1e3 * max(1.0, float(np.abs(normals).max()))
    a = np.vstack([normals.T, np.full(normals.shape[0], big)])
    lam, _ = nnls(a, np.r_[np.zeros(normals.shape[1]), big])
    if not lam.sum() > 0:
        lam = np.full(normals.shape[0], 1.0)
    return float(np.linalg.norm(normals.T @ (lam / lam.sum())))


class ScreenedLevels:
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
        reaches = np.array(
            [min(reach(ev.facets[np.unique(ev.slot_index[:, q])]) for q in g) for g in groups]
        )
        w_norm = np.linalg.norm(ev.surface.wrenches, axis=2).max(axis=1)
        self._cap = reaches[:, None] * w_norm[None, :] + 1e-6 * (1.0 + w_norm[None, :])
        self._cap32 = self._cap.astype(np.float32) + np.float32(1e-6)
        #: Per contact, the candidate best at the last :meth:`value`.
        self._track = np.zeros(ev.n_contacts, dtype=np.intp)

    def _offsets(self, radius: float) -> NDArray[np.float32]:
        ev = self.ev
        return ev.face_slack + np.float32(radius) * ev.lipschitz  # as in the dense path

    def _centre(self, lv: Level, idx: NDArray[np.intp]) -> NDArray[np.float32]:
        if lv.quaternions is None:
            lv.quaternions = lv.cells.quaternions()
        q = lv.quaternions[idx].mean(axis=0)  # one chart: one hemisphere
        return self.ev.rotated_rows(quaternion_to_matrix(q[None] / np.linalg.norm(q)))[0]

    def _run(
        self,
        lv: Level,
        idx: NDArray[np.intp],
        floor: float,
        offsets: NDArray | None,
        rows: NDArray[np.float32] | None = None,
        centre: NDArray[np.float32] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        if centre is None:
            centre = self._centre(lv, idx)
        if rows is None:
            rows = self.ev.rotated_rows(lv.rotations[idx])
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

    def level(self, cells: Cells) -> Level:
        """Evaluate a level: the max-min contact quality (exact above the floor) and, on
        the same sweep, the largest cell bound exactly (``lv.cert``)."""
        r = cells.rotations()
        n = len(cells)
        lv = Level(
            cells,
            r,
            float(cells.radius().max()),
            np.full(n, -np.inf),
            np.full(n, np.inf),
            np.full(n, np.inf),
        )
        offsets = self._offsets(lv.radius)
        batches = neighbour_batches(cells)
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
        self, lv: Level, batches: list[NDArray[np.intp]], offsets: NDArray[np.float32]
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
            rows = self.ev.rotated_rows(lv.rotations[idx])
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
        rows = self.ev.rotated_rows(lv.rotations[start : start + 1])
        cert = float(self.fs.values(rows, np.array([-np.inf]), offsets, rows[0])[0][0])
        lv.upper[start] = cert
        keep = np.flatnonzero((offsets + self._cap > cert - self.fs.eps).any(axis=0))
        high = FrictionScreen(self.ev, keep)
        h_off = np.ascontiguousarray(offsets[:, keep])
        h_cap = np.ascontiguousarray(self._cap32[:, keep])
        chart = -1
        for batch in neighbour_batches(cells, share, edge=2 * BLOCK_EDGE):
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
            rows = self.ev.rotated_rows(lv.rotations[idx])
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

    def _upper_values(self, lv: Level, idx: NDArray[np.intp], floor: float) -> NDArray:
        """Exact cell bounds of cells ``idx`` above ``floor`` (``-inf`` below)."""
        out = np.full(idx.size, -np.inf)
        pos = {int(c): k for k, c in enumerate(idx)}
        offsets = self._offsets(lv.radius)
        for batch, v, _ in self._run_batches(lv, neighbour_batches(lv.cells, idx), floor, offsets):
            out[[pos[int(c)] for c in batch]] = v
            lv.upper[batch] = np.where(np.isfinite(v), v, np.minimum(lv.upper[batch], floor))
        return out

    def _run_batches(
        self,
        lv: Level,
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

    def _upper_floor(self, lv: Level) -> float:
        """A lower bound of the cell bound of every cell (rotation-independent)."""
        ev = self.ev
        return float((ev.cq_floor + self._offsets(lv.radius)).max(axis=1).min()) - self.fs.eps

    def _upper_lows(self, lv: Level, idx: NDArray[np.intp]) -> NDArray[np.float64]:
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
            sc = self.ev.rotated_rows(lv.rotations[part]) @ w  # (n, J, c * K * k')
            sc = sc.reshape(part.size, fs.n_facets, fs.c, top.shape[1], kp)
            low = np.full(part.size, np.inf)
            for i in range(fs.c):
                g = np.take(sc[:, :, i], fs._padded[i], axis=1)  # (n, groups, g, K, k')
                cq = np.minimum.reduce(g, axis=2).max(axis=3).min(axis=1)  # (n, K)
                low = np.minimum(low, (cq + offsets[i, top[i]][None, :]).max(axis=1))
            out[lo : lo + 256] = low
        return out

    def alive(
        self, lv: Level, idx: NDArray[np.intp], thr: float, limit: int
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

    def max_upper(self, lv: Level, idx: NDArray[np.intp]) -> float:
        """The largest cell bound of cells ``idx`` (not empty, the cells kept by
        :meth:`alive`): the level's largest, which is always kept."""
        return float(lv.cert)

    def resolve(self, levels: list[Level], floor: float) -> None:
        """Make every cell exact above ``floor`` (below the current floor)."""
        for lv in levels:
            todo = np.flatnonzero(~np.isfinite(lv.lower) & (lv.ubl > floor))
            for batch, v, ub in self._run_batches(
                lv, neighbour_batches(lv.cells, todo), floor, None
            ):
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

    def value(self, rotation: NDArray[np.float64]) -> float:
        """The exact (float32) max-min contact quality at one orientation (the refinement's
        objective). Per contact, the candidate best at the last call bounds the maximum
        from below; every other candidate is bounded by its assigned facets here, and the
        ones that could beat it get their facets renewed here (the refinement moves a
        little at a time: few do), are screened again and then evaluated exactly, best
        bounds first. Contacts whose lower bound is above the minimum already found are
        skipped."""
        fs = self.fs
        rows = self.ev.rotated_rows(rotation[None])
        row = rows[0]
        if not fs._assign:
            fs.initialize(row)
        lb = fs.exact_each(row, self._track).astype(np.float64)
        value = np.inf
        for i in np.argsort(lb, kind="stable").tolist():
            if lb[i] >= value:
                continue  # V_i >= lb_i >= the minimum already found
            v = float(lb[i])
            ub = self._screen_one(i, row, None)
            cand = np.flatnonzero(ub > v - fs.eps)
            cand = cand[cand != self._track[i]]
            ub = ub[cand]
            if cand.size > REFINE_CHUNK:  # renew their facets here, screen them again
                fs.renew(i, row, (cand[None, :] + fs._kofs[:, None]).reshape(-1))
                ub = self._screen_one(i, row, cand)
                keep = ub > v - fs.eps
                cand, ub = cand[keep], ub[keep]
            order = np.argsort(-ub, kind="stable")
            cand, ub = cand[order], ub[order]
            # Best bounds first: the rest cannot beat the best exact value once their
            # bounds are below it.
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
