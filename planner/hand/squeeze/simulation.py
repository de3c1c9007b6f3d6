"""The squeeze test's simulation: the scene (`scene_squeeze.xml`), the squeeze, the
settle and the pushes."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.hand.contacts import hand_object_contacts
from planner.hand.decompose import MeshLike
from planner.hand.model import JOINT_NAMES
from planner.hand.scene import ContactMode, SceneInfo, build_scene
from planner.hand.squeeze.config import (
    AXES,
    GRAVITY,
    PUSH_THREADS,
    SAMPLE_EVERY,
    FrameCallback,
    Kind,
    SqueezeConfig,
)
from planner.hand.squeeze.grip import (
    _actuator_ids,
    _clip_targets,
    _com,
    _servo_targets,
    squeeze_pose,
)
from planner.hand.squeeze.protocol import SQUEEZE_XML, protocol_model, resolved_config
from planner.hand.squeeze.results import DirectionResult, SqueezePose, SqueezeResult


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
        hand_xml=SQUEEZE_XML,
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


@dataclass(frozen=True)
class _Settled:
    """The object's pose before the squeeze (the planned pose) and after the settle."""

    pos0: NDArray[np.float64]
    quat0: NDArray[np.float64]
    pos: NDArray[np.float64]
    quat: NDArray[np.float64]


@dataclass(frozen=True)
class _Push:
    """One disturbance: its name, kind, unit axis and magnitude [N or N m]."""

    name: str
    kind: Kind
    axis: NDArray[np.float64]
    magnitude: float


def _checked_inputs(
    model: mujoco.MjModel,
    info: SceneInfo,
    joints: ArrayLike,
    squeeze_joints: ArrayLike | None,
    radius: float | None,
    cfg: SqueezeConfig,
    frame_every: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, int]:
    """``(q, given squeeze targets or None, frame_every)``, validated."""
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
    if cfg.torques and (radius is None or not radius > 0):
        raise InvalidInputError("torque disturbances need a torque_radius > 0")
    every = int(frame_every)
    if every < 1:
        raise InvalidInputError(f"frame_every must be >= 1, got {frame_every}")
    return q, given, every


def _push(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    settled: _Settled,
    run: _Push,
    cfg: SqueezeConfig,
    on_frame: FrameCallback | None,
    every: int,
) -> DirectionResult:
    """One direction from the settled state ``data``, in its own MjData (the runs are
    independent; ``model`` is only read)."""
    body, adr = info.object_body_id, info.object_qpos_adr
    dt = float(model.opt.timestep)
    push_steps = max(1, round(cfg.push_s / dt))
    work = mujoco.MjData(model)
    mujoco.mj_copyData(work, model, data)
    work.xfrc_applied[:] = 0.0
    if run.kind == "force":
        work.xfrc_applied[body, :3] = run.magnitude * run.axis
    else:
        work.xfrc_applied[body, 3:] = run.magnitude * run.axis
    phase = f"{'push' if run.kind == 'force' else 'twist'} {run.name}"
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
            shift = float(np.linalg.norm(com - settled.pos))
            angle = rotation_angle_deg(settled.quat, quat)
            moved, turned = max(moved, shift), max(turned, angle)
            from_start = max(from_start, float(np.linalg.norm(com - settled.pos0)))
            turned_from_start = max(turned_from_start, rotation_angle_deg(settled.quat0, quat))
    worst_shift, worst_turn = max(moved, from_start), max(turned, turned_from_start)
    end_pos, end_quat = work.qpos[adr : adr + 3], work.qpos[adr + 3 : adr + 7]
    return DirectionResult(
        direction=run.name,
        kind=run.kind,
        magnitude=float(run.magnitude),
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
        object_wxyz=tuple(float(v) for v in end_quat),  # type: ignore[arg-type]
    )


def _settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    cfg: SqueezeConfig,
    on_frame: FrameCallback | None,
    every: int,
) -> _Settled:
    """Run the squeeze's settle on ``data`` (forwarded at the planned pose)."""
    body, adr = info.object_body_id, info.object_qpos_adr
    dt = float(model.opt.timestep)
    settle_steps = round(cfg.settle_s / dt)
    pos0 = _com(model, data, body, adr)
    quat0 = data.qpos[adr + 3 : adr + 7].copy()
    if on_frame is not None:
        on_frame("squeeze", 0.0, model, data)
    for step in range(1, settle_steps + 1):
        mujoco.mj_step(model, data)
        if on_frame is not None and (step % every == 0 or step == settle_steps):
            on_frame("squeeze", step * dt, model, data)
    return _Settled(pos0, quat0, _com(model, data, body, adr), data.qpos[adr + 3 : adr + 7].copy())


def _run_pushes(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    settled: _Settled,
    runs: list[_Push],
    cfg: SqueezeConfig,
    on_frame: FrameCallback | None,
    every: int,
) -> list[DirectionResult]:
    """Every disturbance from the settled state ``data``, in the order of ``runs``."""

    def push(run: _Push) -> DirectionResult:
        return _push(model, data, info, settled, run, cfg, on_frame, every)

    if on_frame is None and PUSH_THREADS > 1:
        # mj_step releases the GIL: the independent pushes share the cores (same numbers:
        # each run has its own MjData and the model is read only).
        with ThreadPoolExecutor(max_workers=PUSH_THREADS) as pool:
            return list(pool.map(push, runs))
    return [push(run) for run in runs]  # recorded frames come in the protocol's order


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
    cfg = resolved_config(config)
    t0 = time.perf_counter() if started is None else started
    radius = cfg.torque_radius if torque_radius is None else torque_radius
    q, given, every = _checked_inputs(model, info, joints, squeeze_joints, radius, cfg, frame_every)
    model = protocol_model(model, info.hand_geom_ids, cfg)
    if given is None:
        pose = squeeze_pose(model, info, q, config=cfg)
    else:
        pose = SqueezePose("given", _clip_targets(model, given))
    mass = float(model.body_subtreemass[info.object_body_id])
    force = mass * GRAVITY
    torque = force * float(radius) if cfg.torques and radius is not None else 0.0
    dt = float(model.opt.timestep)
    settle_steps = round(cfg.settle_s / dt)
    push_steps = max(1, round(cfg.push_s / dt))

    data = mujoco.MjData(model)
    data.qpos[np.asarray(info.hand_qpos_adr)] = q
    data.ctrl[:] = _servo_targets(model, np.asarray(pose.targets))
    mujoco.mj_forward(model, data)
    settled = _settle(model, data, info, cfg, on_frame, every)
    probe = mujoco.MjData(model)
    mujoco.mj_copyData(probe, model, data)
    contacts = hand_object_contacts(model, probe, info)
    penetration = max([0.0] + [-c.dist for c in contacts])

    runs = [_Push(name, "force", np.array(axis), force) for name, axis in AXES]
    if cfg.torques:
        runs += [_Push(name, "torque", np.array(axis), torque) for name, axis in AXES]
    results = _run_pushes(model, data, info, settled, runs, cfg, on_frame, every)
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
        settle_translation_m=float(np.linalg.norm(settled.pos - settled.pos0)),
        settle_rotation_deg=rotation_angle_deg(settled.quat0, settled.quat),
        settle_contacts=len(contacts),
        settle_max_penetration_m=float(penetration),
        servo_targets=tuple(float(t) for t in data.ctrl[_actuator_ids(model)]),
        squeeze=pose,
        sim_time_s=(settle_steps + push_steps * len(runs)) * dt,
        steps=settle_steps + push_steps * len(runs),
        wall_time_s=time.perf_counter() - t0,
        config=cfg,
    )
