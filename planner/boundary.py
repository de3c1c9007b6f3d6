"""The object boundary surface: candidate contacts on a mesh (paper section 11;
design section 5).

Three kinds of frictionless contact with a polyhedron:

- *Face* contacts: fixed face normal, the point anywhere on the triangle. Each face is
  sampled at its centroid, or at the centroids of ``k^2`` congruent sub-triangles when
  it is larger than ``face_spacing``. Every sample carries its *slack*: the largest
  distance from it to a point of its (sub-)triangle. Moving the point by ``s`` changes
  the wrench by at most ``lam * s`` (only the torque changes, ``|f| = 1``), so the
  sample's contact quality plus ``lam * s * max |a_j torque part|`` bounds the contact
  quality anywhere on its piece of the face: the search's upper bounds use it.
- *Edge* contacts on sharp convex edges: a robot surface touching the edge has its
  normal in the arc between the two face normals. The edge's midpoint, with normals
  sampled inside the arc, and the half-length as its slack.
- *Vertex* contacts at sharp convex vertices: normals sampled inside the vertex's
  normal cone.

Candidate wrenches are computed once per object, in the object frame; orientations
are searched by rotating the prototype's facet normals instead (design section 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.mesh import ObjectMesh, SharpEdges, sharp_edges, sharp_vertices
from planner.wrench import Friction, FrictionLike, as_friction, contact_wrenches

#: Row kinds of a :class:`BoundarySurface`.
FACE, EDGE, VERTEX = 0, 1, 2
KIND_NAMES = ("face", "edge", "vertex")


@dataclass(frozen=True, eq=False)
class BoundarySurface:
    """Candidate contacts of one object, with their wrenches.

    Rows are laid out as: face samples, then edge samples, then vertex samples.

    Attributes:
        points: ``(M, 3)`` contact points [m], object frame (origin at the COM).
        normals: ``(M, 3)`` unit outward normals.
        kind: ``(M,)`` one of ``FACE``, ``EDGE``, ``VERTEX``.
        feature: ``(M,)`` face id, sharp-edge id or sharp-vertex id of each row.
        wrenches: ``(M, k, 6)`` unit contact wrenches (``k = 1`` frictionless).
        slack: ``(M,)`` [m] the farthest point of the face piece (or edge) a sample
            stands for; 0 for vertex samples. Sampled normals of edges and vertices
            are discrete: bounds hold over the points, at those normals.
        n_faces: Number of faces ``F`` of the mesh.
        torque_scale: The ``lam`` used [1/m] (the prototype's).
        friction: The friction model of the new contacts, or ``None``.
    """

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    kind: NDArray[np.int8]
    feature: NDArray[np.int64]
    wrenches: NDArray[np.float64]
    slack: NDArray[np.float64]
    n_faces: int
    torque_scale: float
    friction: Friction | None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_face_rows(self) -> int:
        """Rows that sample faces (the first rows)."""
        return int(np.count_nonzero(self.kind == FACE))


_MAX_ARC = np.radians(179.0)  # [rad] wider arcs (a fold back onto itself) have no midway normal
_MIN_AXIS = 1e-6  # a vertex cone whose mean normal is shorter has no axis


def _defined_arcs(edges: SharpEdges) -> SharpEdges:
    """The sharp edges whose two normals are not (nearly) opposite: the great arc between
    opposite normals is undefined (a zero-thickness fin's edge)."""
    keep = edges.angles < _MAX_ARC
    if np.all(keep):
        return edges
    return SharpEdges(
        endpoints=edges.endpoints[keep],
        normals=edges.normals[keep],
        face_ids=edges.face_ids[keep],
        vertex_ids=edges.vertex_ids[keep],
        angles=edges.angles[keep],
    )


def _slerp(
    a: NDArray[np.float64], b: NDArray[np.float64], t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Unit vectors on the great arc from ``a`` to ``b`` ``(E, 3)`` at fractions ``t``."""
    cos = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    omega = np.arccos(cos)[:, None, None]
    sin = np.sin(omega)
    tt = t[None, :, None]
    wa = np.where(sin > 1e-9, np.sin((1 - tt) * omega) / np.maximum(sin, 1e-12), 1 - tt)
    wb = np.where(sin > 1e-9, np.sin(tt * omega) / np.maximum(sin, 1e-12), tt)
    v = wa * a[:, None, :] + wb * b[:, None, :]
    return v / np.linalg.norm(v, axis=2, keepdims=True)


def boundary_surface(
    mesh: ObjectMesh,
    *,
    torque_scale: float,
    friction: FrictionLike = None,
    edge_angle_deg: float = 30.0,
    vertex_angle_deg: float = 30.0,
    arc_samples: int = 3,
    face_spacing: float | None = None,
) -> BoundarySurface:
    """Candidate contacts of ``mesh`` (faces, sharp edges, sharp vertices) and their wrenches.

    Args:
        mesh: The validated object.
        torque_scale: The prototype's ``lam`` [1/m] (targets use the prototype's).
        friction: Friction of the new contacts (``None``: frictionless, as in the paper).
        edge_angle_deg: Dihedral above which a convex edge is a contact candidate.
        vertex_angle_deg: Normal-cone opening above which a convex vertex is one.
        arc_samples: Normals sampled strictly inside each sharp edge's arc.
        face_spacing: Largest slack [m] of a face sample: bigger faces are split into
            sub-triangles. ``None``: one sample per face.
    """
    v, f = mesh.vertices, mesh.faces
    n_faces = f.shape[0]
    centres, slack, face_of = _face_samples(v[f], face_spacing)
    pts = [centres]
    nrm = [mesh.face_normals[face_of]]
    kind = [np.full(centres.shape[0], FACE)]
    feature = [face_of]
    slacks = [slack]

    edges = sharp_edges(mesh, angle_deg=edge_angle_deg)
    edges = _defined_arcs(edges)
    if len(edges) and arc_samples > 0:
        # Edge midpoints, normals inside the arc; the slack covers the whole segment.
        t = np.arange(1, arc_samples + 1) / (arc_samples + 1)
        arcs = _slerp(edges.normals[:, 0], edges.normals[:, 1], t)  # (E, s, 3)
        a, b = edges.endpoints[:, 0], edges.endpoints[:, 1]
        pts.append(np.repeat(0.5 * (a + b), arc_samples, axis=0))
        nrm.append(arcs.reshape(-1, 3))
        kind.append(np.full(arcs.shape[0] * arc_samples, EDGE))
        feature.append(np.repeat(np.arange(len(edges)), arc_samples))
        slacks.append(np.repeat(0.5 * np.linalg.norm(b - a, axis=1), arc_samples))

    verts = sharp_vertices(mesh, angle_deg=vertex_angle_deg)
    for i in range(len(verts)):
        cone = verts.cone(i)
        axis = cone.mean(axis=0)
        if not np.linalg.norm(axis) > _MIN_AXIS:  # a degenerate cone: no defined direction
            continue
        axis /= np.linalg.norm(axis)
        inner = cone + axis
        samples = np.vstack([axis, inner / np.linalg.norm(inner, axis=1, keepdims=True)])
        pts.append(np.repeat(verts.positions[i : i + 1], samples.shape[0], axis=0))
        nrm.append(samples)
        kind.append(np.full(samples.shape[0], VERTEX))
        feature.append(np.full(samples.shape[0], i))
        slacks.append(np.zeros(samples.shape[0]))

    points = np.concatenate(pts)
    normals = np.concatenate(nrm)
    # Degenerate rows (a zero-area face's normal, an arc or cone with no direction) are
    # dropped: their normals are not unit vectors.
    good = np.all(np.isfinite(points), axis=1) & np.all(np.isfinite(normals), axis=1)
    good[good] &= np.abs(np.linalg.norm(normals[good], axis=1) - 1.0) < 1e-6
    points, normals = points[good], normals[good]
    fr = as_friction(friction)
    wrenches = contact_wrenches(points, normals, torque_scale=torque_scale, friction=fr)
    return BoundarySurface(
        points=points,
        normals=normals,
        kind=np.concatenate(kind).astype(np.int8)[good],
        feature=np.concatenate(feature).astype(np.int64)[good],
        wrenches=wrenches,
        slack=np.concatenate(slacks)[good],
        n_faces=n_faces,
        torque_scale=float(torque_scale),
        friction=fr,
    )


def _face_samples(
    tri: NDArray[np.float64], spacing: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Sample points ``(S, 3)``, their slack ``(S,)`` and face ids ``(S,)`` of triangles
    ``(F, 3, 3)``: centroids of ``k^2`` congruent sub-triangles per face."""
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None, :], axis=2).max(axis=1)
    if spacing is None:
        return centre, radius, np.arange(tri.shape[0])
    k = np.maximum(1, np.ceil(radius / spacing)).astype(int)
    pts, slk, ids = [], [], []
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        bary, sub_radius = _sub_triangle_centres(int(kk))  # (s, 3)
        p = np.einsum("sc,fcd->fsd", bary, tri[sel]).reshape(-1, 3)
        pts.append(p)
        slk.append(np.repeat(radius[sel] / kk, bary.shape[0]) * sub_radius)
        ids.append(np.repeat(sel, bary.shape[0]))
    return np.concatenate(pts), np.concatenate(slk), np.concatenate(ids)


def _sub_triangle_centres(k: int) -> tuple[NDArray[np.float64], float]:
    """Barycentric centroids of the ``k^2`` sub-triangles of a ``k``-fold split, and the
    ratio of a sub-triangle's slack to ``radius / k`` (1: they are similar, scaled 1/k,
    and the inverted ones have the same circum-distance from their centroid)."""
    cells = []
    for i in range(k):
        for j in range(k - i):
            cells.append([(i + 1 / 3) / k, (j + 1 / 3) / k])  # upright, corner offset 1/3
            if j < k - i - 1:
                cells.append([(i + 2 / 3) / k, (j + 2 / 3) / k])  # inverted
    ab = np.array(cells)
    return np.column_stack([1 - ab.sum(axis=1), ab]), 1.0
