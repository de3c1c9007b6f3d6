"""Where each fingertip sphere can go, in the palm frame: a joint grid and its refinement.

A fingertip contact is a sphere of radius `TIP_RADIUS` at the end of the distal link.
To touch a surface point p with outward normal n, the sphere's centre goes to
p + (r - depth) n, whatever the finger's direction (a sphere touches with any normal).
A finger has 3 joints (roll j1, flexions j2, j3), so its sphere centre has a 3-D
workspace given the palm: `FingerReach` samples it on a joint grid once (palm frame:
the palm body's frame, as `planner.hand.model.forward_kinematics` places it), finds
the grid point nearest to a wanted centre (a KD-tree), and refines it by damped
Gauss-Newton on the three joints (finite-difference Jacobian, joint limits clipped).

Frames: palm body frame, metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.hand.model import FINGERS, LINK_HALF_WIDTH, load_hand_model

#: Radius of a fingertip sphere [m] (the model's `<f>_tip_collision`).
TIP_RADIUS = LINK_HALF_WIDTH
#: Grid samples per joint (j1, j2, j3).
GRID = (17, 19, 19)
#: Refinement: steps, damping, finite-difference step [rad].
STEPS, DAMPING, FD = 20, 1e-6, 1e-5


@dataclass(frozen=True)
class TipPose:
    """One finger's joints for a wanted sphere centre.

    Attributes:
        joints: (3,) j1, j2, j3 [rad].
        error: Distance of the reached centre from the wanted one [m].
        rotation: (3, 3) the distal link's rotation in the palm frame (z: the finger's
            pointing direction).
    """

    joints: NDArray[np.float64]
    error: float
    rotation: NDArray[np.float64]


class FingerReach:
    """The sphere-centre workspace of one finger on the hand model (palm frame, the chain's
    forward kinematics vectorized in numpy from the model's body offsets and joint axes).

    Args:
        finger: "f1", "f2" or "th".
    """

    def __init__(self, finger: str) -> None:
        if finger not in FINGERS:
            raise ValueError(f"unknown finger {finger!r}; valid: {list(FINGERS)}")
        self.finger = finger
        m = load_hand_model()
        self.ranges = np.array([m.jnt_range[m.joint(f"{finger}_j{k}").id] for k in (1, 2, 3)])
        # The chain palm -> proximal (j1) -> middle (j2) -> distal (j3) -> tip sphere,
        # each body's fixed offset and its joint's axis, from the model.
        self._links = []
        for name in ("proximal", "middle", "distal"):
            b = m.body(f"{finger}_{name}").id
            j = int(m.body_jntadr[b])
            self._links.append((m.body_pos[b].copy(), _mat(m.body_quat[b]), m.jnt_axis[j].copy()))
        self._tip = m.geom_pos[m.geom(f"{finger}_tip_collision").id].copy()
        axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(self.ranges, GRID, strict=True)]
        self.grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        self.centres, self.rotations = self.frames(self.grid)
        self.tree = cKDTree(self.centres)

    def frames(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n, 3) sphere centres and (n, 3, 3) distal link rotations (columns: its x, y
        and z = the distal axis), palm frame, for joints (n, 3)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        rot = np.broadcast_to(np.eye(3), (q.shape[0], 3, 3))
        pos = np.zeros((q.shape[0], 3))
        for k, (offset, fixed, axis) in enumerate(self._links):
            pos = pos + rot @ offset
            rot = rot @ fixed @ _rodrigues(axis, q[:, k])
        return pos + rot @ self._tip, np.array(rot)

    def frame(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(3,) sphere centre and (3, 3) distal rotation in the palm frame for joints (3,)."""
        c, a = self.frames(np.asarray(q, dtype=float)[None])
        return c[0], a[0]

    def nearest(self, centres: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """For (n, 3) wanted centres: (n,) distance to the nearest grid centre [m] and
        (n,) its grid index."""
        dist, idx = self.tree.query(np.asarray(centres, dtype=float).reshape(-1, 3))
        return np.asarray(dist, dtype=float), np.asarray(idx, dtype=int)

    def solve(self, centre: NDArray[np.float64], start: int) -> TipPose:
        """Joints whose sphere centre is nearest `centre` (3,), from grid point `start`."""
        q = self.grid[start].copy()
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        c, _ = self.frame(q)
        for _ in range(STEPS):
            err = centre - c
            if float(np.linalg.norm(err)) < 1e-6:
                break
            moved, _ = self.frames(q + FD * np.eye(3))
            jac = (moved - c).T / FD
            step = np.linalg.solve(jac.T @ jac + DAMPING * np.eye(3), jac.T @ err)
            q = np.clip(q + step, lo, hi)
            c, _ = self.frame(q)
        c, rot = self.frame(q)
        return TipPose(q, float(np.linalg.norm(centre - c)), rot)


def _mat(wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(wxyz, dtype=float))
    return out.reshape(3, 3)


def _rodrigues(axis: NDArray[np.float64], angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, 3, 3) rotations by `angles` (n,) about the unit `axis` (3,)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@cache
def finger_reach(finger: str) -> FingerReach:
    """The (cached) `FingerReach` of `finger`."""
    return FingerReach(finger)
