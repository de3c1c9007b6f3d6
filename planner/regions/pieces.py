"""The exact region ``{cq_i >= Q}`` of one contact on every face (paper eqs. 5-6).

With corner values ``D[v, f, k', j] = a_j.(B w_k'(v_v))`` (see :mod:`.faces`), the
constraint of facet ``j`` on face ``f`` for new-contact primitive ``k'`` is the
half-plane ``D_j(s, t) >= Q`` of face coordinates.

- Frictionless prototype and new contacts (one group ``G_i``, one primitive): the
  region on a face is the triangle clipped by the ``|G_i|`` half-planes, one convex
  polygon (:func:`.clip.clip_triangles`).
- In general ``cq_i = min_k max_k' min_{j in G_ik} D_j`` (eq. 6 with friction), so the
  region is ``cap_k cup_k' P_kk'`` with convex ``P_kk'`` clipped as above. Faces where
  the answer is decided by the corner signs (some ``k`` has an unclipped ``P_kk'``: no
  constraint; some ``k`` has only empty ``P_kk'``: empty face) skip the boolean
  operations; a face with a single non-trivial convex piece uses it directly; the
  rest go through shapely's (exact-predicate) union and intersection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from planner.regions.clip import TRIANGLE, clip_triangles, polygon_areas

#: Pieces thinner than this (2 area / perimeter, face-coordinate units) are rounding
#: slivers, e.g. where a region boundary runs exactly along a mesh edge: dropped.
SLIVER_WIDTH = 1e-13


@dataclass(frozen=True, eq=False)
class Pieces:
    """Region pieces of one contact in face coordinates (internal, ragged).

    Attributes:
        points: ``(P, 2)`` ring vertices ``(s, t)``; ring ``r`` is
            ``points[offsets[r]:offsets[r + 1]]``, not closed.
        offsets: ``(R + 1,)`` ring offsets.
        ring_piece: ``(R,)`` piece of each ring.
        ring_hole: ``(R,)`` True for a hole (interior ring).
        face: ``(N,)`` face of each piece.
        area_st: ``(N,)`` piece area in face-coordinate units (the triangle is 1/2).
    """

    points: NDArray[np.float64]
    offsets: NDArray[np.int64]
    ring_piece: NDArray[np.int64]
    ring_hole: NDArray[np.bool_]
    face: NDArray[np.int64]
    area_st: NDArray[np.float64]

    @property
    def n_pieces(self) -> int:
        return int(self.face.shape[0])


def _convex_pieces(
    poly: NDArray[np.float64], counts: NDArray[np.int64], faces: NDArray[np.int64]
) -> Pieces:
    areas = polygon_areas(poly, counts)
    keep = (counts >= 3) & (areas > 0.5 * SLIVER_WIDTH * _perimeters(poly, counts))
    poly, counts, faces, areas = poly[keep], counts[keep], faces[keep], areas[keep]
    mask = np.arange(poly.shape[1])[None, :] < counts[:, None]
    n = faces.shape[0]
    return Pieces(
        points=poly[mask],
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        ring_piece=np.arange(n, dtype=np.int64),
        ring_hole=np.zeros(n, dtype=bool),
        face=faces.astype(np.int64),
        area_st=areas,
    )


def _perimeters(poly: NDArray[np.float64], counts: NDArray[np.int64]) -> NDArray[np.float64]:
    cap = poly.shape[1]
    idx = np.arange(cap)[None, :]
    nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
    step = np.take_along_axis(poly, nxt[..., None], axis=1) - poly
    return np.where(idx < counts[:, None], np.linalg.norm(step, axis=2), 0.0).sum(axis=1)


def _shapely_pieces(geoms: NDArray[np.object_], faces: NDArray[np.int64]) -> Pieces:
    parts, owner = shapely.get_parts(geoms, return_index=True)
    ok = (shapely.get_type_id(parts) == 3) & (
        shapely.area(parts) > 0.5 * SLIVER_WIDTH * shapely.length(parts)
    )
    parts, owner = parts[ok], owner[ok]
    rings, ring_piece = shapely.get_rings(parts, return_index=True)
    coords, point_ring = shapely.get_coordinates(rings, return_index=True)
    ring_len = np.bincount(point_ring, minlength=rings.shape[0])
    # get_rings lists the exterior first, then the holes, per polygon
    first = np.r_[True, ring_piece[1:] != ring_piece[:-1]]
    keep = np.ones(coords.shape[0], dtype=bool)
    keep[np.cumsum(ring_len) - 1] = False  # drop the closing point of each ring
    return Pieces(
        points=coords[keep],
        offsets=np.concatenate([[0], np.cumsum(ring_len - 1)]).astype(np.int64),
        ring_piece=ring_piece.astype(np.int64),
        ring_hole=~first,
        face=faces[owner].astype(np.int64),
        area_st=np.asarray(shapely.area(parts), dtype=np.float64),
    )


def concat_pieces(items: list[Pieces]) -> Pieces:
    """Concatenate piece sets, ordered by face."""
    items = [p for p in items if p.n_pieces]
    if not items:
        z = np.zeros(0, dtype=np.int64)
        return Pieces(np.zeros((0, 2)), np.zeros(1, np.int64), z, z.astype(bool), z, np.zeros(0))
    pts: list[NDArray[np.float64]] = []
    offs: list[NDArray[np.int64]] = [np.zeros(1, dtype=np.int64)]
    ring_piece: list[NDArray[np.int64]] = []
    hole: list[NDArray[np.bool_]] = []
    face: list[NDArray[np.int64]] = []
    area: list[NDArray[np.float64]] = []
    n_pts, n_pieces = 0, 0
    for p in items:
        pts.append(p.points)
        offs.append(p.offsets[1:] + n_pts)
        ring_piece.append(p.ring_piece + n_pieces)
        hole.append(p.ring_hole)
        face.append(p.face)
        area.append(p.area_st)
        n_pts += p.points.shape[0]
        n_pieces += p.n_pieces
    merged = Pieces(
        np.concatenate(pts),
        np.concatenate(offs),
        np.concatenate(ring_piece),
        np.concatenate(hole),
        np.concatenate(face),
        np.concatenate(area),
    )
    return _sorted_by_face(merged)


def _sorted_by_face(p: Pieces) -> Pieces:
    order = np.argsort(p.face, kind="stable")
    if np.all(order == np.arange(order.size)):
        return p
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    ring_order = np.lexsort((np.arange(p.ring_piece.size), rank[p.ring_piece]))
    lengths = np.diff(p.offsets)[ring_order]
    starts = p.offsets[:-1][ring_order]
    idx = np.concatenate([np.arange(s, s + n) for s, n in zip(starts, lengths, strict=True)])
    return Pieces(
        p.points[idx],
        np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        rank[p.ring_piece[ring_order]],
        p.ring_hole[ring_order],
        p.face[order],
        p.area_st[order],
    )


def region_pieces(values: NDArray[np.float64], groups: list[NDArray[np.intp]], q: float) -> Pieces:
    """The exact region ``{cq_i >= q}`` on every face.

    Args:
        values: ``(3, F, k', J_i)`` corner values of the contact's facets.
        groups: Non-empty ``G_ik`` as indices into the ``J_i`` axis, one per ``k``.
        q: Threshold ``Q`` (absolute).
    """
    _, f, kp, n_j = values.shape
    faces = np.arange(f, dtype=np.int64)
    if not groups:  # unconstrained contact: every face is full
        poly = np.broadcast_to(TRIANGLE, (f, 3, 2)).copy()
        return _convex_pieces(poly, np.full(f, 3, dtype=np.int64), faces)
    if len(groups) == 1 and kp == 1:
        vals = values[:, :, 0] if groups[0].size == n_j else values[:, :, 0][..., groups[0]]
        vals = vals.transpose(1, 0, 2)  # (F, 3, g)
        poly, counts = clip_triangles(vals - q)
        return _convex_pieces(poly, counts, faces)
    n_k = len(groups)
    # pass 1: corner signs decide most (face, k, k'), for all groups in one product;
    # faces that some k excludes entirely are skipped
    # (a facet below Q at all three corners kills P_kk'; one below Q at some corner
    # keeps it from being the whole face; ties go on to the clipping, which is exact)
    lt0, lt1, lt2 = (values[v].reshape(f * kp, n_j) < q for v in range(3))
    member = np.zeros((n_j, n_k), dtype=np.float32)
    for k, group in enumerate(groups):
        member[group, k] = 1.0
    kills = (lt0 & lt1 & lt2).astype(np.float32) @ member  # (F * k', K)
    breaks = (lt0 | lt1 | lt2).astype(np.float32) @ member
    empty = (kills > 0).reshape(f, kp, n_k).transpose(0, 2, 1)
    full = (breaks == 0).reshape(f, kp, n_k).transpose(0, 2, 1)
    trivial = full.any(axis=2)  # (F, K): constraint k holds on the whole face
    alive = ~(empty.all(axis=2) & ~trivial).any(axis=1)
    face_full = alive & trivial.all(axis=1)
    todo = alive & ~face_full
    # pass 2: clip the undecided polygons of the faces still open
    rows = np.flatnonzero(todo)
    nonempty = np.zeros((rows.size, n_k, kp), dtype=bool)
    clipped = []
    for k, group in enumerate(groups):
        need = ~trivial[rows, k, None] & ~empty[rows, k]  # (n, k')
        r, c = np.nonzero(need)
        vals = values[:, rows[r], c][..., group].transpose(1, 0, 2) - q  # (m, 3, g)
        poly, counts = clip_triangles(vals)
        ok = (counts >= 3) & (
            polygon_areas(poly, counts) > 0.5 * SLIVER_WIDTH * _perimeters(poly, counts)
        )
        nonempty[r, k, c] = ok
        clipped.append((r, c, poly, counts))
    dead = ~nonempty.any(axis=2) & ~trivial[rows]
    open_ = ~dead.any(axis=1)
    n_open = np.where(trivial[rows], 0, nonempty.sum(axis=2))  # (n, K)
    simple = open_ & ((n_open > 0).sum(axis=1) == 1) & (n_open.sum(axis=1) == 1)
    hard = open_ & ~simple
    n_full = int(face_full.sum())
    out = [
        _convex_pieces(
            np.broadcast_to(TRIANGLE, (n_full, 3, 2)).copy(),
            np.full(n_full, 3, np.int64),
            faces[face_full],
        )
    ]
    cap = max(p.shape[1] for _, _, p, _ in clipped)
    if simple.any():
        sel = np.flatnonzero(simple)
        poly = np.zeros((sel.size, cap, 2))
        counts = np.zeros(sel.size, dtype=np.int64)
        where = np.full(rows.size, -1)
        where[sel] = np.arange(sel.size)
        for k, (r, c, pk, ck) in enumerate(clipped):
            m = (where[r] >= 0) & nonempty[r, k, c]
            poly[where[r[m]], : pk.shape[1]] = pk[m]
            counts[where[r[m]]] = ck[m]
        out.append(_convex_pieces(poly, counts, faces[rows[sel]]))
    if hard.any():
        sel = np.flatnonzero(hard)
        geoms = _boolean(sel, rows.size, clipped, nonempty, trivial[rows])
        out.append(_shapely_pieces(geoms, faces[rows[sel]]))
    return concat_pieces(out)


def _boolean(
    sel: NDArray[np.intp],
    n_rows: int,
    clipped: list[
        tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.int64]]
    ],
    nonempty: NDArray[np.bool_],
    trivial: NDArray[np.bool_],
) -> NDArray[np.object_]:
    """``cap_k cup_k' P_kk'`` with shapely for the rows ``sel`` -> geometries ``(n,)``."""
    n_k, kp = nonempty.shape[1], nonempty.shape[2]
    where = np.full(n_rows, -1)
    where[sel] = np.arange(sel.size)
    geoms = np.full((sel.size, n_k, kp), None, dtype=object)
    for k, (r, c, pk, ck) in enumerate(clipped):
        m = np.flatnonzero((where[r] >= 0) & nonempty[r, k, c])
        if m.size:
            cnt = ck[m]
            mask = np.arange(pk.shape[1])[None, :] < cnt[:, None]
            rings = shapely.linearrings(pk[m][mask], indices=np.repeat(np.arange(m.size), cnt))
            geoms[where[r[m]], k, c[m]] = shapely.polygons(rings)
    tri = shapely.Polygon(TRIANGLE)
    for k in range(n_k):
        t = trivial[sel, k]
        geoms[t, k, :] = None
        geoms[t, k, 0] = tri
    unions = shapely.union_all(geoms, axis=2)  # (n, K)
    return shapely.intersection_all(unions, axis=1)
