"""Convex decomposition of object meshes for MuJoCo collisions (CoACD, cached on disk).

MuJoCo collides a mesh geom as its convex hull, so a non-convex object (a torus, a
mug) needs a set of convex parts. `convex_decomposition` runs CoACD once per mesh and
parameter set and caches the parts in an `.npz` file named by a SHA-256 hash of the
vertices, faces, parameters and CoACD version. A convex mesh is returned as it is.

The parts of the bundled objects (`objects/`) ship with the package
(`planner/data/coacd/`, made by `scripts/make_coacd_cache.py`), so a fresh machine's
first `grasp plan objects/toy_plane.stl` does not spend seconds in CoACD: with the
default cache they are read when the user's cache has no entry. The key names the
exact input and CoACD version, so an edited mesh or another CoACD misses them.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError, MeshError

MeshLike = trimesh.Trimesh | tuple[ArrayLike, ArrayLike]
"""A `trimesh.Trimesh` or a `(vertices (V, 3), faces (F, 3))` pair."""

_CONVEX_RTOL = 1e-6


@dataclass(frozen=True)
class ConvexDecomposition:
    """Convex parts of a mesh, in the mesh's own frame.

    Attributes:
        parts: Each part a `(vertices (k, 3) [m], faces (m, 3) int)` pair.
        volume: Volume of the input mesh [m^3].
        convex_input: True when the input was convex and is returned as the only part.
        from_cache: True when the parts were read from the disk cache.
        key: SHA-256 hex digest naming the cache entry.
    """

    parts: tuple[tuple[NDArray[np.float64], NDArray[np.int64]], ...]
    volume: float
    convex_input: bool
    from_cache: bool
    key: str


def as_arrays(mesh: MeshLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (V, 3) float64 and faces (F, 3) int64 of `mesh`, validated."""
    vertices: ArrayLike
    faces: ArrayLike
    if isinstance(mesh, trimesh.Trimesh):
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    else:
        try:
            vertices, faces = mesh
        except (TypeError, ValueError):
            raise InvalidInputError(
                "mesh must be a trimesh.Trimesh or a (vertices, faces) pair"
            ) from None
    v = finite_array(vertices, "vertices", ndim=2)
    f_raw = np.asarray(faces)
    if v.shape[1:] != (3,) or f_raw.ndim != 2 or f_raw.shape[1:] != (3,) or len(f_raw) == 0:
        raise InvalidInputError(
            f"need vertices (V, 3) and faces (F>0, 3); got {v.shape} and {f_raw.shape}"
        )
    if not np.issubdtype(f_raw.dtype, np.integer):
        raise InvalidInputError(f"faces must be integers, got dtype {f_raw.dtype}")
    f = f_raw.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise InvalidInputError(f"faces index vertices outside 0..{len(v) - 1}")
    return v, f


#: Read-only decompositions of the bundled objects, consulted after the default cache.
BUNDLED_CACHE = Path(__file__).resolve().parents[1] / "data" / "coacd"


def default_cache_dir() -> Path:
    """`$XDG_CACHE_HOME/planner/coacd` (default `~/.cache/planner/coacd`)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "planner" / "coacd"


def _check_volume(v: NDArray[np.float64], f: NDArray[np.int64]) -> trimesh.Trimesh:
    with np.errstate(divide="ignore", invalid="ignore"):  # flat input: 0/0 in trimesh
        return _checked(v, f)


def _checked(v: NDArray[np.float64], f: NDArray[np.int64]) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(v, f, process=True)
    scale = float(np.linalg.norm(np.ptp(v, axis=0)))
    tiny = 1e-9 * scale**3
    try:
        hull_volume = float(mesh.convex_hull.volume) if scale > 0 else 0.0
    except Exception:  # qhull raises several types on flat input
        hull_volume = 0.0
    if scale == 0.0 or hull_volume <= tiny:
        raise MeshError(
            f"mesh has no volume (it is flat, a line or a point: hull volume {hull_volume:.3g}"
            " m^3); a solid object is needed for collisions and mass"
        )
    if not _is_closed(np.asarray(mesh.faces)):
        raise MeshError(
            "mesh cannot be decomposed: it is not closed (an edge is not matched by an"
            " oppositely oriented edge: a hole or inconsistent winding), so its inside is"
            " undefined; repair it first"
        )
    if abs(mesh.volume) <= tiny:
        raise MeshError(f"mesh has no volume: enclosed volume {mesh.volume:.3g} m^3")
    return mesh


def _is_closed(faces: NDArray[np.int64]) -> bool:
    """Every directed edge a->b is matched by as many edges b->a (a closed, oriented
    surface; non-manifold edges where parts of an object touch are allowed)."""
    edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    n = int(faces.max()) + 1
    forward = np.sort(edges[:, 0] * n + edges[:, 1])
    backward = np.sort(edges[:, 1] * n + edges[:, 0])
    return bool(np.array_equal(forward, backward))


def convex_decomposition(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
    threshold: float = 0.05,
    resolution: int = 1000,
    mcts_iterations: int = 150,
    max_convex_hull: int = -1,
    preprocess_mode: str = "off",
    seed: int = 0,
) -> ConvexDecomposition:
    """Convex parts of a closed triangle mesh (CoACD), cached on disk.

    Args:
        vertices: (V, 3) vertex positions [m].
        faces: (F, 3) vertex indices of the triangles.
        cache_dir: Folder of the cache; None uses `default_cache_dir()`.
        use_cache: Read and write the cache.
        threshold: CoACD concavity threshold (smaller: more, tighter parts).
        resolution: CoACD sampling resolution.
        mcts_iterations: CoACD tree-search iterations.
        max_convex_hull: Upper bound on the number of parts (-1: no bound).
        preprocess_mode: CoACD's manifold remeshing, "off" (default), "auto" or "on".
            The mesh is checked to be closed first, so "off" is safe; "auto" remeshes
            a closed mesh with a non-manifold edge on a 50^3 voxel grid, which
            thickened the mug's thin walls (objects/mug.stl: spill 50% and 111 s,
            against 13% and 15 s with "off").
        seed: CoACD random seed (the result is deterministic for a seed).

    Raises:
        InvalidInputError: Malformed arrays.
        MeshError: The mesh has no volume, is not closed, or CoACD produced no parts.
    """
    v, f = as_arrays((vertices, faces))
    if not 0.0 < threshold <= 1.0 or resolution < 100 or mcts_iterations < 1:
        raise InvalidInputError("need 0 < threshold <= 1, resolution >= 100, mcts_iterations >= 1")
    if preprocess_mode not in ("off", "auto", "on"):
        raise InvalidInputError(
            f"preprocess_mode must be 'off', 'auto' or 'on', got {preprocess_mode!r}"
        )
    mesh = _check_volume(v, f)
    volume = float(abs(mesh.volume))
    params = {
        "threshold": threshold,
        "resolution": resolution,
        "mcts": mcts_iterations,
        "max_ch": max_convex_hull,
        "preprocess": preprocess_mode,
        "seed": seed,
        "coacd": version("coacd"),
    }
    digest = hashlib.sha256(np.ascontiguousarray(v).tobytes())
    digest.update(np.ascontiguousarray(f).tobytes())
    digest.update(json.dumps(params, sort_keys=True).encode())
    key = digest.hexdigest()
    if volume >= (1.0 - _CONVEX_RTOL) * float(mesh.convex_hull.volume):
        return ConvexDecomposition(((v, f),), volume, True, False, key)

    path = Path(cache_dir or default_cache_dir()) / f"{key}.npz"
    shipped = BUNDLED_CACHE / f"{key}.npz"
    if use_cache and cache_dir is None and not path.is_file() and shipped.is_file():
        path = shipped
    if use_cache and path.is_file():
        with np.load(path) as npz:
            n = len(npz.files) // 2
            parts = tuple((npz[f"v{i}"], npz[f"f{i}"]) for i in range(n))
        return ConvexDecomposition(parts, volume, False, True, key)

    parts = _run_coacd(
        v,
        f,
        threshold=threshold,
        resolution=resolution,
        mcts_iterations=mcts_iterations,
        max_convex_hull=max_convex_hull,
        preprocess_mode=preprocess_mode,
        seed=seed,
    )
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, NDArray[Any]] = {}
        for i, (pv, pf) in enumerate(parts):
            arrays[f"v{i}"], arrays[f"f{i}"] = pv, pf
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".npz", delete=False) as tmp:
            np.savez(tmp, **arrays)  # type: ignore[arg-type]
        os.replace(tmp.name, path)  # atomic: concurrent runs never see a partial file
    return ConvexDecomposition(parts, volume, False, False, key)


def _run_coacd(
    v: NDArray[np.float64], f: NDArray[np.int64], **params: Any
) -> tuple[tuple[NDArray[np.float64], NDArray[np.int64]], ...]:
    import coacd

    coacd.set_log_level("error")
    try:
        raw = coacd.run_coacd(coacd.Mesh(v, f), **params)
    except Exception as exc:  # CoACD raises RuntimeError and others
        raise MeshError(f"CoACD could not decompose the mesh: {exc}") from None
    parts = []
    for part_v, part_f in raw:
        pv = np.asarray(part_v, dtype=np.float64)
        pf = np.asarray(part_f, dtype=np.int64)
        if len(pv) >= 4 and len(pf) >= 4:
            hull = trimesh.Trimesh(pv, pf).convex_hull
            if hull.volume > 0:
                parts.append((np.asarray(hull.vertices), np.asarray(hull.faces, np.int64)))
    if not parts:
        raise MeshError("CoACD returned no convex part with volume for this mesh")
    return tuple(parts)
