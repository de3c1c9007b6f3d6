"""Connected components of region pieces over the mesh, and points in or near pieces.

Connection rule: two pieces on faces that share a mesh edge (an edge of exactly two
faces, as in :func:`planner.mesh.face_adjacency`) are connected when their traces on
that edge overlap in a segment longer than ``tol`` (relative to the edge length). A
trace is the union of the piece's exterior-ring segments lying on the edge. Pieces
meeting only at a point (a mesh vertex, or one point of an edge) are *not*
connected: a contact sliding from one to the other would leave the region. Note that
the two faces generally have different regions along their common edge (the contact
normal jumps across it), so the overlap, not the edge, is what matters. Pieces on the
same face are disjoint by construction.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.mesh.topology import components_from_pairs
from planner.regions.clip import crossing_parity, ring_segments, segment_owner
from planner.regions.faces import FaceTable
from planner.regions.pieces import Pieces

#: Tolerance in face coordinates for "on an edge" and for a positive overlap.
EDGE_TOL = 1e-9


def edge_traces(
    table: FaceTable, pieces: Pieces, tol: float = EDGE_TOL
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Traces of pieces on shared mesh edges: ``(key, piece, lo, hi)``, each ``(S,)``.

    ``lo, hi`` are parameters along the global edge, from its smaller vertex id (0) to
    its larger (1).
    """
    a, b = ring_segments(pieces.points, pieces.offsets)
    ring = segment_owner(pieces.offsets)
    piece = pieces.ring_piece[ring]
    face = pieces.face[piece]
    ext = ~pieces.ring_hole[ring]
    keys, owners, los, his = [], [], [], []
    on_line = (
        (np.abs(a[:, 1]) <= tol) & (np.abs(b[:, 1]) <= tol),
        (np.abs(a.sum(1) - 1.0) <= tol) & (np.abs(b.sum(1) - 1.0) <= tol),
        (np.abs(a[:, 0]) <= tol) & (np.abs(b[:, 0]) <= tol),
    )
    params = ((a[:, 0], b[:, 0]), (a[:, 1], b[:, 1]), (1.0 - a[:, 1], 1.0 - b[:, 1]))
    for e in range(3):
        sel = np.flatnonzero(on_line[e] & ext)
        if not sel.size:
            continue
        ua, ub = params[e][0][sel], params[e][1][sel]
        fwd = table.edge_forward[face[sel], e]
        ua, ub = np.where(fwd, ua, 1.0 - ua), np.where(fwd, ub, 1.0 - ub)
        key = table.edge_keys[face[sel], e]
        ok = (key >= 0) & (np.abs(ub - ua) > tol)
        keys.append(key[ok])
        owners.append(piece[sel][ok])
        los.append(np.minimum(ua, ub)[ok])
        his.append(np.maximum(ua, ub)[ok])
    if not keys:
        z = np.zeros(0, dtype=np.int64)
        return z, z, np.zeros(0), np.zeros(0)
    return (np.concatenate(keys), np.concatenate(owners), np.concatenate(los), np.concatenate(his))


def piece_components(
    table: FaceTable, pieces: Pieces, tol: float = EDGE_TOL
) -> tuple[int, NDArray[np.int64]]:
    """Number of components and the component label ``(N,)`` of every piece."""
    n = pieces.n_pieces
    if n == 0:
        return 0, np.zeros(0, dtype=np.int64)
    key, piece, lo, hi = edge_traces(table, pieces, tol)
    order = np.argsort(key, kind="stable")
    key, piece, lo, hi = key[order], piece[order], lo[order], hi[order]
    face = pieces.face[piece]
    links = []
    gap = 1
    while gap < key.size:
        same = key[gap:] == key[:-gap]
        if not same.any():
            break
        i = np.flatnonzero(same)
        j = i + gap
        overlap = np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j])
        ok = (face[i] != face[j]) & (overlap > tol)
        links.append(np.stack([piece[i[ok]], piece[j[ok]]], axis=1))
        gap += 1
    pairs = np.concatenate(links) if links else np.zeros((0, 2), dtype=np.int64)
    return components_from_pairs(pairs.astype(np.int64), n)


def nearest_in_pieces(
    table: FaceTable, pieces: Pieces, candidates: NDArray[np.int64], target: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int, float]:
    """The point of the pieces ``candidates`` nearest to ``target`` ``(3,)`` [m].

    Returns the point ``(3,)``, its piece and the distance [m]. The nearest point of a
    piece is the target's projection on the face plane when that lies inside the
    piece, else the nearest point of the piece's boundary.
    """
    m = candidates.size
    faces = pieces.face[candidates]
    st_q = table.to_st(faces, np.broadcast_to(target, (m, 3)))
    # all ring segments of the candidate pieces
    ring_sel = np.flatnonzero(np.isin(pieces.ring_piece, candidates))
    local = np.searchsorted(candidates, pieces.ring_piece[ring_sel])
    starts, ends = pieces.offsets[ring_sel], pieces.offsets[ring_sel + 1]
    lengths = ends - starts
    idx = np.repeat(starts - np.cumsum(np.r_[0, lengths[:-1]]), lengths) + np.arange(lengths.sum())
    owner = np.repeat(local, lengths)
    a_all, b_all = ring_segments(pieces.points, pieces.offsets)
    a, b = a_all[idx], b_all[idx]
    inside = crossing_parity(a, b, st_q[owner], owner, m)
    proj = table.to_points(faces, st_q)
    dist = np.where(inside, np.linalg.norm(proj - target, axis=1), np.inf)
    a3 = table.to_points(faces[owner], a)
    b3 = table.to_points(faces[owner], b)
    ab = b3 - a3
    denom = np.maximum((ab * ab).sum(1), 1e-300)
    tau = np.clip(((target - a3) * ab).sum(1) / denom, 0.0, 1.0)
    near = a3 + tau[:, None] * ab
    seg_dist = np.linalg.norm(near - target, axis=1)
    best_seg = int(np.argmin(seg_dist))
    best_piece = int(np.argmin(dist))
    if dist[best_piece] <= seg_dist[best_seg]:
        return proj[best_piece], int(candidates[best_piece]), float(dist[best_piece])
    return near[best_seg], int(candidates[owner[best_seg]]), float(seg_dist[best_seg])
