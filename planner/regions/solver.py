"""Independent contact regions on a mesh (paper sections 7-11; design sections 4-6).

For contact ``i`` of a generalized prototype, threshold ``Q`` and object orientation
``R``, the independent contact region is the part of the surface where a new face
contact has ``cq_i >= Q`` (eq. 6): by the theorem of design section 4, contacts
chosen anywhere in their regions give a grasp of quality ``>= Q`` (eq. 5). Only face
contacts are covered here (fixed face normal, the point moving over the triangle).

Choices (see also :mod:`.components` for the connection rule):

- Best point: the point of maximum ``cq_i`` on the surface. Frictionless prototype
  (one ``G_i``; the new contacts may have friction): exact, the maximum of the concave
  piecewise-linear ``min_j a_j.w_k'(p)`` over each triangle by enumerating the vertices
  of its small LP (:func:`.maxima.concave_maxima`), then the max over ``k'`` and faces.
  Prototype with friction: ``cq_i = min_k max_k' ...`` is not concave; the best point is
  the best of the face corners, edge midpoints, centroid and every region-polygon
  vertex and piece centroid, each evaluated exactly: a lower bound of the maximum
  (exact whenever the maximum is at one of those points).
- Centre: the area-weighted centroid of the largest component, snapped to the
  nearest point of that component (the paper's "center of the largest region").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.mesh import ObjectMesh
from planner.regions.clip import TRIANGLE, ring_centroids, segment_owner
from planner.regions.components import nearest_in_pieces, piece_components
from planner.regions.faces import FaceTable
from planner.regions.maxima import concave_maxima, quality_at
from planner.regions.pieces import Pieces, region_pieces
from planner.regions.result import ContactRegion, ContactRegions
from planner.wrench import FrictionLike, as_friction, rotation_block

_ORTHO_TOL = 1e-6


class RegionSolver:
    """Regions of one mesh and prototype at any orientation and threshold.

    Building it precomputes the orientation-independent corner wrenches (docs/design.md
    section 5), so each orientation costs one small matrix product per contact plus
    the clipping of the faces the region boundary crosses.

    Args:
        mesh: The target object (object frame, origin at the COM).
        ggp: A spatial prototype (wrench dimension 6).
        torque_scale: ``lam`` [1/m] of the prototype.
        friction: ``None`` (frictionless new contacts), ``(mu, edges)`` or a Friction.
    """

    def __init__(
        self,
        mesh: ObjectMesh,
        ggp: GeneralizedPrototype,
        *,
        torque_scale: float,
        friction: FrictionLike = None,
    ) -> None:
        if not isinstance(mesh, ObjectMesh):
            raise InvalidInputError(f"mesh must be an ObjectMesh, got {type(mesh).__name__}")
        if not isinstance(ggp, GeneralizedPrototype):
            raise InvalidInputError(f"ggp must be a GeneralizedPrototype, got {type(ggp).__name__}")
        if ggp.dim != 6:
            raise InvalidInputError(
                f"regions on a mesh need a spatial prototype (wrench dim 6), got {ggp.dim}"
            )
        lam = float(torque_scale)
        if not np.isfinite(lam) or lam <= 0:
            raise InvalidInputError(f"torque_scale must be finite and > 0, got {torque_scale}")
        fr = as_friction(friction)
        if fr is not None and fr.edges < 3:
            raise InvalidInputError(f"a spatial friction cone needs >= 3 edges, got {fr.edges}")
        self.mesh, self.ggp, self.friction = mesh, ggp, fr
        self.table = FaceTable.build(mesh, lam, fr)
        self._facets: list[NDArray[np.intp]] = []
        self._groups: list[list[NDArray[np.intp]]] = []
        for i in range(ggp.n_contacts):
            sets = [s for s in ggp.facet_sets(i) if s.size]
            union = np.unique(np.concatenate(sets)) if sets else np.zeros(0, np.intp)
            self._facets.append(union)
            self._groups.append([np.searchsorted(union, s) for s in sets])

    @property
    def torque_scale(self) -> float:
        return self.table.torque_scale

    def _values(self, i: int, block: NDArray[np.float64]) -> NDArray[np.float64]:
        rotated = self.ggp.scaled_normals[self._facets[i]] @ block  # rows (B' a_j)'
        return self.table.corner_values(rotated)

    def areas(
        self, rotations: ArrayLike, threshold: float, *, largest: bool = False
    ) -> NDArray[np.float64]:
        """Region sizes at many orientations: ``(N, c)`` [m^2].

        Args:
            rotations: ``(N, 3, 3)`` or ``(3, 3)`` rotation matrices.
            threshold: ``Q`` (absolute).
            largest: Area of the largest component (the region-size objective of
                paper section 10, step 3(b)i) instead of the total area.
        """
        rots = _rotations(rotations)
        q = _threshold(threshold)
        out = np.zeros((rots.shape[0], self.ggp.n_contacts))
        two_a = 2.0 * self.mesh.face_areas
        for n, rot in enumerate(rots):
            block = rotation_block(rot)
            for i in range(self.ggp.n_contacts):
                pieces = region_pieces(self._values(i, block), self._groups[i], q)
                area = pieces.area_st * two_a[pieces.face]
                if largest and area.size:
                    n_comp, labels = piece_components(self.table, pieces)
                    out[n, i] = np.bincount(labels, area, minlength=n_comp).max()
                else:
                    out[n, i] = area.sum()
        return out

    def regions(self, rotation: ArrayLike, threshold: float) -> ContactRegions:
        """Exact regions, components, best points and centres at one orientation."""
        rot = _rotations(rotation)
        if rot.shape[0] != 1:
            raise InvalidInputError("regions() takes one rotation (3, 3)")
        q = _threshold(threshold)
        block = rotation_block(rot[0])
        out = tuple(self._contact(i, self._values(i, block), q) for i in range(self.ggp.n_contacts))
        return ContactRegions(out, rot[0].copy(), q, self.torque_scale, self.friction)

    def _contact(self, i: int, values: NDArray[np.float64], q: float) -> ContactRegion:
        t = self.table
        groups = self._groups[i]
        pieces = region_pieces(values, groups, q)
        n_f = t.n_faces
        area = pieces.area_st * 2.0 * self.mesh.face_areas[pieces.face]
        n_comp, labels = piece_components(t, pieces)
        comp_area = np.bincount(labels, area, minlength=n_comp)
        face_q, face_st = self._face_maxima(values, groups, pieces)
        best_face = int(np.argmax(face_q))
        best_q = float(face_q[best_face])
        best_point = t.to_points(np.array([best_face]), face_st[best_face : best_face + 1])[0]
        best_comp = -1
        on_face = np.flatnonzero(pieces.face == best_face)
        if best_q >= q and on_face.size:
            _, piece, _ = nearest_in_pieces(t, pieces, on_face, best_point)
            best_comp = int(labels[piece])
        largest = int(np.argmax(comp_area)) if n_comp else -1
        center, center_face = np.full(3, np.nan), -1
        if largest >= 0:
            members = np.flatnonzero(labels == largest)
            centroid = _centroid(t, pieces, members, area)
            center, piece, _ = nearest_in_pieces(t, pieces, members, centroid)
            center_face = int(pieces.face[piece])
        points = t.to_points(
            pieces.face[pieces.ring_piece[segment_owner(pieces.offsets)]], pieces.points
        )
        region = ContactRegion(
            contact=i,
            threshold=q,
            points=points,
            face_coords=pieces.points,
            offsets=pieces.offsets,
            ring_piece=pieces.ring_piece,
            ring_hole=pieces.ring_hole,
            piece_face=pieces.face,
            piece_area=area,
            piece_component=labels,
            component_area=comp_area.astype(np.float64),
            face_area=np.bincount(pieces.face, area, minlength=n_f).astype(np.float64),
            face_quality=face_q,
            best_point=best_point,
            best_face=best_face,
            best_quality=best_q,
            best_component=best_comp,
            largest_component=largest,
            center=center,
            center_face=center_face,
            face_corners=t.corners,
        )
        for arr in (region.points, region.face_coords, region.piece_area, region.face_area):
            arr.setflags(write=False)
        return region

    def _face_maxima(
        self, values: NDArray[np.float64], groups: list[NDArray[np.intp]], pieces: Pieces
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        _, n_f, kp, _ = values.shape
        if not groups:
            return np.full(n_f, np.inf), np.broadcast_to(TRIANGLE.mean(0), (n_f, 2)).copy()
        if len(groups) == 1:  # frictionless prototype: concave per primitive, exact
            vals = np.empty((n_f, kp))
            sts = np.empty((n_f, kp, 2))
            for k in range(kp):
                vals[:, k], sts[:, k] = concave_maxima(
                    values[:, :, k][..., groups[0]].transpose(1, 2, 0)
                )
            best = np.argmax(vals, axis=1)
            return vals[np.arange(n_f), best], sts[np.arange(n_f), best]
        fixed = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0], [0.5, 0.5], [0, 0.5], [1 / 3, 1 / 3]])
        face = np.repeat(np.arange(n_f), fixed.shape[0])
        st = np.tile(fixed, (n_f, 1))
        if pieces.n_pieces:
            area, mom = ring_centroids(pieces.points, pieces.offsets)
            ext = ~pieces.ring_hole
            cen = mom[ext] / np.where(area[ext] == 0, 1.0, area[ext])[:, None]
            owner = pieces.face[pieces.ring_piece[segment_owner(pieces.offsets)]]
            face = np.concatenate([face, owner, pieces.face[pieces.ring_piece[ext]]])
            st = np.concatenate([st, pieces.points, cen])
        cq = quality_at(values, groups, face, st)
        order = np.lexsort((-cq, face))
        first = np.r_[True, face[order][1:] != face[order][:-1]]
        pick = order[first]
        return cq[pick], st[pick]


def _centroid(
    table: FaceTable, pieces: Pieces, members: NDArray[np.intp], area: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Area-weighted centroid ``(3,)`` [m] of the pieces ``members``."""
    ring_area, mom = ring_centroids(pieces.points, pieces.offsets)
    sign = np.where(pieces.ring_hole, -1.0, 1.0) * np.sign(ring_area)
    a = np.bincount(pieces.ring_piece, sign * ring_area, minlength=pieces.n_pieces)
    m = np.stack(
        [
            np.bincount(pieces.ring_piece, sign * mom[:, k], minlength=pieces.n_pieces)
            for k in (0, 1)
        ],
        axis=1,
    )
    st = m[members] / a[members, None]
    pts = table.to_points(pieces.face[members], st)
    w = area[members]
    return (w[:, None] * pts).sum(axis=0) / w.sum()


def _rotations(rotations: ArrayLike) -> NDArray[np.float64]:
    r = finite_array(rotations, "rotation", ndim=(2, 3))
    if r.ndim == 2:
        r = r[None]
    if r.shape[1:] != (3, 3) or r.shape[0] == 0:
        raise InvalidInputError(f"rotations must be (3, 3) or (N, 3, 3), got {r.shape}")
    err = np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(r)
    bad = np.flatnonzero((err > _ORTHO_TOL) | (det <= 0))
    if bad.size:
        raise InvalidInputError(
            f"rotation {bad[0]} is not a proper rotation (|R'R - I| = {err[bad[0]]:.3g}, "
            f"det = {det[bad[0]]:.3g})"
        )
    return r


def _threshold(threshold: float) -> float:
    try:
        q = float(threshold)
    except (TypeError, ValueError):
        raise InvalidInputError(f"threshold must be a number, got {threshold!r}") from None
    if not np.isfinite(q) or q < 0:
        raise InvalidInputError(f"threshold must be finite and >= 0, got {threshold}")
    return q


def contact_regions(
    mesh: ObjectMesh,
    ggp: GeneralizedPrototype,
    rotation: ArrayLike,
    *,
    torque_scale: float,
    threshold: float,
    friction: FrictionLike = None,
) -> ContactRegions:
    """Independent contact regions ``{cq_i >= Q}`` (eqs. 5-6) of every contact on a mesh.

    Args:
        mesh: Target object.
        ggp: Spatial generalized prototype.
        rotation: ``(3, 3)`` orientation of the object relative to the prototype frame.
        torque_scale: ``lam`` [1/m] of the prototype.
        threshold: ``Q`` (absolute; e.g. ``fraction * ggp.quality``), ``>= 0``.
        friction: Cone of the new contacts (``None``: frictionless).
    """
    solver = RegionSolver(mesh, ggp, torque_scale=torque_scale, friction=friction)
    return solver.regions(rotation, threshold)


def region_areas(
    mesh: ObjectMesh,
    ggp: GeneralizedPrototype,
    rotations: ArrayLike,
    *,
    torque_scale: float,
    threshold: float,
    friction: FrictionLike = None,
    largest: bool = False,
) -> NDArray[np.float64]:
    """Region areas ``(N, c)`` [m^2] at orientations ``(N, 3, 3)`` (total, or the largest
    component with ``largest=True``): the region-size objective of section 10."""
    solver = RegionSolver(mesh, ggp, torque_scale=torque_scale, friction=friction)
    return solver.areas(rotations, threshold, largest=largest)
