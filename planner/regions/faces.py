"""Face contacts of a mesh as affine wrench fields (design sections 2 and 5).

On face ``f`` (outward unit normal ``n``) a new contact with primitive force ``f_k'``
(``-n`` frictionless, a cone edge with friction) at ``p`` has the wrench
``w_k'(p) = [f_k', lam p x f_k']``, affine in ``p``. After rotating the object by ``R``
the contact quality uses ``(B' a_j).w`` (``B = blockdiag(R, R)``, ``a_j = n_j / gamma_j``),
so ``a_j.(B w_k'(p))`` is affine on the face and is fixed by its values at the three
corners: one matrix product of the corner wrenches ``(F * k' * 3, 6)`` with the
rotated facet normals ``(6, J_i)``. The mesh is never rotated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.mesh import ObjectMesh, face_adjacency
from planner.wrench import Friction, cone_forces


@dataclass(frozen=True, eq=False)
class FaceTable:
    """Orientation-independent data of the face contacts of one mesh.

    Attributes:
        mesh: The object mesh (object frame, origin at the COM) [m].
        corners: ``(F, 3, 3)`` face corners ``v0, v1, v2`` [m].
        corner_wrenches: ``(3, F, k', 6)`` wrench of primitive ``k'`` at corner ``v`` of
            face ``f`` (corner-major: each corner's values come out contiguous).
        edge_keys: ``(F, 3)`` key ``min * V + max`` of local edge ``e`` (corner ``e``
            to corner ``e + 1``); ``-1`` for edges that are not shared by exactly two
            faces (they connect nothing, as in :func:`planner.mesh.face_adjacency`).
        edge_forward: ``(F, 3)`` True if local edge ``e`` runs from the smaller vertex id
            to the larger (the global edge parameter runs that way).
        torque_scale: ``lam`` [1/m].
        friction: Cone of the new contacts, or ``None``.
    """

    mesh: ObjectMesh
    corners: NDArray[np.float64]
    corner_wrenches: NDArray[np.float64]
    edge_keys: NDArray[np.int64]
    edge_forward: NDArray[np.bool_]
    torque_scale: float
    friction: Friction | None

    @classmethod
    def build(cls, mesh: ObjectMesh, torque_scale: float, friction: Friction | None) -> FaceTable:
        corners = mesh.vertices[mesh.faces]  # (F, 3, 3)
        forces = cone_forces(mesh.face_normals, friction)  # (F, k', 3)
        f = np.broadcast_to(forces[:, :, None, :], (*forces.shape[:2], 3, 3))
        p = np.broadcast_to(corners[:, None, :, :], f.shape)
        wrenches = np.concatenate([f, torque_scale * np.cross(p, f)], axis=-1)
        n_v = mesh.vertices.shape[0]
        start = mesh.faces
        end = np.roll(mesh.faces, -1, axis=1)
        keys = np.minimum(start, end) * n_v + np.maximum(start, end)
        adj = face_adjacency(mesh)
        shared = np.sort(adj.edges, axis=1) @ np.array([n_v, 1])
        keys = np.where(np.isin(keys, shared), keys, -1)
        return cls(
            mesh=mesh,
            corners=corners,
            corner_wrenches=np.ascontiguousarray(wrenches.transpose(2, 0, 1, 3)),
            edge_keys=keys.astype(np.int64),
            edge_forward=start < end,
            torque_scale=float(torque_scale),
            friction=friction,
        )

    @property
    def n_faces(self) -> int:
        return int(self.corners.shape[0])

    @property
    def n_primitives(self) -> int:
        return int(self.corner_wrenches.shape[2])

    def corner_values(self, rotated: NDArray[np.float64]) -> NDArray[np.float64]:
        """``a_j.(B w_k'(v))`` for rotated scaled normals ``(J, 6)`` -> ``(3, F, k', J)``."""
        _, f, kp, _ = self.corner_wrenches.shape
        flat = self.corner_wrenches.reshape(3 * f * kp, 6) @ rotated.T  # one BLAS call
        return flat.reshape(3, f, kp, rotated.shape[0])

    def to_points(self, face: NDArray[np.int64], st: NDArray[np.float64]) -> NDArray[np.float64]:
        """Object-frame points ``(n, 3)`` [m] of face coordinates ``st`` ``(n, 2)``."""
        c = self.corners[face]
        return c[:, 0] + st[:, :1] * (c[:, 1] - c[:, 0]) + st[:, 1:] * (c[:, 2] - c[:, 0])

    def to_st(self, face: NDArray[np.int64], points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Face coordinates ``(n, 2)`` of points ``(n, 3)`` (projected on the face plane)."""
        c = self.corners[face]
        e1, e2, d = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0], points - c[:, 0]
        g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        r1, r2 = (e1 * d).sum(1), (e2 * d).sum(1)
        det = g11 * g22 - g12 * g12
        return np.stack([(g22 * r1 - g12 * r2) / det, (g11 * r2 - g12 * r1) / det], axis=1)
