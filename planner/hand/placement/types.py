"""Result values of the hand placement (`planner.hand.placement.place_hand`).

Every pose and point is in the TARGET OBJECT's frame (origin at its COM), SI units.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class IKSummary:
    """IK residuals of the placed hand (before settling).

    Attributes:
        converged: Every contact within 1 mm and 20 degrees of its target.
        max_position_error_m: Largest distance of a contact site from its target [m].
        max_normal_error_deg: Largest angle between a link normal and -(object normal) [deg].
    """

    converged: bool
    max_position_error_m: float
    max_normal_error_deg: float


@dataclass(frozen=True)
class CollisionSummary:
    """MuJoCo collision check of the placed hand against the object's convex parts.

    Attributes:
        max_penetration_m: Largest hand-object penetration [m] (0: none).
        self_collision: Whether two hand geoms penetrate each other.
    """

    max_penetration_m: float
    self_collision: bool


@dataclass(frozen=True)
class PlacedContact:
    """One realized contact, as MuJoCo reports it, in the target object's frame.

    Attributes:
        link: The prototype's contact site (e.g. `f1_distal_contact`).
        point: (3,) contact point [m].
        normal: (3,) the object's outward unit normal there.
        contact_quality: cq_i of this contact at its prototype contact (eq. 6).
        margin: cq_i - t, t the orientation's one region threshold (>= 0: in its
            region), for the placements held to one threshold (link-wise, fingertips);
            NaN for the approach placement.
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
        thresholds: (c,) region threshold t_i of each contact at that orientation
            (quality units, eq. 6; see `planner.hand.placement.approach.targets.RegionRows`;
            all equal to `threshold` for the placements held to one threshold).
        attempts: Attempts made.
        timings_s: Seconds: `setup` (scene, GGP, IK model), `attempts`, `total`.
        method: The strategy that found the pose: "approach" or "ik" (approach
            placement), "sampled" or "closed" (link-wise, also the fingertip
            placement's failed value), "tips" (fingertips).
        in_regions: Whether every realized contact lies in its region. For the
            placements held to one threshold: every prototype contact is realized and
            every cq_i >= `threshold` > 0, so `lower_bound >= threshold > 0` and
            `quality >= lower_bound` (eq. 6). (The approach phase also validates
            force-closure poses outside, best margin first.)
        threshold: The one region threshold t > 0 of the orientation used (NaN: none,
            or the approach placement).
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
    #: How the pose was found: "approach" (palm placed, fingers closed onto the
    #: object) or "ik" (links driven to region rows by mink, then settled).
    method: str = "ik"
    #: Every realized contact reaches its region threshold (cq_i >= t_i).
    in_regions: bool = True
    threshold: float = float("nan")


def rejected_placement(p: Placement, reasons: list[str], n: int, t0: float, t1: float) -> Placement:
    """`p`, a pose that passed the method's checks but not the validator, as the
    method's failed result: its reasons, `n` attempts, the run's timings."""
    return dataclasses.replace(
        p,
        success=False,
        reasons=tuple(reasons),
        attempts=n,
        timings_s=placement_timings(t0, t1),
    )


#: How a failed placement held to one threshold (link-wise, fingertips) labels itself:
#: `empty_placement(..., **HELD_EMPTY)` (the approach placement keeps the defaults).
HELD_EMPTY: dict[str, Any] = {"method": "sampled", "in_regions": False}


def placement_timings(t0: float, t1: float) -> dict[str, float]:
    """A placement's `timings_s` from its start `t0` and the end of its setup `t1`."""
    t2 = time.perf_counter()
    return {"setup": t1 - t0, "attempts": t2 - t1, "total": t2 - t0}


def empty_placement(
    n_links: int,
    joints: int,
    reasons: list[str],
    n: int,
    t0: float,
    t1: float,
    **labels: Any,
) -> Placement:
    """A failed placement with no pose: every number NaN; `labels` sets `method` and
    `in_regions` as the calling placement reports them."""
    fields: dict[str, Any] = dict(
        success=False,
        reasons=tuple(reasons) or ("no attempt could be made",),
        joints=np.full(joints, np.nan),
        palm_pos=np.full(3, np.nan),
        palm_wxyz=np.full(4, np.nan),
        orientation_index=-1,
        rotation=np.full((3, 3), np.nan),
        ik=IKSummary(False, float("nan"), float("nan")),
        collision=CollisionSummary(float("nan"), False),
        contacts=(),
        quality=0.0,
        lower_bound=float("-inf"),
        thresholds=np.full(n_links, np.nan),
        attempts=n,
        timings_s=placement_timings(t0, t1),
    )
    return Placement(**fields, **labels)
