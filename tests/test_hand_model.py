"""The Salisbury hand model: Menagerie checks, kinematics, keyframes, contact sites."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from planner.exceptions import InvalidInputError
from planner.hand import (
    ACTUATOR_NAMES,
    CONTACT_SITE_NAMES,
    CONTACT_SURFACES,
    FINGERS,
    HAND_XML,
    JOINT_NAMES,
    KEYFRAME_NAMES,
    MODEL_DIR,
    contact_site_frames,
    forward_kinematics,
    joint_ranges,
    keyframe,
    load_hand_model,
)

# Documented dimensions (README.md), written out here as the oracle [m].
PROXIMAL, MIDDLE, DISTAL, HALF_WIDTH = 0.020, 0.050, 0.045, 0.009
PRIMITIVES = {
    int(t)
    for t in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
    )
}
MOUNTS = {"f1": (0.04, 0.024), "f2": (0.04, -0.024), "th": (-0.04, 0.0)}


@pytest.fixture(scope="module")
def hand() -> mujoco.MjModel:
    return load_hand_model()


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return load_hand_model(scene=True)


def _random_q(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    lo, hi = joint_ranges(model).T
    return rng.uniform(lo, hi)


def test_scene_random_controls_one_second_no_warnings(scene: mujoco.MjModel) -> None:
    data = mujoco.MjData(scene)
    rng = np.random.default_rng(0)
    lo, hi = scene.actuator_ctrlrange.T
    steps = round(1.0 / scene.opt.timestep)
    for i in range(steps):
        if i % 25 == 0:
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(scene, data)
    assert data.time == pytest.approx(1.0)
    assert np.all(data.warning.number == 0), data.warning.number
    assert np.all(np.isfinite(data.qpos))
    lo_j, hi_j = joint_ranges(scene).T
    assert np.all(data.qpos >= lo_j - 0.05) and np.all(data.qpos <= hi_j + 0.05)


def test_model_folder_layout(hand: mujoco.MjModel) -> None:
    for name in ("salisbury_hand.xml", "scene.xml", "README.md", "LICENSE", "CHANGELOG.md"):
        assert (MODEL_DIR / name).is_file(), name
    assert list(MODEL_DIR.glob("*.png")), "README picture missing"
    readme = (MODEL_DIR / "README.md").read_text()
    assert re.search(r"!\[.*\]\(.*\.png\)", readme)
    text = HAND_XML.read_text()
    for name in (*JOINT_NAMES, *ACTUATOR_NAMES, *CONTACT_SITE_NAMES, *KEYFRAME_NAMES):
        assert name in text
    header = text.split("<mujoco")[0]  # the naming table in the header comment
    for pattern in ("<f>_proximal", "<f>_j1", "<f>_a1", "palm_contact", "<f>_tip_contact"):
        assert pattern in header
    indents = {len(line) - len(line.lstrip(" ")) for line in text.splitlines() if line.strip()}
    assert all(i % 2 == 0 for i in indents), "2-space XML indentation"
    root = ET.fromstring(text)
    assert [child.tag for child in root][:3] == ["compiler", "option", "default"]


def test_menagerie_classes_and_actuators(hand: mujoco.MjModel) -> None:
    for g in range(hand.ngeom):
        name = hand.geom(g).name
        if name.endswith("_visual"):
            assert (hand.geom_contype[g], hand.geom_conaffinity[g], hand.geom_group[g]) == (0, 0, 2)
        else:
            assert name.endswith("_collision") and hand.geom_group[g] == 3, name
            assert int(hand.geom_type[g]) in PRIMITIVES, name
    assert hand.nu == 9 and hand.nq == 9
    for a, j in zip(ACTUATOR_NAMES, JOINT_NAMES, strict=True):
        act = hand.actuator(a)
        assert hand.joint(act.trnid[0]).name == j
        assert int(act.biastype[0]) == int(mujoco.mjtBias.mjBIAS_AFFINE)  # a position servo
        np.testing.assert_array_equal(act.ctrlrange, hand.joint(j).range)
    for s in CONTACT_SITE_NAMES:
        assert hand.site(s).group[0] == 4
    excluded = {
        tuple(sorted((hand.body(b1).name, hand.body(b2).name)))
        for b1, b2 in zip(*np.divmod(hand.exclude_signature, 1 << 16), strict=True)
    }
    for f in FINGERS:
        for pair in (
            ("palm", f"{f}_proximal"),
            (f"{f}_proximal", f"{f}_middle"),
            (f"{f}_middle", f"{f}_distal"),
        ):
            assert tuple(sorted(pair)) in excluded


def test_joint_axes_orthogonal_and_parallel(hand: mujoco.MjModel) -> None:
    data = mujoco.MjData(hand)
    rng = np.random.default_rng(1)
    worst_orth, worst_par = 0.0, 0.0
    for _ in range(20):
        data.qpos[:] = _random_q(hand, rng)
        mujoco.mj_kinematics(hand, data)
        for f in FINGERS:
            a1, a2, a3 = (data.xaxis[hand.joint(f"{f}_j{i}").id] for i in (1, 2, 3))
            worst_orth = max(worst_orth, abs(a1 @ a2), abs(a1 @ a3))
            worst_par = max(worst_par, np.linalg.norm(np.cross(a2, a3)))
    assert worst_orth < 1e-12 and worst_par < 1e-12
    # At q = 0, j1 is along the palm normal and the flexion axes are along y.
    data.qpos[:] = 0
    mujoco.mj_kinematics(hand, data)
    for f in FINGERS:
        np.testing.assert_allclose(np.abs(data.xaxis[hand.joint(f"{f}_j1").id]), [0, 0, 1])
        np.testing.assert_allclose(
            np.abs(data.xaxis[hand.joint(f"{f}_j2").id]), [0, 1, 0], atol=1e-12
        )


def test_link_lengths_as_documented(hand: mujoco.MjModel) -> None:
    data = mujoco.MjData(hand)
    rng = np.random.default_rng(2)
    for _ in range(10):
        data.qpos[:] = _random_q(hand, rng)
        mujoco.mj_kinematics(hand, data)
        for f in FINGERS:
            p1, p2, p3 = (data.xanchor[hand.joint(f"{f}_j{i}").id] for i in (1, 2, 3))
            tip = data.site(f"{f}_tip_contact").xpos
            assert np.linalg.norm(p2 - p1) == pytest.approx(PROXIMAL, abs=1e-12)
            assert np.linalg.norm(p3 - p2) == pytest.approx(MIDDLE, abs=1e-12)
            assert np.linalg.norm(tip - p3) == pytest.approx(DISTAL, abs=1e-12)
            np.testing.assert_allclose(p1, [*MOUNTS[f], 0.0], atol=1e-12)


def test_planar_thumb_forward_kinematics_analytic(hand: mujoco.MjModel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = _random_q(hand, rng)
        q[6] = 0.0  # thumb roll 0: the thumb flexes in the xz plane toward +x
        frames = forward_kinematics(hand, q)
        q2, q3 = q[7], q[8]
        x = -0.04 + MIDDLE * np.sin(q2) + DISTAL * np.sin(q2 + q3)
        z = PROXIMAL + MIDDLE * np.cos(q2) + DISTAL * np.cos(q2 + q3)
        i = CONTACT_SITE_NAMES.index("th_tip_contact")
        np.testing.assert_allclose(frames.positions[i], [x, 0.0, z], atol=1e-12)
        np.testing.assert_allclose(
            frames.normals[i], [np.sin(q2 + q3), 0, np.cos(q2 + q3)], atol=1e-12
        )


def test_forward_kinematics_with_palm_pose_matches_floating_model(hand: mujoco.MjModel) -> None:
    spec = mujoco.MjSpec.from_file(str(HAND_XML))
    spec.body("palm").add_freejoint()
    for key in list(spec.keys):
        spec.delete(key)
    floating = spec.compile()
    data = mujoco.MjData(floating)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = _random_q(hand, rng)
        pos, quat = rng.normal(size=3), rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        data.qpos[:] = np.concatenate([pos, quat, q])
        mujoco.mj_kinematics(floating, data)
        expected = contact_site_frames(floating, data)
        got = forward_kinematics(hand, q, pos, quat)
        np.testing.assert_allclose(got.positions, expected.positions, atol=1e-12)
        np.testing.assert_allclose(got.normals, expected.normals, atol=1e-12)
        np.testing.assert_allclose(got.object_normals, -expected.normals, atol=1e-12)


def _inside_geom(model: mujoco.MjModel, geom: int, p_body: np.ndarray) -> bool:
    """Analytic containment of a body-frame point in a box or sphere geom."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    local = rot.reshape(3, 3).T @ (p_body - model.geom_pos[geom])
    size = model.geom_size[geom]
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
        return bool(np.all(np.abs(local) < size))
    assert model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE
    return bool(np.linalg.norm(local) < size[0])


def test_contact_surfaces_lie_on_their_geoms_with_outward_z(hand: mujoco.MjModel) -> None:
    assert tuple(s.site for s in CONTACT_SURFACES) == CONTACT_SITE_NAMES
    eps = 1e-4
    for s in CONTACT_SURFACES:
        site = hand.site(s.site)
        assert hand.body(site.bodyid[0]).name == s.body
        np.testing.assert_allclose(site.pos, s.center, atol=1e-12)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, site.quat)
        np.testing.assert_allclose(rot.reshape(3, 3)[:, 2], s.normal, atol=1e-7)
        geom = hand.geom(s.geom).id
        n = np.asarray(s.normal)
        corners = [np.asarray(s.center)]
        for axis, half in zip(s.axes, s.half_lengths, strict=True):
            assert abs(np.dot(axis, n)) < 1e-12
            corners += [c + sign * half * np.asarray(axis) for c in corners for sign in (-1, 1)]
        for c in corners:  # on the surface: just inside below it, outside above it
            assert _inside_geom(hand, geom, c - eps * n), (s.site, c)
            assert not _inside_geom(hand, geom, c + eps * n), (s.site, c)


def test_keyframes_within_ranges_and_collision_free(hand: mujoco.MjModel) -> None:
    assert tuple(hand.key(i).name for i in range(hand.nkey)) == KEYFRAME_NAMES
    lo, hi = joint_ranges(hand).T
    data = mujoco.MjData(hand)
    for name in KEYFRAME_NAMES:
        q = keyframe(hand, name)
        assert np.all(q >= lo) and np.all(q <= hi), name
        np.testing.assert_array_equal(hand.key(name).ctrl, q)
        data.qpos[:] = q
        mujoco.mj_forward(hand, data)
        assert data.ncon == 0, name


def test_unknown_keyframe_lists_valid_names(hand: mujoco.MjModel) -> None:
    with pytest.raises(InvalidInputError, match="power_wrap"):
        keyframe(hand, "fist")


def test_forward_kinematics_rejects_bad_input(hand: mujoco.MjModel) -> None:
    with pytest.raises(InvalidInputError):
        forward_kinematics(hand, np.zeros(8))
    with pytest.raises(InvalidInputError):
        forward_kinematics(hand, np.zeros(9), palm_wxyz=(0, 0, 0, 0))
    with pytest.raises(InvalidInputError):
        forward_kinematics(hand, np.full(9, np.nan))
