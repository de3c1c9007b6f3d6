"""The balanced squeeze (`squeeze_pose`): contact forces with zero net wrench on the
object, sized from its weight, and the servo targets `q + K^-1 J^T f` that produce them.

The grasps are built here: each fingertip's centre is put (by least squares on the
finger's three joints) at the point where its sphere presses 0.3 mm into the object,
so the contacts, their normals and the expected forces are known: an antipodal pinch
of a ball between f1 and the thumb along x, and a cylinder (axis along y) held by the
three fingertips at +-x, the thumb opposing the two fingers.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
from scipy.optimize import least_squares

from planner.hand import build_scene, keyframe, load_hand_model
from planner.hand.model import JOINT_NAMES, LINK_HALF_WIDTH
from planner.hand.squeeze import (
    CLOSING_DIRECTION,
    GRAVITY,
    SqueezeConfig,
    protocol_model,
    squeeze_pose,
    squeeze_scene,
)

HAND = load_hand_model()
PRESS = 0.0003  # how far each fingertip presses into the object at the planned pose [m]
BALL_R = 0.02
BALL_CENTRE = np.array([0.0, 0.012, 0.08])  # between f1 (y = 0.024) and the thumb (y = 0)
CYL_R, CYL_LENGTH, CYL_HEIGHT = 0.025, 0.11, 0.1
ABOUT_X = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # cylinder axis z -> -y
OPEN = np.array([0.0, -0.2, 0.1])  # an open finger, far from the objects here


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("balanced_cache")


def tip_joints(finger: str, centre: np.ndarray) -> np.ndarray:
    """(3,) joints of `finger` that put its fingertip sphere's centre at `centre` [m]
    (palm frame = world frame)."""
    data = mujoco.MjData(HAND)
    adr = [HAND.jnt_qposadr[HAND.joint(f"{finger}_j{k}").id] for k in (1, 2, 3)]
    tip = HAND.geom(f"{finger}_tip_collision").id
    lo, hi = HAND.jnt_range[[HAND.joint(f"{finger}_j{k}").id for k in (1, 2, 3)]].T

    def residual(x: np.ndarray) -> np.ndarray:
        data.qpos[adr] = x
        mujoco.mj_kinematics(HAND, data)
        return data.geom_xpos[tip] - centre

    sol = least_squares(residual, [0.0, 0.3, 1.0], bounds=(lo, hi), xtol=1e-15, ftol=1e-15)
    assert np.linalg.norm(sol.fun) < 1e-7, (finger, sol.fun)
    return np.asarray(sol.x)


def pinch_joints() -> np.ndarray:
    """f1's and the thumb's tips on the ball at +-x, f2 open."""
    offset = np.array([BALL_R + LINK_HALF_WIDTH - PRESS, 0.0, 0.0])
    return np.concatenate(
        [
            tip_joints("f1", BALL_CENTRE + offset),
            OPEN,
            tip_joints("th", BALL_CENTRE - offset),
        ]
    )


def three_finger_joints() -> np.ndarray:
    """The fingertips on the cylinder's sides at the height of its axis: f1 and f2 at
    +x (y = +-0.024, their own planes), the thumb at -x (y = 0)."""
    side = CYL_R + LINK_HALF_WIDTH - PRESS
    return np.concatenate(
        [
            tip_joints("f1", np.array([side, 0.024, CYL_HEIGHT])),
            tip_joints("f2", np.array([side, -0.024, CYL_HEIGHT])),
            tip_joints("th", np.array([-side, 0.0, CYL_HEIGHT])),
        ]
    )


def ball_scene(density: float, cache: Path, contact: str = "frictional"):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=BALL_R)
    return build_scene(
        ball,
        object_pos=BALL_CENTRE,
        contact=contact,  # type: ignore[arg-type]
        density=density,
        gravity=False,
        cache_dir=cache,
    )


def cylinder_scene(mass: float, mu: float, cache: Path, contact: str = "frictional"):
    cylinder = trimesh.creation.cylinder(radius=CYL_R, height=CYL_LENGTH, sections=64)
    # Half a section about the axis: a face, not an edge, at +-x where the tips touch.
    cylinder.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 64, [0, 0, 1]))
    density = mass / cylinder.volume
    model, info = build_scene(
        cylinder,
        object_pos=(0.0, 0.0, CYL_HEIGHT),
        object_wxyz=ABOUT_X,
        contact=contact,  # type: ignore[arg-type]
        mu=mu,
        density=density,
        gravity=False,
        cache_dir=cache,
    )
    assert info.object_mass == pytest.approx(mass)
    return model, info, density


def settled_forces(
    model: mujoco.MjModel, info, joints: np.ndarray, targets, settle_s: float = 0.5
) -> dict[str, np.ndarray]:
    """World force [N] of each hand geom on the object after `settle_s` of the servos
    driven to `targets` (the protocol's solver), from MuJoCo's contact forces."""
    from planner.hand.squeeze.grip import _servo_targets

    sim = protocol_model(model, info.hand_geom_ids)
    data = mujoco.MjData(sim)
    data.qpos[np.asarray(info.hand_qpos_adr)] = joints
    data.ctrl[:] = _servo_targets(sim, np.asarray(targets))
    for _ in range(round(settle_s / sim.opt.timestep)):
        mujoco.mj_step(sim, data)
    parts = set(info.object_geom_ids)
    out: dict[str, np.ndarray] = {}
    f6 = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        if c.geom1 in parts:
            hand, sign = int(c.geom2), -1.0  # MuJoCo's force acts on geom2
        elif c.geom2 in parts:
            hand, sign = int(c.geom1), 1.0
        else:
            continue
        mujoco.mj_contactForce(sim, data, k, f6)
        name = sim.geom(hand).name
        out[name] = out.get(name, np.zeros(3)) + sign * c.frame.reshape(3, 3).T @ f6[:3]
    return out


def test_antipodal_pinch_forces_are_equal_and_opposite(cache: Path) -> None:
    """f1 and the thumb pinch a ball along x: the planned forces are equal, opposite and
    along the normals at the grip m g / mu, and the servos' targets produce them in
    MuJoCo. The uniform margin presses 5 times harder, 6 % off the normal, and the
    pushes then turn the ball 90 degrees and more."""
    density = 2000.0
    model, info = ball_scene(density, cache)
    joints = pinch_joints()
    cfg = SqueezeConfig(density=density)
    pose = squeeze_pose(protocol_model(model, info.hand_geom_ids, cfg), info, joints, config=cfg)
    assert pose.method == "balanced" and pose.note == ""
    assert pose.grip_n == pytest.approx(info.object_mass * GRAVITY / 0.6)
    assert pose.grip_n > cfg.grip_min_n  # the weight sets it, not the floor
    by_geom = {c.hand_geom: c for c in pose.contacts}
    assert set(by_geom) == {"f1_tip_collision", "th_tip_collision"}
    f1, th = by_geom["f1_tip_collision"], by_geom["th_tip_collision"]
    np.testing.assert_allclose(f1.normal, [1.0, 0.0, 0.0], atol=0.02)  # the ball's +x side
    np.testing.assert_allclose(th.normal, [-1.0, 0.0, 0.0], atol=0.02)
    for c in (f1, th):
        assert c.normal_force_n == pytest.approx(pose.grip_n, rel=1e-3)
        along = -c.normal_force_n * np.array(c.normal)
        np.testing.assert_allclose(c.force_n, along, atol=1e-5 * pose.grip_n)
    np.testing.assert_allclose(f1.force_n, -np.array(th.force_n), atol=1e-6)
    assert pose.residual_n < 1e-6
    # f2 is not touched: its servos hold where it is.
    np.testing.assert_allclose(pose.targets[3:6], joints[3:6], atol=1e-9)

    measured = settled_forces(model, info, joints, pose.targets)
    assert set(measured) == set(by_geom)
    for name, c in by_geom.items():  # what the servos press with is what was planned
        np.testing.assert_allclose(measured[name], c.force_n, atol=0.06 * pose.grip_n)
    margin = squeeze_pose(model, info, joints, config=SqueezeConfig(squeeze="margin"))
    pressed = settled_forces(model, info, joints, margin.targets)["f1_tip_collision"]
    assert np.linalg.norm(pressed) > 4 * pose.grip_n and abs(pressed[1]) > 0.05 * pressed[0]

    quick = SqueezeConfig(density=density, torques=False)
    held = squeeze_scene(model, info, joints, config=quick)
    assert held.squeeze.method == "balanced" and held.passed and held.strict_passed
    assert held.settle_translation_m < 1e-4
    uniform = SqueezeConfig(density=density, torques=False, squeeze="margin")
    spun = squeeze_scene(model, info, joints, config=uniform)
    assert not spun.passed and max(d.start_rotation_deg for d in spun.forces) > 45


def test_heavier_object_gets_proportionally_larger_grip(cache: Path) -> None:
    """Three times the mass: three times the grip, the planned forces, the torques and
    the servo offsets, and (within 4 %) the forces MuJoCo then measures. A light ball
    gets the floor `grip_min_n`."""
    joints = pinch_joints()
    poses, measured = [], []
    for density in (2000.0, 6000.0):
        model, info = ball_scene(density, cache)
        cfg = SqueezeConfig(density=density)
        pose = squeeze_pose(model, info, joints, config=cfg)
        assert pose.method == "balanced"
        poses.append(pose)
        forces = settled_forces(model, info, joints, pose.targets)
        measured.append(np.array([np.linalg.norm(f) for f in forces.values()]))
    light, heavy = poses
    assert heavy.grip_n / light.grip_n == pytest.approx(3.0, rel=1e-9)
    for a, b in zip(light.contacts, heavy.contacts, strict=True):
        assert b.normal_force_n / a.normal_force_n == pytest.approx(3.0, rel=1e-3)
    np.testing.assert_allclose(heavy.torques_nm, 3.0 * np.array(light.torques_nm), atol=1e-6)
    offsets = np.array(light.targets) - joints, np.array(heavy.targets) - joints
    np.testing.assert_allclose(offsets[1], 3.0 * offsets[0], atol=1e-6)
    np.testing.assert_allclose(measured[1] / measured[0], 3.0, rtol=0.04)

    model, info = ball_scene(200.0, cache)  # 6.7 g: m g / mu = 0.11 N
    floor = squeeze_pose(model, info, joints, config=SqueezeConfig(density=200.0))
    assert floor.grip_n == SqueezeConfig().grip_min_n == 1.0
    assert [c.normal_force_n for c in floor.contacts] == pytest.approx([1.0, 1.0], rel=1e-3)


@pytest.mark.parametrize(("mass", "mu"), [(0.3, 0.3), (0.5, 0.6)])
def test_heavy_cylinder_held_by_three_fingers(mass: float, mu: float, cache: Path) -> None:
    """A 0.3 kg cylinder (mu 0.3) or a 0.5 kg one (mu 0.6) between the fingertips: the
    uniform margin's 0.2 N m per joint (about 2 N per finger, 4 N on the thumb) lets it
    be pulled out (+z; also +-y, along its axis, at mu 0.3); the balanced squeeze (m g /
    mu per finger, twice that on the thumb, up to the 15 N cap) holds it, the 0.3 kg one
    within the strict thresholds (the 0.5 kg one turns 6 degrees under +-x, on the
    servos' stiffness)."""
    model, info, density = cylinder_scene(mass, mu, cache)
    joints = three_finger_joints()
    cfg = SqueezeConfig(density=density, mu=mu, torques=False)
    held = squeeze_scene(model, info, joints, config=cfg)
    pose = held.squeeze
    assert pose.method == "balanced"
    forces = {c.hand_geom: c.normal_force_n for c in pose.contacts}
    assert set(forces) == {"f1_tip_collision", "f2_tip_collision", "th_tip_collision"}
    finger = min(mass * GRAVITY / mu, cfg.grip_max_n / 2)  # the thumb carries two fingers
    assert forces["f1_tip_collision"] == pytest.approx(finger, rel=0.01)
    assert forces["f2_tip_collision"] == pytest.approx(finger, rel=0.01)
    assert forces["th_tip_collision"] == pytest.approx(2 * finger, rel=0.01)
    assert held.passed, [d.to_dict() for d in held.forces]
    assert held.strict_passed == (mass == 0.3)
    assert held.settle_translation_m < 5e-4

    uniform = SqueezeConfig(density=density, mu=mu, torques=False, squeeze="margin")
    dropped = squeeze_scene(model, info, joints, config=uniform)
    assert dropped.squeeze.method == "margin"
    np.testing.assert_allclose(dropped.servo_targets, joints + 0.1 * CLOSING_DIRECTION)
    assert not dropped.passed
    assert not dropped.direction("+z").passed  # pulled out of the fingertips


def test_frictionless_forces_lie_on_the_normals(cache: Path) -> None:
    """Without friction the planned forces are along the normals (the cone shrinks to its
    axis) and the grip is m g (mu taken as 1)."""
    model, info, density = cylinder_scene(0.3, 0.6, cache, contact="frictionless")
    cfg = SqueezeConfig(density=density)
    pose = squeeze_pose(model, info, three_finger_joints(), config=cfg)
    assert pose.method == "balanced"
    assert pose.grip_n == pytest.approx(0.3 * GRAVITY)
    for c in pose.contacts:
        np.testing.assert_allclose(c.force_n, -c.normal_force_n * np.array(c.normal), atol=1e-9)
    assert sum(c.normal_force_n for c in pose.contacts) == pytest.approx(4 * pose.grip_n, rel=1e-3)


def test_torques_stay_within_the_servos_reach(cache: Path) -> None:
    """A 2 kg cylinder and no force cap: the grip m g / mu = 33 N per finger would need
    more than the servos' 2 N m, so the planned torques stop at `torque_fraction` of it,
    still balanced; the targets stay inside the ctrl range."""
    model, info, density = cylinder_scene(2.0, 0.6, cache)
    cfg = SqueezeConfig(density=density, grip_max_n=1000.0)
    pose = squeeze_pose(model, info, three_finger_joints(), config=cfg)
    assert pose.method == "balanced" and pose.grip_n == pytest.approx(2.0 * GRAVITY / 0.6)
    assert np.max(np.abs(pose.torques_nm)) == pytest.approx(0.9 * 2.0, rel=1e-6)
    assert max(c.normal_force_n for c in pose.contacts) < pose.grip_n
    assert pose.residual_n < 1e-3
    lo, hi = model.actuator_ctrlrange.T
    assert np.all(np.array(pose.targets) >= lo) and np.all(np.array(pose.targets) <= hi)


def test_falls_back_to_the_uniform_margin(cache: Path) -> None:
    """No contact to balance (the open hand, the ball far above it): the uniform margin,
    and the result says so; `squeeze="margin"` asks for it."""
    model, info = ball_scene(2000.0, cache)
    open_hand = keyframe(model, "open")
    pose = squeeze_pose(model, info, open_hand)
    assert pose.method == "margin" and "no hand-object contact" in pose.note
    assert pose.contacts == () and pose.grip_n == 0.0
    np.testing.assert_allclose(pose.targets, open_hand + 0.1 * CLOSING_DIRECTION)
    asked = squeeze_pose(model, info, pinch_joints(), config=SqueezeConfig(squeeze="margin"))
    assert asked.method == "margin" and asked.note == ""
    result = squeeze_scene(
        model, info, open_hand, config=SqueezeConfig(push_s=0.1, settle_s=0.05, torques=False)
    )
    entry = result.to_dict()["settle"]["squeeze"]
    assert entry["method"] == "margin" and "no hand-object contact" in entry["note"]
    assert entry["targets"] == list(result.servo_targets)


def test_result_records_the_squeeze_pose(cache: Path) -> None:
    """`to_dict` carries the method, the targets and the planned forces, and the run is
    deterministic: the same numbers twice."""
    model, info = ball_scene(2000.0, cache)
    cfg = SqueezeConfig(density=2000.0, push_s=0.1, settle_s=0.1, torques=False)
    first = squeeze_scene(model, info, pinch_joints(), config=cfg).to_dict()
    second = squeeze_scene(model, info, pinch_joints(), config=cfg).to_dict()
    first.pop("wall_time_s")
    second.pop("wall_time_s")
    assert first == second
    entry = first["settle"]["squeeze"]
    assert entry["method"] == "balanced"
    assert entry["targets"] == first["settle"]["servo_targets"]
    assert [c["hand_geom"] for c in entry["contacts"]] == ["f1_tip_collision", "th_tip_collision"]
    for c in entry["contacts"]:
        assert c["normal_force_n"] == pytest.approx(entry["grip_n"], rel=1e-3)
        assert len(c["force_n"]) == 3 and len(c["position"]) == 3
    assert first["config"]["squeeze"] == "balanced"
    assert first["config"]["grip"]["factor"] == 1.0
    for d in first["directions"]:
        assert len(d["object_pos"]) == 3 and len(d["object_wxyz"]) == 4
    assert len(entry["torques_nm"]) == len(JOINT_NAMES)
