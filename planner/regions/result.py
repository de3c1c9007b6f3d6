"""Results of the contact-region stage: frozen dataclasses with documented shapes.

:class:`ContactRegion` holds one contact's exact region (polygons on faces in the
object frame, areas, components, heat-map values, best point and centre);
:class:`ContactRegions` one per contact at one orientation. See :mod:`.solver`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.regions.clip import crossing_parity, ring_segments, segment_owner
from planner.wrench import Friction


@dataclass(frozen=True, eq=False)
class ContactRegion:
    """The independent contact region of one contact: exact polygons on the faces.

    Lengths: ``F`` faces, ``N`` pieces (a piece is one connected polygon on one face;
    frictionless regions have at most one per face, convex), ``R`` rings, ``P`` ring
    vertices, ``C`` components. Points are in the target object's own frame [m]
    (``R @ p`` places them in the prototype frame).

    Attributes:
        contact: Prototype contact index ``i``.
        threshold: ``Q`` (absolute quality units).
        points: ``(P, 3)`` ring vertices [m]; ring ``r`` is
            ``points[offsets[r]:offsets[r + 1]]`` (not closed), counter-clockwise or
            not (use ``ring_hole``).
        face_coords: ``(P, 2)`` the same vertices in face coordinates ``(s, t)``,
            ``p = v0 + s (v1 - v0) + t (v2 - v0)``.
        offsets: ``(R + 1,)`` ring offsets.
        ring_piece: ``(R,)`` piece of each ring.
        ring_hole: ``(R,)`` True for an interior ring (a hole; only with friction).
        piece_face: ``(N,)`` face of each piece, non-decreasing.
        piece_area: ``(N,)`` piece areas [m^2].
        piece_component: ``(N,)`` component label of each piece.
        component_area: ``(C,)`` component areas [m^2].
        face_area: ``(F,)`` region area on each face [m^2] (heat map).
        face_quality: ``(F,)`` maximum of ``cq_i`` over each face (heat map): exact for a
            frictionless prototype, else a lower bound (see the module notes).
        best_point: ``(3,)`` point of maximum ``cq_i`` found [m].
        best_face: Its face.
        best_quality: ``cq_i`` there.
        best_component: Component holding the best point (``-1``: below ``Q``).
        largest_component: Component of largest area (``-1``: empty region).
        center: ``(3,)`` centre of the largest component [m] (NaN if empty).
        center_face: Its face (``-1`` if empty).
        face_corners: ``(F, 3, 3)`` the mesh's face corners ``v0, v1, v2`` [m].
    """

    contact: int
    threshold: float
    points: NDArray[np.float64]
    face_coords: NDArray[np.float64]
    offsets: NDArray[np.int64]
    ring_piece: NDArray[np.int64]
    ring_hole: NDArray[np.bool_]
    piece_face: NDArray[np.int64]
    piece_area: NDArray[np.float64]
    piece_component: NDArray[np.int64]
    component_area: NDArray[np.float64]
    face_area: NDArray[np.float64]
    face_quality: NDArray[np.float64]
    best_point: NDArray[np.float64]
    best_face: int
    best_quality: float
    best_component: int
    largest_component: int
    center: NDArray[np.float64]
    center_face: int
    face_corners: NDArray[np.float64]

    @property
    def area(self) -> float:
        """Total region area [m^2]."""
        return float(self.piece_area.sum())

    @property
    def largest_area(self) -> float:
        """Area of the largest component [m^2] (0 if empty)."""
        return float(self.component_area.max(initial=0.0))

    @property
    def n_components(self) -> int:
        return int(self.component_area.shape[0])

    def contains(self, faces: ArrayLike, face_coords: ArrayLike) -> NDArray[np.bool_]:
        """Are the points ``face_coords`` ``(n, 2)`` of faces ``faces`` ``(n,)`` in the region?

        Even-odd test against the pieces of each point's face; points on a piece
        boundary may go either way.
        """
        f = np.asarray(faces, dtype=np.int64).ravel()
        st = finite_array(face_coords, "face_coords", ndim=2)
        if st.shape != (f.size, 2):
            raise InvalidInputError(f"face_coords must be ({f.size}, 2), got {st.shape}")
        n_faces = self.face_area.shape[0]
        if f.size and (f.min() < 0 or f.max() >= n_faces):
            raise InvalidInputError(f"face ids must be in 0..{n_faces - 1}")
        lo = np.searchsorted(self.piece_face, f, side="left")
        hi = np.searchsorted(self.piece_face, f, side="right")
        q_idx = np.repeat(np.arange(f.size), hi - lo)  # (query, piece) pairs
        p_idx = np.repeat(lo - np.cumsum(np.r_[0, (hi - lo)[:-1]]), hi - lo) + np.arange(q_idx.size)
        a_all, b_all = ring_segments(self.face_coords, self.offsets)
        seg_piece = self.ring_piece[segment_owner(self.offsets)]
        order = np.argsort(seg_piece, kind="stable")
        seg_start = np.searchsorted(seg_piece[order], np.arange(self.piece_face.size + 1))
        n_seg = np.diff(seg_start)[p_idx]
        pair = np.repeat(np.arange(p_idx.size), n_seg)
        seg = order[
            np.repeat(seg_start[p_idx] - np.cumsum(np.r_[0, n_seg[:-1]]), n_seg)
            + np.arange(pair.size)
        ]
        inside = crossing_parity(a_all[seg], b_all[seg], st[q_idx[pair]], pair, p_idx.size)
        out = np.zeros(f.size, dtype=bool)
        np.logical_or.at(out, q_idx, inside)
        return out

    def triangles(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """A triangulation of the region for drawing: corners ``(T, 3, 3)`` [m] and the
        face of each triangle ``(T,)``. The triangles cover the pieces exactly."""
        if not self.piece_face.size:
            return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
        rings = shapely.linearrings(self.face_coords, indices=segment_owner(self.offsets))
        polys = []
        for p in range(self.piece_face.size):
            mine = self.ring_piece == p
            ext = rings[mine & ~self.ring_hole][0]
            polys.append(shapely.Polygon(ext, holes=list(rings[mine & self.ring_hole])))
        tris, owner = shapely.get_parts(
            shapely.constrained_delaunay_triangles(np.array(polys, dtype=object)),
            return_index=True,
        )
        st = shapely.get_coordinates(shapely.get_exterior_ring(tris)).reshape(-1, 4, 2)[:, :3]
        face = self.piece_face[owner]
        c = self.face_corners[np.repeat(face, 3)]
        st = st.reshape(-1, 2)
        pts = c[:, 0] + st[:, :1] * (c[:, 1] - c[:, 0]) + st[:, 1:] * (c[:, 2] - c[:, 0])
        return pts.reshape(-1, 3, 3), face.astype(np.int64)


@dataclass(frozen=True, eq=False)
class ContactRegions:
    """Independent contact regions of every contact at one orientation.

    Attributes:
        regions: One :class:`ContactRegion` per prototype contact (``c``).
        rotation: ``(3, 3)`` object orientation relative to the prototype frame.
        threshold: ``Q`` (absolute).
        torque_scale: ``lam`` [1/m] (the prototype's).
        friction: Cone of the new contacts, or ``None``.
    """

    regions: tuple[ContactRegion, ...]
    rotation: NDArray[np.float64]
    threshold: float
    torque_scale: float
    friction: Friction | None

    @property
    def areas(self) -> NDArray[np.float64]:
        """``(c,)`` total region areas [m^2]."""
        return np.array([r.area for r in self.regions])

    @property
    def largest_areas(self) -> NDArray[np.float64]:
        """``(c,)`` areas of the largest components [m^2]."""
        return np.array([r.largest_area for r in self.regions])

    @property
    def face_areas(self) -> NDArray[np.float64]:
        """``(c, F)`` region area per contact and face [m^2] (viewer heat map)."""
        return np.stack([r.face_area for r in self.regions])

    @property
    def face_qualities(self) -> NDArray[np.float64]:
        """``(c, F)`` max ``cq_i`` per contact and face (viewer heat map)."""
        return np.stack([r.face_quality for r in self.regions])

    @property
    def best_points(self) -> NDArray[np.float64]:
        """``(c, 3)`` best points [m]."""
        return np.stack([r.best_point for r in self.regions])

    @property
    def best_qualities(self) -> NDArray[np.float64]:
        """``(c,)`` ``cq_i`` at the best points; their minimum bounds the grasp's Q (eq. 6)."""
        return np.array([r.best_quality for r in self.regions])

    @property
    def centers(self) -> NDArray[np.float64]:
        """``(c, 3)`` centres of the largest components [m]."""
        return np.stack([r.center for r in self.regions])
