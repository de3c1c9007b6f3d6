"""The state and steps of one `place_hand` call (internal to `planner.hand.placement.approach`).

`Placer` holds the target's MuJoCo scene (object at the origin: world = object
frame), the GGP, the region evaluator and the IK model; `Attempt` is the scratch of
one attempt. The steps are: `fit` (Kabsch of the start hand onto the targets),
`put_palm` / `palm_clear` / `palm_on_region` / `back_off` (palm placement),
`fingers` (per-finger mink IK, polish, settle) and `settle`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype
from planner.hand.closing import close_along, close_finger, geom_distance
from planner.hand.model import FINGERS, JOINT_NAMES, forward_kinematics
from planner.hand.placement.approach.ik import ContactTarget, HandIK, IKResult, is_tip
from planner.hand.placement.approach.targets import (
    MAX_NORMAL_ANGLE,
    RegionRows,
    align,
    kabsch,
    nearest_row,
)
from planner.hand.realized import (
    SURFACE_BY_SITE,
    ContactReport,
    RealizedQuality,
    hand_pose,
    placement_scene,
    read_contacts,
    set_hand_pose,
)
from planner.mesh import ObjectMesh
from planner.rotations import mat_of, quat_of  # noqa: F401  (re-exported for placement)
from planner.search import OrientationEvaluator
from planner.synthesis import ContactSynthesis
from planner.wrench import FrictionLike, as_friction

#: Penetration [m] the settled links are closed to (so MuJoCo reports the contact).
SETTLE_DEPTH = 3e-4
#: Hand geoms report contacts up to this gap [m].
#: A fingertip sphere may touch with normals this far [rad] from its axis.
TIP_NORMAL_ANGLE = np.radians(100.0)
FINGER_GEOMS = ("proximal", "middle", "distal", "tip")
#: A region keeps at least this share of the candidate rows (capped by min_region_rows).
MIN_REGION_SHARE = 0.02
#: Palm-region rows tried per attempt for a collision-free palm placement.
PALM_CANDIDATES = 40
#: Reject an attempt whose IK leaves a contact site farther than this from its target [m].
MAX_IK_ERROR = 0.006


@dataclass
class Attempt:
    """Mutable scratch of one attempt (internal)."""

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_rot: NDArray[np.float64]
    rows: list[int]
    ik: IKResult | None = None
    #: Contact indices (prototype order) of the IK result's errors.
    ik_contacts: tuple[int, ...] = ()
    report: ContactReport | None = None
    #: The realized quality of `report` (the report it was computed from, and it).
    realized: tuple[ContactReport, RealizedQuality] | None = None


class Placer:
    """The state shared by the attempts of one `place_hand` call."""

    def __init__(
        self,
        mesh: ObjectMesh,
        prototype: GraspPrototype,
        synthesis: ContactSynthesis,
        friction: FrictionLike,
        threshold_fraction: float,
        max_penetration: float,
        cache_dir: str | Path | None,
    ) -> None:
        self.proto_joints, self.proto_palm_pos, self.proto_palm_rot = hand_pose(prototype)
        if not synthesis.grasps:
            raise InvalidInputError("the synthesis has no orientations")
        self.mesh = mesh
        self.prototype = prototype
        self.links = tuple(prototype.links)
        self.synthesis = synthesis
        self.surface = synthesis.surface
        self.friction = as_friction(friction) if friction is not None else self.surface.friction
        self.threshold_fraction = threshold_fraction
        self.max_penetration = max_penetration
        self.ggp = prototype.generalize()
        self.lam = prototype.torque_scale
        self.evaluator = OrientationEvaluator(self.ggp, self.surface, 0.0, mesh.face_areas)
        self.model, self.info, self.data = placement_scene(mesh, cache_dir)
        self.ik = HandIK()
        self.palm_index = self.links.index("palm_contact") if "palm_contact" in self.links else -1
        #: (2,) where the prototype's palm contact sits on the palm face [m] (palm x, y).
        self.proto_palm_offset = np.zeros(2)
        if self.palm_index >= 0:
            local = self.proto_palm_rot.T @ (
                prototype.points[self.palm_index] - self.proto_palm_pos
            )
            self.proto_palm_offset = local[:2].copy()
        self.finger_contacts = {
            f: [i for i, n in enumerate(self.links) if n.startswith(f"{f}_")] for f in FINGERS
        }

    # -- geometry -------------------------------------------------------------------
    def site_frames(
        self, joints: NDArray[np.float64], palm_pos: NDArray[np.float64], palm_rot: NDArray
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(c, 3) positions and (c, 3) expected object normals (-site z) of the links."""
        fr = forward_kinematics(self.model, joints, palm_pos, quat_of(palm_rot), names=self.links)
        return fr.positions, fr.object_normals

    def pick_rows(
        self,
        regions: RegionRows,
        points: NDArray[np.float64],
        normals: NDArray[np.float64],
        which: list[int],
        rows: list[int],
        tried: list[set[int]],
        rng: np.random.Generator | None,
        pool: int,
    ) -> list[str]:
        """Re-pick the rows of contacts `which` near the links; returns contacts with none."""
        empty = []
        for i in which:
            angle = TIP_NORMAL_ANGLE if is_tip(self.links[i]) else MAX_NORMAL_ANGLE
            row = nearest_row(
                self.surface,
                regions,
                i,
                points[i],
                normals[i],
                exclude=tried[i],
                rng=rng,
                pool=pool,
                max_angle=angle,
            )
            if row is None:
                empty.append(self.links[i])
            else:
                rows[i] = row
        return empty

    def targets(self, rows: list[int], which: list[int]) -> list[ContactTarget]:
        s = self.surface
        return [
            ContactTarget(
                self.links[i],
                s.points[rows[i]] - SETTLE_DEPTH * s.normals[rows[i]],
                s.normals[rows[i]],
            )
            for i in which
        ]

    def fit(self, att: Attempt) -> None:
        """Fit the start hand rigidly (Kabsch) to the current targets."""
        pts, _ = self.site_frames(att.joints, att.palm_pos, att.palm_rot)
        rot, t = kabsch(pts, self.surface.points[att.rows], np.ones(len(self.links)))
        att.palm_rot = rot @ att.palm_rot
        att.palm_pos = rot @ att.palm_pos + t

    def put_palm(self, att: Attempt, row: int, offset: NDArray[np.float64] | None = None) -> None:
        """Turn the palm face onto the tangent plane of candidate `row` and move it there.

        The palm contact slides on the palm face: it goes to the in-face `offset` (2,)
        [m] from the palm centre (default: where the row already is relative to the
        palm), clipped to the face; the face is put `SETTLE_DEPTH` inside the plane.
        """
        p0, n0 = self.surface.points[row], self.surface.normals[row]
        att.palm_rot = align(att.palm_rot[:, 2], -n0) @ att.palm_rot
        local = att.palm_rot.T @ (p0 - att.palm_pos)
        if offset is not None:
            local[:2] = offset
        half = np.asarray(SURFACE_BY_SITE["palm_contact"].half_lengths)
        local[:2] = np.clip(local[:2], -half, half)
        local[2] = 0.0
        att.palm_pos = p0 - SETTLE_DEPTH * n0 - att.palm_rot @ local

    def palm_clear(self, att: Attempt) -> float:
        """Penetration [m] of the palm and proximal links with the fingers opened."""
        opened = att.joints.copy()
        lo = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 0]
        opened[[1, 4, 7]] = lo[[1, 4, 7]]
        opened[[2, 5, 8]] = 0.0
        set_hand_pose(self.model, self.data, self.info, opened, att.palm_pos, quat_of(att.palm_rot))
        rep = read_contacts(self.model, self.data, self.info, self.links)
        base = ("palm_collision",) + tuple(f"{f}_proximal_collision" for f in FINGERS)
        return max((rep.penetration.get(g, 0.0) for g in base), default=0.0)

    def settle(self, att: Attempt) -> None:
        """Back each finger off until it is clear of the object, then close it onto it.

        The IK pose is blended toward the open finger (j2 at its lower limit, j3 = 0)
        in quarters until none of the finger's geoms penetrates; from there the finger
        closes by bisection (`close_finger`: j2 then j3 for a wrap, j3 for a tip). If it
        cannot close, the IK pose is kept if it did not penetrate, else the backed-off one.
        """
        set_hand_pose(
            self.model, self.data, self.info, att.joints, att.palm_pos, quat_of(att.palm_rot)
        )
        for f in FINGERS:
            names = [self.links[i] for i in self.finger_contacts[f]]
            if not names:
                continue
            mode = "tip" if all(n.endswith("_tip_contact") for n in names) else "wrap"
            k = [self.info.hand_qpos_adr[JOINT_NAMES.index(f"{f}_j{j}")] for j in (1, 2, 3)]
            before = self.data.qpos[k].copy()
            lo = self.model.jnt_range[[self.model.joint(f"{f}_j{j}").id for j in (1, 2, 3)], 0]
            open_q = before.copy()
            if mode == "wrap":
                open_q[1:] = (lo[1], 0.0)
            else:
                open_q[2] = lo[2]
            geoms = [self.model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS]
            mujoco.mj_kinematics(self.model, self.data)
            ik_dist = geom_distance(self.model, self.data, self.info, geoms)
            for alpha in (0.25, 0.5, 0.75, 1.0):
                self.data.qpos[k] = (1 - alpha) * before + alpha * open_q
                mujoco.mj_kinematics(self.model, self.data)
                if geom_distance(self.model, self.data, self.info, geoms) > 0:
                    break
            if mode == "tip":  # close along the IK's own direction, to the first touch
                cleared = self.data.qpos[k].copy()
                closed = close_along(
                    self.model, self.data, self.info, f, cleared, before, depth=SETTLE_DEPTH
                )
            else:
                cleared = self.data.qpos[k].copy()
                closed = close_finger(
                    self.model, self.data, self.info, f, mode=mode, depth=SETTLE_DEPTH
                )
                if closed is None:  # the distal link touched first: close along the IK
                    closed = close_along(
                        self.model, self.data, self.info, f, cleared, before, depth=SETTLE_DEPTH
                    )
            if closed is None and ik_dist >= -self.max_penetration:
                self.data.qpos[k] = before  # keep the IK pose if it did not penetrate
        att.joints = self.data.qpos[list(self.info.hand_qpos_adr)].copy()

    # -- one attempt ----------------------------------------------------------------
    def fingers(self, att: Attempt) -> None:
        """Each finger chain alone (palm fixed), then all fingers together, then settle."""
        q = self.ik.initial_q(att.joints, att.palm_pos, quat_of(att.palm_rot))
        for f in FINGERS:
            which = self.finger_contacts[f]
            if which:
                q, _ = self.ik.solve(
                    q, self.targets(att.rows, which), finger=f, posture=self.proto_joints
                )
        moving = [i for i in range(len(self.links)) if i != self.palm_index]
        q, res = self.ik.solve(
            q,
            self.targets(att.rows, moving),
            posture=self.proto_joints,
            avoid_self_collision=True,
            move_palm=self.palm_index < 0,
        )
        att.ik = res
        att.ik_contacts = tuple(moving)
        att.joints, att.palm_pos, att.palm_rot = res.joints, res.palm_pos, mat_of(res.palm_wxyz)
        if self.palm_index < 0 and self.palm_clear(att) > self.max_penetration:
            # The polish moved the palm into the object: back it off, reach again.
            back_off(self, att)
            q = self.ik.initial_q(att.joints, att.palm_pos, quat_of(att.palm_rot))
            for f in FINGERS:
                which = self.finger_contacts[f]
                if which:
                    q, res = self.ik.solve(
                        q, self.targets(att.rows, which), finger=f, posture=self.proto_joints
                    )
            q, res = self.ik.solve(
                q,
                self.targets(att.rows, moving),
                posture=self.proto_joints,
                avoid_self_collision=True,
                move_palm=False,
            )
            att.ik = res
            att.joints = res.joints
        self.settle(att)
        set_hand_pose(
            self.model, self.data, self.info, att.joints, att.palm_pos, quat_of(att.palm_rot)
        )
        att.report = read_contacts(self.model, self.data, self.info, self.links)


def back_off(pl: Placer, att: Attempt) -> bool:
    """Without a palm contact: move the fitted hand back along its palm normal (5 mm
    steps, up to 30 mm) until the palm and proximal links clear the object."""
    base = att.palm_pos.copy()
    for d in np.arange(0.0, 0.0301, 0.005):
        att.palm_pos = base - d * att.palm_rot[:, 2]
        if pl.palm_clear(att) <= pl.max_penetration:
            return True
    att.palm_pos = base
    return False


def palm_on_region(pl: Placer, att: Attempt, regions: RegionRows, tried: set[int]) -> bool:
    """Put the palm on the nearest palm-region row whose placement does not penetrate.

    Each row is tried with the palm contact at the prototype's place on the palm face,
    at the place the rigid fit gave, and at the face centre.
    """
    i = pl.palm_index
    site, normal = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
    rot0, pos0 = att.palm_rot.copy(), att.palm_pos.copy()
    offsets: list[NDArray[np.float64] | None] = [pl.proto_palm_offset, None, np.zeros(2)]
    for _ in range(PALM_CANDIDATES):
        row = nearest_row(
            pl.surface, regions, i, site[i], normal[i], exclude=tried, max_angle=np.pi / 2
        )
        if row is None:
            return False
        tried.add(row)
        for offset in offsets:
            att.palm_rot, att.palm_pos = rot0.copy(), pos0.copy()
            pl.put_palm(att, row, offset)
            if pl.palm_clear(att) <= pl.max_penetration:
                att.rows[i] = row
                return True
    return False
