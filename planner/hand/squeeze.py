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
2. Squeeze: the hand starts at the contact joints `q`; the position servos are driven
   to `q + margin_rad * c`, past the contact pose in the closing direction `c` (+1 on
   the flexion joints j2, j3, which curl a finger toward the palm; 0 on the roll j1).
   A blocked servo then presses with `kp * margin_rad` (the model's kp = 2 N m/rad:
   0.2 N m per flexion joint at the default 0.1 rad). A caller with a squeeze pose of
   its own (the protocol's `squeeze_qpos`, e.g. from balanced contact forces,
   `q + K^-1 J^T f`) passes it as `squeeze_joints` instead. The scene runs `settle_s`.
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
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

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

Kind = Literal["force", "torque"]


@dataclass(frozen=True)
class SqueezeConfig:
    """Parameters of the squeeze test.

    Attributes:
        density: Object density [kg/m^3] (mass = density * volume).
        mu: Sliding friction coefficient of the frictional mode.
        margin_rad: How far past the contact joints the flexion servos are driven [rad].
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
    margin_rad: float = 0.1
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
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise InvalidInputError(f"SqueezeConfig.{name} must be > 0, got {value}")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise InvalidInputError(f"SqueezeConfig.mu must be >= 0, got {self.mu}")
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
            },
            "sim_time_s": self.sim_time_s,
            "steps": self.steps,
            "wall_time_s": self.wall_time_s,
            "config": {
                "density": c.density,
                "mu": c.mu if self.mode == "frictional" else 0.0,
                "margin_rad": c.margin_rad,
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
        squeeze_joints: (9,) servo targets of the squeeze [rad]; None drives the
            flexion joints `config.margin_rad` past `joints`.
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
) -> SqueezeResult:
    """The squeeze test on a scene already built (palm fixed, gravity off).

    The object starts at the scene's `qpos0` pose (its `object_pos`, `object_wxyz`)
    and the hand at `joints`. `torque_radius` overrides `config.torque_radius`; one of
    them is needed when `config.torques`. `squeeze_joints` (9,) are the servo targets of
    the squeeze (default `joints + config.margin_rad * CLOSING_DIRECTION`), clipped to
    the actuators' ranges. The simulation runs on
    `protocol_model(model, info.hand_geom_ids, config)`; `model` itself is not changed.
    """
    cfg = SqueezeConfig() if config is None else config
    t0 = time.perf_counter() if started is None else started
    q = finite_array(joints, "joints", ndim=1)
    if q.shape != (len(JOINT_NAMES),):
        raise InvalidInputError(f"joints must have shape (9,), got {q.shape}")
    if squeeze_joints is None:
        target = q + cfg.margin_rad * CLOSING_DIRECTION
    else:
        target = finite_array(squeeze_joints, "squeeze_joints", ndim=1)
        if target.shape != q.shape:
            raise InvalidInputError(f"squeeze_joints must have shape (9,), got {target.shape}")
    if info.base != "fixed":
        raise InvalidInputError("the squeeze test needs a scene with a fixed hand base")
    if np.any(model.opt.gravity != 0):
        raise InvalidInputError("the squeeze test needs a scene without gravity")
    radius = cfg.torque_radius if torque_radius is None else torque_radius
    if cfg.torques and (radius is None or not radius > 0):
        raise InvalidInputError("torque disturbances need a torque_radius > 0")

    model = protocol_model(model, info.hand_geom_ids, cfg)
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
    data.ctrl[:] = _servo_targets(model, target)
    mujoco.mj_forward(model, data)
    pos0 = _com(model, data, body, adr)
    quat0 = data.qpos[adr + 3 : adr + 7].copy()
    for _ in range(settle_steps):
        mujoco.mj_step(model, data)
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
    work = mujoco.MjData(model)
    results = []
    for name, kind, axis, magnitude in runs:
        mujoco.mj_copyData(work, model, data)
        work.xfrc_applied[:] = 0.0
        if kind == "force":
            work.xfrc_applied[body, :3] = magnitude * axis
        else:
            work.xfrc_applied[body, 3:] = magnitude * axis
        moved = turned = from_start = turned_from_start = 0.0
        for step in range(1, push_steps + 1):
            mujoco.mj_step(model, work)
            if step % SAMPLE_EVERY == 0 or step == push_steps:
                com, quat = _com(model, work, body, adr), work.qpos[adr + 3 : adr + 7]
                shift = float(np.linalg.norm(com - settled_pos))
                angle = rotation_angle_deg(settled_quat, quat)
                moved, turned = max(moved, shift), max(turned, angle)
                from_start = max(from_start, float(np.linalg.norm(com - pos0)))
                turned_from_start = max(turned_from_start, rotation_angle_deg(quat0, quat))
        worst_shift, worst_turn = max(moved, from_start), max(turned, turned_from_start)
        results.append(
            DirectionResult(
                direction=name,
                kind=kind,
                magnitude=float(magnitude),
                translation_m=shift,
                rotation_deg=angle,
                max_translation_m=moved,
                max_rotation_deg=turned,
                start_translation_m=from_start,
                start_rotation_deg=turned_from_start,
                passed=bool(
                    worst_shift < cfg.max_translation_m and worst_turn < cfg.max_rotation_deg
                ),
                strict_passed=bool(
                    worst_shift < cfg.strict_translation_m and worst_turn < cfg.strict_rotation_deg
                ),
            )
        )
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
