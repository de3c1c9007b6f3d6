"""Grasp wrench space and the grasp quality measure (paper eqs. 1-4).

The grasp wrench space ``GS`` is the convex hull of the unit primitive wrenches
(eq. 1). Its facets are ``{x : n_j.x <= b_j}`` with ``|n_j| = 1``; the origin is
strictly inside (force closure) iff every ``b_j > 0``. The task ``TS`` fits in
``kappa GS`` iff ``h(n_j) <= kappa b_j`` for every facet, hence (eqs. 3-4)

    Q = 1 / kappa_m = min_j b_j / h_TS(n_j).

For ``TS_ball`` this is the Ferrari-Canny L1 epsilon: the distance from the origin to
the hull boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from planner.task import Task, as_task
from planner.wrench import as_wrench_set

#: Relative tolerance (times the largest wrench norm) for "a point lies on a facet".
FACET_TOL = 1e-9
#: Relative singular-value threshold below which a wrench set does not span the space.
RANK_TOL = 1e-10


@dataclass(frozen=True)
class HullFacets:
    """The distinct facets of a convex hull, qhull's coplanar simplices merged.

    Attributes:
        normals: Unit outward facet normals ``(J, d)``.
        offsets: Facet offsets ``b_j`` ``(J,)``: the hull is ``{x : normals @ x <= offsets}``.
        incidence: ``(N, J)`` bool, ``incidence[p, j]`` iff input point ``p`` lies on facet
            ``j`` (within ``FACET_TOL``).
    """

    normals: NDArray[np.float64]
    offsets: NDArray[np.float64]
    incidence: NDArray[np.bool_]

    @property
    def force_closure(self) -> bool:
        """Whether the origin is strictly inside the hull."""
        scale = max(1.0, float(np.max(np.abs(self.offsets), initial=0.0)))
        return bool(np.min(self.offsets) > FACET_TOL * scale)


def spans_space(points: NDArray[np.float64]) -> bool:
    """Whether ``points`` ``(N, d)`` have a full-dimensional convex hull."""
    n, d = points.shape
    if n < d + 1:
        return False
    centred = points - points.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    return bool(sv[-1] > RANK_TOL * max(sv[0], 1e-300))


def hull_facets(points: ArrayLike) -> HullFacets | None:
    """Distinct facets of ``conv(points)``, or ``None`` if the hull is flat.

    qhull triangulates facets into simplices; simplices whose hyperplane holds the same
    set of input points are one facet.
    """
    pts = np.asarray(points, dtype=np.float64)
    if not spans_space(pts):
        return None
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return None
    normals = hull.equations[:, :-1]
    offsets = -hull.equations[:, -1]
    scale = max(1.0, float(np.max(np.linalg.norm(pts, axis=1))))
    on_plane = np.abs(pts @ normals.T - offsets[None, :]) <= FACET_TOL * scale  # (N, S)
    # Rows of on_plane.T are the point sets of the simplices' hyperplanes.
    keys = np.packbits(on_plane.T, axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    count = len(first)
    merged_n = np.zeros((count, pts.shape[1]))
    np.add.at(merged_n, inverse, normals)
    merged_n /= np.linalg.norm(merged_n, axis=1, keepdims=True)
    merged_b = np.zeros(count)
    np.add.at(merged_b, inverse, offsets)
    merged_b /= np.bincount(inverse, minlength=count)
    incidence = on_plane[:, first]
    return HullFacets(merged_n, merged_b, incidence)


def quality_from_facets(facets: HullFacets | None, task: Task) -> float:
    """``Q = min_j b_j / h(n_j)``, or 0 without force closure."""
    if facets is None or not facets.force_closure:
        return 0.0
    task.check_dim(facets.normals.shape[1])
    return float(np.min(facets.offsets / task.support(facets.normals)))


def grasp_quality(wrenches: ArrayLike, task: Task | None = None) -> float:
    """Grasp quality ``Q = 1/kappa_m`` (paper eqs. 3-4) of a set of contact wrenches.

    Args:
        wrenches: ``(c, k, d)`` primitive wrenches, or ``(c, d)`` for one per contact.
        task: Task wrench space; ``None`` is the unit ball ``TS_ball``.

    Returns:
        ``Q >= 0``. Zero when the grasp is not force closure or its wrenches do not span
        the wrench space.

    Raises:
        InvalidInputError: Malformed wrenches (NaN/inf, wrong rank, empty) or a task of
            another dimension.
    """
    w = as_wrench_set(wrenches)
    ts = as_task(task)
    ts.check_dim(w.shape[2])
    return quality_from_facets(hull_facets(w.reshape(-1, w.shape[2])), ts)
