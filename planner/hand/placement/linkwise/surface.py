"""The target's surface for the link samplers: signed distances and exact projections.

`ObjectSurface` samples the mesh densely (seeded, about one point per `SPACING`^2 of
area) into a KD-tree. The signed distance of a query point x is approximated by the
largest distance to the planes of the faces of its `NEIGHBOURS` nearest samples,
max_f (x - v_f) . n_f (exact for a convex polyhedron's faces; near a concave crease it
may call a point outside that is just inside); outside, beyond a convex edge, by the
distance to the nearest sample less the sampling slack when that is larger. That is
all the sampler needs: it finds where the links touch as the finger closes. `project` is
exact: the closest point of the mesh and the mesh's normal there (used for the
realized contacts, `planner.hand.placement.linkwise.checks`).
"""

from __future__ import annotations

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.mesh import ObjectMesh

#: Target spacing [m] of the surface samples.
SPACING = 1.5e-3
MIN_SAMPLES = 4000
MAX_SAMPLES = 60000
#: Nearest samples whose face planes bound the signed distance.
NEIGHBOURS = 4
#: Points farther than this [m] from every sample are only said to be this far (the
#: samplers look for where links touch; the tree's search stops here, several times
#: faster). A point deeper inside than this is said to be outside: the sweeps step in
#: millimetres and find the first touch long before.
FAR = 0.02
#: Distance [m] within which two faces count as equally close to a contact point.
TIE = 5e-4
#: Spread [rad] of the nearby faces' normals above which a point is at a mesh edge.
EDGE_SPREAD = np.radians(2.0)


class ObjectSurface:
    """Dense surface samples of a mesh (object frame) with a KD-tree."""

    def __init__(self, mesh: ObjectMesh, spacing: float = SPACING, seed: int = 0) -> None:
        self.trimesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        area = float(np.sum(mesh.face_areas))
        count = int(np.clip(area / spacing**2, MIN_SAMPLES, MAX_SAMPLES))
        pts, faces = trimesh.sample.sample_surface(self.trimesh, count, seed=seed)
        # Every face centroid too, so that small faces are never missed.
        centroids = mesh.vertices[mesh.faces].mean(axis=1)
        self.points = np.vstack([pts, centroids])
        self.faces = np.concatenate([faces, np.arange(len(mesh.faces))]).astype(np.intp)
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)
        self.face_origin = mesh.vertices[mesh.faces[:, 0]]
        self.tree = cKDTree(self.points)
        #: Largest distance [m] of a surface point from its nearest sample, about.
        self.slack = 0.75 * float(np.sqrt(area / count))

    def signed_distance(self, x: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Approximate signed distances (...,) [m] of points (..., 3) (negative inside)
        and the face id (...,) of each nearest sample."""
        flat = np.asarray(x, dtype=float).reshape(-1, 3)
        gap, k = self.tree.query(flat, k=NEIGHBOURS, distance_upper_bound=FAR)
        far = ~np.isfinite(gap[:, 0])
        # Fewer than K samples within FAR: the nearest ones stand for the rest (a max
        # over the same planes); with none, the point is FAR away or more.
        missing = k >= self.points.shape[0]
        k = np.where(missing, k[:, :1], k)
        k[far] = 0
        gap = np.where(missing, gap[:, :1], gap)
        f = self.faces[k]  # (n, K)
        d = np.einsum("ikj,ikj->ik", flat[:, None] - self.face_origin[f], self.face_normals[f])
        best = np.argmax(d, axis=1)
        rows = np.arange(flat.shape[0])
        plane = d[rows, best]
        # Outside, the distance to the nearest sample (less the samples' spacing) bounds
        # the distance from above; beyond a convex edge it exceeds every plane's.
        out = np.where(plane > 0.0, np.maximum(plane, gap[:, 0] - self.slack), plane)
        out[far] = FAR
        shape = np.shape(x)[:-1]
        return out.reshape(shape), f[rows, best].reshape(shape)

    def project(
        self, x: NDArray[np.float64], hints: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Closest mesh points (n, 3) of points (n, 3), and the mesh's outward normals there.

        Without `hints`: the closest face's normal. With `hints` (n, 3), MuJoCo's contact
        normals: the faces within `TIE` of the closest distance are the point's
        neighbourhood; if their normals spread by more than `EDGE_SPREAD` the point is at
        a mesh edge or vertex, where the surface's normal is any of the cone they span:
        the hint is kept if it lies within the cone (no farther from each face normal
        than the spread), else the face normal nearest the hint; inside a face (one
        normal) it is that face's normal."""
        pts = np.asarray(x, dtype=float).reshape(-1, 3)
        closest, dist, tri = trimesh.proximity.closest_point(self.trimesh, pts)
        closest = np.asarray(closest, dtype=float)
        normals = self.face_normals[np.asarray(tri, dtype=np.intp)].copy()
        if hints is None:
            return closest, normals
        for j, p in enumerate(pts):
            hint = np.asarray(hints[j], dtype=float)
            near = np.unique(
                np.append(
                    self.faces[self.tree.query_ball_point(p, float(dist[j]) + 3 * SPACING)], tri[j]
                )
            )
            cp = trimesh.triangles.closest_point(
                self.trimesh.triangles[near], np.repeat(p[None], near.size, axis=0)
            )
            near = near[np.linalg.norm(cp - p, axis=1) <= float(dist[j]) + TIE]
            fn = self.face_normals[near]
            cos = np.clip(fn @ fn.T, -1.0, 1.0)
            spread = float(np.arccos(cos.min()))
            if spread <= EDGE_SPREAD:
                continue
            angles = np.arccos(np.clip(fn @ hint, -1.0, 1.0))
            if angles.max() <= spread + np.radians(1.0):
                normals[j] = hint / np.linalg.norm(hint)
            else:
                normals[j] = fn[int(np.argmin(angles))]
        return closest, normals
