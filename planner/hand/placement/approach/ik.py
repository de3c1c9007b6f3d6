"""Inverse kinematics of the Salisbury hand onto contact targets (mink, design section 7).

The IK model is the hand (`salisbury_hand.xml`) with a free joint on the palm and, for
every contact site that may slide along its link (`CONTACT_SURFACES`), an IK-only child
body `<site>_ik` carrying slide joints along the surface's axes (range: the surface's
half lengths) and a site `<site>_ik` with the site's orientation. A contact task then
pulls the sliding site onto its target point (`FrameTask`, position only, the target
rotation reset to the site's current rotation every iteration so it does not leak into
the error) and aligns the site z-axis with the target's inward direction
(`AxisAlignTask`: z = -n, n the object's outward normal). A fingertip is a sphere: its
IK site is the sphere's centre, put at p + r n, with no normal task. A `PostureTask` pulls toward
the prototype joints, `ConfigurationLimit` and `VelocityLimit` keep the joints in range;
solver daqp, dt = 1 (static IK). There is no object in the IK model; collisions are
checked afterwards in MuJoCo.

`solve_chain` moves the joints of one finger (everything else frozen by an equality
constraint), `polish` moves the palm and every finger together, optionally with
`CollisionAvoidanceLimit` between the fingers. All positions are in the object frame
(the IK model's world).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.hand.model import (
    CONTACT_SURFACES,
    FINGERS,
    HAND_XML,
    JOINT_NAMES,
    LINK_HALF_WIDTH,
    PALM_BODY,
)

SURFACES = {s.site: s for s in CONTACT_SURFACES}
#: Converged when every position error is below this [m] ...
POSITION_TOL = 1e-3
#: ... and every normal error below this [deg].
NORMAL_TOL = 20.0


@dataclass(frozen=True)
class ContactTarget:
    """Where one contact site should go, in the object frame.

    Attributes:
        site: Contact site name (e.g. `f1_middle_contact`).
        point: (3,) target point on the object [m].
        normal: (3,) the object's outward unit normal there (the site z-axis goes to -normal).
    """

    site: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    """The outcome of one IK solve.

    Attributes:
        joints: (9,) hand joints [rad], `JOINT_NAMES` order.
        palm_pos: (3,) palm position [m], object frame.
        palm_wxyz: (4,) palm orientation, object frame.
        converged: All errors within `POSITION_TOL` and `NORMAL_TOL`.
        position_errors: (n,) distance of each sliding site from its target [m].
        normal_errors_deg: (n,) angle between each site z-axis and -normal [deg].
        iterations: Iterations used.
    """

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    converged: bool
    position_errors: NDArray[np.float64]
    normal_errors_deg: NDArray[np.float64]
    iterations: int

    @property
    def max_position_error(self) -> float:
        return float(self.position_errors.max(initial=0.0))

    @property
    def max_normal_error_deg(self) -> float:
        return float(self.normal_errors_deg.max(initial=0.0))


def is_tip(site: str) -> bool:
    """Whether a contact site is a fingertip (a sphere, no sliding)."""
    return not SURFACES[site].axes


def slide_axes(site: str) -> tuple[tuple[tuple[float, float, float], ...], tuple[float, ...]]:
    """Slide axes (body frame) and half lengths [m] of a contact site in the IK model.

    The surface's own axes (`CONTACT_SURFACES`), plus, for a link face (one axis along
    the link), the axis across the face (+-`LINK_HALF_WIDTH`): MuJoCo's contact point
    on a flat link face may lie anywhere on it, so IK must not pin it to the mid line.
    """
    surf = SURFACES[site]
    axes, half = tuple(surf.axes), tuple(surf.half_lengths)
    if len(axes) == 1:
        across = tuple(float(v) for v in np.cross(surf.normal, axes[0]))
        axes += ((across[0], across[1], across[2]),)
        half += (LINK_HALF_WIDTH,)
    return axes, half


def build_ik_model() -> mujoco.MjModel:
    """The hand with a free palm and IK-only slide joints under its sliding contact sites."""
    spec = mujoco.MjSpec.from_file(str(HAND_XML))
    spec.body(PALM_BODY).add_freejoint(name="palm_freejoint")
    for surf in CONTACT_SURFACES:
        site = spec.site(surf.site)
        child = spec.body(surf.body).add_body(name=f"{surf.site}_ik", pos=list(surf.center))
        child.explicitinertial = True
        child.mass = 1e-6
        child.inertia = [1e-10, 1e-10, 1e-10]
        for k, (axis, half) in enumerate(zip(*slide_axes(surf.site), strict=True)):
            child.add_joint(
                name=f"{surf.site}_slide{k}",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=list(axis),
                range=[-half, half],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
        if surf.axes:
            child.add_site(name=f"{surf.site}_ik", quat=list(site.quat), size=[0.002, 0, 0])
        else:  # a fingertip: the IK site is the tip sphere's centre
            centre = [-LINK_HALF_WIDTH * v for v in surf.normal]
            child.add_site(name=f"{surf.site}_ik", pos=centre, size=[0.002, 0, 0])
    for key in list(spec.keys):
        spec.delete(key)
    return spec.compile()


class HandIK:
    """mink IK on the hand's IK model (built once; reuse it for many solves).

    Args:
        posture_cost: Cost of the posture task on the hand joints.
        normal_cost: Cost of each contact's normal alignment.
        iterations: Most iterations per solve.
    """

    def __init__(
        self, *, posture_cost: float = 0.02, normal_cost: float = 0.005, iterations: int = 60
    ) -> None:
        self.model = build_ik_model()
        self.posture_cost = posture_cost
        self.normal_cost = normal_cost
        self.iterations = iterations
        m = self.model
        self._palm_adr = int(m.jnt_qposadr[m.joint("palm_freejoint").id])
        self._joint_adr = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._joint_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self._finger_dofs: dict[str, list[int]] = {}
        for f in FINGERS:
            dofs = [int(self._joint_dof[JOINT_NAMES.index(f"{f}_j{k}")]) for k in (1, 2, 3)]
            for s in ("middle", "distal"):
                dofs += self._slide_dofs(f"{f}_{s}_contact")
            self._finger_dofs[f] = dofs
        self._limits: list[mink.Limit] = [
            mink.ConfigurationLimit(m),
            mink.VelocityLimit(m, {n: 0.6 for n in JOINT_NAMES}),
        ]
        self._fingers_apart: list[mink.Limit] | None = None

    def _slide_dofs(self, site: str) -> list[int]:
        m = self.model
        n = len(slide_axes(site)[0])
        return [int(m.jnt_dofadr[m.joint(f"{site}_slide{k}").id]) for k in range(n)]

    def _avoidance(self) -> list[mink.Limit]:
        if self._fingers_apart is None:
            geoms = {
                f: [
                    self.model.geom(g).name
                    for g in range(self.model.ngeom)
                    if self.model.geom(g).name.startswith(f"{f}_")
                    and self.model.geom(g).name.endswith("_collision")
                ]
                for f in FINGERS
            }
            pairs = [(geoms[a], geoms[b]) for i, a in enumerate(FINGERS) for b in FINGERS[i + 1 :]]
            self._fingers_apart = [
                mink.CollisionAvoidanceLimit(
                    self.model,
                    pairs,
                    minimum_distance_from_collisions=0.001,
                    collision_detection_distance=0.01,
                )
            ]
        return self._fingers_apart

    def initial_q(
        self, joints: NDArray[np.float64], palm_pos: NDArray[np.float64], palm_wxyz: NDArray
    ) -> NDArray[np.float64]:
        """The IK model's qpos for a hand pose (slides at 0)."""
        q = self.model.qpos0.copy()
        a = self._palm_adr
        q[a : a + 3] = palm_pos
        q[a + 3 : a + 7] = np.asarray(palm_wxyz) / np.linalg.norm(palm_wxyz)
        q[self._joint_adr] = joints
        return q

    def solve(
        self,
        q0: NDArray[np.float64],
        targets: Sequence[ContactTarget],
        *,
        finger: str | None = None,
        posture: NDArray[np.float64] | None = None,
        avoid_self_collision: bool = False,
        move_palm: bool = True,
        tip_axis_cost: float = 0.0,
    ) -> tuple[NDArray[np.float64], IKResult]:
        """Solve from qpos `q0` (IK model) for `targets`.

        Args:
            q0: Start configuration of the IK model (see `initial_q`).
            targets: Contact targets (sites with or without slides).
            finger: Move only this finger's joints and slides ("f1", "f2", "th");
                None moves everything (palm, fingers, slides): the whole-hand polish.
            posture: (9,) joints the posture task pulls toward (default: those of q0).
            avoid_self_collision: Add collision avoidance between the fingers.
            move_palm: With `finger` None, whether the palm moves too.
            tip_axis_cost: Cost of aligning each fingertip's distal axis with the
                inward normal -n (0: a sphere touches with any normal, no such task);
                a finger that points into the surface keeps its distal link off it.

        Returns:
            The final IK-model qpos and an `IKResult`.
        """
        m = self.model
        config = mink.Configuration(m, q0.copy())
        tasks, frames = self._contact_tasks(targets, tip_axis_cost)
        tasks.append(self._posture_task(q0, finger, posture))
        constraints = self._freezing(finger, move_palm)
        limits = list(self._limits)
        if avoid_self_collision:
            limits += self._avoidance()
        iterations = 0
        for iterations in range(1, self.iterations + 1):  # noqa: B007
            for ft, _, t in frames:
                rot = config.get_transform_frame_to_world(ft.frame_name, "site").rotation()
                ft.set_target(mink.SE3.from_rotation_and_translation(rot, np.asarray(t.point)))
            vel = mink.solve_ik(
                config,
                tasks,
                dt=1.0,
                solver="daqp",
                damping=1e-4,
                limits=limits,
                constraints=constraints or None,
            )
            config.integrate_inplace(vel, 1.0)
            if float(np.abs(vel).max(initial=0.0)) < 1e-5:
                break
        result = self._result(config, frames, iterations)
        return config.q.copy(), result

    def _contact_tasks(
        self, targets: Sequence[ContactTarget], tip_axis_cost: float = 0.0
    ) -> tuple[list[mink.Task], list[tuple[mink.FrameTask, mink.AxisAlignTask, ContactTarget]]]:
        """A position task per target and, for flat links, an axis task on its normal."""
        tasks: list[mink.Task] = []
        frames: list[tuple[mink.FrameTask, mink.AxisAlignTask, ContactTarget]] = []
        for given in targets:
            t = given
            if t.site not in SURFACES:
                raise InvalidInputError(f"unknown contact site {t.site!r}; valid: {list(SURFACES)}")
            name = f"{t.site}_ik"
            ft = mink.FrameTask(name, "site", position_cost=1.0, orientation_cost=0.0)
            at = mink.AxisAlignTask(name, "site", axis=(0.0, 0.0, 1.0), cost=self.normal_cost)
            at.set_target(-np.asarray(t.normal))
            if is_tip(t.site):  # a sphere touches with any normal: place its centre
                point = np.asarray(t.point) + LINK_HALF_WIDTH * np.asarray(t.normal)
                t = ContactTarget(t.site, point, np.asarray(t.normal))
                tasks.append(ft)
                if tip_axis_cost > 0.0:
                    at.cost[:] = tip_axis_cost
                    tasks.append(at)
            else:
                tasks += [ft, at]
            frames.append((ft, at, t))
        return tasks, frames

    def _posture_task(
        self, q0: NDArray[np.float64], finger: str | None, posture: NDArray[np.float64] | None
    ) -> mink.PostureTask:
        """Pulls the joints toward `posture` (or q0's); slides and palm nearly free."""
        m = self.model
        cost = np.full(m.nv, 1e-4)
        cost[self._joint_dof] = self.posture_cost
        cost[:6] = 1e-3 if finger is None else 1e-4
        post = mink.PostureTask(m, cost=cost)
        target_q = q0.copy()
        if posture is not None:
            target_q[self._joint_adr] = posture
        post.set_target(target_q)
        return post

    def _freezing(self, finger: str | None, move_palm: bool) -> list[mink.Task]:
        """Freeze every dof but `finger`'s, or the palm's when it must not move."""
        m = self.model
        constraints: list[mink.Task] = []
        if finger is not None:
            if finger not in self._finger_dofs:
                raise InvalidInputError(f"unknown finger {finger!r}; valid: {list(FINGERS)}")
            moving = set(self._finger_dofs[finger])
            frozen = [d for d in range(m.nv) if d not in moving]
            constraints.append(mink.DofFreezingTask(m, dof_indices=frozen))
        elif not move_palm:
            constraints.append(mink.DofFreezingTask(m, dof_indices=list(range(6))))
        return constraints

    def _result(
        self,
        config: mink.Configuration,
        frames: list[tuple[mink.FrameTask, mink.AxisAlignTask, ContactTarget]],
        iterations: int,
    ) -> IKResult:
        pos_err, nrm_err = [], []
        for ft, _, t in frames:
            tf = config.get_transform_frame_to_world(ft.frame_name, "site")
            pos_err.append(float(np.linalg.norm(tf.translation() - t.point)))
            if is_tip(t.site):
                nrm_err.append(0.0)  # the sphere's normal is the target's by construction
                continue
            z = tf.rotation().as_matrix()[:, 2]
            cos = float(np.clip(-z @ t.normal, -1.0, 1.0))
            nrm_err.append(float(np.degrees(np.arccos(cos))))
        pe, ne = np.array(pos_err), np.array(nrm_err)
        q = config.q
        a = self._palm_adr
        return IKResult(
            joints=q[self._joint_adr].copy(),
            palm_pos=q[a : a + 3].copy(),
            palm_wxyz=q[a + 3 : a + 7].copy(),
            converged=bool(
                (pe.max(initial=0) <= POSITION_TOL) and (ne.max(initial=0) <= NORMAL_TOL)
            ),
            position_errors=pe,
            normal_errors_deg=ne,
            iterations=iterations,
        )
