"""Rotations: quaternions (wxyz, as MuJoCo, mink and viser use) and matrices.

The one place the project converts between them; scipy's ``xyzw`` order appears only
inside :func:`matrix_to_quaternion`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def quaternion_to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices ``(n, 3, 3)`` of unit quaternions ``(n, 4)`` wxyz."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quaternion(r: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (wxyz, ``w >= 0``) of a rotation matrix ``(3, 3)``."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(np.asarray(r, dtype=np.float64)).as_quat()
    q = np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])
    return q if q[0] >= 0 else -q


def rotation_angle(r1: ArrayLike, r2: ArrayLike) -> NDArray[np.float64]:
    """Geodesic distance [rad] between rotation matrices (broadcasting over leading axes)."""
    a = np.asarray(r1, dtype=np.float64)
    b = np.asarray(r2, dtype=np.float64)
    trace = np.einsum("...ij,...ij->...", a, b)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def unit_quaternion_to_matrix(wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``(3, 3)`` of a quaternion ``(4,)`` wxyz, normalized first (a
    quaternion read from a file)."""
    q = np.asarray(wxyz, dtype=np.float64)
    return quaternion_to_matrix(q / np.linalg.norm(q))
