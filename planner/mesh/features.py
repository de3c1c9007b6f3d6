"""Sharp features of an object mesh: face adjacency, sharp edges, sharp vertices.

These are the candidate contacts besides the faces (design section 5): a robot
link touching a *sharp convex edge* has its contact normal in the arc between the
two face normals; touching a *sharp convex vertex*, in the vertex's normal cone
(spanned by the incident face normals). Concave edges and vertices are never
contacts of a convex link, so they are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.mesh.object_mesh import ObjectMesh

_CONVEX_REL = 1e-6  # convexity tolerance, relative to the max radius (float32 files: ~1e-7)


@dataclass(frozen=True, eq=False)
class FaceAdjacency:
    """Pairs of faces sharing an edge (edges with exactly two faces only).

    Attributes:
        pairs: (E, 2) face ids ``(f0, f1)``.
        edges: (E, 2) vertex ids ``(a, b)`` of the shared edge, in the order face
            ``f0`` traverses it (counter-clockwise seen from outside).
        angles: (E,) angle between the two face normals [rad], in [0, pi]; 0 is flat.
        convex: (E,) True if the edge is convex or flat (each face's third vertex is
            on or below the other face's plane).
    """

    pairs: NDArray[np.int64]
    edges: NDArray[np.int64]
    angles: NDArray[np.float64]
    convex: NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class SharpEdges:
    """Convex edges whose dihedral (angle between the face normals) exceeds a threshold.

    Attributes:
        endpoints: (E, 2, 3) edge endpoints ``(a, b)`` [m], ordered as face 0 traverses
            the edge, so that ``b - a`` is parallel to ``normals[:, 0] x normals[:, 1]``.
        normals: (E, 2, 3) unit outward normals of the two faces; a contact on the edge
            has its normal in the arc between them.
        face_ids: (E, 2) the two faces.
        vertex_ids: (E, 2) vertex ids of ``endpoints``.
        angles: (E,) angle between the two normals [rad].
    """

    endpoints: NDArray[np.float64]
    normals: NDArray[np.float64]
    face_ids: NDArray[np.int64]
    vertex_ids: NDArray[np.int64]
    angles: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.face_ids.shape[0])


@dataclass(frozen=True, eq=False)
class SharpVertices:
    """Convex vertices whose normal cone is wide.

    Attributes:
        vertex_ids: (n,) vertex ids.
        positions: (n, 3) vertex positions [m].
        normals: (n, K, 3) distinct unit normals of the incident faces, in
            counter-clockwise order around the vertex seen from outside; rows past
            ``counts[i]`` are zero padding. They span the normal cone.
        counts: (n,) number of valid rows of ``normals``.
        solid_angles: (n,) solid angle of the normal cone [sr], which for a convex
            vertex is its angle defect ``2 pi - sum of incident face angles``.
    """

    vertex_ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    normals: NDArray[np.float64]
    counts: NDArray[np.int64]
    solid_angles: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.vertex_ids.shape[0])

    def cone(self, i: int) -> NDArray[np.float64]:
        """(counts[i], 3) the normals spanning vertex ``i``'s cone."""
        return self.normals[i, : self.counts[i]]


def face_adjacency(mesh: ObjectMesh) -> FaceAdjacency:
    """Faces sharing an edge, the edge, the angle between normals and convexity.

    Edges on a boundary or shared by three or more faces are not included.
    """
    f = mesh.faces
    directed = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    face_of = np.repeat(np.arange(len(f), dtype=np.int64), 3)
    lo, hi = np.sort(directed, axis=1).T
    key = lo * len(mesh.vertices) + hi
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[start, len(k)])
    first = order[start[count == 2]]
    second = order[start[count == 2] + 1]
    pairs = np.stack([face_of[first], face_of[second]], axis=1)
    edges = directed[first]
    n0, n1 = mesh.face_normals[pairs[:, 0]], mesh.face_normals[pairs[:, 1]]
    angles = np.arccos(np.clip(np.einsum("ij,ij->i", n0, n1), -1.0, 1.0))
    # The vertex of f1 off the shared edge, projected on f0's outward normal.
    tri1 = f[pairs[:, 1]]
    off = tri1[(tri1 != edges[:, :1]) & (tri1 != edges[:, 1:])]
    height = np.einsum("ij,ij->i", n0, mesh.vertices[off] - mesh.vertices[edges[:, 0]])
    convex = height <= _CONVEX_REL * mesh.max_radius
    return FaceAdjacency(pairs=pairs, edges=edges, angles=angles, convex=convex)


def sharp_edges(mesh: ObjectMesh, *, angle_deg: float = 30.0) -> SharpEdges:
    """Convex edges whose dihedral (angle between the adjacent face normals) > ``angle_deg``."""
    threshold = _angle(angle_deg)
    adj = face_adjacency(mesh)
    keep = adj.convex & (adj.angles > threshold)
    edges = adj.edges[keep]
    pairs = adj.pairs[keep]
    return SharpEdges(
        endpoints=mesh.vertices[edges],
        normals=mesh.face_normals[pairs],
        face_ids=pairs,
        vertex_ids=edges,
        angles=adj.angles[keep],
    )


def sharp_vertices(mesh: ObjectMesh, *, angle_deg: float = 30.0) -> SharpVertices:
    """Convex vertices whose normal cone is wide.

    A vertex qualifies if it is not on a boundary or non-manifold edge, none of its
    edges is concave, and its normal cone's solid angle (the angle defect) is at
    least that of a circular cone of apex angle ``angle_deg``:
    ``2 pi (1 - cos(angle_deg / 2))``. A box corner (pi/2 sr) qualifies; a vertex in
    the middle of a box edge or face (0 sr), or of a finely tessellated sphere, does not.
    """
    threshold = _angle(angle_deg)
    v, f = mesh.vertices, mesh.faces
    n_v = len(v)
    tri = v[f]
    defect = np.full(n_v, 2.0 * np.pi)
    for corner in range(3):
        e1 = tri[:, (corner + 1) % 3] - tri[:, corner]
        e2 = tri[:, (corner + 2) % 3] - tri[:, corner]
        angle = np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=1), np.einsum("ij,ij->i", e1, e2))
        defect -= np.bincount(f[:, corner], weights=angle, minlength=n_v)
    adj = face_adjacency(mesh)
    ok = np.zeros(n_v, dtype=bool)
    ok[np.unique(f)] = True
    degree = np.bincount(f.ravel(), minlength=n_v)  # faces around each vertex
    paired = np.bincount(adj.edges.ravel(), minlength=n_v)  # 2-face edges around it
    ok &= paired == degree  # closed fan: as many interior edges as faces
    ok[adj.edges[~adj.convex].ravel()] = False
    ok &= defect >= 2.0 * np.pi * (1.0 - np.cos(0.5 * threshold))
    ids = np.flatnonzero(ok)

    cones = [_cone(mesh, int(i)) for i in ids]
    width = max((len(c) for c in cones), default=0)
    normals = np.zeros((len(ids), width, 3))
    for row, cone in enumerate(cones):
        normals[row, : len(cone)] = cone
    return SharpVertices(
        vertex_ids=ids.astype(np.int64),
        positions=v[ids],
        normals=normals,
        counts=np.array([len(c) for c in cones], dtype=np.int64),
        solid_angles=defect[ids],
    )


def _cone(mesh: ObjectMesh, vertex: int) -> NDArray[np.float64]:
    """Distinct incident face normals of a convex vertex, counter-clockwise from outside."""
    incident = np.flatnonzero(np.any(mesh.faces == vertex, axis=1))
    normals = mesh.face_normals[incident]
    axis = normals.sum(axis=0)
    if not np.linalg.norm(axis) > 1e-9:  # opposite faces cancel: no cone axis
        return normals[:1]
    axis /= np.linalg.norm(axis)
    t1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    order = np.argsort(np.arctan2(normals @ t2, normals @ t1), kind="stable")
    normals = normals[order]
    distinct = [normals[0]]
    for n in normals[1:]:
        if n @ distinct[-1] < 1.0 - 1e-9:
            distinct.append(n)
    if len(distinct) > 1 and distinct[0] @ distinct[-1] >= 1.0 - 1e-9:
        distinct.pop()
    return np.asarray(distinct)


def _angle(angle_deg: float) -> float:
    if not np.isfinite(angle_deg) or not 0.0 <= angle_deg < 180.0:
        raise InvalidInputError(f"angle_deg must be in [0, 180), got {angle_deg!r}")
    return float(np.radians(angle_deg))
