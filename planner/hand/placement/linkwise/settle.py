"""Settle a finger onto the object in MuJoCo, and keep its best start (given the palm).

`close_clear` closes one finger by bisection on MuJoCo's signed distance (the object as
its convex parts), each joint's travel first capped where the finger would hit the
fingers placed before it. `place_finger` settles each start of a finger (from
`planner.hand.placement.linkwise.fingers`), reads MuJoCo's contacts and keeps the start whose
realized contacts have the largest smallest margin cq_i - t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.hand import closing
from planner.hand.model import finger_joints
from planner.hand.placement.linkwise.checks import contact_qualities
from planner.hand.placement.linkwise.context import FINGER_GEOMS, SETTLE_DEPTH, Context, quat_of
from planner.hand.placement.linkwise.fingers import OPEN_BY
from planner.hand.realized import read_contacts, set_hand_pose

#: Bisection steps of a joint's closing (2^-12 of its range).
BISECTIONS = closing.CLEAR_BISECTIONS
#: Geoms of two fingers may overlap this much [m] (under the self-collision tolerance).
SELF_GAP = closing.CLEAR_GAP
#: A finger is kept when its smallest margin is at least -FINGER_SLACK t: the hand's
#: check may still lift it above t by turning the orientation (`orient.refine`), which
#: moves every contact's cq at once; the check holds every contact to t.
FINGER_SLACK = 0.5


def close_clear(
    ctx: Context, finger: str, mode: str, others: list[int], depth: float = SETTLE_DEPTH
) -> NDArray[np.float64] | None:
    """`planner.hand.closing.close_clear` on the placement's scene, at the settle depth."""
    return closing.close_clear(ctx, finger, mode, others, depth)


@dataclass(frozen=True)
class FingerPlacement:
    """The best settled start of one finger.

    Attributes:
        joints: (3,) its j1, j2, j3 [rad] (None: no start settled in its regions).
        margin: Smallest cq_i - t of its realized contacts (-inf if none).
        why: Why the best start failed ("" when `joints` is set).
    """

    joints: NDArray[np.float64] | None
    margin: float
    why: str


def place_finger(
    ctx: Context,
    finger: str,
    joints: NDArray[np.float64],
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
    others: list[int],
    starts: list[NDArray[np.float64]],
) -> FingerPlacement:
    """Settle each start of `finger` (the rest of the hand at `joints`) and keep the one
    whose realized contacts have the largest smallest margin, at least
    -`FINGER_SLACK` t."""
    model, data, info = ctx.model, ctx.data, ctx.info
    which = ctx.finger_contacts[finger]
    k = finger_joints(finger)
    tip = all(ctx.links[i].endswith("_tip_contact") for i in which)
    wxyz = quat_of(palm_rot)
    best = FingerPlacement(None, float("-inf"), "no start")
    for s in starts:
        trial = joints.copy()
        opened = np.array([s[0], s[1] if tip else s[1] - OPEN_BY[0], s[2] - OPEN_BY[1]])
        trial[k] = np.clip(opened, ctx.lower[k], ctx.upper[k])
        set_hand_pose(model, data, info, trial, palm_pos, wxyz)
        closed = close_clear(ctx, finger, "tip" if tip else "wrap", others)
        if closed is None:
            if best.joints is None:
                best = FingerPlacement(None, float("-inf"), "did not close onto the object")
            continue
        trial[k] = closed
        set_hand_pose(model, data, info, trial, palm_pos, wxyz)
        rep = read_contacts(model, data, info, ctx.links)
        pen = max(rep.penetration.get(f"{finger}_{g}_collision", 0.0) for g in FINGER_GEOMS)
        missing = [ctx.links[i] for i in which if rep.contacts[i] is None]
        why = ""
        if pen > ctx.max_penetration:
            why = f"penetration {1000 * pen:.1f} mm"
        elif any(f"{finger}_" in pair for pair in rep.self_pairs):
            why = "hits a finger placed before it"
        elif missing:
            why = f"no contact on {', '.join(missing)}"
        if why:
            if best.joints is None and best.margin == float("-inf"):
                best = FingerPlacement(None, float("-inf"), why)
            continue
        raw = np.array([rep.contacts[i].point for i in which])  # type: ignore[union-attr]
        hint = np.array([rep.contacts[i].normal for i in which])  # type: ignore[union-attr]
        p, n = ctx.surface.project(raw, hint)
        margin = float((contact_qualities(ctx, which, p, n, rotation) - threshold).min())
        if margin >= -FINGER_SLACK * threshold and margin > best.margin:
            best = FingerPlacement(closed.copy(), margin, "")
        elif best.joints is None and margin > best.margin:
            best = FingerPlacement(None, margin, f"outside its region (margin {margin:.4f})")
    return best
