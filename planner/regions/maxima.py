"""Maxima of the contact quality over faces (the best point; paper section 10, step 3d).

On a face, ``cq_i`` of a frictionless prototype is ``min_j d_j(s, t)``, concave and
piecewise linear in face coordinates, so its maximum is exact by enumerating the
vertices of a small LP (:func:`concave_maxima`). :func:`quality_at` evaluates ``cq_i``
(eq. 6, with friction ``min_k max_k' min_{j in G_ik}``) at given face points.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from planner.regions.clip import TRIANGLE

#: Candidate points per face-chunk are bounded by this many score entries.
_CHUNK_ENTRIES = 1 << 21


def concave_maxima(d: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``max_T min_j d_j`` of affine functions over the triangle, per face.

    The maximum of a concave piecewise-linear function over ``T`` is attained at a
    vertex of the arrangement (the small LP ``max z : z <= d_j(s, t), (s, t) in T``):
    a corner, a crossing of two ``d_j`` on an edge, or a crossing of three inside.
    Faces where one ``d_j`` is the minimum at all three corners are affine (max at a
    corner). For the others two exact reductions leave few facets: ``d_j`` dominated
    at the corners by another ``d_l`` (so everywhere) never binds, nor does one with
    ``min_T d_j >= U = min_l max_T d_l``; the arrangement vertices of the rest are
    enumerated, faces bucketed by how many facets remain, and every candidate is
    evaluated with all the facets.

    Args:
        d: ``(n, g, 3)`` corner values.

    Returns:
        Maxima ``(n,)`` and maximizers ``(n, 2)`` in face coordinates.
    """
    n, g, _ = d.shape
    corner_min = d.min(axis=1)  # (n, 3)
    best_v = np.argmax(corner_min, axis=1)
    lower = corner_min[np.arange(n), best_v]
    top = d.max(axis=2)
    upper = top.min(axis=1)
    value, st = lower.copy(), TRIANGLE[best_v].copy()
    rest = np.flatnonzero(lower < upper)
    if not rest.size:
        return value, st
    dr = d[rest]
    ge = np.all(dr[:, :, None, :] >= dr[:, None, :, :], axis=3)  # d_j >= d_l at corners
    eq = np.all(dr[:, :, None, :] == dr[:, None, :, :], axis=3)
    idx = np.arange(g)
    dominated = (ge & ~np.eye(g, dtype=bool) & ~(eq & (idx[:, None] < idx[None, :]))).any(axis=2)
    keep = ~dominated & ((dr.min(axis=2) < upper[rest, None]) | (top[rest] == upper[rest, None]))
    counts = keep.sum(axis=1)
    for m in np.unique(counts):
        sel = np.flatnonzero(counts == m)
        order = np.argsort(~keep[sel], axis=1, kind="stable")[:, :m]
        step = max(1, _CHUNK_ENTRIES // max(1, (3 + 3 * m * m + m**3) * g))
        for lo in range(0, sel.size, step):
            rows = sel[lo : lo + step]
            sub = dr[rows]
            reduced = np.take_along_axis(sub, order[lo : lo + step, :, None], axis=1)
            v, p = _enumerate(reduced, sub)
            out = rest[rows]
            better = v > value[out]
            value[out[better]], st[out[better]] = v[better], p[better]
    return value, st


def _enumerate(
    r: NDArray[np.float64], d: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Best arrangement vertex of the facets ``r`` ``(n, m, 3)``, valued with ``d``."""
    n, m, _ = r.shape
    c0, cs, ct = r[..., 0], r[..., 1] - r[..., 0], r[..., 2] - r[..., 0]
    cands = [np.broadcast_to(TRIANGLE, (n, 3, 2))]
    pairs = np.array(list(combinations(range(m), 2)), dtype=np.intp).reshape(-1, 2)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        if not pairs.size:
            break
        da = r[:, pairs[:, 0], a] - r[:, pairs[:, 1], a]
        db = r[:, pairs[:, 0], b] - r[:, pairs[:, 1], b]
        ok = da * db < 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(ok, da / (da - db), 0.0)
        cands.append(TRIANGLE[a] + tau[..., None] * (TRIANGLE[b] - TRIANGLE[a]))
    triples = np.array(list(combinations(range(m), 3)), dtype=np.intp).reshape(-1, 3)
    if triples.size:
        j, k, l_ = triples.T
        a11, a12 = cs[:, j] - cs[:, k], ct[:, j] - ct[:, k]
        a21, a22 = cs[:, j] - cs[:, l_], ct[:, j] - ct[:, l_]
        b1, b2 = c0[:, k] - c0[:, j], c0[:, l_] - c0[:, j]
        det = a11 * a22 - a12 * a21
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(det != 0.0, (b1 * a22 - a12 * b2) / det, 0.0)
            t = np.where(det != 0.0, (a11 * b2 - a21 * b1) / det, 0.0)
        cands.append(_into_triangle(np.stack([s, t], axis=-1)))
    pts = np.concatenate(cands, axis=1)  # (n, n_cand, 2), all inside T
    full0, fs, ft = d[..., 0], d[..., 1] - d[..., 0], d[..., 2] - d[..., 0]
    vals = (full0[:, None, :] + pts[..., :1] * fs[:, None, :] + pts[..., 1:] * ft[:, None, :]).min(
        axis=2
    )
    best = np.argmax(vals, axis=1)
    return vals[np.arange(n), best], pts[np.arange(n), best]


def _into_triangle(st: NDArray[np.float64]) -> NDArray[np.float64]:
    """Clamp face coordinates into ``T`` (candidates outside only lose value)."""
    st = np.where(np.isfinite(st), st, 0.0)
    st = np.clip(st, 0.0, 1.0)
    total = st.sum(axis=-1, keepdims=True)
    return np.where(total > 1.0, st / np.maximum(total, 1e-300), st)


def quality_at(
    values: NDArray[np.float64],
    groups: list[NDArray[np.intp]],
    face: NDArray[np.int64],
    st: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``cq_i`` (eq. 6) at points ``st`` ``(n, 2)`` of faces ``face`` ``(n,)`` -> ``(n,)``."""
    out = np.full(face.shape[0], np.inf)
    step = max(1, _CHUNK_ENTRIES // max(1, values[:, 0].size))
    for lo in range(0, face.shape[0], step):
        v = values[:, face[lo : lo + step]]  # (3, n, k', J)
        s, t = st[lo : lo + step, 0, None, None], st[lo : lo + step, 1, None, None]
        w = v[0] + s * (v[1] - v[0]) + t * (v[2] - v[0])  # (n, k', J)
        part = out[lo : lo + step]
        for group in groups:
            np.minimum(part, w[:, :, group].min(axis=2).max(axis=1), out=part)
    return out
