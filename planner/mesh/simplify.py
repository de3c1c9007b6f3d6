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

FACE_BUDGET = 20_000
"""Faces above which a mesh is simplified (measured: docs/mesh_budget.md)."""


def simplify(
    v: NDArray[np.float64], f: NDArray[np.int64], target: int
) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """Quadric-simplify ``(v, f)`` to about ``target`` faces.

    Returns the vertices ``(V', 3)``, faces ``(F', 3)`` (unreferenced vertices removed)
    and the number of fin faces removed.
    """
    import fast_simplification

    vs, fs = fast_simplification.simplify(
        np.ascontiguousarray(v, dtype=np.float64),
        np.ascontiguousarray(f, dtype=np.int32),
        target_count=int(target),
    )
    fs = np.asarray(fs, dtype=np.int64)
    fs, n_fins = topology.drop_fins(fs)
    used = np.zeros(len(vs), dtype=bool)
    used[fs.ravel()] = True
    index = np.cumsum(used) - 1
    return np.asarray(vs, dtype=np.float64)[used], index[fs], n_fins
