"""The smallest width of a point set's convex hull over its facet normals, in bounded memory.

The width along a facet's outward normal ``n`` is ``max_v (-n).v - d`` (the facet's
plane is ``n.x + d = 0`` with the hull on its negative side: the facet is the hull's
farthest point along ``n``). The maximum over the hull's vertices is found for every
facet at once by hill climbing on the hull's vertex graph:
a linear function on a convex polytope has no local maximum on its graph but the global
one, so a walk that moves to a better neighbour while there is one ends at the
antipodal vertex. Each walk starts at the vertex whose normal (the mean of its
facets') is nearest to ``-n`` (a KD-tree), usually the answer or a few steps from it.
Memory is O(facets x largest vertex degree) per chunk of facets, never
O(vertices x facets).

The true minimum width of a polytope is attained along a facet normal or across two
edges; the facet-normal value is an upper bound, exact for boxes and prisms, and within
a few per cent for rounded shapes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

_CHUNK_ENTRIES = 4_000_000  # facets x neighbours evaluated at once (~100 MB of float64)


def _neighbours(simplices: NDArray[np.intp], n: int) -> NDArray[np.intp]:
    """Padded adjacency ``(n, max degree)`` of the hull vertices (padding: the vertex itself)."""
    e = simplices[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    e = np.unique(np.sort(e, axis=1), axis=0)
    both = np.concatenate([e, e[:, ::-1]])
    both = both[np.argsort(both[:, 0], kind="stable")]
    degree = np.bincount(both[:, 0], minlength=n)
    start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    slot = np.arange(len(both)) - start[both[:, 0]]
    table = np.repeat(np.arange(n)[:, None], max(1, int(degree.max())), axis=1)
    table[both[:, 0], slot] = both[:, 1]
    return table


def smallest_width(vertices: NDArray[np.float64]) -> float:
    """Smallest width [m] of the convex hull of ``vertices`` ``(V, 3)`` over its facet
    normals (see the module docstring); 0 for a flat or degenerate point set."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(vertices, dtype=float)
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):  # flat, too few points: zero width
        return 0.0
    ids = hull.vertices
    remap = np.full(len(points), -1, dtype=np.intp)
    remap[ids] = np.arange(len(ids))
    hv = points[ids]
    simp = remap[hull.simplices]
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    directions = -normals  # towards the antipodal vertex
    table = _neighbours(simp, len(hv))
    vnormal = np.zeros_like(hv)
    for k in range(3):
        np.add.at(vnormal, simp[:, k], normals)
    vnormal /= np.maximum(np.linalg.norm(vnormal, axis=1, keepdims=True), 1e-300)
    _, current = cKDTree(vnormal).query(directions)
    current = np.asarray(current, dtype=np.intp)
    value = np.einsum("ij,ij->i", hv[current], directions)
    scale = float(np.abs(hv).max()) or 1.0
    chunk = max(1, _CHUNK_ENTRIES // table.shape[1])
    active = np.arange(len(normals))
    while active.size:
        moved = []
        for lo in range(0, active.size, chunk):
            fa = active[lo : lo + chunk]
            cand = table[current[fa]]  # (c, degree)
            vals = np.einsum("cdk,ck->cd", hv[cand], directions[fa])
            best = vals.argmax(axis=1)
            top = vals[np.arange(fa.size), best]
            better = top > value[fa] + 1e-12 * scale
            current[fa[better]] = cand[better, best[better]]
            value[fa[better]] = top[better]
            moved.append(fa[better])
        active = np.concatenate(moved)
    return float(np.min(value - offsets))
