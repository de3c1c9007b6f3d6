"""A tight upper bound of the objective over a rotation cell, facet by facet.

The cell bound of :class:`planner.search.evaluator.OrientationEvaluator` adds one
Lipschitz constant ``r max|a| max|w|`` and one face slack ``lam slack max|a_tau|`` to
every candidate's cq: sound, but a whole 20-degree cell then looks better than any
orientation is. Here every pair (facet ``a_j``, candidate primitive ``w``) gets its own
range over the cell.

Rotation: every rotation of a cell of covering radius ``r`` about the centre ``R_c`` is
``R_c R_d`` with ``R_d`` a rotation by ``theta <= r`` about a unit axis ``u``. With
``p = B(R_c)' a_j`` (the rotated row, force part ``p_f``, torque part ``p_t``) and
``w = (f, t)``, Rodrigues' formula gives exactly

    a_j.B(R)w = s0 + sin(theta) u.g + (1 - cos(theta)) [(u.p_f)(u.f) + (u.p_t)(u.t) - s0]

with ``s0 = p.w`` and ``g = f x p_f + t x p_t``. Cauchy-Schwarz bounds the bracket by
``h = |p_f||f| + |p_t||t| - s0 >= 0``, so for ``r <= pi/2``

    a_j.B(R)w <= s0 + sin(r) |g| + (1 - cos(r)) h,

(past ``pi/2``, ``sin`` is replaced by its largest value, 1),

first-order exact in the direction of ``g`` (the old constant is ``r |a||w|``).

Face pieces: a face sample stands for every point ``x`` of its piece within ``slack`` of
it, in the face's plane; the torque part is ``lam x x f``, so the score moves by
``lam (x - x_s).(f x q)`` with ``q = R' a_t``. Over the piece that is at most
``lam slack |P(f x q)|`` (``P``: projection on the face plane; edge pieces: no
projection), and ``|q - p_t| <= 2 sin(r/2) |p_t|`` over the cell.

Then ``min_i max_m min_k max_k' min_{j in G_ik}`` of the pair bounds bounds the objective
over the cell and every face and edge piece (a min of bounds bounds a min, and so on).
Float64 throughout, plus a small margin for rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.boundary import FACE, VERTEX
from planner.parallel import available_workers, fork_map
from planner.search.evaluator import SCREEN_MARGIN, OrientationEvaluator

#: Added to every pair bound: float64 rounding of the six-term products (values O(1)).
ROUNDING = 1e-9
#: Score-matrix entries per chunk of columns.
CHUNK_ENTRIES = 1 << 21
#: :meth:`CellBound.bound_above`: candidates whose pair bounds are taken at a time,
#: largest Lipschitz bounds first (the chunks double).
FIRST_CHUNK = 64
#: Cells below which :meth:`CellBound.bounds_above` works in this process.
PARALLEL_CELLS = 16
#: :meth:`CellBound.bounds_above`'s blocks of cells (a running floor in each).
RUNNING_BLOCK = 64
#: :meth:`CellBound.work`'s fixed cost of a cell [ns of this machine].
CELL_OVERHEAD = 1e6
#: Relative margin on the evaluator's float32 slack and Lipschitz constants.
CONSTANT_MARGIN = 1e-6


def cell_work(ev: OrientationEvaluator) -> float:
    """About how long :meth:`CellBound.bound_above` takes on one cell of ``ev``, in ns of
    this machine (a model: an overhead, the dense product and the per-slot minima); it
    needs no :class:`CellBound`, so a search that cannot afford the pass builds none."""
    return CELL_OVERHEAD + ev.kp * ev.m * (ev.facets.shape[0] + ev.size * ev.n_groups)


class CellBound:
    """Pair-wise cell bounds of one evaluator's candidates.

    Args:
        ev: The evaluator (its facets, candidates and facet groups).
        rotation_term: Include the rotation's spread (``False`` only to show, in a test,
            that the bound is then unsound).
        pieces: Bound every point of the face and edge pieces (``False``: the sampled
            contacts only).
    """

    def __init__(
        self, ev: OrientationEvaluator, *, rotation_term: bool = True, pieces: bool = True
    ) -> None:
        self.ev = ev
        self.rotation_term = rotation_term
        s = ev.surface
        w = ev.wt64  # (6, P), column k' * M + m
        self._w = w
        self._f, self._t = w[:3], w[3:]
        self._fn = np.linalg.norm(self._f, axis=0)
        self._tn = np.linalg.norm(self._t, axis=0)
        m = ev.m
        normal = np.tile(s.normals.T, (1, ev.kp))  # (3, P)
        self._nxf = np.cross(normal.T, self._f.T).T  # (3, P)
        kind = np.tile(s.kind, ev.kp)
        #: Per column: lam * slack of its piece (0 at vertices), and whether it is a face.
        self._reach = s.torque_scale * np.tile(s.slack, ev.kp) * (kind != VERTEX) * pieces
        self._face = kind == FACE
        self._m = m
        # The evaluator's per-candidate offsets (float32 constants, widened), float64.
        widen = 1.0 + CONSTANT_MARGIN
        self._slack = ev.face_slack.astype(np.float64) * (widen * pieces)
        self._lip = ev.lipschitz.astype(np.float64) * widen
        # Per contact: the facets its groups use, and each slot's index into them.
        ends = [*ev.group_starts[1:].tolist(), ev.n_groups]
        self._contacts = []
        for lo, hi in zip(ev.group_starts.tolist(), ends, strict=True):
            used, local = np.unique(ev.slot_index[:, lo:hi], return_inverse=True)
            self._contacts.append((used, local.reshape(ev.size, hi - lo)))

    def pair_bounds(
        self, rows: NDArray[np.float64], radius: float, cols: slice = slice(None)
    ) -> NDArray[np.float64]:
        """Upper bounds ``(J, P)`` of every ``a_j.B(R)w(x)`` over the cell (rotated rows
        ``rows`` ``(J, 6)`` of its centre, covering radius ``radius`` [rad]) and over each
        candidate's piece, for the columns ``cols``."""
        w = self._w[:, cols]
        f, t = self._f[:, cols], self._t[:, cols]
        pf, pt = rows[:, :3], rows[:, 3:]
        s0 = rows @ w
        out = s0.copy()
        if self.rotation_term:
            r = min(float(radius), np.pi)  # sin: its largest, 1, past pi/2
            sin_r = 1.0 if r >= 0.5 * np.pi else np.sin(r)
            g2 = np.zeros_like(s0)
            for a in range(3):  # g = f x p_f + t x p_t, component a: one product
                b, c = (a + 1) % 3, (a + 2) % 3
                left = np.column_stack([pf[:, c], -pf[:, b], pt[:, c], -pt[:, b]])
                ga = left @ np.vstack([f[b], f[c], t[b], t[c]])
                g2 += ga * ga
            norms = np.column_stack([np.linalg.norm(pf, axis=1), np.linalg.norm(pt, axis=1)])
            h = norms @ np.vstack([self._fn[cols], self._tn[cols]]) - s0
            out += sin_r * np.sqrt(g2) + (1.0 - np.cos(r)) * np.maximum(h, 0.0)
        # The piece: lam slack (|P(f x q)| + |f| |q - p_t|), |f x q|^2 = |f|^2|q|^2 - (f.q)^2.
        qn = np.linalg.norm(pt, axis=1)
        fq = pt @ f
        cross2 = np.outer(qn * qn, self._fn[cols] ** 2) - fq * fq
        face = self._face[cols]
        if face.any():
            nq = pt @ self._nxf[:, cols]  # (n x f).q: the off-plane part of f x q
            cross2 -= np.where(face[None, :], nq * nq, 0.0)
        spread = 2.0 * np.sin(0.5 * min(float(radius), np.pi)) * np.outer(qn, self._fn[cols])
        out += self._reach[cols][None, :] * (np.sqrt(np.maximum(cross2, 0.0)) + spread)
        return out + ROUNDING * (1.0 + np.abs(out))

    def contact_bounds(self, rotation: NDArray[np.float64], radius: float) -> NDArray:
        """Upper bounds ``(c, M)`` of every candidate's cq_i over the cell of centre
        ``rotation`` ``(3, 3)`` and covering radius ``radius``."""
        ev = self.ev
        rows = ev.rotated_rows(rotation[None], exact=True)[0]
        m, kp = ev.m, ev.kp
        out = np.empty((ev.n_groups, m))
        step = max(1, CHUNK_ENTRIES // max(1, rows.shape[0] * kp))
        for lo in range(0, m, step):
            hi = min(m, lo + step)
            cols = np.concatenate([np.arange(lo, hi) + k * m for k in range(kp)])
            u = self.pair_bounds(rows, radius, cols).reshape(-1, kp, hi - lo)  # type: ignore[arg-type]
            per = u[ev.slot_index[0]]
            for s in range(1, ev.size):
                np.minimum(per, u[ev.slot_index[s]], out=per)
            out[:, lo:hi] = per.max(axis=1)  # (groups, n)
        if ev.n_groups == ev.n_contacts:
            return out
        return np.minimum.reduceat(out, ev.group_starts, axis=0)

    def cell(self, rotation: NDArray[np.float64], radius: float) -> float:
        """An upper bound of the max-min contact quality over the cell."""
        return float(self.contact_bounds(rotation, radius).max(axis=1).min())

    def _contact_pairs(
        self, i: int, rows: NDArray[np.float64], radius: float, ms: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """Upper bounds ``(n,)`` of cq_i of candidates ``ms`` over the cell (centre's
        rotated rows ``rows`` ``(J, 6)``): the pair bounds, reduced as cq_i is."""
        ev = self.ev
        used, local = self._contacts[i]
        cols = (ms[None, :] + self._m * np.arange(ev.kp)[:, None]).reshape(-1)
        u = self.pair_bounds(rows[used], radius, cols).reshape(used.size, ev.kp, ms.size)  # type: ignore[arg-type]
        per = u[local[0]]  # (groups of contact i, k', n)
        for s in range(1, ev.size):
            np.minimum(per, u[local[s]], out=per)
        return per.max(axis=1).min(axis=0)

    def _contact_cheap(
        self, i: int, rows: NDArray[np.float64], radius: float
    ) -> NDArray[np.float64]:
        """``C_i`` ``(M,)``: cq_i of every candidate at the centre (a float32 product of
        the facets of contact i, widened by the search's float32 margin) plus
        ``radius * lipschitz`` and the face slack."""
        ev = self.ev
        used, local = self._contacts[i]
        scores = (rows[used].astype(np.float32) @ ev.wt).reshape(used.size, ev.kp, ev.m)
        per = scores[local[0]]  # (groups of contact i, k', M), a copy
        for s in range(1, ev.size):
            np.minimum(per, scores[local[s]], out=per)
        cq = per.max(axis=1).min(axis=0).astype(np.float64) + SCREEN_MARGIN
        c = cq + self._slack[i] + float(radius) * self._lip[i]
        return c + ROUNDING * (1.0 + np.abs(c))

    def bound_above(
        self, rotation: NDArray[np.float64], radius: float, floor: float, first: int = 0
    ) -> tuple[float, int]:
        """``max(floor, B)``, ``B`` an upper bound of the max-min contact quality over the
        cell of centre ``rotation`` ``(3, 3)`` and covering radius ``radius`` [rad]:
        ``min_i max_m min(C_i(m), U_i(m))`` with ``C`` the evaluator's Lipschitz bound
        (cq at the centre, float32 plus its margin, plus ``radius * lipschitz`` plus,
        with ``pieces``, the face slack) and ``U`` the pair bounds
        (:meth:`contact_bounds`). Each is an upper bound of cq_i(m) over the cell, so
        their minimum is too, and ``B`` is at most both the evaluator's cell bound and
        :meth:`cell`. Also returns the contact that set it (a good ``first`` for a
        neighbouring cell).

        Exact early exit: contacts are taken from ``first`` on; per contact, candidates
        by decreasing ``C``: the others cannot raise the maximum once their ``C`` is
        below it (or below ``floor``), a contact whose maximum is already above the
        smallest of the others cannot lower ``B``, and once that smallest is at
        ``floor`` the other contacts are not looked at.
        """
        ev = self.ev
        rows = ev.rotated_rows(rotation[None], exact=True)[0]
        out, arg = np.inf, first
        for i in [first, *(k for k in range(ev.n_contacts) if k != first)]:
            c = self._contact_cheap(i, rows, radius)
            ranked = np.argsort(-c, kind="stable")
            v, lo, step = float(floor), 0, FIRST_CHUNK
            while lo < ranked.size and c[ranked[lo]] > v and v < out:
                ms = ranked[lo : lo + step]
                u = np.minimum(self._contact_pairs(i, rows, radius, ms), c[ms])
                v = max(v, float(u.max()))
                lo, step = lo + step, 2 * step
            if v < out:
                out, arg = v, i
            if out <= floor:
                break
        return float(out), arg

    def work(self) -> float:
        """:func:`cell_work` of this bound's evaluator."""
        return cell_work(self.ev)

    def bounds_above(
        self, rotations: NDArray[np.float64], radius: float, floor: float, running: bool = False
    ) -> NDArray[np.float64]:
        """:meth:`bound_above` of the cells of centres ``rotations`` ``(n, 3, 3)``, all of
        covering radius at most ``radius`` [rad]: ``(n,)``.

        ``running``: only the largest bound is wanted (the values' maximum is exact):
        in each block of :data:`RUNNING_BLOCK` cells, a cell's floor is the largest
        bound before it in the block, so most cells are only shown to be below it.
        The blocks do not depend on the number of workers.
        """
        n = rotations.shape[0]
        blocks = [(lo, min(n, lo + RUNNING_BLOCK)) for lo in range(0, n, RUNNING_BLOCK)]

        def block(lh: tuple[int, int]) -> NDArray[np.float64]:
            out = np.empty(lh[1] - lh[0])
            low, first = float(floor), 0
            for k in range(lh[0], lh[1]):
                budget.check("search")  # in the process that set the deadline only
                out[k - lh[0]], first = self.bound_above(rotations[k], radius, low, first)
                if running:
                    low = max(low, float(out[k - lh[0]]))
            return out

        workers = available_workers() if n >= PARALLEL_CELLS else 1
        return np.concatenate([np.empty(0), *fork_map(block, blocks, workers)])
