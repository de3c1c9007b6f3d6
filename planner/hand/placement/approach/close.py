"""Approach-and-close placement: the palm on its region, then each finger closed onto
the object (paper Sec. 11, link-wise; design section 7).

The IK placement of `planner.hand.placement.approach` aims every link at a chosen region row;
when the target object is not shaped like the prototype object (a fuselage instead of
a barrel) those rows are often out of the fingers' reach. Here the contacts come from
closing the fingers instead, so they are always on the surface and never deeper than
the settle depth, and the regions decide which closure to keep:

1. Palm: a palm-region row, the palm face turned onto its tangent plane (the
   prototype's palm contact offset on the face), the rotation about the normal taken
   from the prototype's hand carried over by R^T (plus a few yaw offsets). Rows are
   visited nearest-first from where the carried-over palm contact lands, then spread
   over the region by farthest-point sampling. The pose is kept if the palm and the
   proximal links, fingers open, clear the object.
2. Fingers, independently given the palm (linear in the number of fingers): for
   each roll j1 in a small fan around the prototype's, the finger opens and closes
   onto the object (`close_finger`: j2 until the middle link touches, then j3; a
   fingertip prototype closes j3); the roll whose realized contacts score best is
   kept. A finger's score is the smallest margin cq_i - t_i over its contacts (a
   missing contact scores far below any margin).
3. The whole hand is checked by the caller (penetration, self-collision, every link
   touching, every contact in its region, force closure).

Everything is in the target object's frame; deterministic.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.hand.closing import CLEAR_BISECTIONS, CLEAR_GAP, close_clear
from planner.hand.model import FINGERS, JOINT_NAMES, finger_joints
from planner.hand.placement.approach.placer import FINGER_GEOMS, Attempt, Placer, quat_of
from planner.hand.placement.approach.targets import RegionRows, kabsch
from planner.hand.realized import prototype_frame_wrenches, read_contacts, set_hand_pose
from planner.parallel import fork_map

#: Roll (j1) offsets [rad] tried per finger around the prototype's roll.
ROLL_FAN = (0.0, -0.15, 0.15, -0.3, 0.3)
#: j2 offsets [rad] around the prototype's at which a fingertip closes j3.
FLEX_FAN = (0.0, 0.2, 0.4, 0.6, 0.8)
#: Yaw offsets [rad] of the palm about its normal, around the carried-over yaw.
YAW_FAN = (0.0, np.radians(-20.0), np.radians(20.0))
#: Largest angle [rad] between the palm face's normal and a palm row's.
PALM_TILT = np.radians(30.0)
#: Bisection steps of a joint's closing (2^-12 of its range: 0.6 mrad, 0.05 mm at the
#: fingertip; the touch itself is decided by the settle depth, not by this).
BISECTIONS = CLEAR_BISECTIONS
#: Geoms of two fingers may overlap this much [m] (under the self-collision tolerance).
SELF_GAP = CLEAR_GAP
#: Smallest distance [m] between two palm rows tried at one orientation.
PALM_SPACING = 0.01
#: Palm back-off distances [m] along its normal tried after a rigid fit (no palm contact).
BACK_OFF = tuple(np.arange(0.0, 0.0301, 0.005))
#: Collision-free back-offs kept per fit.
BACK_OFF_POSES = 3
#: Score of a finger whose prototype link does not touch (per missing link).
MISSING = -1.0


def _rot_about(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def palm_rows(
    pl: Placer, regions: RegionRows, palm_normal: NDArray[np.float64], n: int
) -> Iterator[int]:
    """Rows the palm can lie flat on (normal within `PALM_TILT` of the palm face's),
    best palm cq first, each at least `PALM_SPACING` from the rows already given
    (at most `n`)."""
    i = pl.palm_index
    ok = pl.surface.normals @ (-palm_normal) >= np.cos(PALM_TILT)
    rows = np.flatnonzero(ok)
    rows = rows[np.argsort(-regions.values[i, rows], kind="stable")]
    pts = pl.surface.points
    given: list[int] = []
    for r in rows:
        if len(given) >= n:
            return
        if given and np.min(np.linalg.norm(pts[given] - pts[r], axis=1)) < PALM_SPACING:
            continue
        given.append(int(r))
        yield int(r)


def palm_poses(
    pl: Placer,
    regions: RegionRows,
    start_pos: NDArray[np.float64],
    start_rot: NDArray[np.float64],
    n_rows: int,
) -> Iterator[tuple[int, NDArray[np.float64], NDArray[np.float64]]]:
    """Collision-free palm poses (row, palm_pos, palm_rot) on the palm region."""
    for row in palm_rows(pl, regions, start_rot[:, 2], n_rows):
        for yaw in YAW_FAN:
            rot = _rot_about(start_rot[:, 2], yaw) @ start_rot
            att = Attempt(pl.proto_joints.copy(), start_pos.copy(), rot, [0] * len(pl.links))
            pl.put_palm(att, row, pl.proto_palm_offset)
            if pl.palm_clear(att) <= pl.max_penetration:
                yield row, att.palm_pos, att.palm_rot


def contact_margin(
    pl: Placer,
    i: int,
    point: NDArray[np.float64],
    normal: NDArray[np.float64],
    rot: NDArray[np.float64],
    threshold: float,
) -> float:
    """cq_i - t_i of one realized contact (object frame) at orientation `rot`."""
    w = prototype_frame_wrenches(point[None], normal[None], rot, pl.lam, pl.friction)
    return float(pl.ggp.contact_quality(i, w)[0]) - threshold


def close_fingers(
    pl: Placer, att: Attempt, rot: NDArray[np.float64], thresholds: NDArray[np.float64]
) -> None:
    """Close each finger of `att` (palm fixed) with its best-scoring roll (and, for a
    fingertip, flexion); sets the joints and the contact report.

    The fingers close one at a time from open, each stopped short of the fingers closed
    before it; the first finger that cannot close cleanly ends the pose (the others stay
    open). A fingertip first picks its j2 from `FLEX_FAN` at the prototype's roll,
    then its roll from `ROLL_FAN` at that j2 (a coordinate pass, 10 closings instead of
    30); a wrapping finger only picks its roll.
    """
    model = pl.model
    lo = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES], 0]
    joints = pl.proto_joints.copy()
    joints[[1, 4, 7]] = lo[[1, 4, 7]]
    joints[[2, 5, 8]] = 0.0
    wxyz = quat_of(att.palm_rot)
    done: list[int] = []  # geoms of the fingers closed so far
    for f in FINGERS:
        which = pl.finger_contacts[f]
        if not which:
            continue
        finger = _Finger(pl, att.palm_pos, wxyz, joints, f, which, rot, thresholds, done)
        best = finger.best()
        if best is None or best[0] <= MISSING / 2:
            break  # this finger cannot close cleanly: the pose fails whatever the others do
        joints[finger.k] = best[1]
        done += [model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS[1:]]
    att.joints = joints
    set_hand_pose(model, pl.data, pl.info, joints, att.palm_pos, wxyz)
    att.report = read_contacts(model, pl.data, pl.info, pl.links)


@dataclass
class _Finger:
    """One finger to close, the rest of the hand fixed (palm pose and other joints)."""

    pl: Placer
    palm_pos: NDArray[np.float64]
    wxyz: NDArray[np.float64]
    joints: NDArray[np.float64]
    name: str
    which: list[int]  # its prototype contacts
    rot: NDArray[np.float64]
    thresholds: NDArray[np.float64]
    done: list[int]  # geoms of the fingers closed before it

    @property
    def k(self) -> list[int]:
        """Its joints' indices in `JOINT_NAMES` (j1, j2, j3)."""
        return finger_joints(self.name)

    def best(self) -> tuple[float, NDArray[np.float64]] | None:
        """The best-scoring closure: (score, its 3 joints), None if none closes.

        A score at or below `MISSING` / 2 means a link missing, penetrating or hitting
        an earlier finger."""
        pl, k = self.pl, self.k
        tip = all(pl.links[i].endswith("_tip_contact") for i in self.which)
        roll0 = float(pl.proto_joints[k[0]])
        rolls = [roll0 + d for d in ROLL_FAN] + [0.0]
        best: tuple[float, NDArray[np.float64], float | None] | None = None

        def attempt(roll: float, flex: float | None) -> None:
            nonlocal best
            trial = self.close(roll, flex)
            if trial is not None and (best is None or trial[0] > best[0]):
                best = (trial[0], trial[1], flex)

        if tip:
            for d in FLEX_FAN:
                attempt(roll0, float(pl.proto_joints[k[1]]) + d)
            flex = best[2] if best is not None else float(pl.proto_joints[k[1]])
            for roll in rolls[1:]:
                attempt(roll, flex)
        else:
            for roll in rolls:
                attempt(roll, None)
        return None if best is None else (best[0], best[1])

    def close(self, roll: float, flex: float | None) -> tuple[float, NDArray[np.float64]] | None:
        """Close from (roll, flex) and score it: (score, its 3 joints) or None."""
        pl, k, f = self.pl, self.k, self.name
        model, data, info = pl.model, pl.data, pl.info
        ranges = model.jnt_range[[model.joint(JOINT_NAMES[j]).id for j in k]]
        trial = self.joints.copy()
        trial[k[0]] = np.clip(roll, *ranges[0])
        mode = "wrap"
        if flex is not None:  # a fingertip closes j3 at a fixed j2, from j3's lower limit
            mode = "tip"
            trial[k[1]] = np.clip(flex, *ranges[1])
            trial[k[2]] = ranges[2, 0]
        set_hand_pose(model, data, info, trial, self.palm_pos, self.wxyz)
        closed = close_clear(pl, f, mode, self.done)
        if closed is None:
            return None
        trial[k] = closed
        set_hand_pose(model, data, info, trial, self.palm_pos, self.wxyz)
        rep = read_contacts(model, data, info, pl.links)
        score = 0.0
        margins = []
        for i in self.which:
            c = rep.contacts[i]
            if c is None:
                score += MISSING
            else:
                margins.append(
                    contact_margin(pl, i, c.point, c.normal, self.rot, self.thresholds[i])
                )
        score += min(margins) if margins else 0.0
        pen = max(rep.penetration.get(f"{f}_{g}_collision", 0.0) for g in FINGER_GEOMS)
        if pen > pl.max_penetration:
            score += MISSING
        if any(f"{f}_" in pair for pair in rep.self_pairs):
            score += MISSING  # it hits a finger closed before it
        return score, closed.copy()


def fitted_palm_poses(
    pl: Placer,
    targets: list[NDArray[np.float64]],
    start_pos: NDArray[np.float64],
    start_rot: NDArray[np.float64],
) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Without a palm contact: the prototype hand fitted rigidly (Kabsch) to each set of
    (c, 3) target points, then backed off along its palm normal in `BACK_OFF` steps;
    yields the first `BACK_OFF_POSES` poses whose palm and proximal links clear the
    object, fingers open."""
    pts0, _ = pl.site_frames(pl.proto_joints, start_pos, start_rot)
    for target in targets:
        r, t = kabsch(pts0, target, np.ones(len(pl.links)))
        rot = r @ start_rot
        pos = r @ start_pos + t
        given = 0
        for d in BACK_OFF:
            att = Attempt(pl.proto_joints.copy(), pos - d * rot[:, 2], rot, [0] * len(pl.links))
            if pl.palm_clear(att) <= pl.max_penetration:
                yield att.palm_pos, att.palm_rot
                given += 1
                if given >= BACK_OFF_POSES:
                    break


def approach_attempts(
    pl: Placer,
    grasp_points: NDArray[np.float64],
    rot: NDArray[np.float64],
    regions: RegionRows,
    n_palm: int,
    workers: int | None = None,
) -> Iterator[Attempt]:
    """Closed hands at orientation `rot`: palm poses (on the palm region, or fitted to
    the contacts), each finger closed with its best roll, in the order of the poses.

    The poses are found first; the hands are then closed on up to `workers` processes
    (`planner.parallel.fork_map`; None: `available_workers()`). Each closing is a pure
    function of the placer and the pose (every closing sets the whole `qpos` of the
    placer's scratch data first), so the attempts do not depend on `workers`."""
    start_rot = rot.T @ pl.proto_palm_rot
    start_pos = rot.T @ pl.proto_palm_pos
    if pl.palm_index >= 0:
        poses: Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]] = (
            (p, r) for _, p, r in palm_poses(pl, regions, start_pos, start_rot, n_palm)
        )
    else:
        # Targets: the synthesis' contacts, then the region rows nearest to them.
        near = []
        for i in range(len(pl.links)):
            rows = np.flatnonzero(regions.members[i])
            d = np.linalg.norm(pl.surface.points[rows] - grasp_points[i], axis=1)
            near.append(rows[np.argsort(d)[:n_palm]])
        targets = [grasp_points] + [
            np.array(
                [pl.surface.points[near[i][min(j, near[i].size - 1)]] for i in range(len(pl.links))]
            )
            for j in range(1, n_palm)
        ]
        poses = fitted_palm_poses(pl, targets, start_pos, start_rot)
    seen: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    for pos, prot in poses:
        if any(
            np.linalg.norm(pos - p) < 1e-3 and np.trace(prot.T @ r) > 1 + 2 * np.cos(0.02)
            for p, r in seen
        ):
            continue  # the same palm pose again (targets that coincide)
        seen.append((pos, prot))

    def closed(pose: tuple[NDArray[np.float64], NDArray[np.float64]]) -> Attempt:
        att = Attempt(pl.proto_joints.copy(), pose[0], pose[1], [0] * len(pl.links))
        close_fingers(pl, att, rot, regions.thresholds)
        return att

    # Alternate poses to the two shares (neighbouring poses cost alike), then restore
    # the order.
    order = list(range(0, len(seen), 2)) + list(range(1, len(seen), 2))
    done = fork_map(closed, [seen[i] for i in order], workers)
    yield from (done[k] for k in np.argsort(order, kind="stable").tolist())
