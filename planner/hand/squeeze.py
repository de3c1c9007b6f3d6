"""Squeeze validation of a hand pose in MuJoCo (DESIGN.md section 7).

The protocol DexGraspBench and Dexonomy use, on the Salisbury hand:

1. Scene: gravity off, the palm welded to the world at the placed pose, the object a
   free body (mass and inertia from its volume and `SqueezeConfig.density`). Contact
   model "frictionless" (condim 1, the paper's assumption) or "frictional" (condim 3,
   `mu`, elliptic cones). The test runs on a copy of the scene with the protocol's
   contact solver (`protocol_model`, the settings of DexGraspBench's and Dexonomy's
   MuJoCo evaluators): `impratio` 10 and 2 no-slip iterations, so that a contact
   sticks until its tangential force reaches `mu` times its normal force (MuJoCo's
   defaults, impratio 1 and no no-slip pass, make friction a viscous damper: a pinch
   creeps about 8 mm/s at half its Coulomb limit and lets go at 0.8 of it), and stiff
   hand contacts (solref 0.005 s, solimp 0.5 0.99 0.0001 on the hand's geoms,
   averaged with the object's by MuJoCo) so the fingertips do not sink millimetres
   into a light object under the squeeze.
2. Squeeze: the hand starts at the contact joints `q` and its position servos are
   driven to a squeeze pose (`squeeze_pose`; `SqueezeConfig.squeeze` "balanced", the
   default, after Dexonomy's `get_squeeze_qpos`): balanced and sized from the object's
   weight. The hand-object contacts at the planned pose are read in MuJoCo (pairs
   closer than `contact_margin_m`, one per hand geom: mean point, mean object normal,
   the link); a small QP (daqp) finds contact forces `f_i` with zero net wrench on the
   object (a constraint: internal forces only, so the squeeze does not push it
   around), each inside the friction cone shrunk to `cone_fraction * mu` (an inscribed
   octagonal pyramid; along the normal when frictionless), each finger contact's
   normal force at least the grip `clip(grip_factor * m g / mu, grip_min_n,
   grip_max_n)` (mu taken as 1 when frictionless; a soft bound) and at most
   `grip_max_n`, and the joint torques `tau = sum_i J_i^T f_i` (J_i the contact point's
   Jacobian in the hand joints) within the servos' reach (`torque_fraction` of their
   force range, and the ctrl range). Among those it takes the smallest forces, as
   close to the normals as the balance allows. Palm contacts are reactions (no joint:
   no minimum, no torque). The targets are `q + K^-1 tau` (K = kp, 2 N m/rad), so a
   blocked servo presses with `tau`; a finger without contact holds where it is. When
   there is nothing to balance (no contact within the margin, none on a finger) or no
   balanced forces press two contacts with `grip_min_n` (three fingertips whose
   normals do not meet, frictionless), the squeeze falls back to the uniform margin
   ("margin", also selectable): the servos are driven to `q + margin_rad * c`, past the
   contact pose in the closing direction `c` (+1 on the flexion joints j2, j3, which
   curl a finger toward the palm; 0 on the roll j1), so a blocked servo presses with
   `kp * margin_rad` (0.2 N m per flexion joint at the default 0.1 rad: about 2-5 N at a
   fingertip whatever the object weighs, not balanced: the object shifts 1-4 mm while
   the hand settles). The method used, the targets and the planned forces are in
   `SqueezeResult.squeeze` (`SqueezePose`, `to_dict()["settle"]["squeeze"]`). A
   caller with a squeeze pose of its own passes it as `squeeze_joints` instead (method
   "given"). The scene runs `settle_s`.
3. Disturbances: from that settled state (copied, so every direction starts from the
   same numbers) a force of `m g` (g = 9.81 m/s^2) is applied at the object's centre
   of mass along each of +-x, +-y, +-z of the world for `push_s` (`squeeze_test` puts
   the object at the world origin unrotated: these are the object frame's axes); as
   extra figures, a torque of `m g r` (r the object's largest centre-to-surface
   distance) about each axis.
4. Per direction: translation of the centre of mass and rotation angle of the object
   from the settled state to the end of the push, and their maxima during the push;
   also the maxima measured from the pose before the squeeze (the planned pose, as the
   protocol measures), so the squeeze's own motion counts: an object the squeeze
   pushed out of the hand, or turned far into another hold, fails every direction.
   A direction passes when both maximal translations are under 5 cm and both maximal
   rotations under 15 degrees (strict: 1 cm, 5 deg).
   `SqueezeResult.passed` needs every force direction to pass; the torque directions
   are reported beside it (`torque_passed`).

An object the hand does not touch drifts as a free body: translation
`(1/2) (F/m) t^2 = (1/2) g t^2` (19.6 m after 2 s) along the force. Everything is
deterministic: one compiled model, fixed step count, data copied from the settled state.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import daqp
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.hand.contacts import hand_object_contacts
from planner.hand.decompose import MeshLike
from planner.hand.model import JOINT_NAMES
from planner.hand.scene import ContactMode, SceneInfo, build_scene

GRAVITY = 9.81
"""Magnitude of g [m/s^2] used for the disturbance force `m g`."""
CLOSING_DIRECTION: NDArray[np.float64] = np.tile([0.0, 1.0, 1.0], 3)
"""(9,) closing direction of the squeeze in joint space (`JOINT_NAMES` order)."""
AXES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("+x", (1.0, 0.0, 0.0)),
    ("-x", (-1.0, 0.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+z", (0.0, 0.0, 1.0)),
    ("-z", (0.0, 0.0, -1.0)),
)

SAMPLE_EVERY = 5
"""The object's pose is read every this many steps of a push (for the maxima)."""
#: Threads that run the push directions (independent, from the settled state).
PUSH_THREADS = min(2, os.cpu_count() or 1)

Kind = Literal["force", "torque"]
SqueezeMethod = Literal["balanced", "margin"]
FrameCallback = Callable[[str, float, mujoco.MjModel, mujoco.MjData], None]
"""`(phase, time_s, model, data)`: "squeeze", "push +x" ... (forces), "twist +x" ...
(torques); `time_s` is the simulated time within the phase."""


@dataclass(frozen=True)
class SqueezeConfig:
    """Parameters of the squeeze test.

    Attributes:
        density: Object density [kg/m^3] (mass = density * volume).
        mu: Sliding friction coefficient of the frictional mode.
        squeeze: "balanced" (default): servo targets from balanced contact forces sized
            from the object's weight (see the module docstring), the uniform margin if
            that fails; "margin": always the uniform margin.
        margin_rad: How far past the contact joints the flexion servos are driven by the
            uniform margin [rad].
        grip_factor: The balanced squeeze presses each finger contact with
            `grip_factor * m g / mu` (mu = 1 when frictionless), ...
        grip_min_n: ... at least this [N] ...
        grip_max_n: ... and at most this [N] (also the cap of every finger contact's
            planned normal force).
        cone_fraction: Planned contact forces stay inside the friction cone of
            `cone_fraction * mu` (0: along the normals).
        torque_fraction: Fraction of the servos' force range the planned torques may use.
        contact_margin_m: Hand-object pairs closer than this [m] at the planned pose are
            the balanced squeeze's contacts.
        balance_tol: Largest net wrench `|F| + |M| / r` of the planned forces (r the
            contacts' mean distance from the centre of mass), as a fraction of the grip,
            that counts as balanced (a check of the solver: the QP balances exactly).
        settle_s: Squeeze time before the disturbances [s].
        push_s: Duration of each disturbance [s].
        torques: Also apply the six torques (extra figures).
        torque_radius: Lever [m] of the torque `m g r`; None uses the object's largest
            distance from its centre of mass to its surface.
        max_translation_m, max_rotation_deg: Pass thresholds [m], [deg].
        strict_translation_m, strict_rotation_deg: Strict thresholds [m], [deg].
        impratio: MuJoCo's ratio of frictional to normal constraint impedance (elliptic
            cones); the protocol's 10 (MuJoCo's default 1 lets frictional contacts creep).
        noslip_iterations: Iterations of MuJoCo's no-slip post-solver (protocol: 2).
        hand_solref, hand_solimp: solref (timeconst [s], dampratio) and the first three
            solimp numbers of the hand's collision geoms (protocol: 0.005 1 and
            0.5 0.99 0.0001); None keeps the scene's.
    """

    density: float = 500.0
    mu: float = 0.6
    squeeze: SqueezeMethod = "balanced"
    margin_rad: float = 0.1
    grip_factor: float = 1.0
    grip_min_n: float = 1.0
    grip_max_n: float = 15.0
    cone_fraction: float = 0.6
    torque_fraction: float = 0.9
    contact_margin_m: float = 0.0005
    balance_tol: float = 0.05
    settle_s: float = 0.5
    push_s: float = 2.0
    torques: bool = True
    torque_radius: float | None = None
    max_translation_m: float = 0.05
    max_rotation_deg: float = 15.0
    strict_translation_m: float = 0.01
    strict_rotation_deg: float = 5.0
    impratio: float = 10.0
    noslip_iterations: int = 2
    hand_solref: tuple[float, float] | None = (0.005, 1.0)
    hand_solimp: tuple[float, float, float] | None = (0.5, 0.99, 0.0001)

    def __post_init__(self) -> None:
        positive = {
            "density": self.density,
            "settle_s": self.settle_s,
            "push_s": self.push_s,
            "max_translation_m": self.max_translation_m,
            "max_rotation_deg": self.max_rotation_deg,
            "strict_translation_m": self.strict_translation_m,
            "strict_rotation_deg": self.strict_rotation_deg,
            "impratio": self.impratio,
            "grip_factor": self.grip_factor,
            "grip_min_n": self.grip_min_n,
            "grip_max_n": self.grip_max_n,
            "torque_fraction": self.torque_fraction,
            "balance_tol": self.balance_tol,
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise InvalidInputError(f"SqueezeConfig.{name} must be > 0, got {value}")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise InvalidInputError(f"SqueezeConfig.mu must be >= 0, got {self.mu}")
        if self.squeeze not in ("balanced", "margin"):
            raise InvalidInputError(
                f"SqueezeConfig.squeeze must be 'balanced' or 'margin', got {self.squeeze!r}"
            )
        if self.grip_max_n < self.grip_min_n:
            raise InvalidInputError(
                f"SqueezeConfig.grip_max_n ({self.grip_max_n}) must be >= grip_min_n "
                f"({self.grip_min_n})"
            )
        if not (np.isfinite(self.cone_fraction) and 0 <= self.cone_fraction <= 1):
            raise InvalidInputError(
                f"SqueezeConfig.cone_fraction must be in [0, 1], got {self.cone_fraction}"
            )
        if not self.torque_fraction <= 1:
            raise InvalidInputError(
                f"SqueezeConfig.torque_fraction must be in (0, 1], got {self.torque_fraction}"
            )
        if not (np.isfinite(self.contact_margin_m) and self.contact_margin_m >= 0):
            raise InvalidInputError(
                f"SqueezeConfig.contact_margin_m must be >= 0, got {self.contact_margin_m}"
            )
        if not np.isfinite(self.margin_rad):
            raise InvalidInputError(
                f"SqueezeConfig.margin_rad must be finite, got {self.margin_rad}"
            )
        if self.torque_radius is not None and not self.torque_radius > 0:
            raise InvalidInputError(
                f"SqueezeConfig.torque_radius must be > 0, got {self.torque_radius}"
            )
        if int(self.noslip_iterations) != self.noslip_iterations or self.noslip_iterations < 0:
            raise InvalidInputError(
                f"SqueezeConfig.noslip_iterations must be an integer >= 0, "
                f"got {self.noslip_iterations}"
            )
        if self.hand_solref is not None:
            ref = np.asarray(self.hand_solref, dtype=float)
            if ref.shape != (2,) or not np.all(np.isfinite(ref)) or not np.all(ref > 0):
                raise InvalidInputError(
                    f"SqueezeConfig.hand_solref must be 2 numbers > 0, got {self.hand_solref}"
                )
        if self.hand_solimp is not None:
            imp = np.asarray(self.hand_solimp, dtype=float)
            if (
                imp.shape != (3,)
                or not np.all(np.isfinite(imp))
                or not (0 < imp[0] <= imp[1] < 1 and imp[2] > 0)
            ):
                raise InvalidInputError(
                    "SqueezeConfig.hand_solimp must be (dmin, dmax, width) with "
                    f"0 < dmin <= dmax < 1 and width > 0, got {self.hand_solimp}"
                )


@dataclass(frozen=True)
class PlannedContact:
    """One contact of the balanced squeeze and the force planned for it.

    Attributes:
        hand_geom: Name of the hand geom.
        hand_body: Name of the hand link carrying it.
        position: (3,) contact point in the world at the planned pose [m] (the mean of
            MuJoCo's points for this geom, over the object's convex parts).
        normal: (3,) unit outward normal of the object there (into the hand).
        dist: Signed distance at the planned pose [m] (negative: penetration).
        normal_force_n: Planned normal force [N] (the hand pressing on the object).
        force_n: (3,) planned force of the hand on the object [N], world frame.
    """

    hand_geom: str
    hand_body: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]
    dist: float
    normal_force_n: float
    force_n: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "hand_geom": self.hand_geom,
            "hand_body": self.hand_body,
            "position": list(self.position),
            "normal": list(self.normal),
            "dist": self.dist,
            "normal_force_n": self.normal_force_n,
            "force_n": list(self.force_n),
        }


@dataclass(frozen=True)
class SqueezePose:
    """The servo targets of the squeeze and how they were found.

    Attributes:
        method: "balanced" (from balanced contact forces), "margin" (the uniform margin,
            by configuration or as the fallback) or "given" (`squeeze_joints`).
        targets: (9,) servo targets [rad], `JOINT_NAMES` order, within the ctrl range.
        contacts: The balanced squeeze's contacts and planned forces (empty otherwise).
        grip_n: Normal force sought per finger contact [N] (0 unless balanced).
        residual_n: Net wrench of the planned forces, `|F| + |M| / r` [N] (0 unless
            balanced).
        torques_nm: (9,) planned joint torques [N m] (zeros unless balanced).
        note: Why the fallback was taken ("" otherwise).
    """

    method: Literal["balanced", "margin", "given"]
    targets: tuple[float, ...]
    contacts: tuple[PlannedContact, ...] = ()
    grip_n: float = 0.0
    residual_n: float = 0.0
    torques_nm: tuple[float, ...] = (0.0,) * 9
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "targets": list(self.targets),
            "grip_n": self.grip_n,
            "residual_n": self.residual_n,
            "torques_nm": list(self.torques_nm),
            "note": self.note,
            "contacts": [c.to_dict() for c in self.contacts],
        }


@dataclass(frozen=True)
class DirectionResult:
    """The object's motion under one disturbance.

    Attributes:
        direction: "+x", "-x", "+y", "-y", "+z" or "-z".
        kind: "force" or "torque".
        magnitude: Applied force [N] or torque [N m].
        translation_m: Displacement of the centre of mass at the end of the push [m].
        rotation_deg: Rotation angle of the object at the end of the push [deg].
        max_translation_m: Largest displacement during the push [m] (sampled every
            `SAMPLE_EVERY` steps and at the end).
        max_rotation_deg: Largest rotation angle during the push [deg]; angles are in
            [0, 180], so the maximum keeps a spinning object from passing by coming
            round again at the end.
        start_translation_m: Largest displacement during the push from the pose before
            the squeeze (the planned pose) [m], sampled as `max_translation_m`.
        start_rotation_deg: Largest rotation during the push from that pose [deg].
        passed: Both maxima of each kind under the pass thresholds (5 cm, 15 deg by
            default).
        strict_passed: Both maxima of each kind under the strict thresholds (1 cm, 5 deg
            by default).
        object_pos: (3,) the object frame's origin at the end of the push [m].
        object_wxyz: (4,) the object's orientation at the end of the push.
    """

    direction: str
    kind: Kind
    magnitude: float
    translation_m: float
    rotation_deg: float
    max_translation_m: float
    max_rotation_deg: float
    start_translation_m: float
    start_rotation_deg: float
    passed: bool
    strict_passed: bool
    object_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "direction": self.direction,
            "kind": self.kind,
            "magnitude": self.magnitude,
            "translation_m": self.translation_m,
            "rotation_deg": self.rotation_deg,
            "max_translation_m": self.max_translation_m,
            "max_rotation_deg": self.max_rotation_deg,
            "start_translation_m": self.start_translation_m,
            "start_rotation_deg": self.start_rotation_deg,
            "passed": self.passed,
            "strict_passed": self.strict_passed,
            "object_pos": list(self.object_pos),
            "object_wxyz": list(self.object_wxyz),
        }


@dataclass(frozen=True)
class SqueezeResult:
    """Outcome of one squeeze test (one contact mode).

    Attributes:
        mode: "frictionless" or "frictional".
        passed: Every force direction passed.
        strict_passed: Every force direction passed the strict thresholds.
        torque_passed: Every torque direction passed (True if none were run).
        torque_strict_passed: Every torque direction passed strictly.
        directions: Force directions first, then torque directions.
        mass_kg: Object mass [kg].
        force_n: Disturbance force `m g` [N].
        torque_nm: Disturbance torque `m g r` [N m] (0 if torques were off).
        settle_translation_m: Centre-of-mass motion during the squeeze [m].
        settle_rotation_deg: Rotation during the squeeze [deg].
        settle_contacts: Hand-object contacts after the squeeze.
        settle_max_penetration_m: Deepest hand-object penetration after the squeeze [m].
        servo_targets: (9,) servo targets of the squeeze [rad], `JOINT_NAMES` order.
        squeeze: How the targets were found: method, planned contact forces.
        sim_time_s: Simulated time, all phases [s].
        steps: Simulation steps, all phases.
        wall_time_s: Wall-clock time, including building the scene [s].
        config: The parameters used.
    """

    mode: ContactMode
    passed: bool
    strict_passed: bool
    torque_passed: bool
    torque_strict_passed: bool
    directions: tuple[DirectionResult, ...]
    mass_kg: float
    force_n: float
    torque_nm: float
    settle_translation_m: float
    settle_rotation_deg: float
    settle_contacts: int
    settle_max_penetration_m: float
    servo_targets: tuple[float, ...]
    squeeze: SqueezePose
    sim_time_s: float
    steps: int
    wall_time_s: float
    config: SqueezeConfig = field(default_factory=SqueezeConfig)

    @property
    def forces(self) -> tuple[DirectionResult, ...]:
        return tuple(d for d in self.directions if d.kind == "force")

    def direction(self, name: str, kind: Kind = "force") -> DirectionResult:
        """The result of direction `name` ("+x", ...) of `kind`."""
        for d in self.directions:
            if d.direction == name and d.kind == kind:
                return d
        valid = [f"{d.kind} {d.direction}" for d in self.directions]
        raise InvalidInputError(f"no {kind} direction {name!r}; valid: {valid}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (the plan's `squeeze.<mode>` entry)."""
        c = self.config
        return {
            "mode": self.mode,
            "passed": self.passed,
            "strict_passed": self.strict_passed,
            "torque_passed": self.torque_passed,
            "torque_strict_passed": self.torque_strict_passed,
            "directions": [d.to_dict() for d in self.directions],
            "mass_kg": self.mass_kg,
            "force_n": self.force_n,
            "torque_nm": self.torque_nm,
            "settle": {
                "translation_m": self.settle_translation_m,
                "rotation_deg": self.settle_rotation_deg,
                "contacts": self.settle_contacts,
                "max_penetration_m": self.settle_max_penetration_m,
                "servo_targets": list(self.servo_targets),
                "squeeze": self.squeeze.to_dict(),
            },
            "sim_time_s": self.sim_time_s,
            "steps": self.steps,
            "wall_time_s": self.wall_time_s,
            "config": {
                "density": c.density,
                "mu": c.mu if self.mode == "frictional" else 0.0,
                "squeeze": c.squeeze,
                "margin_rad": c.margin_rad,
                "grip": {
                    "factor": c.grip_factor,
                    "min_n": c.grip_min_n,
                    "max_n": c.grip_max_n,
                    "cone_fraction": c.cone_fraction,
                    "torque_fraction": c.torque_fraction,
                    "contact_margin_m": c.contact_margin_m,
                    "balance_tol": c.balance_tol,
                },
                "settle_s": c.settle_s,
                "push_s": c.push_s,
                "solver": {
                    "impratio": c.impratio,
                    "noslip_iterations": c.noslip_iterations,
                    "hand_solref": None if c.hand_solref is None else list(c.hand_solref),
                    "hand_solimp": None if c.hand_solimp is None else list(c.hand_solimp),
                },
                "thresholds": {
                    "translation_m": c.max_translation_m,
                    "rotation_deg": c.max_rotation_deg,
                    "strict_translation_m": c.strict_translation_m,
                    "strict_rotation_deg": c.strict_rotation_deg,
                },
            },
        }


def rotation_angle_deg(wxyz_a: ArrayLike, wxyz_b: ArrayLike) -> float:
    """Angle [deg] of the rotation taking orientation `a` to `b` (unit quaternions, wxyz)."""
    a = np.asarray(wxyz_a, dtype=float)
    b = np.asarray(wxyz_b, dtype=float)
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    dot = min(1.0, abs(float(a @ b)))
    return float(np.degrees(2.0 * np.arccos(dot)))


def squeeze_test(
    mesh: MeshLike,
    joints: ArrayLike,
    palm_pos: ArrayLike,
    palm_wxyz: ArrayLike,
    *,
    mode: ContactMode = "frictional",
    config: SqueezeConfig | None = None,
    cache_dir: str | Path | None = None,
    squeeze_joints: ArrayLike | None = None,
    on_frame: FrameCallback | None = None,
    frame_every: int = 1,
) -> SqueezeResult:
    """Squeeze-validate a hand pose on an object (see the module docstring).

    Args:
        mesh: The object in its own frame [m]; ideally the centre-of-mass frame of an
            `ObjectMesh` (pass `(mesh.vertices, mesh.faces)`).
        joints: (9,) contact joint angles [rad], `JOINT_NAMES` order.
        palm_pos: (3,) palm position in the object's frame [m].
        palm_wxyz: (4,) palm orientation in the object's frame.
        mode: "frictionless" or "frictional".
        config: Parameters (defaults: `SqueezeConfig()`).
        cache_dir: CoACD cache folder.
        squeeze_joints: (9,) servo targets of the squeeze [rad]; None: `squeeze_pose`
            (balanced forces, or the uniform margin `config.margin_rad`).
        on_frame, frame_every: See `squeeze_scene` (a recording of the run).
    """
    cfg = SqueezeConfig() if config is None else config
    start = time.perf_counter()
    model, info = build_scene(
        mesh,
        base="fixed",
        contact=mode,
        mu=cfg.mu,
        density=cfg.density,
        object_pos=(0.0, 0.0, 0.0),
        object_wxyz=(1.0, 0.0, 0.0, 0.0),
        palm_pos=palm_pos,
        palm_wxyz=palm_wxyz,
        gravity=False,
        cache_dir=cache_dir,
    )
    radius = cfg.torque_radius
    if radius is None:
        radius = _max_radius(model, info)
    return squeeze_scene(
        model,
        info,
        joints,
        config=cfg,
        torque_radius=radius,
        started=start,
        squeeze_joints=squeeze_joints,
        on_frame=on_frame,
        frame_every=frame_every,
    )


def _max_radius(model: mujoco.MjModel, info: SceneInfo) -> float:
    """Largest distance from the object's centre of mass to its collision vertices [m]."""
    com = model.body_ipos[info.object_body_id]
    best = 0.0
    for g in info.object_geom_ids:
        mesh_id = model.geom_dataid[g]
        start, count = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
        local = model.mesh_vert[start : start + count].astype(float)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        pts = local @ rot.reshape(3, 3).T + model.geom_pos[g]
        best = max(best, float(np.max(np.linalg.norm(pts - com, axis=1))))
    return best


def protocol_model(
    model: mujoco.MjModel, hand_geoms: Sequence[int], config: SqueezeConfig | None = None
) -> mujoco.MjModel:
    """A copy of a scene with the protocol's contact solver (`model` is left as it is).

    Sets `impratio` and `noslip_iterations` and, on the geoms `hand_geoms` (a scene's
    `SceneInfo.hand_geom_ids`), solref and the first three solimp numbers (see
    `SqueezeConfig`). MuJoCo averages a contact's solref and solimp over its two geoms
    (equal `solmix`), so hand-object contacts get the mean of these and the object's
    parameters, as in the protocol.
    """
    cfg = SqueezeConfig() if config is None else config
    out = copy.deepcopy(model)
    out.opt.impratio = cfg.impratio
    out.opt.noslip_iterations = int(cfg.noslip_iterations)
    hand = np.asarray(hand_geoms, dtype=int)
    if hand.ndim != 1 or np.any(hand < 0) or np.any(hand >= model.ngeom):
        raise InvalidInputError(f"hand_geoms must be geom ids of the model, got {hand_geoms}")
    if cfg.hand_solref is not None:
        out.geom_solref[hand] = np.asarray(cfg.hand_solref, dtype=float)
    if cfg.hand_solimp is not None:
        out.geom_solimp[hand, :3] = np.asarray(cfg.hand_solimp, dtype=float)
    return out


def squeeze_scene(
    model: mujoco.MjModel,
    info: SceneInfo,
    joints: ArrayLike,
    *,
    config: SqueezeConfig | None = None,
    torque_radius: float | None = None,
    started: float | None = None,
    squeeze_joints: ArrayLike | None = None,
    on_frame: FrameCallback | None = None,
    frame_every: int = 1,
) -> SqueezeResult:
    """The squeeze test on a scene already built (palm fixed, gravity off).

    The object starts at the scene's `qpos0` pose (its `object_pos`, `object_wxyz`)
    and the hand at `joints`. `torque_radius` overrides `config.torque_radius`; one of
    them is needed when `config.torques`. `squeeze_joints` (9,) are the servo targets of
    the squeeze (default: `squeeze_pose`), clipped to the actuators' ranges. The
    simulation runs on `protocol_model(model, info.hand_geom_ids, config)`; `model`
    itself is not changed.

    `on_frame(phase, time_s, model, data)`, if given, is called on the state of the
    run: at the start of each phase ("squeeze", then "push +x" ... for the forces and
    "twist +x" ... for the torques), every `frame_every` steps and at its end (a
    recording, e.g. the viewer's playback; it must not change `data`).
    """
    cfg = SqueezeConfig() if config is None else config
    t0 = time.perf_counter() if started is None else started
    q = finite_array(joints, "joints", ndim=1)
    if q.shape != (len(JOINT_NAMES),):
        raise InvalidInputError(f"joints must have shape (9,), got {q.shape}")
    given = None
    if squeeze_joints is not None:
        given = finite_array(squeeze_joints, "squeeze_joints", ndim=1)
        if given.shape != q.shape:
            raise InvalidInputError(f"squeeze_joints must have shape (9,), got {given.shape}")
    if info.base != "fixed":
        raise InvalidInputError("the squeeze test needs a scene with a fixed hand base")
    if np.any(model.opt.gravity != 0):
        raise InvalidInputError("the squeeze test needs a scene without gravity")
    radius = cfg.torque_radius if torque_radius is None else torque_radius
    if cfg.torques and (radius is None or not radius > 0):
        raise InvalidInputError("torque disturbances need a torque_radius > 0")
    every = int(frame_every)
    if every < 1:
        raise InvalidInputError(f"frame_every must be >= 1, got {frame_every}")

    model = protocol_model(model, info.hand_geom_ids, cfg)
    if given is None:
        pose = squeeze_pose(model, info, q, config=cfg)
    else:
        pose = SqueezePose("given", _clip_targets(model, given))
    body = info.object_body_id
    adr = info.object_qpos_adr
    hand_adr = np.asarray(info.hand_qpos_adr)
    mass = float(model.body_subtreemass[body])
    force = mass * GRAVITY
    torque = force * float(radius) if cfg.torques and radius is not None else 0.0
    dt = float(model.opt.timestep)
    settle_steps = round(cfg.settle_s / dt)
    push_steps = max(1, round(cfg.push_s / dt))

    data = mujoco.MjData(model)
    data.qpos[hand_adr] = q
    data.ctrl[:] = _servo_targets(model, np.asarray(pose.targets))
    mujoco.mj_forward(model, data)
    pos0 = _com(model, data, body, adr)
    quat0 = data.qpos[adr + 3 : adr + 7].copy()
    if on_frame is not None:
        on_frame("squeeze", 0.0, model, data)
    for step in range(1, settle_steps + 1):
        mujoco.mj_step(model, data)
        if on_frame is not None and (step % every == 0 or step == settle_steps):
            on_frame("squeeze", step * dt, model, data)
    settled_pos = _com(model, data, body, adr)
    settled_quat = data.qpos[adr + 3 : adr + 7].copy()
    probe = mujoco.MjData(model)
    mujoco.mj_copyData(probe, model, data)
    contacts = hand_object_contacts(model, probe, info)
    penetration = max([0.0] + [-c.dist for c in contacts])

    runs: list[tuple[str, Kind, NDArray[np.float64], float]] = [
        (name, "force", np.array(axis), force) for name, axis in AXES
    ]
    if cfg.torques:
        runs += [(name, "torque", np.array(axis), torque) for name, axis in AXES]

    def push(run: tuple[str, Kind, NDArray[np.float64], float]) -> DirectionResult:
        """One direction from the settled state, in its own MjData (runs are independent)."""
        name, kind, axis, magnitude = run
        work = mujoco.MjData(model)
        mujoco.mj_copyData(work, model, data)
        work.xfrc_applied[:] = 0.0
        if kind == "force":
            work.xfrc_applied[body, :3] = magnitude * axis
        else:
            work.xfrc_applied[body, 3:] = magnitude * axis
        phase = f"{'push' if kind == 'force' else 'twist'} {name}"
        if on_frame is not None:
            on_frame(phase, 0.0, model, work)
        moved = turned = from_start = turned_from_start = 0.0
        shift = angle = 0.0
        for step in range(1, push_steps + 1):
            mujoco.mj_step(model, work)
            if on_frame is not None and (step % every == 0 or step == push_steps):
                on_frame(phase, step * dt, model, work)
            if step % SAMPLE_EVERY == 0 or step == push_steps:
                com, quat = _com(model, work, body, adr), work.qpos[adr + 3 : adr + 7]
                shift = float(np.linalg.norm(com - settled_pos))
                angle = rotation_angle_deg(settled_quat, quat)
                moved, turned = max(moved, shift), max(turned, angle)
                from_start = max(from_start, float(np.linalg.norm(com - pos0)))
                turned_from_start = max(turned_from_start, rotation_angle_deg(quat0, quat))
        worst_shift, worst_turn = max(moved, from_start), max(turned, turned_from_start)
        end_pos, end_quat = work.qpos[adr : adr + 3], work.qpos[adr + 3 : adr + 7]
        return DirectionResult(
            direction=name,
            kind=kind,
            magnitude=float(magnitude),
            translation_m=shift,
            rotation_deg=angle,
            max_translation_m=moved,
            max_rotation_deg=turned,
            start_translation_m=from_start,
            start_rotation_deg=turned_from_start,
            passed=bool(worst_shift < cfg.max_translation_m and worst_turn < cfg.max_rotation_deg),
            strict_passed=bool(
                worst_shift < cfg.strict_translation_m and worst_turn < cfg.strict_rotation_deg
            ),
            object_pos=(float(end_pos[0]), float(end_pos[1]), float(end_pos[2])),
            object_wxyz=(
                float(end_quat[0]),
                float(end_quat[1]),
                float(end_quat[2]),
                float(end_quat[3]),
            ),
        )

    if on_frame is None and PUSH_THREADS > 1:
        # mj_step releases the GIL: the independent pushes share the cores (same numbers:
        # each run has its own MjData and the model is read only).
        with ThreadPoolExecutor(max_workers=PUSH_THREADS) as pool:
            results = list(pool.map(push, runs))
    else:  # recorded frames come in the protocol's order
        results = [push(run) for run in runs]
    forces = [r for r in results if r.kind == "force"]
    torques = [r for r in results if r.kind == "torque"]
    return SqueezeResult(
        mode=info.contact,
        passed=all(r.passed for r in forces),
        strict_passed=all(r.strict_passed for r in forces),
        torque_passed=all(r.passed for r in torques),
        torque_strict_passed=all(r.strict_passed for r in torques),
        directions=tuple(results),
        mass_kg=mass,
        force_n=force,
        torque_nm=torque,
        settle_translation_m=float(np.linalg.norm(settled_pos - pos0)),
        settle_rotation_deg=rotation_angle_deg(quat0, settled_quat),
        settle_contacts=len(contacts),
        settle_max_penetration_m=float(penetration),
        servo_targets=tuple(float(t) for t in data.ctrl[_actuator_ids(model)]),
        squeeze=pose,
        sim_time_s=(settle_steps + push_steps * len(runs)) * dt,
        steps=settle_steps + push_steps * len(runs),
        wall_time_s=time.perf_counter() - t0,
        config=cfg,
    )


def _com(model: mujoco.MjModel, data: mujoco.MjData, body: int, adr: int) -> NDArray[np.float64]:
    """(3,) the object's centre of mass from its free-joint `qpos` (`xipos` lags a step)."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, data.qpos[adr + 3 : adr + 7])
    return np.asarray(data.qpos[adr : adr + 3] + rot.reshape(3, 3) @ model.body_ipos[body])


def _actuator_ids(model: mujoco.MjModel) -> list[int]:
    """Ids of the hand's actuators in `JOINT_NAMES` order."""
    from planner.hand.model import ACTUATOR_NAMES

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATOR_NAMES]
    if min(ids) < 0 or model.nu != len(ids):
        raise InvalidInputError(f"scene must have exactly the actuators {ACTUATOR_NAMES}")
    return ids


def _servo_targets(model: mujoco.MjModel, target: NDArray[np.float64]) -> NDArray[np.float64]:
    """`target` (9,) in actuator order, clipped to the actuators' ctrlrange."""
    ids = _actuator_ids(model)
    ctrl = np.zeros(model.nu)
    lo, hi = model.actuator_ctrlrange[ids].T
    ctrl[ids] = np.clip(target, lo, hi)
    return ctrl


def _clip_targets(model: mujoco.MjModel, target: NDArray[np.float64]) -> tuple[float, ...]:
    """`target` (9,) clipped to the actuators' ctrlrange, `JOINT_NAMES` order."""
    lo, hi = model.actuator_ctrlrange[_actuator_ids(model)].T
    return tuple(float(t) for t in np.clip(target, lo, hi))


# Weights of the balanced squeeze's QP (forces in units of the grip; the zero net
# wrench is a constraint): reaching the grip on every finger contact first, then small
# forces and little tangential force (so the normal forces settle at the grip and the
# forces lie along the normals where the balance allows).
_W_GRIP = 1e4
_W_NORMAL = 1.0
_W_TANGENT = 1.0
_INF = 1e30
_SIDES = 8  # sides of the pyramid that stands for a friction cone
_EQUALITY = 5  # daqp's sense of an equality constraint


@dataclass(frozen=True)
class _Touch:
    """One hand geom touching the object at the planned pose (MuJoCo's contacts between
    it and the object's convex parts merged: mean point, mean normal; a fingertip on the
    seam of two parts is one contact, not two)."""

    geom: int
    body: int
    position: NDArray[np.float64]
    normal: NDArray[np.float64]
    dist: float
    mu: float


def _touches(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo, margin: float
) -> list[_Touch]:
    """Hand-object contacts of `data`'s pose within `margin` [m], one per hand geom, in
    MuJoCo's order. The hand geoms' margins are raised to `margin` for
    the collision pass and restored."""
    hand_ids = np.asarray(info.hand_geom_ids, dtype=int)
    saved = model.geom_margin[hand_ids].copy()
    model.geom_margin[hand_ids] = np.maximum(saved, margin)
    try:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_collision(model, data)
    finally:
        model.geom_margin[hand_ids] = saved
    hand = set(int(g) for g in hand_ids)
    parts = set(info.object_geom_ids)
    groups: dict[int, list[Any]] = {}
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if c.dist > margin:
            continue
        # MuJoCo's frame normal points from geom1 to geom2; ours from the object out.
        if g1 in hand and g2 in parts:
            key, normal = g1, -c.frame[:3]
        elif g2 in hand and g1 in parts:
            key, normal = g2, c.frame[:3].copy()
        else:
            continue
        mu = float(c.friction[0]) if c.dim >= 3 else 0.0
        groups.setdefault(key, []).append((c.pos.copy(), np.asarray(normal), float(c.dist), mu))
    out = []
    for geom, items in groups.items():
        normal = np.sum([n for _, n, _, _ in items], axis=0)
        if np.linalg.norm(normal) < 1e-9:  # opposite normals of one geom: skip it
            continue
        out.append(
            _Touch(
                geom=geom,
                body=int(model.geom_bodyid[geom]),
                position=np.mean([p for p, _, _, _ in items], axis=0),
                normal=normal / np.linalg.norm(normal),
                dist=min(d for _, _, d, _ in items),
                mu=min(m for _, _, _, m in items),
            )
        )
    return out


def _tangents(n: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors orthogonal to the unit vector `n` and to each other."""
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(n)))] = 1.0
    t1 = np.cross(n, axis)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def squeeze_pose(
    model: mujoco.MjModel,
    info: SceneInfo,
    joints: ArrayLike,
    *,
    config: SqueezeConfig | None = None,
) -> SqueezePose:
    """Servo targets of the squeeze for the hand at `joints` and the object at the
    scene's `qpos0` pose (see the module docstring, item 2).

    `config.squeeze` "balanced": contact forces that hold the object with zero net
    wrench and a grip sized from its weight, `q + K^-1 J^T f`; the uniform margin
    `q + margin_rad * CLOSING_DIRECTION` when that fails (`note` says why) or when
    `config.squeeze` is "margin". Targets are clipped to the ctrl range. The contacts are
    read with the hand geoms' margins raised to `config.contact_margin_m` for one
    collision pass (then restored: `model` is left as it was).
    """
    cfg = SqueezeConfig() if config is None else config
    q = finite_array(joints, "joints", ndim=1)
    if q.shape != (len(JOINT_NAMES),):
        raise InvalidInputError(f"joints must have shape (9,), got {q.shape}")
    margin = SqueezePose("margin", _clip_targets(model, q + cfg.margin_rad * CLOSING_DIRECTION))
    if cfg.squeeze == "margin":
        return margin

    def fallback(note: str) -> SqueezePose:
        return SqueezePose("margin", margin.targets, note=f"uniform margin: {note}")

    ids = _actuator_ids(model)
    kp = model.actuator_gainprm[ids, 0].astype(float)
    gear = model.actuator_gear[ids, 0].astype(float)
    servo = (
        np.all(model.actuator_trntype[ids] == mujoco.mjtTrn.mjTRN_JOINT)
        and np.all(kp > 0)
        and np.allclose(model.actuator_biasprm[ids, 1], -kp)
        and np.all(gear > 0)
    )
    if not servo:
        return fallback("the hand's actuators are not position servos on its joints")
    dofs = model.jnt_dofadr[model.actuator_trnid[ids, 0]]

    data = mujoco.MjData(model)
    data.qpos[np.asarray(info.hand_qpos_adr)] = q
    touches = _touches(model, data, info, cfg.contact_margin_m)
    if not touches:
        return fallback(f"no hand-object contact within {cfg.contact_margin_m} m")
    jacobians = []
    jacp = np.zeros((3, model.nv))
    for t in touches:
        mujoco.mj_jac(model, data, jacp, None, t.position, t.body)
        jacobians.append(jacp[:, dofs].copy())
    active = [bool(np.any(np.abs(j) > 1e-9)) for j in jacobians]
    if not any(active):
        return fallback("no contact on a finger")

    body = info.object_body_id
    com = data.xipos[body].copy()
    mass = float(model.body_subtreemass[body])
    frictional = [t.mu for t in touches if t.mu > 0]
    mu_ref = float(np.mean(frictional)) if frictional else 1.0
    grip = float(np.clip(cfg.grip_factor * mass * GRAVITY / mu_ref, cfg.grip_min_n, cfg.grip_max_n))
    radius = max(float(np.mean([np.linalg.norm(t.position - com) for t in touches])), 1e-3)

    # Unknowns, in units of the grip: normal forces a_i, tangential forces b_i (two per
    # frictional contact, in the octagonal pyramid inscribed in the shrunken cone),
    # slacks s_i of the finger contacts' grip (a_i + s_i >= 1).
    n = len(touches)
    cone = [cfg.cone_fraction * t.mu for t in touches]
    b_col: dict[int, int] = {}
    for i in range(n):
        if cone[i] > 0:
            b_col[i] = n + 2 * len(b_col)
    s_col = {i: n + 2 * len(b_col) + k for k, i in enumerate(j for j in range(n) if active[j])}
    nx = n + 2 * len(b_col) + len(s_col)
    to_force = np.zeros((3 * n, nx))  # stacked forces on the object
    for i, t in enumerate(touches):
        to_force[3 * i : 3 * i + 3, i] = -t.normal
        if i in b_col:
            t1, t2 = _tangents(t.normal)
            to_force[3 * i : 3 * i + 3, b_col[i]] = t1
            to_force[3 * i : 3 * i + 3, b_col[i] + 1] = t2
    wrench = np.zeros((6, 3 * n))
    for i, t in enumerate(touches):
        wrench[:3, 3 * i : 3 * i + 3] = np.eye(3)
        wrench[3:, 3 * i : 3 * i + 3] = _skew(t.position - com) / radius
    to_wrench = wrench @ to_force
    to_torque = np.hstack([j.T for j in jacobians]) @ to_force  # (9, nx) joint torques

    weights = np.zeros(nx)
    weights[:n] = _W_NORMAL
    for c in b_col.values():
        weights[c : c + 2] = _W_TANGENT
    for c in s_col.values():
        weights[c] = _W_GRIP
    hessian = 2.0 * np.diag(weights)
    lower = np.zeros(nx)
    upper = np.full(nx, _INF)
    for i in s_col:  # finger contacts; the palm's reactions are not capped
        upper[i] = cfg.grip_max_n / grip
    for c in b_col.values():
        lower[c : c + 2] = -_INF
    for c in s_col.values():
        upper[c] = 1.0
    # Zero net wrench: the independent combinations of the wrench rows (a pinch cannot
    # make a torque about its axis, so that row is 0 and left out).
    _, sv, vt = np.linalg.svd(to_wrench, full_matrices=False)
    rank = int(np.count_nonzero(sv > 1e-9 * max(float(sv[0]), 1.0)))
    rows: list[NDArray[np.float64]] = list(vt[:rank])
    row_lo: list[float] = [0.0] * rank
    row_hi: list[float] = [0.0] * rank
    sense = [_EQUALITY] * rank
    for i, c in b_col.items():
        for k in range(_SIDES):  # b . d_k <= cone cos(pi / sides) a
            angle = 2.0 * np.pi * k / _SIDES
            row = np.zeros(nx)
            row[c], row[c + 1] = np.cos(angle), np.sin(angle)
            row[i] = -cone[i] * np.cos(np.pi / _SIDES)
            rows.append(row)
            row_lo.append(-_INF)
            row_hi.append(0.0)
    for i, c in s_col.items():
        row = np.zeros(nx)
        row[i] = row[c] = 1.0
        rows.append(row)
        row_lo.append(1.0)
        row_hi.append(_INF)
    # Joint torques the servos reach: kp (ctrl - gear q) within the force range and the
    # ctrl range, times the gear.
    lo_ctrl, hi_ctrl = model.actuator_ctrlrange[ids].T
    limit = np.where(
        model.actuator_forcelimited[ids] > 0,
        cfg.torque_fraction * np.max(np.abs(model.actuator_forcerange[ids]), axis=1),
        _INF,
    )
    reach_lo = np.minimum(np.maximum(-limit, kp * (lo_ctrl - gear * q)), 0.0) * gear
    reach_hi = np.maximum(np.minimum(limit, kp * (hi_ctrl - gear * q)), 0.0) * gear
    for k in range(len(ids)):
        if np.any(np.abs(to_torque[k]) > 0):
            rows.append(to_torque[k])
            row_lo.append(reach_lo[k] / grip)
            row_hi.append(reach_hi[k] / grip)
    x, _, flag, _ = daqp.solve(
        np.ascontiguousarray(hessian),
        np.zeros(nx),
        np.ascontiguousarray(np.array(rows).reshape(-1, nx)),
        np.concatenate([upper, row_hi]),
        np.concatenate([lower, row_lo]),
        np.array([0] * nx + sense + [0] * (len(rows) - rank), dtype=np.int32),
    )
    if flag != 1:
        return fallback(f"the force QP failed (daqp exit flag {flag})")
    x = grip * np.asarray(x, dtype=float)
    forces = (to_force @ x).reshape(n, 3)
    normal = x[:n]
    torques = to_torque @ x
    net_f = forces.sum(axis=0)
    net_m = sum(np.cross(t.position - com, f) for t, f in zip(touches, forces, strict=True))
    residual = float(np.linalg.norm(net_f) + np.linalg.norm(net_m) / radius)
    total = float(normal.sum())
    loaded = int(np.count_nonzero(normal >= (1.0 - 1e-3) * cfg.grip_min_n))
    if loaded < 2:
        along = " along the normals (frictionless)" if not b_col else ""
        return fallback(
            f"no balanced contact forces{along} press two contacts with "
            f"{cfg.grip_min_n:.3g} N or more (largest {float(normal.max()):.3g} N of the grip "
            f"{grip:.3g} N)"
        )
    if residual > cfg.balance_tol * grip:
        return fallback(
            f"the forces are not balanced: net wrench {residual:.3g} N for {total:.3g} N of "
            "normal force"
        )
    targets = gear * q + torques / (gear * kp)
    planned = tuple(
        PlannedContact(
            hand_geom=model.geom(t.geom).name,
            hand_body=model.body(t.body).name,
            position=(float(t.position[0]), float(t.position[1]), float(t.position[2])),
            normal=(float(t.normal[0]), float(t.normal[1]), float(t.normal[2])),
            dist=t.dist,
            normal_force_n=float(a),
            force_n=(float(f[0]), float(f[1]), float(f[2])),
        )
        for t, a, f in zip(touches, normal, forces, strict=True)
    )
    return SqueezePose(
        "balanced",
        _clip_targets(model, targets),
        contacts=planned,
        grip_n=grip,
        residual_n=residual,
        torques_nm=tuple(float(v) for v in torques),
    )
