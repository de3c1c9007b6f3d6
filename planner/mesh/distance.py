"""Surface sampling and the (estimated) Hausdorff distance between two triangle meshes.

The Hausdorff distance ``max(sup_a d(a, B), sup_b d(b, A))`` is estimated from
``n`` area-weighted random points on each surface: each point's distance to the other
surface is the exact point-to-triangle distance to the faces of its ``k`` nearest
samples and face centroids (a KD-tree over a denser sampling of that surface and its
face centroids). Each distance is an upper
bound of the true one (it is a distance to some face); the largest are then made exact
(every face whose bounding box meets the ball of that radius), so the estimate is the
exact maximum over the sampled points, a lower bound of the supremum within the
sample spacing.
Memory and time are O(F + n), whatever the face counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

HAUSDORFF_SAMPLES = 10_000
"""Points sampled on each surface for the estimate."""
_TREE_FACTOR = 4  # the KD-tree of the other surface holds this many times more samples
_NEIGHBOURS = 10  # candidate faces per point: those of its nearest samples and centroids
_CENTROID_FACES = 100_000  # up to this many faces, their centroids join the samples
_ROUND = 16  # the largest distances made exact per round
_MAX_ROUNDS = 8
_BOX_ENTRIES = 8_000_000  # point x face box tests at once (memory bound)


@dataclass(frozen=True)
class Hausdorff:
    """Estimated distances [m] between a surface ``A`` (the input) and ``B`` (the repair).

    Attributes:
        a_to_b: Largest distance from a point of ``A`` to ``B`` (how far the input lies
            from the repaired surface).
        b_to_a: Largest distance from a point of ``B`` to ``A`` (new surface, e.g. hole
            caps, lies this far from the input).
        samples: Points sampled on each surface.
    """

    a_to_b: float
    b_to_a: float
    samples: int

    @property
    def distance(self) -> float:
        """The Hausdorff distance [m]: the larger of the two one-sided ones."""
        return max(self.a_to_b, self.b_to_a)


def sample_surface(
    v: NDArray[np.float64], f: NDArray[np.int64], n: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """``n`` uniform random points on the surface (area-weighted) ``(n, 3)`` and their faces."""
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cdf = np.cumsum(area)
    face = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1]), len(f) - 1)
    r1, r2 = np.sqrt(rng.random(n)), rng.random(n)
    w = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
    return np.einsum("nk,nkd->nd", w, tri[face]), face.astype(np.int64)


def point_triangle_distance(
    p: NDArray[np.float64], tri: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact distances ``(N,)`` from points ``(N, 3)`` to triangles ``(N, 3, 3)`` (row-wise):
    to the plane when the projection falls inside, else to the nearest of the 3 edges."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    safe = np.where(nn > 0, nn, 1.0)
    ap = p - a
    plane = np.einsum("ij,ij->i", ap, n) / safe  # signed distance * |n| / |n|^2
    q = p - plane[:, None] * n  # projection on the plane
    inside = nn > 0
    for u, w in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(w - u, q - u), n) >= 0
    best = np.full(len(p), np.inf)
    for u, w in ((a, b), (b, c), (c, a)):
        e = w - u
        ee = np.einsum("ij,ij->i", e, e)
        t = np.clip(np.einsum("ij,ij->i", p - u, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (u + t[:, None] * e), axis=1))
    return np.where(inside, np.abs(plane) * np.sqrt(nn), best)


def _candidates(
    points: NDArray[np.float64], samples: NDArray[np.float64], k: int, bound: float
) -> NDArray[np.intp]:
    """Indices ``(N, k)`` of the ``k`` nearest samples of each point; points with none
    within ``bound`` search a coarse subset instead (a KD-tree search far from every
    sample visits most of the tree)."""
    _, idx = cKDTree(samples).query(points, k=k, distance_upper_bound=bound)
    idx = idx.reshape(len(points), k)
    miss = np.flatnonzero(idx[:, 0] >= len(samples))
    if miss.size:
        step = max(1, len(samples) // 4096)
        _, far = cKDTree(samples[::step]).query(points[miss], k=k)
        idx[miss] = far.reshape(miss.size, k) * step
    return np.where(idx >= len(samples), idx[:, :1], idx)


def _one_way(
    points: NDArray[np.float64], v: NDArray[np.float64], f: NDArray[np.int64], n_tree: int,
    rng: np.random.Generator,
) -> float:  # fmt: skip
    samples, face = sample_surface(v, f, n_tree, rng)
    tri = v[f]
    # Face centroids too: a point's own face is among its nearest centroids on a fine
    # mesh, the samples find it on a coarse one with large faces.
    if len(f) <= _CENTROID_FACES:
        samples = np.vstack([samples, tri.mean(axis=1)])
        face = np.concatenate([face, np.arange(len(f))])
    k = min(_NEIGHBOURS, len(samples))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    spacing = float(np.sqrt(area.sum() / n_tree))
    idx = _candidates(points, samples, k, 8.0 * spacing)
    best = np.full(len(points), np.inf)
    for j in range(k):
        best = np.minimum(best, point_triangle_distance(points, tri[face[idx[:, j]]]))
    return _exact_maximum(points, tri, best)


def _exact_maximum(
    points: NDArray[np.float64], tri: NDArray[np.float64], best: NDArray[np.float64]
) -> float:
    """The largest of the points' distances to the triangles, the candidates' upper bounds
    ``best`` made exact for the largest ones: a point's nearest face lies within its
    bound, so only faces whose bounding box meets that ball are measured."""
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    exact = np.zeros(len(points), dtype=bool)
    step = max(1, _BOX_ENTRIES // (_ROUND * len(tri)))
    for _ in range(_MAX_ROUNDS):
        order = np.argsort(-best, kind="stable")
        if exact[order[0]]:
            break
        top = order[:_ROUND][~exact[order[:_ROUND]]]
        for lo_i in range(0, top.size, step):
            sel = top[lo_i : lo_i + step]
            p, r = points[sel], best[sel][:, None]
            for c0 in range(0, len(tri), _BOX_ENTRIES // max(1, sel.size)):
                c1 = c0 + _BOX_ENTRIES // max(1, sel.size)
                near = np.all(lo[None, c0:c1] <= (p + r)[:, None], axis=2) & np.all(
                    hi[None, c0:c1] >= (p - r)[:, None], axis=2
                )
                which, fid = np.nonzero(near)
                if which.size:
                    d = point_triangle_distance(p[which], tri[c0 + fid])
                    np.minimum.at(best, sel[which], d)
        exact[top] = True
    return float(best.max())


def hausdorff(
    va: NDArray[np.float64],
    fa: NDArray[np.int64],
    vb: NDArray[np.float64],
    fb: NDArray[np.int64],
    n: int = HAUSDORFF_SAMPLES,
    seed: int = 0,
) -> Hausdorff:
    """Estimated one-sided and Hausdorff distances [m] between meshes ``A`` and ``B``
    (vertices ``(V, 3)`` [m], faces ``(F, 3)``); see the module docstring."""
    rng = np.random.default_rng(seed)
    pa, _ = sample_surface(va, fa, n, rng)
    pb, _ = sample_surface(vb, fb, n, rng)
    return Hausdorff(
        a_to_b=_one_way(pa, vb, fb, _TREE_FACTOR * n, rng),
        b_to_a=_one_way(pb, va, fa, _TREE_FACTOR * n, rng),
        samples=n,
    )
