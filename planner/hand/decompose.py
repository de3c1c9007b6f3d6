"""Convex decomposition of object meshes for MuJoCo collisions (CoACD, isolated, cached).

MuJoCo collides a mesh geom as its convex hull, so a non-convex object (a torus, a
mug) needs a set of convex parts. `convex_decomposition` checks that the mesh is a
solid, then gives each connected component its own parts (`planner.hand.coacd_parts`):
a convex or nearly convex component is its hull; the others go to CoACD, each in a
child process with a time limit, and a crash, error or timeout falls back to the
component's hull. CoACD therefore never crashes or hangs the planner. Each
component's method, reason, seconds and spill are in
`ConvexDecomposition.components` (and the plan's `object.decomposition`). A whole
convex mesh is returned as it is.

The parts are cached in an `.npz` file named by a SHA-256 hash of the vertices, faces,
parameters and CoACD version (not the time limits); fallbacks are cached too, so a
mesh that timed out is not retried on every plan (delete the entry to retry). The
parts of the bundled objects (`objects/`) ship with the package (`planner/data/coacd/`,
made by `scripts/make_coacd_cache.py`) and are read when the user's cache has no entry.
"""

from __future__ import annotations

import dataclasses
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
from planner.hand.coacd_parts import (
    CONVEX_RTOL,
    ComponentRecord,
    Part,
    decompose_components,
)

MeshLike = trimesh.Trimesh | tuple[ArrayLike, ArrayLike]
"""A `trimesh.Trimesh` or a `(vertices (V, 3), faces (F, 3))` pair."""


_FORMAT = 2  # cache layout: parts v{i}/f{i} and a JSON "meta" with the components


@dataclass(frozen=True)
class ConvexDecomposition:
    """Convex parts of a mesh, in the mesh's own frame.

    Attributes:
        parts: Each part a `(vertices (k, 3) [m], faces (m, 3) int)` pair.
        volume: Volume of the input mesh [m^3].
        convex_input: True when the input was convex and is returned as the only part.
        from_cache: True when the parts were read from the disk cache.
        key: SHA-256 hex digest naming the cache entry.
        components: One record per connected component, in the order of their first
            face (a convex input: one "convex" record).
    """

    parts: tuple[Part, ...]
    volume: float
    convex_input: bool
    from_cache: bool
    key: str
    components: tuple[ComponentRecord, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: counts, fallbacks and the per-component records."""
        fallbacks = [c for c in self.components if c.method == "hull_fallback"]
        return {
            "parts": len(self.parts),
            "convex_input": self.convex_input,
            "from_cache": self.from_cache,
            "key": self.key,
            "n_components": len(self.components),
            "n_fallbacks": len(fallbacks),
            "fallback_spill_m3": float(sum(c.spill_m3 or 0.0 for c in fallbacks)),
            "components": [dataclasses.asdict(c) for c in self.components],
        }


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
    """The mesh, if it is a solid; else a `MeshError` naming the one thing that is wrong
    (in this order: flat, not closed, closed but enclosing no volume)."""
    mesh = trimesh.Trimesh(v, f, process=True)
    scale = float(np.linalg.norm(np.ptp(v, axis=0)))
    tiny = 1e-9 * scale**3
    try:
        hull_volume = float(mesh.convex_hull.volume) if scale > 0 else 0.0
    except Exception:  # qhull raises several types on flat input
        hull_volume = 0.0
    if scale == 0.0 or hull_volume <= tiny:
        raise MeshError(
            f"mesh has no volume: it is flat, a line or a point (hull volume {hull_volume:.3g}"
            " m^3); a solid object is needed for collisions and mass"
        )
    unmatched = _unmatched_edges(np.asarray(mesh.faces))
    if unmatched:
        raise MeshError(
            f"mesh cannot be decomposed: it is not closed ({unmatched} directed edges are"
            " not matched by an oppositely oriented edge: a hole or inconsistent winding),"
            " so its inside is undefined; repair it first"
        )
    if abs(mesh.volume) <= tiny:
        raise MeshError(
            f"mesh cannot be decomposed: it is closed but encloses no volume"
            f" ({mesh.volume:.3g} m^3: its sides cancel, as for a surface glued to its own"
            " reverse); a solid object is needed for collisions and mass"
        )
    return mesh


def _unmatched_edges(faces: NDArray[np.int64]) -> int:
    """Directed edges a->b not matched by an edge b->a (0: a closed, oriented surface;
    non-manifold edges where parts of an object touch are allowed)."""
    edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    n = int(faces.max()) + 1
    forward = edges[:, 0] * n + edges[:, 1]
    backward = edges[:, 1] * n + edges[:, 0]
    f_keys, f_counts = np.unique(forward, return_counts=True)
    b_keys, b_counts = np.unique(backward, return_counts=True)
    if np.array_equal(f_keys, b_keys) and np.array_equal(f_counts, b_counts):
        return 0
    both = np.union1d(f_keys, b_keys)
    fc = np.zeros(len(both), np.int64)
    bc = np.zeros(len(both), np.int64)
    fc[np.searchsorted(both, f_keys)] = f_counts
    bc[np.searchsorted(both, b_keys)] = b_counts
    return int(np.maximum(fc - bc, 0).sum())


_KEY_PARAMS = (
    "threshold",
    "resolution",
    "mcts_iterations",
    "max_convex_hull",
    "preprocess_mode",
    "seed",
    "hull_tolerance",
)


def _cache_key(v: NDArray[np.float64], f: NDArray[np.int64], params: dict[str, Any]) -> str:
    """SHA-256 of the arrays, the parameters that shape the parts, the cache format
    and CoACD's version (the time limits are left out)."""
    named = {k: params[k] for k in _KEY_PARAMS} | {"format": _FORMAT, "coacd": version("coacd")}
    digest = hashlib.sha256(np.ascontiguousarray(v).tobytes())
    digest.update(np.ascontiguousarray(f).tobytes())
    digest.update(json.dumps(named, sort_keys=True).encode())
    return digest.hexdigest()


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
    hull_tolerance: float = 0.01,
    part_timeout_s: float | None = 30.0,
    total_timeout_s: float | None = 60.0,
) -> ConvexDecomposition:
    """Convex parts of a closed triangle mesh, per connected component, cached on disk.

    Args:
        vertices: (V, 3) vertex positions [m].
        faces: (F, 3) vertex indices of the triangles.
        cache_dir: Folder of the cache; None uses `default_cache_dir()`.
        use_cache: Read and write the cache.
        threshold: CoACD concavity threshold (smaller: more, tighter parts).
        resolution: CoACD sampling resolution.
        mcts_iterations: CoACD tree-search iterations.
        max_convex_hull: Upper bound on the number of parts per component (-1: none).
        preprocess_mode: CoACD's manifold remeshing, "off" (default), "auto" or "on".
            "off" keeps the detail of a closed component ("auto" remeshed the mug's
            non-manifold edge on a 50^3 grid: spill 50% and 111 s, against 13% and
            15 s); a component whose "off" run crashes or raises is retried with "on".
        seed: CoACD random seed (the result is deterministic for a seed).
        hull_tolerance: Non-convex components are used as their hulls, without CoACD,
            smallest spill first, while their spills add up to at most this fraction
            of the whole mesh's volume.
        part_timeout_s: Time limit of one component's CoACD child [s] (None: none).
        total_timeout_s: Time for all the components' CoACD children [s] (None: no
            limit); once spent, the remaining components fall back to their hulls.

    Raises:
        InvalidInputError: Malformed arrays or parameters.
        MeshError: The mesh is flat, not closed, or closed but enclosing no volume.
    """
    v, f = as_arrays((vertices, faces))
    coacd_params = {
        "threshold": threshold,
        "resolution": resolution,
        "mcts_iterations": mcts_iterations,
        "max_convex_hull": max_convex_hull,
        "preprocess_mode": preprocess_mode,
        "seed": seed,
    }
    _check_params(coacd_params, hull_tolerance, part_timeout_s, total_timeout_s)
    mesh = _check_volume(v, f)
    volume = float(abs(mesh.volume))
    key = _cache_key(v, f, {**coacd_params, "hull_tolerance": hull_tolerance})
    hull_volume = float(mesh.convex_hull.volume)
    if volume >= (1.0 - CONVEX_RTOL) * hull_volume:
        record = ComponentRecord(
            len(f), "convex", "the mesh is convex", 0.0, 1, volume, hull_volume, 0.0, 0.0
        )
        return ConvexDecomposition(((v, f),), volume, True, False, key, (record,))

    path = _cache_path(key, cache_dir, use_cache)
    if use_cache and path.is_file():
        parts, records = _read_cache(path)
        return ConvexDecomposition(parts, volume, False, True, key, records)

    parts, records = decompose_components(
        v, f, coacd_params, volume, hull_tolerance, part_timeout_s, total_timeout_s
    )
    if not parts:
        raise MeshError("no component of the mesh gave a convex part with volume")
    if use_cache:
        try:
            _write_cache(path, parts, records)
        except OSError:  # a read-only or full cache: the result is still good
            pass
    return ConvexDecomposition(parts, volume, False, False, key, records)


def _check_params(
    coacd: dict[str, Any],
    hull_tolerance: float,
    part_timeout_s: float | None,
    total_timeout_s: float | None,
) -> None:
    if not 0.0 < coacd["threshold"] <= 1.0 or coacd["resolution"] < 100:
        raise InvalidInputError("need 0 < threshold <= 1, resolution >= 100, mcts_iterations >= 1")
    if coacd["mcts_iterations"] < 1:
        raise InvalidInputError("need 0 < threshold <= 1, resolution >= 100, mcts_iterations >= 1")
    if coacd["preprocess_mode"] not in ("off", "auto", "on"):
        raise InvalidInputError(
            f"preprocess_mode must be 'off', 'auto' or 'on', got {coacd['preprocess_mode']!r}"
        )
    if not 0.0 <= hull_tolerance < 1.0:
        raise InvalidInputError(f"need 0 <= hull_tolerance < 1, got {hull_tolerance}")
    for name, limit in (("part_timeout_s", part_timeout_s), ("total_timeout_s", total_timeout_s)):
        if limit is not None and not limit > 0:
            raise InvalidInputError(f"{name} must be > 0 or None, got {limit}")


def _cache_path(key: str, cache_dir: str | Path | None, use_cache: bool) -> Path:
    path = Path(cache_dir or default_cache_dir()) / f"{key}.npz"
    shipped = BUNDLED_CACHE / f"{key}.npz"
    if use_cache and cache_dir is None and not path.is_file() and shipped.is_file():
        return shipped
    return path


def _read_cache(path: Path) -> tuple[tuple[Part, ...], tuple[ComponentRecord, ...]]:
    with np.load(path) as npz:
        n = sum(1 for name in npz.files if name.startswith("v"))
        parts = tuple((npz[f"v{i}"], npz[f"f{i}"]) for i in range(n))
        meta = json.loads(str(npz["meta"])) if "meta" in npz.files else []
    return parts, tuple(ComponentRecord(**m) for m in meta)


def _write_cache(path: Path, parts: tuple[Part, ...], records: tuple[ComponentRecord, ...]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, NDArray[Any]] = {}
    for i, (pv, pf) in enumerate(parts):
        arrays[f"v{i}"], arrays[f"f{i}"] = pv, pf
    arrays["meta"] = np.array(json.dumps([dataclasses.asdict(r) for r in records]))
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".npz", delete=False) as tmp:
        np.savez(tmp, **arrays)  # type: ignore[arg-type]
    os.replace(tmp.name, path)  # atomic: concurrent runs never see a partial file


def cached_decomposition(
    vertices: ArrayLike, faces: ArrayLike, *, cache_dir: str | Path | None = None, **params: Any
) -> ConvexDecomposition | None:
    """The decomposition `convex_decomposition` would return without running CoACD:
    a convex mesh's, or the cached one; None when it would have to compute."""
    v, f = as_arrays((vertices, faces))
    try:
        mesh = _check_volume(v, f)
    except MeshError:
        return None
    if abs(mesh.volume) >= (1.0 - CONVEX_RTOL) * float(mesh.convex_hull.volume):
        return convex_decomposition(v, f, use_cache=False, **params)
    defaults = convex_decomposition.__kwdefaults__ or {}
    key = _cache_key(v, f, defaults | params)
    path = _cache_path(key, cache_dir, True)
    if not path.is_file():
        return None
    parts, records = _read_cache(path)
    return ConvexDecomposition(parts, float(abs(mesh.volume)), False, True, key, records)


def decomposition_record(vertices: ArrayLike, faces: ArrayLike) -> dict[str, Any]:
    """The plan's `object.decomposition`: `ConvexDecomposition.to_dict()` of the
    default-parameter decomposition the scenes used, read from the cache (CoACD is not
    run for the record); `{"computed": False, ...}` when no scene was built."""
    found = cached_decomposition(vertices, faces)
    if found is None:
        why = "no hand-object scene was built for this plan (or its parts could not be cached)"
        return {"computed": False, "reason": why}
    return {"computed": True, **found.to_dict()}
