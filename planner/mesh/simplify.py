"""Quadric simplification of large meshes (``fast-simplification``, as trimesh uses).

The planner's stages scale with the face count (one search candidate per face, the
decomposition, the size check), so a mesh above ``FACE_BUDGET`` faces is simplified to
it before they run; the face counts and the Hausdorff distance are recorded by
:mod:`planner.mesh.solid`. On a closed mesh the simplifier can leave a few pairs of
coincident, oppositely wound faces (zero-thickness fins); they are removed here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.mesh import topology

_PASSES = 3

FACE_BUDGET = 5_000
"""Faces above which a mesh is simplified. Measured (docs/mesh_budget.md): the search
costs about 6 ms of CPU per face (precision3, one core: 7.6 s at 1,280 faces, 31 s at
5,120), so 5,000 faces leave the 60 s budget room for the placement, the squeeze and
a second prototype; 20,000 would take about 120 s of search alone."""


def simplify(
    v: NDArray[np.float64], f: NDArray[np.int64], target: int
) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """Quadric-simplify ``(v, f)`` to about ``target`` faces.

    Returns the vertices ``(V', 3)``, faces ``(F', 3)`` (unreferenced vertices removed)
    and the number of fin faces removed.
    """
    import fast_simplification

    vs, fs = v, f
    for _ in range(_PASSES):  # one pass can stop short of the target (its iteration limit)
        vs, fs = fast_simplification.simplify(  # writable copies: it rejects read-only arrays
            np.array(vs, dtype=np.float64, order="C"),
            np.array(fs, dtype=np.int32, order="C"),
            target_count=int(target),
        )
        if len(fs) <= 1.05 * target:
            break
    fs = np.asarray(fs, dtype=np.int64)
    fs, n_fins = topology.drop_fins(fs)
    used = np.zeros(len(vs), dtype=bool)
    used[fs.ravel()] = True
    index = np.cumsum(used) - 1
    return np.asarray(vs, dtype=np.float64)[used], index[fs], n_fins


def simplify_closed(
    v: NDArray[np.float64], f: NDArray[np.int64], target: int, tolerance: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], float] | None:
    """Simplify a closed 2-manifold ``(v, f)`` keeping it one (manifold3d's edge collapses,
    which never pinch it): at ``tolerance`` [m], doubled until at most ``target`` faces
    (four tries; the smallest result otherwise).

    Returns the vertices, faces and the tolerance used [m] (every surface point moved
    by less), or ``None`` if manifold3d does not accept the mesh as a manifold.
    """
    import manifold3d

    solid = manifold3d.Manifold(
        manifold3d.Mesh64(
            np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.uint64)
        )
    )
    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        return None
    best: tuple[int, float, object] | None = None
    tol = tolerance
    for _ in range(4):
        out = solid.simplify(tol)
        if best is None or out.num_tri() < best[0]:
            best = (out.num_tri(), tol, out)
        if out.num_tri() <= target:
            break
        tol *= 2.0
    assert best is not None
    mesh = best[2].to_mesh64()  # type: ignore[attr-defined]
    verts = np.array(np.asarray(mesh.vert_properties)[:, :3], dtype=np.float64)
    return verts, np.array(mesh.tri_verts, dtype=np.int64), best[1]
