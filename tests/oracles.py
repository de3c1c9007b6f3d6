"""Independent oracles for the grasp quality: cddlib's H-representation and an LP.

Neither uses qhull, which the package uses; they are test-only.
"""

from __future__ import annotations

import cdd
import numpy as np
from scipy.optimize import linprog


def cdd_facets(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Facets ``(normals (J, d) unit, offsets (J,))`` of ``conv(points)`` from cddlib."""
    rows = np.hstack([np.ones((points.shape[0], 1)), points])
    mat = cdd.matrix_from_array(rows.tolist(), rep_type=cdd.RepType.GENERATOR)
    poly = cdd.polyhedron_from_matrix(mat)
    h = cdd.copy_inequalities(poly)
    arr = np.asarray(h.array, dtype=float)
    keep = np.array([i not in h.lin_set for i in range(arr.shape[0])], dtype=bool)
    arr = arr[keep]
    # Row [b, a] means b + a.x >= 0, i.e. (-a).x <= b.
    normals = -arr[:, 1:]
    scale = np.linalg.norm(normals, axis=1)
    return normals / scale[:, None], arr[:, 0] / scale


def cdd_quality(wrenches: np.ndarray, support) -> float:
    """``min_j b_j / h(n_j)`` over cddlib's facets; 0 if the origin is not inside."""
    pts = wrenches.reshape(-1, wrenches.shape[-1])
    normals, offsets = cdd_facets(pts)
    if offsets.min() <= 1e-12:
        return 0.0
    return float(np.min(offsets / support(normals)))


def lp_polytope_quality(wrenches: np.ndarray, task_vertices: np.ndarray) -> float:
    """Largest ``t`` with ``t * v_k`` in ``conv(wrenches)`` for every task vertex ``v_k``.

    Variables: ``t`` and, per task vertex, convex weights ``alpha_k`` over the wrenches.
    Valid for force-closure grasps (then ``conv(W u {0}) = conv(W)``).
    """
    w = wrenches.reshape(-1, wrenches.shape[-1])
    n, d = w.shape
    m = task_vertices.shape[0]
    nvar = 1 + m * n
    a_eq = np.zeros((m * d, nvar))
    b_eq = np.zeros(m * d)
    a_ub = np.zeros((m, nvar))
    b_ub = np.ones(m)
    for k in range(m):
        a_eq[k * d : (k + 1) * d, 0] = -task_vertices[k]
        a_eq[k * d : (k + 1) * d, 1 + k * n : 1 + (k + 1) * n] = w.T
        a_ub[k, 1 + k * n : 1 + (k + 1) * n] = 1.0
    c = np.zeros(nvar)
    c[0] = -1.0
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    assert res.status == 0, res.message
    return float(res.x[0])
