"""Palm poses at one orientation (object frame), each clear of the object with the
fingers open.

- With a palm contact: the palm face on a candidate of the palm's region (its normal
  opposed to the candidate's), the palm contact at the prototype's place on the face,
  the rotation about the normal taken from the prototype's hand carried over by R^T
  plus a few yaw offsets. Candidates are visited nearest first to where the carried-
  over hand touches with its palm, each at least `PALM_SPACING` from those used.
- Without one (fingertip prototypes): the prototype's hand carried over, then fitted
  rigidly (Kabsch) to the search's contacts and to region candidates near them, each
  backed off along the palm normal until the palm and proximal links clear the object.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from planner.hand.placement.linkwise.context import Attempt, Context, kabsch, rot_about
from planner.hand.placement.linkwise.region_rows import AnyRegionRows

#: Yaw offsets [rad] of the palm about its normal, around the carried-over yaw.
YAW_FAN = tuple(
    np.radians([0.0, -10.0, 10.0, -20.0, 20.0, -30.0, 30.0, -45.0, 45.0, 90.0, -90.0, 180.0])
)
#: Offsets [m] of the palm contact on the palm face (palm x, y) tried after the
#: prototype's own: the palm may touch with its edge, its body clear of the rest.
OFFSETS = ((0.0, 0.0), (0.0, 0.025), (0.0, -0.025))
#: Then the rest of the circle [rad], every 15 degrees: on a cluttered target (a wing
#: beside a fuselage) the few clear palm poses may be at any yaw.
YAW_CIRCLE = tuple(
    y for y in np.radians(np.arange(-180.0, 180.0, 15.0)) if min(abs(y - f) for f in YAW_FAN) > 1e-6
)
#: Then the palm contact at these places of the palm face [m] (palm x, y; clipped to
#: the face), its edges and corners included: the palm may touch with its rim, its
#: body clear of what stands beside the contact (measured: on the toy plane's
#: fuselage every clear palm pose of handle35f has the contact at the face's edge).
FACE_GRID = tuple((x, y) for y in (-0.035, 0.035, 0.0) for x in (-0.045, 0.0, 0.045, -0.02, 0.02))
#: Palm poses checked for clearance per orientation, at most (about 1.5 ms of CPU each).
MAX_PALM_CHECKS = 600
#: Smallest distance [m] between two palm candidates tried at one orientation.
PALM_SPACING = 0.01
#: Largest angle [rad] between the carried-over palm normal and a palm candidate's.
PALM_TILT = np.radians(45.0)
#: Palm back-off distances [m] along its normal tried after a rigid fit (no palm contact).
BACK_OFF = tuple(np.arange(0.0, 0.0301, 0.005))
#: Collision-free back-offs kept per fit.
BACK_OFF_POSES = 2


def carried(ctx: Context, rotation: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """The prototype's palm pose carried to the target by R^T: (pos, rot)."""
    return rotation.T @ ctx.proto_palm_pos, rotation.T @ ctx.proto_palm_rot


def palm_rows(
    ctx: Context, regions: AnyRegionRows, palm_normal: NDArray, near: NDArray, n: int
) -> list[int]:
    """Palm-region candidates nearest to `near` first (where the carried-over prototype
    hand touches with its palm), each at least `PALM_SPACING` from those already given
    (at most `n`)."""
    i = ctx.palm_index
    cand = ctx.candidates
    ok = regions.members[i] & (cand.normals @ (-palm_normal) >= np.cos(PALM_TILT))
    rows = np.flatnonzero(ok)
    rows = rows[np.argsort(np.linalg.norm(cand.points[rows] - near, axis=1), kind="stable")]
    given: list[int] = []
    for r in rows.tolist():
        if len(given) >= n:
            break
        if given and np.min(np.linalg.norm(cand.points[given] - cand.points[r], axis=1)) < (
            PALM_SPACING
        ):
            continue
        given.append(r)
    return given


def _palm_grid(ctx: Context, rows: list[int]) -> Iterator[tuple[NDArray, float, int]]:
    """(palm-face offset (2,), yaw, row) in the order tried: the prototype's offset and
    its neighbours (`OFFSETS`) at the yaws of `YAW_FAN`, then the face grid at every
    yaw of the circle; each pair once."""
    seen: set[tuple[float, float, float, int]] = set()
    first = [(ctx.proto_palm_offset + np.asarray(o), YAW_FAN) for o in OFFSETS]
    grid = [(np.asarray(o, dtype=float), YAW_FAN + YAW_CIRCLE) for o in FACE_GRID]
    for where, yaws in first + grid:
        for row in rows:
            for yaw in yaws:
                key = (round(float(where[0]), 4), round(float(where[1]), 4), round(yaw, 4), row)
                if key not in seen:
                    seen.add(key)
                    yield where, float(yaw), row


def palm_poses(
    ctx: Context,
    rotation: NDArray[np.float64],
    grasp_points: NDArray[np.float64],
    regions: AnyRegionRows,
    n: int,
) -> Iterator[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    """Collision-free palm poses (label, palm_pos, palm_rot) at this orientation."""
    pos0, rot0 = carried(ctx, rotation)
    if ctx.palm_index >= 0:
        cand = ctx.candidates
        near = rotation.T @ ctx.prototype.points[ctx.palm_index]
        rows = palm_rows(ctx, regions, rot0[:, 2], near, n)
        checks = 0
        for where, yaw, row in _palm_grid(ctx, rows):
            if checks >= MAX_PALM_CHECKS:
                return
            checks += 1
            turn = rot_about(rot0[:, 2], yaw) @ rot0
            att = Attempt(ctx.proto_joints.copy(), pos0.copy(), turn)
            ctx.put_palm(att, cand.points[row], cand.normals[row], where)
            if ctx.palm_clear(att) <= ctx.max_penetration:
                label = (
                    f"palm on candidate {row}, yaw {np.degrees(yaw):+.0f} deg, "
                    f"offset ({1000 * where[0]:.0f}, {1000 * where[1]:.0f}) mm"
                )
                yield label, att.palm_pos, att.palm_rot
        return
    # Targets: the search's contacts, then the region candidates nearest to them.
    near = []
    for i in range(len(ctx.links)):
        rows = np.flatnonzero(regions.members[i])
        d = np.linalg.norm(ctx.candidates.points[rows] - grasp_points[i], axis=1)
        near.append(rows[np.argsort(d)[:n]])
    targets = [grasp_points] + [
        np.array([ctx.candidates.points[r[min(j, r.size - 1)]] for r in near]) for j in range(1, n)
    ]
    sites, _ = ctx.site_frames(ctx.proto_joints, pos0, rot0)
    fits = [(np.eye(3), np.zeros(3))]  # the carried-over hand itself first
    fits += [kabsch(sites, target, np.ones(len(ctx.links))) for target in targets]
    for j, (r, t) in enumerate(fits):
        rot, pos = r @ rot0, r @ pos0 + t
        given = 0
        for d in BACK_OFF:
            att = Attempt(ctx.proto_joints.copy(), pos - d * rot[:, 2], rot)
            if ctx.palm_clear(att) <= ctx.max_penetration:
                yield f"hand fit {j}, backed off {1000 * d:.0f} mm", att.palm_pos, rot
                given += 1
                if given >= BACK_OFF_POSES:
                    break
