"""Watertight remesh of a broken surface: a signed distance on a grid, then marching
tetrahedra (the last resort of :mod:`planner.mesh.solid`).

1. A grid of nodes with spacing ``pitch = largest extent / cells`` (``REMESH_CELLS``
   by default), padded by two cells.
2. The surface is sampled every ``pitch / 2`` or closer; a node's distance to the surface
   is its distance to the nearest sample (an estimate within the sample spacing).
3. Sign: a node within one pitch of the surface takes the side of the outward face
   normals of its nearest samples (a vote). A node farther away is inside when the
   grid's border does not reach it through such far nodes (a flood fill: any gap of the
   surface narrower than a pitch is closed), and also when the normals of its nearest
   samples vote inside (a hole wider than a pitch lets the flood in).
4. The zero level of the signed distance, linear on the six tetrahedra of each cell
   (Kuhn's split, the same diagonal in every cell), is a closed 2-manifold: no node is
   exactly on it (nodes nearer than ``_SNAP`` pitches are moved to that distance, which
   keeps slivers out of the simplifier's way), and neighbouring cells cut their shared
   faces alike. Each triangle is
   oriented towards increasing distance (outward). Parts and cavities smaller than
   ``_MIN_PART`` of the largest part (noise bubbles) are dropped.

The result lies within about a pitch of the input surface where the input was closed;
an open sheet becomes a solid about one pitch thick. Memory is O(cells^3) nodes
(300,000 at 64 cells) and O(samples) points.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from planner.mesh.distance import sample_surface

REMESH_CELLS = 64
"""Grid cells along the object's largest extent (1.6 mm for a 10 cm object)."""
_PAD = 2  # cells of padding around the bounding box
_SAMPLE_FRACTION = 0.5  # surface sample spacing, in pitches
_MAX_SAMPLES = 3_000_000  # memory cap on the surface samples (about 100 MB)
_SNAP = 0.2  # nodes nearer the surface are put this many pitches off it (no slivers)
_FAR_SAMPLES = 50_000  # surface samples the far nodes' vote reads
_VOTES = 9  # nearest samples whose normals decide a near node's side
_MIN_PART = 1e-3  # parts of the remesh smaller than this fraction of the largest are dropped

# Kuhn's split of the unit cube into 6 tetrahedra around the diagonal 0 -> 7; corner
# c has offset (c >> 2 & 1, c >> 1 & 1, c & 1).
_TETS = np.array(
    [[0, 4, 6, 7], [0, 4, 5, 7], [0, 2, 6, 7], [0, 2, 3, 7], [0, 1, 5, 7], [0, 1, 3, 7]]
)
_CORNERS = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)])


def signed_distance_grid(
    v: NDArray[np.float64], f: NDArray[np.int64], cells: int, vote_far: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Signed distance (negative inside) at the grid nodes ``(nx, ny, nz)``, the grid's
    origin ``(3,)`` [m] and its pitch [m] (see the module docstring, steps 1-3)."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    pitch = float(np.max(hi - lo)) / cells
    origin = lo - _PAD * pitch
    shape = tuple(int(s) for s in np.ceil((hi - lo) / pitch).astype(int) + 2 * _PAD + 1)
    points, face, normals = _samples(v, f, pitch)
    tree = cKDTree(points)
    dist = _near_distances(tree, points, origin, pitch, shape)
    near = dist < pitch
    outside = _flood_outside(near, shape)
    # Near nodes: the side by a vote of the nearest samples' face normals (one noisy
    # normal of a scan would leave a bubble).
    hit = np.flatnonzero(near)
    near_inside = np.zeros(near.size, dtype=bool)
    hit_inside = _votes_inside(tree, points, face, normals, hit, origin, pitch, shape)
    near_inside[hit[hit_inside]] = True
    # Far nodes: inside where the flood did not reach, and where the nearest samples'
    # normals vote inside (a hole wider than a pitch lets the flood in) if that region
    # touches the surface's inside (else it is noise of the vote, away from the object).
    far = np.flatnonzero(outside) if vote_far else np.zeros(0, dtype=np.intp)
    step = max(1, len(points) // _FAR_SAMPLES)
    sub = slice(0, None, step)
    voted = np.zeros(near.size, dtype=bool)
    sub_tree = cKDTree(points[sub])
    far_inside = _votes_inside(sub_tree, points[sub], face[sub], normals, far, origin, pitch, shape)
    voted[far[far_inside]] = True
    inside = (~outside & ~near) | near_inside
    regions, _ = ndimage.label((inside | voted).reshape(shape))
    regions = regions.ravel()
    touching = np.unique(regions[near_inside])
    inside |= voted & np.isin(regions, touching[touching > 0])
    sign = np.where(inside, -1.0, 1.0).reshape(shape)
    for axis in range(3):  # the border is outside: the level set closes inside the grid
        np.moveaxis(sign, axis, 0)[[0, -1]] = 1.0
    sign = sign.ravel()
    magnitude = np.maximum(dist, _SNAP * pitch)
    return (sign * magnitude).reshape(shape), origin, pitch


def _samples(
    v: NDArray[np.float64], f: NDArray[np.int64], pitch: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Surface samples ``(n, 3)`` every ``_SAMPLE_FRACTION * pitch`` or closer plus the
    vertices, the face of each ``(n,)``, and the unit face normals ``(F, 3)``."""
    tri = v[f]
    area = float(
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    spacing = _SAMPLE_FRACTION * pitch
    n = int(min(_MAX_SAMPLES, max(4 * len(f), 2.0 * area / spacing**2)))
    rng = np.random.default_rng(0)
    points, face = sample_surface(v, f, n, rng)
    points = np.vstack([points, v])  # the vertices too: corners and thin tips
    face = np.concatenate([face, _vertex_faces(f, len(v))])
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return points, face, normals


def _near_distances(
    tree: cKDTree,
    points: NDArray[np.float64],
    origin: NDArray[np.float64],
    pitch: float,
    shape: tuple[int, ...],
) -> NDArray[np.float64]:
    """Distance [m] of every node (flat) to the nearest sample, capped at two pitches."""
    # Only nodes around a sample can be within a pitch of the surface (a point within a
    # pitch of a node rounds to a node at most one step away on each axis).
    cell = np.clip(np.rint((points - origin) / pitch).astype(np.int64), 0, np.array(shape) - 1)
    mark = np.zeros(shape, dtype=bool)
    mark[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    mark = ndimage.binary_dilation(mark, structure=np.ones((3, 3, 3), dtype=bool))
    cand = np.flatnonzero(mark)
    ijk = np.stack(np.unravel_index(cand, shape), axis=1)
    dist = np.full(mark.size, 2.0 * pitch)
    d_c, _ = tree.query(origin + pitch * ijk, distance_upper_bound=2.0 * pitch)
    dist[cand] = np.minimum(d_c, 2.0 * pitch)
    return dist


def _flood_outside(near: NDArray[np.bool_], shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Far nodes (flat) that a flood from the grid's border reaches (6-connected)."""
    labels, _ = ndimage.label((~near).reshape(shape))
    border = np.unique(
        np.concatenate(
            [
                labels[[0, -1]].ravel(),
                labels[:, [0, -1]].ravel(),
                labels[:, :, [0, -1]].ravel(),
            ]
        )
    )
    return np.isin(labels, border[border > 0]).ravel()


def _votes_inside(
    tree: cKDTree,
    points: NDArray[np.float64],
    face: NDArray[np.int64],
    normals: NDArray[np.float64],
    nodes: NDArray[np.intp],
    origin: NDArray[np.float64],
    pitch: float,
    shape: tuple[int, ...],
) -> NDArray[np.bool_]:
    """Whether each of ``nodes`` (flat indices) is inside by a vote of the face normals
    of its ``_VOTES`` nearest samples (``tree`` is built on ``points``)."""
    pos = origin + pitch * np.stack(np.unravel_index(nodes, shape), axis=1)
    _, votes = tree.query(pos, k=_VOTES)
    votes = votes.reshape(len(nodes), _VOTES)
    side = np.einsum("nkj,nkj->nk", pos[:, None, :] - points[votes], normals[face[votes]])
    return np.sum(np.sign(side), axis=1) < 0.0


def _vertex_faces(f: NDArray[np.int64], n_vertices: int) -> NDArray[np.int64]:
    """One face incident to each vertex ``(V,)`` (an unused vertex gets face 0)."""
    out = np.zeros(n_vertices, dtype=np.int64)
    out[f.ravel()] = np.repeat(np.arange(len(f)), 3)
    return out


def marching_tetrahedra(
    field: NDArray[np.float64], origin: NDArray[np.float64], pitch: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The zero level of ``field`` (nodes ``(nx, ny, nz)``, no node exactly 0) as a closed
    triangle mesh: vertices ``(V, 3)`` [m] and outward faces ``(F, 3)``."""
    shape = np.array(field.shape)
    neg = field < 0
    # Cells with a sign change among their 8 corners.
    cell_shape = tuple(shape - 1)
    any_neg = np.zeros(cell_shape, dtype=bool)
    any_pos = np.zeros(cell_shape, dtype=bool)
    for c in _CORNERS:
        sl = neg[tuple(slice(c[a], c[a] + cell_shape[a]) for a in range(3))]
        any_neg |= sl
        any_pos |= ~sl
    cells = np.argwhere(any_neg & any_pos)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    corner_id = (cells @ strides)[:, None] + (_CORNERS @ strides)[None, :]  # (C, 8)
    flat = field.ravel()
    tets = corner_id[:, _TETS].reshape(-1, 4)  # (6C, 4) node ids
    vals = flat[tets]
    inside = vals < 0
    n_in = inside.sum(axis=1)
    edges_a: list[NDArray[np.int64]] = []
    for count in (1, 3):  # one triangle: the lone node's three edges
        sel = n_in == count
        t, ins = tets[sel], inside[sel]
        lone_mask = ins if count == 1 else ~ins
        lone = t[lone_mask]  # (T,)
        others = t[~lone_mask].reshape(-1, 3)
        for k in range(3):
            edges_a.append(np.stack([lone, others[:, k]], axis=1))
    sel = n_in == 2
    t, ins = tets[sel], inside[sel]
    a = t[ins].reshape(-1, 2)
    b = t[~ins].reshape(-1, 2)
    quad = [np.stack([a[:, i], b[:, j]], axis=1) for i, j in ((0, 0), (0, 1), (1, 1), (1, 0))]
    # Triangles as triples of grid edges (E, 2): the one-cut tets, then the quads' halves.
    tri_edges = [np.stack(edges_a[0:3], axis=1), np.stack(edges_a[3:6], axis=1)]
    tri_edges.append(np.stack([quad[0], quad[1], quad[2]], axis=1))
    tri_edges.append(np.stack([quad[0], quad[2], quad[3]], axis=1))
    all_edges = np.concatenate(tri_edges)  # (T, 3, 2)
    pairs = np.sort(all_edges.reshape(-1, 2), axis=1)
    n_nodes = int(flat.size)
    keys, inverse = np.unique(pairs[:, 0] * n_nodes + pairs[:, 1], return_inverse=True)
    ea, eb = keys // n_nodes, keys % n_nodes
    pa, pb = _node_positions(ea, shape, origin, pitch), _node_positions(eb, shape, origin, pitch)
    sa, sb = flat[ea], flat[eb]
    t_cut = np.clip(sa / (sa - sb), 1e-3, 1.0 - 1e-3)
    verts = pa + t_cut[:, None] * (pb - pa)
    faces = inverse.reshape(-1, 3).astype(np.int64)
    # Orient: the normal along the field's increase (from the inside node to the outside).
    inner = np.where(flat[all_edges[:, 0, 0]] < 0, all_edges[:, 0, 0], all_edges[:, 0, 1])
    outer = all_edges[:, 0, 0] + all_edges[:, 0, 1] - inner
    grad = _node_positions(outer, shape, origin, pitch)
    grad = grad - _node_positions(inner, shape, origin, pitch)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, grad) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces


def _node_positions(
    ids: NDArray[np.int64], shape: NDArray[np.int64], origin: NDArray[np.float64], pitch: float
) -> NDArray[np.float64]:
    ijk = np.stack(np.unravel_index(ids, tuple(shape)), axis=1)
    return origin + pitch * ijk


def voxel_remesh(
    v: NDArray[np.float64], f: NDArray[np.int64], cells: int = REMESH_CELLS,
    closed: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:  # fmt: skip
    """A closed, outward-oriented remesh of the surface ``(v, f)``: vertices, faces and the
    grid pitch [m] (see the module docstring). ``closed``: the surface is closed, the
    flood alone gives the far nodes' side (no vote)."""
    field, origin, pitch = signed_distance_grid(v, f, cells, vote_far=not closed)
    verts, faces = marching_tetrahedra(field, origin, pitch)
    return verts, _largest_parts(verts, faces), pitch


def _largest_parts(v: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.int64]:
    """Drop the parts (and cavities) of volume under ``_MIN_PART`` of the largest part's:
    bubbles left by noise, not the object."""
    from planner.mesh.topology import part_volumes

    face_part, vol = part_volumes(v, f)
    keep = np.abs(vol) >= _MIN_PART * np.abs(vol).max()
    return f[keep[face_part]]
