"""The check of a chained fingertip pose on the contacts MuJoCo reports, and its result.

A pose passes when, in MuJoCo (the object as its convex parts): no hand geom
penetrates the object deeper than `max_penetration`, no two hand geoms penetrate each
other, every prototype fingertip touches and nothing else of the hand does (so each
realized contact is its sphere's alone), every realized contact is in its region,
cq_i >= t (MuJoCo's point and normal, the prototype's lam and the synthesis' contact
model), and the realized contacts are in force closure (Q > 0). Then
`lower_bound = min_i cq_i >= t > 0` and `quality >= lower_bound` (eq. 6).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from planner.hand.placement.types import (
    CollisionSummary,
    IKSummary,
    PlacedContact,
    Placement,
    placement_timings,
)
from planner.hand.realized import realized_quality
from planner.rotations import quat_of

if TYPE_CHECKING:
    from planner.hand.placement.tips.targets import TipRegions

#: The result's `method`.
METHOD = "tips"


@dataclass(frozen=True, eq=False)
class Checked:
    """A pose that passed `check_pose`, with what the plan reports of it.

    Attributes:
        joints: (9,) hand joints [rad]; palm_pos (3,) [m] and palm_rot (3, 3), object frame.
        orientation_index, rotation: The orientation used and its R.
        threshold: The region threshold t > 0.
        contacts: The realized contacts with their cq_i and margin cq_i - t.
        quality, lower_bound: Exact Q and min_i cq_i of the realized contacts.
        max_penetration_m: Largest hand-object penetration [m].
    """

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_rot: NDArray[np.float64]
    orientation_index: int
    rotation: NDArray[np.float64]
    threshold: float
    contacts: tuple[PlacedContact, ...]
    quality: float
    lower_bound: float
    max_penetration_m: float

    def placement(self, success: bool, reasons: list[str], n: int, t0: float) -> Placement:
        """The `Placement` of this pose (`in_regions` True: it passed the check)."""
        return Placement(
            success=success,
            reasons=tuple(reasons),
            joints=self.joints.copy(),
            palm_pos=self.palm_pos.copy(),
            palm_wxyz=quat_of(self.palm_rot),
            orientation_index=self.orientation_index,
            rotation=self.rotation.copy(),
            ik=IKSummary(True, 0.0, 0.0),  # no IK target: the joints put each centre
            collision=CollisionSummary(self.max_penetration_m, False),
            contacts=self.contacts,
            quality=self.quality,
            lower_bound=self.lower_bound,
            thresholds=np.full(len(self.contacts), self.threshold),
            attempts=n,
            timings_s=placement_timings(t0, t0),
            method=METHOD,
            in_regions=True,
            threshold=self.threshold,
        )

    def failed(self, reasons: list[str], n: int, t0: float, t1: float) -> Placement:
        """This pose as a failed placement (it passed the checks, failed validation)."""
        p = self.placement(False, reasons, n, t0)
        return dataclasses.replace(p, timings_s=placement_timings(t0, t1))


def check_pose(
    sc: Any,
    regions: TipRegions,
    k: int,
    joints: NDArray[np.float64],
    pos: NDArray[np.float64],
    rot: NDArray[np.float64],
) -> Checked | str:
    """The chained pose checked in MuJoCo (module docstring): a `Checked`, or why not.
    `sc` is the placement's scene (`planner.hand.placement.tips.driver.Scene`)."""
    rep = sc.report(joints, pos, rot)
    tips = {f"{f}_tip_collision" for f in sc.fingers}
    if rep.max_penetration_m > sc.max_penetration:
        return f"penetration {1000 * rep.max_penetration_m:.1f} mm by {rep.deepest_geom}"
    if rep.self_collision:
        return f"self-collision {', '.join(rep.self_pairs)}"
    others = sorted(g for g in rep.penetration if g not in tips)
    if others:
        return f"not only the fingertips touch ({', '.join(others)})"
    missing = rep.missing(sc.links)
    if missing:
        return f"no contact on {', '.join(missing)}"
    return _in_regions(sc, regions, k, rep, joints, pos, rot)


def _in_regions(
    sc: Any,
    regions: TipRegions,
    k: int,
    rep: Any,
    joints: NDArray[np.float64],
    pos: NDArray[np.float64],
    rot: NDArray[np.float64],
) -> Checked | str:
    """The realized contacts' cq against t, and their Q."""
    pts = np.array([c.point for c in rep.contacts])
    nrm = np.array([c.normal for c in rep.contacts])
    rq = realized_quality(
        sc.ggp, pts, nrm, regions.rotation, torque_scale=sc.lam, friction=sc.friction
    )
    t = regions.threshold
    margins = rq.contact_quality - t
    outside = [i for i in range(len(sc.links)) if margins[i] < 0]
    if outside:
        return "contact outside its region: " + ", ".join(
            f"{sc.links[i]} cq {rq.contact_quality[i]:.4f} < t {t:.4f}" for i in outside
        )
    if not rq.quality > 0.0:
        return "realized contacts not force closure (Q = 0)"
    contacts = tuple(
        PlacedContact(c.link, c.point.copy(), c.normal.copy(), float(cq), float(cq - t))
        for c, cq in zip(rep.contacts, rq.contact_quality, strict=True)
    )
    return Checked(
        joints.copy(), pos.copy(), rot.copy(), k, regions.rotation.copy(), t, contacts,
        rq.quality, rq.lower_bound, rep.max_penetration_m,
    )  # fmt: skip
