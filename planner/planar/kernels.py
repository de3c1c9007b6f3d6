"""Batched value kernels of the orientation search (design sections 4-6).

The search needs, at many orientations ``theta``, only one number per contact: its
largest contact quality or its largest connected region over the boundary curve. The
closed forms are those of :mod:`planner.planar.regions` (which also return the argmax
and the region endpoints, and place the final contacts); here they are laid out for
throughput:

- Every facet product is one matrix product for the whole sweep. With the target
  turned by ``theta`` (design section 5), ``m_j.w = cos(theta) P + sin(theta) Q + Z``
  with ``P = m_xy.f``, ``Q = m_xy x f`` (the 2-D cross product) and ``Z = m_z w_z``,
  none of which depend on ``theta``: ``[cos, sin, 1] (T, 3) @ [P; Q; Z] (3, c g F)``
  gives every contact, facet and feature column at once (``F = E + 2V``: edge start
  wrenches, and the two sinusoid coefficients of every convex vertex).
- Edge slopes ``b_j = lam m_jz`` do not rotate, so the reciprocals of the slopes and
  of the slope differences (for the crossings of two lines) are computed once.
- Minima over a contact's ``g`` facets are elementwise ``np.minimum`` over slices, and
  connected region sizes are segmented cumulative sums, with no loop over features.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.planar.boundary import BoundaryCurve
from planner.planar.connected import BoundarySequence


@dataclass(frozen=True, eq=False)
class SearchKernels:
    """Orientation-independent data of one prototype and one target curve.

    Attributes:
        coefficients: ``[P; Q; Z]`` ``(3, c * g * F)`` (see the module docstring).
        shape: ``(c, g, F)``.
        n_edges: ``E``; columns ``E .. E+V`` are the vertices' cosine and ``E+V ..``
            their sine coefficients, in each arc's own frame.
        slope: Edge slopes ``b = lam m_z`` ``(c, g)`` [1/m].
        inv_slope: ``1 / b`` where ``|b| > tol``, else 0 ``(c, g)``.
        rising, falling, flat: Slope signs ``(c, g)``.
        pairs: Facet index pairs ``(2, P)`` of the crossings.
        inv_gap: ``1 / (b_j - b_k)`` per pair where non-zero, else 0 ``(c, P)``.
        length: Edge lengths ``(E,)`` [m].
        half: Half widths of the vertex arcs ``(V,)`` [rad]; ``cos_half``, ``sin_half``
            their cosines and sines.
        seq_column: Column (edge ``e`` or ``E + k`` for vertex ``k``) per sequence
            position ``(S,)``; ``seq_scale`` the size factor (1 or ``1/lam``) ``(S,)``.
        seq_start, seq_end: Parameter range of every position ``(S,)`` (``0 .. L_e``,
            or ``-half .. half`` in the arc's frame); ``seq_tol`` the tolerance of a piece
            reaching an end, as :func:`planner.planar.connected.sequence_pieces` (from
            the absolute end: arc length, or normal angle).
        continuous: Whether position ``k`` continues the curve of ``k - 1`` ``(S,)``.
        vertices: Whether line-vertex contacts are used.
    """

    coefficients: NDArray[np.float64]
    shape: tuple[int, int, int]
    n_edges: int
    slope: NDArray[np.float64]
    inv_slope: NDArray[np.float64]
    rising: NDArray[np.bool_]
    falling: NDArray[np.bool_]
    flat: NDArray[np.bool_]
    pairs: NDArray[np.intp]
    inv_gap: NDArray[np.float64]
    length: NDArray[np.float64]
    half: NDArray[np.float64]
    cos_half: NDArray[np.float64]
    sin_half: NDArray[np.float64]
    seq_column: NDArray[np.intp]
    seq_scale: NDArray[np.float64]
    seq_start: NDArray[np.float64]
    seq_end: NDArray[np.float64]
    seq_tol: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    vertices: bool

    def products(self, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
        """``m_j(theta).w`` for every orientation, contact, facet and column ``(T, c, g, F)``."""
        t = np.asarray(thetas, dtype=np.float64)
        trig = np.stack([np.cos(t), np.sin(t), np.ones_like(t)], axis=1)
        return (trig @ self.coefficients).reshape((t.size, *self.shape))

    def contact_quality(self, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
        """Largest contact quality over the boundary curve ``(T, c)`` (exact closed forms)."""
        edges, big_a, big_b = self._split(self.products(thetas))
        # Screen edges: min_j a_j and min_j (a_j + b_j L) are values at the edge ends (a
        # lower bound of the contact's best), min_j max(a_j, a_j + b_j L) bounds the
        # edge from above; crossings are solved only where that bound beats the best end.
        far = edges + (self.slope[:, :, None] * self.length)[None]
        best_end = np.maximum(_reduce(np.minimum, edges), _reduce(np.minimum, far))
        upper = _reduce(np.minimum, np.maximum(edges, far))  # (T, c, E)
        best = best_end.max(axis=-1)
        ti, ci, ei = np.nonzero(upper > best[..., None])
        if ti.size:
            values = self._edge_maxima(edges[ti, ci, :, ei], ci, ei)
            np.maximum.at(best, (ti, ci), values)
        if big_a is None:
            return best
        # A vertex can only matter where its cheap bound min_j max_psi (A_j cos + B_j sin)
        # beats the best edge: solve the closed form there only (exact; the arc ends are
        # edge end points, already counted).
        radius = np.hypot(big_a, big_b)
        ends = big_a * self.cos_half + np.abs(big_b) * self.sin_half
        inside = big_a >= radius * self.cos_half  # the sinusoid's peak lies on the arc
        bound = _reduce(np.minimum, np.where(inside, radius, ends))  # (T, c, V)
        ti, ci, vi = np.nonzero(bound > best[..., None])
        if ti.size:
            values = self._vertex_maxima(big_a[ti, ci, :, vi], big_b[ti, ci, :, vi], vi)
            np.maximum.at(best, (ti, ci), values)
        return best

    def _split(self, x: NDArray[np.float64]):
        """Contiguous edge ``(T, c, g, E)`` and vertex ``A, B`` ``(T, c, g, V)`` blocks.

        Contiguous operands keep every later elementwise result in C order (mixed
        layouts made numpy's broadcasting several times slower here).
        """
        e = self.n_edges
        v = (x.shape[-1] - e) // 2
        edges = np.ascontiguousarray(x[..., :e])
        if not (self.vertices and v):
            return edges, None, None
        return edges, np.ascontiguousarray(x[..., e : e + v]), np.ascontiguousarray(x[..., e + v :])

    def _edge_maxima(
        self, a: NDArray[np.float64], contact: NDArray[np.intp], edge: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """``max_s min_j (a_j + b_j s)`` over ``[0, L_e]`` for selected (row, edge) pairs,
        ``a`` ``(n, g)`` -> ``(n,)``: the ends and the crossings of every pair of lines."""
        j, k = self.pairs
        n, g = a.shape
        length = self.length[edge][:, None]
        s = np.empty((n, 2 + j.size))
        s[:, :1] = 0.0
        s[:, 1:2] = length
        np.subtract(a[:, k], a[:, j], out=s[:, 2:])
        s[:, 2:] *= self.inv_gap[contact]
        np.clip(s, 0.0, length, out=s)
        b = self.slope[contact]  # (n, g)
        values = a[:, :1] + b[:, :1] * s
        for i in range(1, g):
            np.minimum(values, a[:, i : i + 1] + b[:, i : i + 1] * s, out=values)
        return values.max(axis=1)

    def _vertex_maxima(
        self, big_a: NDArray[np.float64], big_b: NDArray[np.float64], vertex: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """``max_psi min_j (A_j cos psi + B_j sin psi)`` on ``|psi| <= half`` for selected
        (row, vertex) pairs, ``A, B`` ``(n, g)`` -> ``(n,)``: arc ends, the peak of each
        sinusoid, and both crossings of every pair."""
        j, k = self.pairs
        n, g = big_a.shape
        p = j.size
        half = self.half[vertex][:, None]
        psi = np.empty((n, 2 + g + 2 * p))
        psi[:, :1] = -half
        psi[:, 1:2] = half
        np.arctan2(big_b, big_a, out=psi[:, 2 : 2 + g])
        cross = psi[:, 2 + g : 2 + g + p]
        np.arctan2(big_a[:, k] - big_a[:, j], big_b[:, j] - big_b[:, k], out=cross)
        other = psi[:, 2 + g + p :]
        np.subtract(cross, np.pi, out=other)
        np.add(cross, np.pi, out=other, where=cross <= 0)
        np.clip(psi, -half, half, out=psi)
        cos, sin = np.cos(psi), np.sin(psi)
        values = cos * big_a[:, :1] + sin * big_b[:, :1]
        for i in range(1, g):
            np.minimum(values, cos * big_a[:, i : i + 1] + sin * big_b[:, i : i + 1], out=values)
        return values.max(axis=1)

    def region_size(
        self, thetas: NDArray[np.float64], q: float, relax: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Largest connected region at threshold ``q - relax`` ``(T, c)`` [m]; ``-inf`` for
        none. ``relax`` ``(T, c)`` >= 0 gives upper bounds (relaxed vertex arcs where the
        threshold is negative, as :func:`planner.planar.regions.vertex_cover`)."""
        edges, big_a, big_b = self._split(self.products(thetas))
        t, c = edges.shape[:2]
        qq = np.full((t, c), float(q)) if relax is None else float(q) - relax
        lo, hi = self._edge_intervals(edges, qq)
        if big_a is not None:
            vlo, vhi = self._vertex_intervals(big_a, big_b, qq)
            lo, hi = np.concatenate([lo, vlo], axis=-1), np.concatenate([hi, vhi], axis=-1)
        return self._merged(lo[..., self.seq_column], hi[..., self.seq_column])

    def _edge_intervals(self, a: NDArray[np.float64], q: NDArray[np.float64]):
        """``{s : min_j (a_j + b_j s) >= q}`` on every edge: ``lo, hi`` ``(T, c, E)``."""
        bound = (q[:, :, None, None] - a) * self.inv_slope[None, :, :, None]  # (T, c, g, E)
        lo = _reduce(np.maximum, np.where(self.rising[None, :, :, None], bound, -np.inf))
        hi = _reduce(np.minimum, np.where(self.falling[None, :, :, None], bound, np.inf))
        np.maximum(lo, 0.0, out=lo)
        np.minimum(hi, self.length, out=hi)
        if self.flat.any():
            blocked = self.flat[None, :, :, None] & (a < q[:, :, None, None])
            hi[_reduce(np.logical_or, blocked)] = -np.inf
        return lo, hi

    def _vertex_intervals(self, big_a, big_b, q: NDArray[np.float64]):
        """``{psi : min_j (A_j cos psi + B_j sin psi) >= q}`` on ``|psi| <= half`` ``(T, c, V)``
        (one interval for ``q >= 0``; the whole arc where ``q < 0``)."""
        radius = np.hypot(big_a, big_b)
        centre = np.arctan2(big_b, big_a)
        qq = np.maximum(q, 0.0)[:, :, None, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(radius > 0, qq / radius, np.where(qq > 0, np.inf, 0.0))
        width = np.arccos(np.clip(ratio, -1.0, 1.0))
        lo = np.maximum(_reduce(np.maximum, centre - width), -self.half)
        hi = np.minimum(_reduce(np.minimum, centre + width), self.half)
        hi[_reduce(np.logical_or, ratio > 1.0)] = -np.inf
        relaxed = q < 0
        if relaxed.any():
            lo[relaxed], hi[relaxed] = -self.half, self.half
        return lo, hi

    def _merged(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
        """Largest connected region from pieces along the cyclic sequence ``(T, c)``."""
        full = hi >= lo
        size = np.where(full, (hi - lo) * self.seq_scale, 0.0)
        at_start = full & (lo <= self.seq_start + self.seq_tol)
        at_end = full & (hi >= self.seq_end - self.seq_tol)
        joins = self.continuous & np.roll(at_end, 1, axis=-1) & at_start
        # two laps of segmented cumulative sums; a run never starts at position 0 of lap 1
        n = size.shape[-1]
        size2 = np.concatenate([size, size], axis=-1)
        joins2 = np.concatenate([joins, joins], axis=-1)
        joins2[..., 0] = False
        csum = np.cumsum(size2, axis=-1)
        before = csum - size2  # sum strictly before each position
        start = np.where(joins2, -np.inf, before)
        np.maximum.accumulate(start, axis=-1, out=start)
        best = (csum - start).max(axis=-1)
        best = np.minimum(best, csum[..., n - 1])
        return np.where(full.any(axis=-1), best, -np.inf)


def _reduce(op: np.ufunc, x: NDArray) -> NDArray:
    """``op`` over axis 2 of ``x`` ``(T, c, k, n)`` by elementwise calls over its slices
    (a numpy reduction over a short middle axis is several times slower)."""
    out = x[:, :, 0].copy()
    for i in range(1, x.shape[2]):
        op(out, x[:, :, i], out=out)
    return out


def search_kernels(
    stacked: NDArray[np.float64],
    curve: BoundaryCurve,
    seq: BoundarySequence,
    vertices: bool,
) -> SearchKernels:
    """Precompute the kernels for contacts' stacked scaled normals ``(c, g, 3)``."""
    c, g, _ = stacked.shape
    lam = curve.torque_scale
    half = 0.5 * curve.vertex_sweep
    mid = curve.vertex_phi0 + half
    cm, sm = np.cos(mid)[:, None], np.sin(mid)[:, None]
    d1 = cm * curve.vertex_c1 + sm * curve.vertex_c2  # w(mid + psi) = cos psi d1 + sin psi d2
    d2 = -sm * curve.vertex_c1 + cm * curve.vertex_c2
    cols = np.concatenate([curve.edge_w0, d1, d2])  # (F, 3)
    mx, my, mz = (stacked[..., i, None] for i in range(3))  # (c, g, 1)
    p = mx * cols[:, 0] + my * cols[:, 1]
    q = my * cols[:, 0] - mx * cols[:, 1]
    z = mz * cols[:, 2]
    coefficients = np.stack([p, q, z]).reshape(3, -1)
    slope = lam * stacked[..., 2]
    tol = 1e-14 * max(lam, 1.0)
    with np.errstate(divide="ignore"):
        inv_slope = np.where(np.abs(slope) > tol, 1.0 / slope, 0.0)
    j, k = np.triu_indices(g, 1)
    gap = slope[:, j] - slope[:, k]
    with np.errstate(divide="ignore"):
        inv_gap = np.where(np.abs(gap) > tol, 1.0 / gap, 0.0)
    e = curve.n_edges
    is_edge = seq.kinds == 0
    column = np.where(is_edge, seq.index, e + seq.index)
    safe = np.where(is_edge, 0, seq.index)
    start = np.where(is_edge, 0.0, -half[safe] if half.size else 0.0)
    end = np.where(is_edge, curve.edge_length[np.where(is_edge, seq.index, 0)], -start)
    absolute = end
    if half.size:
        absolute = np.where(is_edge, end, curve.vertex_phi0[safe] + curve.vertex_sweep[safe])
    return SearchKernels(
        coefficients=np.ascontiguousarray(coefficients),
        shape=(c, g, cols.shape[0]),
        n_edges=e,
        slope=slope,
        inv_slope=inv_slope,
        rising=slope > tol,
        falling=slope < -tol,
        flat=np.abs(slope) <= tol,
        pairs=np.stack([j, k]),
        inv_gap=inv_gap,
        length=curve.edge_length.copy(),
        half=half,
        cos_half=np.cos(half),
        sin_half=np.sin(half),
        seq_column=column,
        seq_scale=np.where(is_edge, 1.0, 1.0 / lam),
        seq_start=start,
        seq_end=end,
        seq_tol=1e-12 * np.maximum(1.0, np.abs(absolute)),
        continuous=np.roll(seq.kinds, 1) != seq.kinds,
        vertices=bool(vertices),
    )
