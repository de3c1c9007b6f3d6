"""Batched convex clipping of triangles by half-planes, in face coordinates.

A point of face ``f`` is ``p(s, t) = v0 + s (v1 - v0) + t (v2 - v0)``; the face is the
reference triangle ``T = {s, t >= 0, s + t <= 1}``, counter-clockwise. An affine
function on the face is given by its values ``(d0, d1, d2)`` at the three corners:
``d(s, t) = d0 + (d1 - d0) s + (d2 - d0) t``. Working from corner values keeps every
test exact up to rounding: the sign pattern at the corners decides whether a
half-plane ``d >= 0`` is redundant, empty or cuts the face, and intersection points
are interpolated only along edges whose end values have strictly opposite signs.

Polygons are stored in a padded batch: vertices ``(M, C, 2)`` and counts ``(M,)``
(``0``: empty). Everything is vectorized over the batch; the only Python loop is over
the (few) half-planes that actually cut a face.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: The reference triangle in face coordinates, counter-clockwise.
TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


def _next_index(counts: NDArray[np.int64], capacity: int) -> NDArray[np.int64]:
    idx = np.arange(capacity)[None, :]
    return np.where(idx + 1 < counts[:, None], idx + 1, 0)


def clip_once(
    poly: NDArray[np.float64], counts: NDArray[np.int64], coef: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Clip convex polygons by ``c0 + c1 s + c2 t >= 0`` (one Sutherland-Hodgman pass).

    Args:
        poly: ``(n, C, 2)`` vertices; rows past ``counts`` are ignored.
        counts: ``(n,)`` vertex counts.
        coef: ``(n, 3)`` half-plane coefficients ``(c0, c1, c2)``.

    Returns:
        New vertices ``(n, C', 2)`` and counts ``(n,)``; a result with fewer than three
        vertices is empty (count 0).
    """
    n, cap, _ = poly.shape
    valid = np.arange(cap)[None, :] < counts[:, None]
    d = coef[:, :1] + coef[:, 1:2] * poly[..., 0] + coef[:, 2:3] * poly[..., 1]
    nxt = _next_index(counts, cap)
    dn = np.take_along_axis(d, nxt, axis=1)
    inside = valid & (d >= 0.0)
    cross = valid & (((d > 0.0) & (dn < 0.0)) | ((d < 0.0) & (dn > 0.0)))
    emit = inside.astype(np.int64) + cross
    pos = np.cumsum(emit, axis=1) - emit
    new_counts = emit.sum(axis=1)
    out = np.zeros((n, max(cap + 1, int(new_counts.max(initial=0))), 2))
    r, c = np.nonzero(inside)
    out[r, pos[r, c]] = poly[r, c]
    r, c = np.nonzero(cross)
    pa = poly[r, c]
    pb = poly[r, nxt[r, c]]
    da, db = d[r, c], dn[r, c]
    tau = da / (da - db)  # in (0, 1): strictly opposite signs
    out[r, pos[r, c] + inside[r, c]] = pa + tau[:, None] * (pb - pa)
    new_counts[new_counts < 3] = 0
    return out, new_counts


def clip_triangles(values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """``T`` intersected with the half-planes ``d_h >= 0``, for a batch of faces.

    Args:
        values: ``(M, 3, h)`` corner values of ``h`` affine functions per polygon
            (corner-major: one matrix product gives this layout).

    Returns:
        Vertices ``(M, C, 2)`` in face coordinates (counter-clockwise) and counts
        ``(M,)``. A polygon is reported empty when some half-plane holds the whole
        triangle on its closed negative side (its positive part has zero area).
    """
    m, _, h = values.shape
    v0, v1, v2 = values[:, 0], values[:, 1], values[:, 2]
    vmin = np.minimum(np.minimum(v0, v1), v2)
    vmax = np.maximum(np.maximum(v0, v1), v2)
    empty = np.any((vmax <= 0.0) & (vmin < 0.0), axis=1)
    cut = (vmin < 0.0) & (vmax > 0.0) & ~empty[:, None]
    n_cut = cut.sum(axis=1)
    order = np.argsort(~cut, axis=1, kind="stable")
    rounds = int(n_cut.max(initial=0))
    poly = np.zeros((m, 3 + rounds, 2))
    poly[:, :3] = TRIANGLE
    counts = np.where(empty, 0, 3).astype(np.int64)
    for r in range(rounds):
        rows = np.flatnonzero((n_cut > r) & (counts >= 3))
        if not rows.size:
            break
        vals = values[rows, :, order[rows, r]]  # (n, 3) corner values
        coef = np.stack([vals[:, 0], vals[:, 1] - vals[:, 0], vals[:, 2] - vals[:, 0]], axis=1)
        cap = int(counts[rows].max())
        new, new_counts = clip_once(poly[rows, :cap], counts[rows], coef)
        if new.shape[1] > poly.shape[1]:  # only after near-degenerate rounding
            poly = np.pad(poly, ((0, 0), (0, new.shape[1] - poly.shape[1]), (0, 0)))
        poly[rows, : new.shape[1]] = new
        counts[rows] = new_counts
    return poly, counts


def polygon_areas(poly: NDArray[np.float64], counts: NDArray[np.int64]) -> NDArray[np.float64]:
    """Signed shoelace areas ``(M,)`` of padded polygons (face-coordinate units)."""
    cap = poly.shape[1]
    valid = np.arange(cap)[None, :] < counts[:, None]
    nxt = _next_index(counts, cap)
    x, y = poly[..., 0], poly[..., 1]
    xn, yn = np.take_along_axis(x, nxt, axis=1), np.take_along_axis(y, nxt, axis=1)
    return 0.5 * np.where(valid, x * yn - xn * y, 0.0).sum(axis=1)


def ring_centroids(
    points: NDArray[np.float64], offsets: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Signed areas ``(R,)`` and area moments ``(R, 2)`` (area x centroid) of rings.

    Rings are stored flat: ring ``r`` is ``points[offsets[r]:offsets[r + 1]]``, not
    closed (the last vertex connects back to the first).
    """
    a, b = ring_segments(points, offsets)
    owner = segment_owner(offsets)
    cross = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    n = offsets.size - 1
    area = 0.5 * np.bincount(owner, cross, minlength=n).astype(np.float64)
    mom = np.stack(
        [np.bincount(owner, cross * (a[:, k] + b[:, k]), minlength=n) / 6.0 for k in range(2)],
        axis=1,
    ).astype(np.float64)
    return area, mom


def segment_owner(offsets: NDArray[np.int64]) -> NDArray[np.int64]:
    """Ring index ``(P,)`` of every point (and of the segment starting there)."""
    return np.repeat(np.arange(offsets.size - 1), np.diff(offsets))


def ring_segments(
    points: NDArray[np.float64], offsets: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Start and end points ``(P, k)`` of every ring segment (rings wrap around)."""
    idx = np.arange(points.shape[0])
    owner = segment_owner(offsets)
    nxt = np.where(idx + 1 < offsets[owner + 1], idx + 1, offsets[owner])
    return points, points[nxt]


def crossing_parity(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    query: NDArray[np.float64],
    owner: NDArray[np.int64],
    n_owners: int,
) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon test: is ``query[o]`` inside the segments of owner ``o``?

    Args:
        a, b: ``(S, 2)`` segment end points (all rings of one region piece, holes too).
        query: ``(S, 2)`` the query point of each segment's owner.
        owner: ``(S,)`` owner index of each segment.
        n_owners: number of owners.
    """
    ya, yb, qy = a[:, 1], b[:, 1], query[:, 1]
    straddle = (ya > qy) != (yb > qy)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (qy - ya) * (b[:, 0] - a[:, 0]) / (yb - ya)
    hit = straddle & (query[:, 0] < x_at)
    return (np.bincount(owner, hit.astype(np.float64), minlength=n_owners) % 2) == 1
