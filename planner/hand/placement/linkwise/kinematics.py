"""Vectorized forward kinematics of one finger (numpy; no MuJoCo call per sample).

A finger is a chain of three hinge bodies below the palm: proximal (roll j1), middle
(flex j2), distal (flex j3). `FingerChain` reads the bodies' offsets, the joints' axes
and anchors from the compiled MuJoCo model, so the chain is the model's, and maps
(N, 3) joint angles plus a palm pose to the link frames, (N, 3, 3) rotations and
(N, 3) origins in the object frame. `tests/test_placement_sampler.py` checks it
against MuJoCo's own kinematics.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

LINKS = ("proximal", "middle", "distal")


def _rotations(axis: NDArray[np.float64], angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3, 3) rotations by `angles` (N,) about the unit `axis` (3,)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3)[None] + s * k[None] + (1.0 - c) * (k @ k)[None]


class FingerChain:
    """The three hinge bodies of finger `finger` of `model` (names `<finger>_<link>`)."""

    def __init__(self, model: mujoco.MjModel, finger: str) -> None:
        self.finger = finger
        self.offsets: list[tuple[NDArray, NDArray, NDArray, NDArray]] = []
        for link, j in zip(LINKS, (1, 2, 3), strict=True):
            body = model.body(f"{finger}_{link}")
            joint = model.joint(f"{finger}_j{j}")
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, body.quat)
            axis = np.asarray(joint.axis, dtype=float)
            self.offsets.append(
                (
                    np.asarray(body.pos, dtype=float).copy(),
                    rot.reshape(3, 3),
                    axis / np.linalg.norm(axis),
                    np.asarray(joint.pos, dtype=float).copy(),
                )
            )

    def frames(
        self,
        q: NDArray[np.float64],
        palm_pos: NDArray[np.float64],
        palm_rot: NDArray[np.float64],
    ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Per link (proximal, middle, distal): its (N, 3, 3) rotation and (N, 3) origin
        in the object frame, for joint angles `q` (N, 3) and the palm body's pose."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        rot = np.broadcast_to(palm_rot, (n, 3, 3))
        pos = np.broadcast_to(palm_pos, (n, 3))
        out = []
        for k, (bpos, brot, axis, anchor) in enumerate(self.offsets):
            pos = pos + rot @ bpos
            rot = rot @ brot
            hinge = _rotations(axis, q[:, k])
            # A hinge at `anchor` (body frame): x -> anchor + H (x - anchor).
            if anchor.any():
                shift = anchor - np.einsum("nij,j->ni", hinge, anchor)
                pos = pos + np.einsum("nij,nj->ni", rot, shift)
            rot = rot @ hinge
            out.append((rot, pos))
        return out

    @staticmethod
    def points(
        frame: tuple[NDArray[np.float64], NDArray[np.float64]], local: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """(N, P, 3) object-frame positions of link-frame points `local` (P, 3)."""
        rot, pos = frame
        return np.einsum("nij,pj->npi", rot, local) + pos[:, None, :]
