"""Surface sampling and the (estimated) Hausdorff distance between two triangle meshes.

The Hausdorff distance ``max(sup_a d(a, B), sup_b d(b, A))`` is estimated from
``n`` area-weighted random points on each surface: each point's distance to the other
surface is the exact point-to-triangle distance to the faces of its ``k`` nearest
samples (a KD-tree over a denser sampling of that surface). Each distance is an upper
bound of the true one (it is a distance to some face) and the maximum over finitely
many points a lower bound of the supremum: the estimate is within the sample spacing.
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
_NEIGHBOURS = 6  # candidate faces per point: those of its nearest tree samples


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
    k = min(_NEIGHBOURS, n_tree)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    spacing = float(np.sqrt(area.sum() / n_tree))
    idx = _candidates(points, samples, k, 8.0 * spacing)
    best = np.full(len(points), np.inf)
    for j in range(k):
        best = np.minimum(best, point_triangle_distance(points, tri[face[idx[:, j]]]))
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
