"""Loading mesh files (STL, OBJ, PLY, GLB/glTF, OFF) through trimesh.

Every failure of the file or of trimesh's parser becomes a :class:`MeshError` that
names the file and the problem; the arrays then go through the same validation and
repair as :func:`planner.mesh.mesh_from_arrays`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from planner.exceptions import MeshError
from planner.mesh.object_mesh import ObjectMesh
from planner.mesh.repair import validate_arrays
from planner.mesh.simplify import FACE_BUDGET

SUPPORTED_FORMATS: dict[str, str] = {
    ".stl": "stl",
    ".obj": "obj",
    ".ply": "ply",
    ".glb": "glb",
    ".gltf": "gltf",
    ".off": "off",
}
"""File suffix (lower case) -> trimesh file type."""


def load_mesh(
    path: str | os.PathLike[str],
    *,
    scale: float | None = None,
    solid: bool = False,
    face_budget: int | None = None,
) -> ObjectMesh:
    """Load, validate and repair a mesh file into the object frame.

    Args:
        path: An ``.stl``, ``.obj``, ``.ply``, ``.glb``, ``.gltf`` or ``.off`` file. Files
            holding several meshes (a glTF scene, an OBJ with groups) are merged, with
            their scene transforms applied.
        scale: Factor applied to the file's coordinates (0.001 for a file in
            millimetres); ``None`` means metres, with a warning if the object is over 1 m.
        solid: Repair into a closed solid (:mod:`planner.mesh.solid`); the planner's
            :func:`load_solid` does.
        face_budget: With ``solid``: simplify meshes with more faces to this many.

    Returns:
        The validated :class:`ObjectMesh` (origin at the centre of mass, metres).

    Raises:
        MeshError: missing or unreadable file, unknown format, no triangles, NaN/inf
            vertices, all faces degenerate; with ``solid``, no solid can be made. The
            message names the file.
        InvalidInputError: ``scale`` is not a finite positive number.
    """
    file = Path(path)
    label = str(file)
    if not file.exists():
        raise MeshError(f"{label}: no such file")
    if not file.is_file():
        raise MeshError(f"{label}: not a regular file")
    suffix = file.suffix.lower()
    if suffix not in SUPPORTED_FORMATS:
        known = ", ".join(sorted(SUPPORTED_FORMATS))
        raise MeshError(f"{label}: unknown mesh format {suffix or '(no suffix)'!r}; use {known}")
    file_type = SUPPORTED_FORMATS[suffix]
    try:
        loaded = trimesh.load(str(file), file_type=file_type, force="mesh", process=False)
    except Exception as exc:  # trimesh's parsers raise anything on a corrupt file
        raise MeshError(f"{label}: cannot read as {file_type.upper()}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(
            f"{label}: no triangles found (the file is empty or not a valid "
            f"{file_type.upper()} file)"
        )
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    del loaded
    return validate_arrays(
        vertices, faces, scale=scale, label=label, path=label, solid=solid, face_budget=face_budget
    )


def load_solid(path: str | os.PathLike[str], *, scale: float | None = None) -> ObjectMesh:
    """The planner's loading: :func:`load_mesh` repaired into a closed solid, simplified
    above ``FACE_BUDGET`` faces (``ObjectMesh.solid`` records how)."""
    return load_mesh(path, scale=scale, solid=True, face_budget=FACE_BUDGET)
