"""Validation and repair of raw triangle arrays into an :class:`ObjectMesh`.

The pipeline (each step that changes something is recorded in ``repairs``):

1. shape and index checks; empty meshes and NaN/inf vertices are errors;
2. scaling (``scale``) and the unit check (largest extent over 1 m: probably mm);
3. merging duplicate vertices (closer than 1e-9 of the bounding-box diagonal);
4. dropping degenerate faces (repeated vertex, zero area) and duplicate faces;
5. making the winding consistent, then filling small holes (boundary loops of at
   most ``MAX_HOLE_EDGES`` edges, by a fan around the loop's centroid);
6. orienting every connected part outward (positive signed volume);
7. centre of mass: the volume centroid if the mesh is closed, else the area
   centroid of the surface (with a warning); the mesh is moved to it.

With ``solid=True`` (the planner's loading), steps 5-6 are :func:`planner.mesh.solid.make_solid`
instead: simplification above ``face_budget`` faces, non-manifold edges split, every hole
filled, a watertight remesh as the last resort; the result is always closed (or a
:class:`MeshError` says why not), the mass properties are the solid's, and
``ObjectMesh.solid`` records what was done with the Hausdorff distance.

Not detected: self-intersections, and nested shells (an inner shell is flipped
outward like any other part).
"""

from __future__ import annotations

import hashlib
import logging

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from planner.exceptions import InvalidInputError, MeshError
from planner.mesh import topology
from planner.mesh.object_mesh import (
    ObjectMesh,
    surface_centroid,
    triangle_geometry,
    volume_and_centroid,
)
from planner.mesh.solid import MAX_HOLE_EDGES, fill_holes, fix_winding, make_solid, orient_outward

logger = logging.getLogger("planner.mesh")

LIKELY_MM_EXTENT = 1.0
"""[m] An object larger than this is almost surely given in millimetres."""

_MERGE_REL = 1e-9  # vertex merge distance, relative to the bounding-box diagonal
_AREA_REL = 1e-14  # zero-area threshold, relative to the squared diagonal


def mesh_from_arrays(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    scale: float | None = None,
    name: str | None = None,
    solid: bool = False,
    face_budget: int | None = None,
) -> ObjectMesh:
    """Validate and repair a triangle mesh given as arrays (same checks as ``load_mesh``).

    Args:
        vertices: (V, 3) vertex positions, in the units of the source times ``scale``.
        faces: (F, 3) integer vertex indices.
        scale: Factor applied to the coordinates (e.g. 0.001 for millimetres); ``None``
            means 1 (metres), with a warning if the object looks like millimetres.
        name: Used in messages (e.g. the object's name); defaults to "mesh".
        solid: Repair into a closed solid (see the module docstring); ``False`` keeps
            an open surface open (with a warning).
        face_budget: With ``solid``: simplify meshes with more faces to this many.

    Returns:
        The validated mesh in the object frame (origin at the centre of mass).

    Raises:
        MeshError: empty, NaN/inf vertices, bad shapes or indices, all faces degenerate;
            with ``solid``, no solid can be made (the message says why).
        InvalidInputError: ``scale`` is not a finite positive number.
    """
    return validate_arrays(
        vertices,
        faces,
        scale=scale,
        label=name or "mesh",
        path=None,
        solid=solid,
        face_budget=face_budget,
    )


def validate_arrays(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    scale: float | None,
    label: str,
    path: str | None,
    solid: bool = False,
    face_budget: int | None = None,
) -> ObjectMesh:
    """The validation pipeline behind ``mesh_from_arrays`` and ``load_mesh``."""
    log = _Log(label)
    factor = _check_scale(scale)
    v, f = _as_arrays(vertices, faces, label)
    v, f = _drop_unused_vertices(v, f, label, log)
    v = v * factor
    diag = _check_extent(v, len(f), scale, factor, label, log)
    v, f = _merge_vertices(v, f, _MERGE_REL * diag, log)
    f = _drop_bad_faces(v, f, _AREA_REL * diag * diag, label, log)
    v, f = _compact(v, f)

    record = None
    if solid:
        v, f, record = make_solid(v, f, label=label, log=log, face_budget=face_budget)
    else:
        f = fix_winding(f, log)
        v, f, _ = fill_holes(v, f, MAX_HOLE_EDGES, log)
        f = orient_outward(v, f, log)
    watertight, volume, com = _volume_and_centre(v, f, diag, log)
    n_parts = topology.vertex_components(f, len(v))[0]
    if n_parts > 1:
        log.warn(f"the mesh has {n_parts} disconnected parts")

    v = v - com
    areas, cross = triangle_geometry(v, f)
    normals = _face_normals(f, areas, cross)
    v = np.ascontiguousarray(v, dtype="<f8")
    f = np.ascontiguousarray(f, dtype="<i8")
    digest = hashlib.sha256(v.tobytes() + f.tobytes()).hexdigest()
    arrays = [v, f, normals, areas, com]
    for arr in arrays:
        arr.setflags(write=False)
    return ObjectMesh(
        vertices=v,
        faces=f,
        face_normals=normals,
        face_areas=areas,
        com_in_file=com,
        scale=factor,
        volume=volume,
        watertight=watertight,
        repairs=tuple(log.repairs),
        warnings=tuple(log.warnings),
        path=path,
        sha256=digest,
        solid=record,
    )


def _drop_unused_vertices(
    v: NDArray[np.float64], f: NDArray[np.int64], label: str, log: _Log
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Raise on non-finite vertices used by faces; drop the vertices no face uses."""
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    bad = ~np.all(np.isfinite(v), axis=1)
    if np.any(bad & used):
        first = int(np.flatnonzero(bad & used)[0])
        raise MeshError(
            f"{label}: {int(np.count_nonzero(bad & used))} vertices used by faces have "
            f"NaN or infinite coordinates (first: vertex {first})"
        )
    if np.any(~used):
        n_nan = int(np.count_nonzero(bad))
        extra = f" ({n_nan} of them NaN/inf)" if n_nan else ""
        log.repair(f"removed {int(np.count_nonzero(~used))} unreferenced vertices{extra}")
        v, f = _compact(v, f)
    return v, f


def _check_extent(
    v: NDArray[np.float64],
    n_faces: int,
    scale: float | None,
    factor: float,
    label: str,
    log: _Log,
) -> float:
    """The bounding box's diagonal [m] (> 0, else `MeshError`); warns on a size that
    looks like the wrong unit."""
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    if diag == 0.0:
        raise MeshError(f"{label}: all {n_faces} faces are degenerate (every vertex coincides)")
    extent = float(np.ptp(v, axis=0).max())
    if extent > LIKELY_MM_EXTENT:
        hint = (
            "pass scale=0.001 (--scale 0.001) if it is in millimetres"
            if scale is None
            else f"check the scale ({factor:g})"
        )
        log.warn(f"largest extent is {extent:.4g} m, over {LIKELY_MM_EXTENT:g} m: {hint}")
    elif extent < 1e-3:
        log.warn(f"largest extent is {extent:.3g} m, under 1 mm: check the units or scale")
    return diag


def _volume_and_centre(
    v: NDArray[np.float64], f: NDArray[np.int64], diag: float, log: _Log
) -> tuple[bool, float | None, NDArray[np.float64]]:
    """``(watertight, volume [m^3] or None, centre of mass (3,))``: the solid's when the
    surface is closed and encloses a volume, else the surface centroid (with a warning)."""
    n_boundary, n_nonmanifold, n_misoriented = topology.edge_report(f)
    if n_boundary == 0 and n_nonmanifold == 0 and n_misoriented == 0:
        vol, com = volume_and_centroid(v, f)
        if vol > 1e-12 * diag**3:
            return True, vol, com
        log.warn("the surface is closed but encloses no volume: using the surface centroid")
        return False, None, surface_centroid(v, f)
    problems = [
        f"{n} {what}"
        for n, what in (
            (n_boundary, "boundary edges"),
            (n_nonmanifold, "non-manifold edges"),
            (n_misoriented, "inconsistently wound edges"),
        )
        if n
    ]
    log.warn(
        f"not watertight after repair ({', '.join(problems)}): the centre of mass is "
        "the surface centroid and the volume is unknown"
    )
    return False, None, surface_centroid(v, f)


class _Log:
    """Collects repairs and warnings and forwards them to the "planner.mesh" logger."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.repairs: list[str] = []
        self.warnings: list[str] = []

    def repair(self, message: str) -> None:
        self.repairs.append(message)
        logger.info("%s: repaired: %s", self.label, message)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        logger.warning("%s: %s", self.label, message)


def _check_scale(scale: float | None) -> float:
    if scale is None:
        return 1.0
    try:
        factor = float(scale)
    except (TypeError, ValueError):
        raise InvalidInputError(f"scale must be a number, got {scale!r}") from None
    if not np.isfinite(factor) or factor <= 0.0:
        raise InvalidInputError(f"scale must be finite and positive, got {scale!r}")
    return factor


def _as_arrays(
    vertices: ArrayLike, faces: ArrayLike, label: str
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f_raw = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{label}: vertices and faces must be numeric arrays ({exc})") from None
    if v.size == 0 or f_raw.size == 0:
        raise MeshError(
            f"{label}: the mesh is empty ({v.size // 3} vertices, {f_raw.size // 3} faces)"
        )
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{label}: vertices must have shape (V, 3), got {v.shape}")
    if f_raw.ndim != 2 or f_raw.shape[1] != 3:
        raise MeshError(f"{label}: faces must have shape (F, 3) (triangles), got {f_raw.shape}")
    if not np.issubdtype(f_raw.dtype, np.integer):
        as_float = np.asarray(f_raw, dtype=np.float64)
        if not np.all(np.isfinite(as_float)) or np.any(as_float != np.round(as_float)):
            raise MeshError(f"{label}: face indices must be integers")
    f = f_raw.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(
            f"{label}: face indices must be in [0, {len(v) - 1}], "
            f"got [{int(f.min())}, {int(f.max())}]"
        )
    return v, f


def _compact(
    v: NDArray[np.float64], f: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Drop unreferenced vertices, keeping the order of the others."""
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    new_index = np.cumsum(used) - 1
    return v[used], new_index[f]


def _merge_vertices(
    v: NDArray[np.float64], f: NDArray[np.int64], tol: float, log: _Log
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Merge vertices closer than ``tol``; each cluster keeps its lowest-index position."""
    pairs = cKDTree(v).query_pairs(tol, output_type="ndarray")
    if len(pairs) == 0:
        return v, f
    n_parts, labels = topology.components_from_pairs(pairs, len(v))
    first = np.full(n_parts, len(v), dtype=np.int64)
    np.minimum.at(first, labels, np.arange(len(v)))
    order = np.argsort(first)  # clusters numbered by their first vertex: stable output
    rank = np.empty(n_parts, dtype=np.int64)
    rank[order] = np.arange(n_parts)
    log.repair(f"merged {len(v) - n_parts} duplicate vertices ({len(v)} -> {n_parts})")
    return v[first[order]], rank[labels][f]


def _drop_bad_faces(
    v: NDArray[np.float64], f: NDArray[np.int64], area_tol: float, label: str, log: _Log
) -> NDArray[np.int64]:
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    areas, _ = triangle_geometry(v, f)
    degenerate = repeated | (areas <= area_tol)
    n_bad = int(np.count_nonzero(degenerate))
    if n_bad == len(f):
        raise MeshError(f"{label}: all {len(f)} faces are degenerate (zero area)")
    if n_bad:
        log.repair(f"dropped {n_bad} degenerate faces (repeated vertex or zero area)")
        f = f[~degenerate]
    s = np.sort(f, axis=1)
    n = int(s.max()) + 1
    if n < 2_000_000:  # one int64 key per face (n**3 < 2**63)
        _, first = np.unique((s[:, 0] * n + s[:, 1]) * n + s[:, 2], return_index=True)
    else:
        _, first = np.unique(s, axis=0, return_index=True)
    if len(first) < len(f):
        log.repair(f"dropped {len(f) - len(first)} duplicate faces")
        f = f[np.sort(first)]
    return f


def _face_normals(
    f: NDArray[np.int64], areas: NDArray[np.float64], cross: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Unit face normals (F, 3); a zero-area face (kept only where dropping it would open
    a solid) takes the normalized sum of its vertices' other faces' (area-weighted)."""
    zero = areas <= 0.0
    normals = cross / np.where(zero, 1.0, 2.0 * areas)[:, None]
    if np.any(zero):
        around = np.zeros((int(f.max()) + 1, 3))
        for k in range(3):
            np.add.at(around, f[:, k], cross)
        guess = around[f[zero]].sum(axis=1)
        norm = np.linalg.norm(guess, axis=1, keepdims=True)
        normals[zero] = np.where(norm > 0, guess / np.where(norm > 0, norm, 1.0), [0.0, 0.0, 1.0])
    return normals
