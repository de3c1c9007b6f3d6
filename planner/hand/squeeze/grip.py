"""The balanced squeeze pose: contact forces from a small QP (zero net wrench, shrunken
friction cones, a grip sized from the weight), servo targets `q + K^-1 tau`."""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.hand.contacts import contact_arrays, merged_normal
from planner.hand.model import JOINT_NAMES
from planner.hand.scene import SceneInfo
from planner.hand.squeeze.config import CLOSING_DIRECTION, GRAVITY, SqueezeConfig
from planner.hand.squeeze.results import PlannedContact, SqueezePose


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
    """Hand-object contacts of `data`'s pose within `margin` [m] (`contact_arrays`),
    one per hand geom in MuJoCo's order: mean point, `merged_normal`, smallest
    distance and friction. Also runs `mj_comPos` (for the contact Jacobians)."""
    arr = contact_arrays(model, data, info, margin=margin)
    mujoco.mj_comPos(model, data)
    out = []
    for geom in dict.fromkeys(arr.hand_geom.tolist()):
        mine = np.flatnonzero(arr.hand_geom == geom)
        out.append(
            _Touch(
                geom=geom,
                body=int(model.geom_bodyid[geom]),
                position=arr.position[mine].mean(axis=0),
                normal=merged_normal(arr.normal[mine], arr.dist[mine]),
                dist=float(arr.dist[mine].min()),
                mu=float(arr.mu[mine].min()),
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


@dataclass(frozen=True)
class _Servos:
    """The hand's position servos: actuator ids, gains, gears and joint dofs (9 each)."""

    ids: list[int]
    kp: NDArray[np.float64]
    gear: NDArray[np.float64]
    dofs: NDArray[np.int64]


def _servos(model: mujoco.MjModel) -> _Servos | None:
    """The hand's actuators if they are position servos on its joints, else None."""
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
        return None
    return _Servos(ids, kp, gear, model.jnt_dofadr[model.actuator_trnid[ids, 0]])


@dataclass(frozen=True)
class _ForceLayout:
    """The force QP's unknowns, in units of the grip: normal forces ``a_i`` (columns
    ``0..n-1``), two tangential forces per frictional contact (``b_col[i]``, in the
    octagonal pyramid inscribed in the shrunken cone), and a slack per finger contact
    (``s_col[i]``: ``a_i + s_i >= 1``), with the maps from them to the stacked forces
    on the object, the object's net wrench and the hand's joint torques."""

    n: int
    nx: int
    cone: list[float]
    b_col: dict[int, int]
    s_col: dict[int, int]
    to_force: NDArray[np.float64]  # (3 n, nx)
    to_wrench: NDArray[np.float64]  # (6, nx), torques divided by the contacts' radius
    to_torque: NDArray[np.float64]  # (9, nx)


def _force_layout(
    touches: list[_Touch],
    jacobians: list[NDArray[np.float64]],
    active: list[bool],
    com: NDArray[np.float64],
    radius: float,
    cone_fraction: float,
) -> _ForceLayout:
    n = len(touches)
    cone = [cone_fraction * t.mu for t in touches]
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
    to_torque = np.hstack([j.T for j in jacobians]) @ to_force  # (9, nx) joint torques
    return _ForceLayout(n, nx, cone, b_col, s_col, to_force, wrench @ to_force, to_torque)


def _solve_forces(
    model: mujoco.MjModel,
    servos: _Servos,
    q: NDArray[np.float64],
    layout: _ForceLayout,
    grip: float,
    cfg: SqueezeConfig,
) -> tuple[NDArray[np.float64], int]:
    """The QP's solution (in units of the grip) and daqp's exit flag: the smallest
    forces, as close to the normals as the balance allows, with zero net wrench, in the
    shrunken cones, each finger contact at the grip, the torques within the servos'
    reach (see the package docstring, item 2)."""
    nx, b_col, s_col = layout.nx, layout.b_col, layout.s_col
    weights = np.zeros(nx)
    weights[: layout.n] = _W_NORMAL
    for c in b_col.values():
        weights[c : c + 2] = _W_TANGENT
    for c in s_col.values():
        weights[c] = _W_GRIP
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
    _, sv, vt = np.linalg.svd(layout.to_wrench, full_matrices=False)
    rank = int(np.count_nonzero(sv > 1e-9 * max(float(sv[0]), 1.0)))
    rows: list[NDArray[np.float64]] = list(vt[:rank])
    row_lo: list[float] = [0.0] * rank
    row_hi: list[float] = [0.0] * rank
    for i, c in b_col.items():
        for k in range(_SIDES):  # b . d_k <= cone cos(pi / sides) a
            angle = 2.0 * np.pi * k / _SIDES
            row = np.zeros(nx)
            row[c], row[c + 1] = np.cos(angle), np.sin(angle)
            row[i] = -layout.cone[i] * np.cos(np.pi / _SIDES)
            rows.append(row)
            row_lo.append(-_INF)
            row_hi.append(0.0)
    for i, c in s_col.items():
        row = np.zeros(nx)
        row[i] = row[c] = 1.0
        rows.append(row)
        row_lo.append(1.0)
        row_hi.append(_INF)
    reach_lo, reach_hi = _torque_reach(model, servos, q, cfg)
    for k in range(len(servos.ids)):
        if np.any(np.abs(layout.to_torque[k]) > 0):
            rows.append(layout.to_torque[k])
            row_lo.append(reach_lo[k] / grip)
            row_hi.append(reach_hi[k] / grip)
    x, _, flag, _ = daqp.solve(
        np.ascontiguousarray(2.0 * np.diag(weights)),
        np.zeros(nx),
        np.ascontiguousarray(np.array(rows).reshape(-1, nx)),
        np.concatenate([upper, row_hi]),
        np.concatenate([lower, row_lo]),
        np.array([0] * nx + [_EQUALITY] * rank + [0] * (len(rows) - rank), dtype=np.int32),
    )
    return np.asarray(x, dtype=float), int(flag)


def _torque_reach(
    model: mujoco.MjModel, servos: _Servos, q: NDArray[np.float64], cfg: SqueezeConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint torques the servos reach at ``q``: ``kp (ctrl - gear q)`` within the force
    range (``cfg.torque_fraction`` of it) and the ctrl range, times the gear."""
    ids, kp, gear = servos.ids, servos.kp, servos.gear
    lo_ctrl, hi_ctrl = model.actuator_ctrlrange[ids].T
    limit = np.where(
        model.actuator_forcelimited[ids] > 0,
        cfg.torque_fraction * np.max(np.abs(model.actuator_forcerange[ids]), axis=1),
        _INF,
    )
    reach_lo = np.minimum(np.maximum(-limit, kp * (lo_ctrl - gear * q)), 0.0) * gear
    reach_hi = np.maximum(np.minimum(limit, kp * (hi_ctrl - gear * q)), 0.0) * gear
    return reach_lo, reach_hi


def _planned_contacts(
    model: mujoco.MjModel,
    touches: list[_Touch],
    normal: NDArray[np.float64],
    forces: NDArray[np.float64],
) -> tuple[PlannedContact, ...]:
    return tuple(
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


def squeeze_pose(
    model: mujoco.MjModel,
    info: SceneInfo,
    joints: ArrayLike,
    *,
    config: SqueezeConfig | None = None,
) -> SqueezePose:
    """Servo targets of the squeeze for the hand at `joints` and the object at the
    scene's `qpos0` pose (see the package docstring, item 2).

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

    servos = _servos(model)
    if servos is None:
        return fallback("the hand's actuators are not position servos on its joints")
    data = mujoco.MjData(model)
    data.qpos[np.asarray(info.hand_qpos_adr)] = q
    touches = _touches(model, data, info, cfg.contact_margin_m)
    if not touches:
        return fallback(f"no hand-object contact within {cfg.contact_margin_m} m")
    jacobians = []
    jacp = np.zeros((3, model.nv))
    for t in touches:
        mujoco.mj_jac(model, data, jacp, None, t.position, t.body)
        jacobians.append(jacp[:, servos.dofs].copy())
    active = [bool(np.any(np.abs(j) > 1e-9)) for j in jacobians]
    if not any(active):
        return fallback("no contact on a finger")

    planned = _balanced_forces(model, data, info, servos, q, touches, jacobians, active, cfg)
    if isinstance(planned, str):
        return fallback(planned)
    normal, forces, torques, grip, residual = planned
    targets = servos.gear * q + torques / (servos.gear * servos.kp)
    return SqueezePose(
        "balanced",
        _clip_targets(model, targets),
        contacts=_planned_contacts(model, touches, normal, forces),
        grip_n=grip,
        residual_n=residual,
        torques_nm=tuple(float(v) for v in torques),
    )


def _balanced_forces(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    servos: _Servos,
    q: NDArray[np.float64],
    touches: list[_Touch],
    jacobians: list[NDArray[np.float64]],
    active: list[bool],
    cfg: SqueezeConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float, float] | str:
    """``(normal forces (n,), forces (n, 3) [N], joint torques [N m], grip [N], net
    wrench [N])`` of the force QP, or why they do not make a balanced squeeze."""
    body = info.object_body_id
    com = data.xipos[body].copy()
    mass = float(model.body_subtreemass[body])
    frictional = [t.mu for t in touches if t.mu > 0]
    mu_ref = float(np.mean(frictional)) if frictional else 1.0
    grip = float(np.clip(cfg.grip_factor * mass * GRAVITY / mu_ref, cfg.grip_min_n, cfg.grip_max_n))
    radius = max(float(np.mean([np.linalg.norm(t.position - com) for t in touches])), 1e-3)
    layout = _force_layout(touches, jacobians, active, com, radius, cfg.cone_fraction)
    x, flag = _solve_forces(model, servos, q, layout, grip, cfg)
    if flag != 1:
        return f"the force QP failed (daqp exit flag {flag})"
    x = grip * x
    n = layout.n
    forces = (layout.to_force @ x).reshape(n, 3)
    normal = x[:n]
    torques = layout.to_torque @ x
    net_f = forces.sum(axis=0)
    net_m = sum(np.cross(t.position - com, f) for t, f in zip(touches, forces, strict=True))
    residual = float(np.linalg.norm(net_f) + np.linalg.norm(net_m) / radius)
    total = float(normal.sum())
    loaded = int(np.count_nonzero(normal >= (1.0 - 1e-3) * cfg.grip_min_n))
    if loaded < 2:
        along = " along the normals (frictionless)" if not layout.b_col else ""
        return (
            f"no balanced contact forces{along} press two contacts with "
            f"{cfg.grip_min_n:.3g} N or more (largest {float(normal.max()):.3g} N of the grip "
            f"{grip:.3g} N)"
        )
    if residual > cfg.balance_tol * grip:
        return (
            f"the forces are not balanced: net wrench {residual:.3g} N for {total:.3g} N of "
            "normal force"
        )
    return normal, forces, torques, grip, residual
