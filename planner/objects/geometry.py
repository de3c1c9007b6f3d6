"""Geometry helpers for procedural objects: lofts, revolutions, booleans, subdivision.

All in metres; every function returns a closed, outward-wound ``trimesh.Trimesh``
(or index arrays for the grid helpers). Booleans use trimesh's ``manifold`` engine
(the ``manifold3d`` package) and are cleaned by ``planner.mesh.mesh_from_arrays``.
"""

from __future__ import annotations

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError
from planner.mesh import ObjectMesh, mesh_from_arrays

# --------------------------------------------------------------------------- primitives


def loft(rings: ArrayLike, start: ArrayLike, end: ArrayLike) -> trimesh.Trimesh:
    """Closed surface through a sequence of rings, capped by fans to two points.

    Args:
        rings: (R, S, 3) R rings of S points each [m]; ring ``r`` point ``s`` connects to
            ring ``r + 1`` point ``s``. Each ring should be a simple closed polygon.
        start: (3,) apex of the fan closing ring 0 (a pole, or the centre of a flat cap).
        end: (3,) apex of the fan closing ring R-1.

    Returns:
        The watertight mesh (R-1)*S*2 + 2*S faces, wound outward (positive volume).
    """
    r = np.asarray(rings, dtype=np.float64)
    n_rings, n_seg = r.shape[:2]
    vertices = np.vstack([r.reshape(-1, 3), start, end])
    i0 = np.arange(n_rings - 1)[:, None] * n_seg
    s0 = np.arange(n_seg)[None, :]
    s1 = (s0 + 1) % n_seg
    a, b, c, d = i0 + s0, i0 + s1, i0 + n_seg + s1, i0 + n_seg + s0
    side = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=1)
    p_start, p_end = n_rings * n_seg, n_rings * n_seg + 1
    last = (n_rings - 1) * n_seg
    caps = [
        np.stack([np.full(n_seg, p_start), s1[0], s0[0]], -1),
        np.stack([np.full(n_seg, p_end), last + s0[0], last + s1[0]], -1),
    ]
    faces = np.vstack([side.reshape(-1, 3), *caps])
    return outward(vertices, faces)


def ellipse_rings(
    centres: ArrayLike, semi_a: ArrayLike, semi_b: ArrayLike, segments: int, axis: int = 2
) -> NDArray[np.float64]:
    """(R, segments, 3) elliptic rings perpendicular to coordinate ``axis``.

    Ring ``r`` is centred at ``centres[r]`` with semi-axes ``semi_a[r]`` and
    ``semi_b[r]`` along the next two axes (cyclically); point ``k`` is at angle
    ``2 pi k / segments``, so point 0 is on the ``a`` semi-axis.
    """
    c = np.atleast_2d(np.asarray(centres, dtype=np.float64))
    theta = 2.0 * np.pi * np.arange(segments) / segments
    out = np.repeat(c[:, None, :], segments, axis=1)
    out[..., (axis + 1) % 3] += np.asarray(semi_a, dtype=np.float64)[:, None] * np.cos(theta)
    out[..., (axis + 2) % 3] += np.asarray(semi_b, dtype=np.float64)[:, None] * np.sin(theta)
    return out


def revolve(profile: ArrayLike, segments: int) -> trimesh.Trimesh:
    """Surface of revolution about z of a profile ``(r, z)`` [m] from axis to axis.

    ``profile[0]`` and ``profile[-1]`` must have ``r = 0`` (the poles); the other
    points ``r > 0``.
    """
    p = np.asarray(profile, dtype=np.float64)
    if p[0, 0] != 0.0 or p[-1, 0] != 0.0 or np.any(p[1:-1, 0] <= 0.0):
        raise InvalidInputError("profile must start and end on the axis (r = 0), r > 0 between")
    inner = p[1:-1]
    centres = np.stack([np.zeros(len(inner)), np.zeros(len(inner)), inner[:, 1]], axis=1)
    rings = ellipse_rings(centres, inner[:, 0], inner[:, 0], segments)
    return loft(rings, [0.0, 0.0, p[0, 1]], [0.0, 0.0, p[-1, 1]])


def subdivide(mesh: trimesh.Trimesh, k: int) -> trimesh.Trimesh:
    """Split every triangle into ``k * k`` (edges into ``k`` parts); geometry unchanged.

    Points on a shared edge are computed from the edge alone, so the result stays
    watertight. ``k = 1`` returns a copy.
    """
    if k < 1:
        raise InvalidInputError(f"k must be >= 1, got {k}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    ii, jj = (g.ravel() for g in np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij"))
    grid = ii + jj <= k
    ii, jj = ii[grid], jj[grid]
    weights = np.stack([k - ii - jj, ii, jj], axis=1)  # (P, 3) on corners a, b, c
    n_f, n_p = len(f), len(ii)
    ids = np.repeat(f[:, None, :], n_p, axis=1)  # (F, P, 3)
    w = np.broadcast_to(weights, (n_f, n_p, 3))
    nonzero = (w > 0).sum(axis=2)
    # Canonical key of every grid point: corner (vertex), edge (lo, hi, weight of lo)
    # or interior (face, i, j); shared points get the same key from both faces.
    key = np.zeros((n_f, n_p, 4), dtype=np.int64)
    corner = nonzero == 1
    key[corner, 1] = ids[corner][np.arange(int(corner.sum())), np.argmax(w[corner], axis=1)]
    edge = nonzero == 2
    ew, eid = w[edge], ids[edge]
    pick = np.argsort(ew == 0, axis=1, kind="stable")[:, :2]
    ends = np.take_along_axis(eid, pick, axis=1)
    ends_w = np.take_along_axis(ew, pick, axis=1)
    lo_first = ends[:, 0] < ends[:, 1]
    key[edge] = np.stack(
        [
            np.ones(len(ends), dtype=np.int64),
            np.where(lo_first, ends[:, 0], ends[:, 1]),
            np.where(lo_first, ends[:, 1], ends[:, 0]),
            np.where(lo_first, ends_w[:, 0], ends_w[:, 1]),
        ],
        axis=1,
    )
    inner = nonzero == 3
    face_idx = np.broadcast_to(np.arange(n_f)[:, None], (n_f, n_p))
    key[inner] = np.stack(
        [
            np.full(int(inner.sum()), 2),
            face_idx[inner],
            np.broadcast_to(ii, (n_f, n_p))[inner],
            np.broadcast_to(jj, (n_f, n_p))[inner],
        ],
        axis=1,
    )
    flat = key.reshape(-1, 4)
    unique, first, inverse = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(n_f, n_p)
    pos = np.empty((len(unique), 3))
    kind = unique[:, 0]
    pos[kind == 0] = v[unique[kind == 0, 1]]
    e = unique[kind == 1]
    pos[kind == 1] = (e[:, 3:4] * v[e[:, 1]] + (k - e[:, 3:4]) * v[e[:, 2]]) / k
    src = first[kind == 2]
    fw = weights[src % n_p]
    pos[kind == 2] = np.einsum("pj,pjd->pd", fw, v[f[src // n_p]]) / k
    index = -np.ones((k + 1, k + 1), dtype=np.int64)
    index[ii, jj] = np.arange(n_p)
    up_i, up_j = np.nonzero(np.add.outer(np.arange(k + 1), np.arange(k + 1)) <= k - 1)
    dn_i, dn_j = np.nonzero(np.add.outer(np.arange(k + 1), np.arange(k + 1)) <= k - 2)
    local = np.vstack(
        [
            np.stack([index[up_i, up_j], index[up_i + 1, up_j], index[up_i, up_j + 1]], 1),
            np.stack([index[dn_i + 1, dn_j], index[dn_i + 1, dn_j + 1], index[dn_i, dn_j + 1]], 1),
        ]
    )
    faces = inverse[:, local].reshape(-1, 3)
    return trimesh.Trimesh(vertices=pos, faces=faces, process=False)


def as_object(mesh: trimesh.Trimesh, name: str | None = None) -> ObjectMesh:
    """Validate a built mesh into an :class:`ObjectMesh` (object frame, origin at the COM)."""
    return mesh_from_arrays(mesh.vertices, mesh.faces, name=name)


def densify(mesh: trimesh.Trimesh, target_faces: int) -> trimesh.Trimesh:
    """Uniformly subdivide to about ``target_faces`` faces (``k = round(sqrt(target/F))``).

    For scaling benchmarks (1k, 10k, 100k faces): the shape is unchanged, only the
    face count grows (by ``k**2``).
    """
    k = max(1, round(float(np.sqrt(target_faces / len(mesh.faces)))))
    return subdivide(mesh, k)


def outward(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> trimesh.Trimesh:
    """The mesh of a closed surface, inverted if needed so that its volume is positive."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if mesh.volume < 0:
        mesh = trimesh.Trimesh(vertices=vertices, faces=faces[:, ::-1], process=False)
    return mesh


def union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    """Boolean union of closed meshes (manifold engine), cleaned."""
    return clean(trimesh.boolean.union(list(meshes), engine="manifold"))


def difference(a: trimesh.Trimesh, *cut: trimesh.Trimesh) -> trimesh.Trimesh:
    """Boolean difference ``a - cut[0] - cut[1] ...`` of closed meshes, cleaned."""
    return clean(trimesh.boolean.difference([a, *cut], engine="manifold"))


def clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Boolean results can hold sub-nanometre slivers: run them through the mesh repair."""
    checked = mesh_from_arrays(mesh.vertices, mesh.faces, name="boolean result")
    if not checked.watertight:
        raise RuntimeError(f"boolean result is not closed: {checked.warnings}")
    return trimesh.Trimesh(
        vertices=checked.vertices + checked.com_in_file, faces=checked.faces, process=False
    )


def grid_box(
    xs: NDArray[np.float64], ys: NDArray[np.float64], zs: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Surface of the box ``[xs[0], xs[-1]] x ...`` as a grid of quads on the coordinates.

    Returns (V, 3) vertices and (Q, 4) quads, counter-clockwise seen from outside.
    """
    axes = [np.asarray(xs), np.asarray(ys), np.asarray(zs)]
    points, quads = [], []
    offset = 0
    for a in range(3):
        u_ax, w_ax = (a + 1) % 3, (a + 2) % 3
        uu, ww = np.meshgrid(axes[u_ax], axes[w_ax], indexing="ij")
        nu, nw = uu.shape
        idx = np.arange(nu * nw).reshape(nu, nw)
        q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
        for value, flip in ((axes[a][-1], False), (axes[a][0], True)):
            p = np.zeros((nu * nw, 3))
            p[:, a], p[:, u_ax], p[:, w_ax] = value, uu.ravel(), ww.ravel()
            points.append(p)
            quads.append((q[:, ::-1] if flip else q) + offset)
            offset += len(p)
    uniq, inverse = np.unique(np.vstack(points), axis=0, return_inverse=True)
    return uniq, inverse.ravel()[np.vstack(quads)]


def split_quads_convex(v: NDArray[np.float64], quads: NDArray[np.int64]) -> NDArray[np.int64]:
    """Triangulate quads choosing, in each, the diagonal that makes a convex edge."""
    p = v[quads]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    concave = np.einsum("ij,ij->i", n, p[:, 3] - p[:, 0]) > 0  # p3 above plane (p0, p1, p2)
    a = np.where(concave[:, None], quads[:, [1, 2, 3, 1, 3, 0]], quads[:, [0, 1, 2, 0, 2, 3]])
    return a.reshape(-1, 3)
