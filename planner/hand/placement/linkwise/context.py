"""The state one `place_hand` call shares between its strategies (internal).

`Context` holds the target's MuJoCo scene (object at the origin: world = object
frame, hand geoms reporting contacts up to `realized.REPORT_MARGIN`), the prototype's hand pose
and links, its GGP and torque scale, the contact model of the new contacts, and the
object's surface (`ObjectSurface`). `Attempt` is the scratch of one hand pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype
from planner.hand.model import FINGERS, JOINT_NAMES, forward_kinematics
from planner.hand.placement.linkwise.surface import ObjectSurface
from planner.hand.realized import (
    SURFACE_BY_SITE,
    ContactReport,
    hand_pose,
    placement_scene,
    read_contacts,
    set_hand_pose,
)
from planner.mesh import ObjectMesh
from planner.rotations import align, kabsch, mat_of, quat_of, rot_about  # noqa: F401  (used by the strategies through here)
from planner.synthesis import ContactSynthesis
from planner.wrench import FrictionLike, as_friction

#: Penetration [m] the settled links are closed to (so MuJoCo reports the contact).
SETTLE_DEPTH = 3e-4
#: Hand geoms report contacts up to this gap [m].
FINGER_GEOMS = ("proximal", "middle", "distal", "tip")


@dataclass
class Attempt:
    """Mutable scratch of one hand pose (object frame)."""

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_rot: NDArray[np.float64]
    report: ContactReport | None = None
    #: Which strategy made it, and a short description of the pose ("palm row 12, yaw 20").
    method: str = ""
    label: str = ""


class Context:
    """The scene, prototype and target shared by the strategies of one `place_hand`."""

    def __init__(
        self,
        mesh: ObjectMesh,
        prototype: GraspPrototype,
        synthesis: ContactSynthesis,
        friction: FrictionLike,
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
        self.candidates = synthesis.surface
        self.friction = as_friction(friction) if friction is not None else self.candidates.friction
        self.max_penetration = max_penetration
        self.ggp = prototype.generalize()
        self.lam = prototype.torque_scale
        self.model, self.info, self.data = placement_scene(mesh, cache_dir)
        self.palm_index = self.links.index("palm_contact") if "palm_contact" in self.links else -1
        #: (2,) where the prototype's palm contact sits on the palm face [m] (palm x, y).
        self.proto_palm_offset = np.zeros(2)
        if self.palm_index >= 0:
            local = self.proto_palm_rot.T @ (
                prototype.points[self.palm_index] - self.proto_palm_pos
            )
            self.proto_palm_offset = local[:2].copy()
        #: finger -> its prototype contacts (indices into `links`).
        self.finger_contacts = {
            f: [i for i, n in enumerate(self.links) if n.startswith(f"{f}_")] for f in FINGERS
        }
        #: `time.process_time()` after which the strategies stop starting work (the
        #: driver's CPU cap; inf: none).
        self.cpu_deadline = float("inf")
        #: (rotation bytes, threshold) -> the ranked palm poses (`Linkwise`).
        self.palm_cache: dict[tuple[bytes, float], list] = {}
        self.lower = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 0]
        self.upper = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 1]

    @cached_property
    def surface(self) -> ObjectSurface:
        """Dense samples of the object's surface (signed distances, projections)."""
        return ObjectSurface(self.mesh)

    def site_frames(
        self, joints: NDArray[np.float64], palm_pos: NDArray[np.float64], palm_rot: NDArray
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(c, 3) positions and (c, 3) expected object normals (-site z) of the links."""
        fr = forward_kinematics(self.model, joints, palm_pos, quat_of(palm_rot), names=self.links)
        return fr.positions, fr.object_normals

    def open_joints(self) -> NDArray[np.float64]:
        """(9,) the prototype's rolls with every finger open (j2 at its lower limit, j3 0)."""
        q = self.proto_joints.copy()
        q[[1, 4, 7]] = self.lower[[1, 4, 7]]
        q[[2, 5, 8]] = 0.0
        return q

    def put_palm(self, att: Attempt, point: NDArray, normal: NDArray, offset: NDArray) -> None:
        """Turn the palm face onto the tangent plane at `point` (outward `normal`) and
        move it there, the palm contact at the in-face `offset` (2,) [m] from the palm
        centre (clipped to the face), `SETTLE_DEPTH` inside the plane."""
        att.palm_rot = align(att.palm_rot[:, 2], -normal) @ att.palm_rot
        half = np.asarray(SURFACE_BY_SITE["palm_contact"].half_lengths)
        local = np.array([*np.clip(offset, -half, half), 0.0])
        att.palm_pos = point - SETTLE_DEPTH * normal - att.palm_rot @ local

    def palm_clear(self, att: Attempt) -> float:
        """Penetration [m] of the palm and proximal links with the fingers opened."""
        opened = self.open_joints()
        set_hand_pose(self.model, self.data, self.info, opened, att.palm_pos, quat_of(att.palm_rot))
        rep = read_contacts(self.model, self.data, self.info, self.links)
        base = ("palm_collision",) + tuple(f"{f}_proximal_collision" for f in FINGERS)
        return max((rep.penetration.get(g, 0.0) for g in base), default=0.0)

    def report(self, att: Attempt) -> ContactReport:
        """MuJoCo's contacts of the attempt's pose (also stored in `att.report`)."""
        set_hand_pose(
            self.model, self.data, self.info, att.joints, att.palm_pos, quat_of(att.palm_rot)
        )
        att.report = read_contacts(self.model, self.data, self.info, self.links)
        return att.report
