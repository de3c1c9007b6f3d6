"""Result values of the hand placement (`planner.hand.placement.linkwise.place_hand`).

Every pose and point is in the TARGET OBJECT's frame (origin at its COM), SI units.
The IK and collision summaries are the approach placement's (one definition).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner.hand.placement.types import CollisionSummary, IKSummary


@dataclass(frozen=True)
class PlacedContact:
    """One realized contact, as MuJoCo reports it, in the target object's frame.

    Attributes:
        link: The prototype's contact site (e.g. `f1_distal_contact`).
        point: (3,) contact point [m].
        normal: (3,) the object's outward unit normal there (the mesh face's at the
            point: `planner.hand.placement.linkwise.checks`).
        contact_quality: cq_i of this contact at its prototype contact (eq. 6).
        margin: cq_i - t, t the orientation's region threshold (>= 0: in its region).
    """

    link: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    contact_quality: float
    margin: float = float("nan")


@dataclass(frozen=True)
class Placement:
    """The result of `place_hand`; every pose is in the TARGET OBJECT's frame.

    Attributes:
        success: A pose passed every check.
        reasons: One str per rejected attempt ("orientation k attempt j: why; why").
        joints: (9,) hand joint angles [rad], `JOINT_NAMES` order (NaN if no attempt ran).
        palm_pos: (3,) palm position [m], object frame (origin at the object's COM).
        palm_wxyz: (4,) palm orientation (unit quaternion, w first), object frame.
        orientation_index: Index into `synthesis.grasps` of the orientation used (-1: none).
        rotation: (3, 3) that orientation R (object -> prototype frame).
        ik: IK residuals.
        collision: Penetration and self-collision.
        contacts: Realized contacts, one per prototype contact realized (prototype order).
        quality: Exact Q (eqs. 3-4) of the realized contacts (0 without closure or contacts).
        lower_bound: GGP bound min_i cq_i (eq. 6) of the realized contacts (-inf if none).
        thresholds: (c,) region threshold of each contact at that orientation, all
            equal to `threshold` (quality units, eq. 6).
        attempts: Attempts made.
        timings_s: Seconds: `setup` (scene, GGP, IK model), `attempts`, `total`.
        method: The strategy that found the pose ("sampled" or "closed").
        in_regions: Every prototype contact is realized by MuJoCo and every realized
            contact's cq_i >= `threshold` > 0, so `lower_bound >= threshold > 0` and
            `quality >= lower_bound` (eq. 6).
        threshold: The one region threshold t > 0 of the orientation used (NaN: none).
    """

    success: bool
    reasons: tuple[str, ...]
    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    orientation_index: int
    rotation: NDArray[np.float64]
    ik: IKSummary
    collision: CollisionSummary
    contacts: tuple[PlacedContact, ...]
    quality: float
    lower_bound: float
    thresholds: NDArray[np.float64]
    attempts: int
    timings_s: dict[str, float] = field(default_factory=dict)
    method: str = "sampled"
    in_regions: bool = False
    threshold: float = float("nan")
