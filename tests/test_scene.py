"""Hand-object scenes: composition, mass, contact modes, distances, contacts, render."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
from PIL import Image

from planner.exceptions import InvalidInputError, MeshError
from planner.hand import (
    CONTACT_SURFACES,
    FINGERS,
    JOINT_NAMES,
    Camera,
    build_scene,
    contact_site_frames,
    hand_object_contacts,
    hand_object_distances,
    keyframe,
    load_hand_model,
    render_png,
)

BOX = (0.04, 0.03, 0.02)  # object box extents [m]
ABOUT_X = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # turns the z axis to -y


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("scene_cache")


@pytest.fixture(scope="module")
def box_scene(cache: Path) -> tuple[mujoco.MjModel, object]:
    box = trimesh.creation.box(extents=BOX)
    return build_scene(box, object_pos=(0.0, 0.0, 0.03), density=800.0, cache_dir=cache)


@pytest.fixture(scope="module")
def wrap_scene(cache: Path) -> tuple[mujoco.MjModel, object]:
    """The power_wrap keyframe's cylinder (radius 25 mm, axis y, resting on the palm)."""
    cylinder = trimesh.creation.cylinder(radius=0.025, height=0.11, sections=96)
    return build_scene(
        cylinder,
        object_pos=(0, 0, 0.025),
        object_wxyz=ABOUT_X,
        contact="frictionless",
        gravity=False,
        cache_dir=cache,
    )


def test_fixed_and_floating_layouts(box_scene, cache: Path) -> None:
    model, info = box_scene
    assert info.base == "fixed" and info.palm_qpos_adr == -1
    assert model.nq == 9 + 7 and model.nu == 9
    assert info.hand_qpos_adr == tuple(range(9)) and info.object_qpos_adr == 9
    np.testing.assert_allclose(model.key("open").qpos[9:], [0, 0, 0.03, 1, 0, 0, 0])
    box = trimesh.creation.box(extents=BOX)
    floating, finfo = build_scene(
        box, base="floating", palm_pos=(0.1, 0.2, 0.3), palm_wxyz=(0, 0, 0, 1), cache_dir=cache
    )
    assert floating.nq == 7 + 9 + 7 and finfo.palm_qpos_adr == 0
    np.testing.assert_allclose(floating.qpos0[:7], [0.1, 0.2, 0.3, 0, 0, 0, 1])
    for name in ("open", "power_wrap", "pinch"):
        np.testing.assert_allclose(keyframe(floating, name), keyframe(model, name))
        np.testing.assert_allclose(floating.key(name).qpos[:7], [0.1, 0.2, 0.3, 0, 0, 0, 1])


def test_object_mass_and_inertia_from_density(box_scene) -> None:
    model, info = box_scene
    a, b, c = BOX
    mass = 800.0 * a * b * c
    body = info.object_body_id
    assert info.object_volume == pytest.approx(a * b * c)
    assert model.body_mass[body] == pytest.approx(mass)
    expected = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(np.sort(model.body_inertia[body]), np.sort(expected), rtol=1e-9)
    np.testing.assert_allclose(model.body_ipos[body], 0.0, atol=1e-12)


def test_non_convex_object_uses_its_parts(cache: Path) -> None:
    outline = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6]], dtype=float) * 0.01
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    l_prism = trimesh.creation.extrude_triangulation(outline, triangles, height=0.02)
    model, info = build_scene((l_prism.vertices, l_prism.faces), density=1000.0, cache_dir=cache)
    volume = (0.06 * 0.02 + 0.02 * 0.04) * 0.02  # analytic: two arms of the L
    assert info.object_volume == pytest.approx(volume)
    assert model.body_mass[info.object_body_id] == pytest.approx(1000.0 * volume)
    assert len(info.object_geom_ids) >= 2
    for g in info.object_geom_ids:
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and model.geom_group[g] == 3
    visual = model.geom("object_visual")
    assert visual.contype[0] == 0 and visual.conaffinity[0] == 0
    # The notch of the L (x, y > 0.02, x + y < 0.08) is free: a point there is outside every
    # part, though it is inside the L's convex hull.
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    notch = np.array([0.03, 0.03, 0.05 + 0.01])  # object at z = 0.05 (default pose)
    for g in info.object_geom_ids:
        rot = data.geom_xmat[g].reshape(3, 3)
        local = rot.T @ (notch - data.geom_xpos[g])
        mesh = model.geom_dataid[g]
        start = model.mesh_vertadr[mesh]
        hull = trimesh.Trimesh(model.mesh_vert[start : start + model.mesh_vertnum[mesh]])
        hull = hull.convex_hull
        assert not hull.contains(local[None])[0]
    assert trimesh.Trimesh(l_prism.vertices, l_prism.faces).convex_hull.contains(
        (notch - [0, 0, 0.05])[None]
    )[0]


def test_contact_modes(box_scene, wrap_scene) -> None:
    frictional, finfo = box_scene
    frictionless, linfo = wrap_scene
    assert finfo.mu == 0.6 and linfo.mu == 0.0
    assert frictional.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    for model, info, condim in ((frictional, finfo, 3), (frictionless, linfo, 1)):
        for g in (*info.hand_geom_ids, *info.object_geom_ids):
            assert model.geom_condim[g] == condim
            if condim == 3:
                assert model.geom_friction[g][0] == 0.6
    np.testing.assert_array_equal(frictionless.opt.gravity, 0.0)


def test_palm_distance_to_box_is_analytic(box_scene) -> None:
    model, info = box_scene
    data = mujoco.MjData(model)
    half_z = BOX[2] / 2
    for height in (0.05, 0.02, 0.0125, 0.009):
        data.qpos[:9] = keyframe(model, "open")
        data.qpos[9:16] = [0.0, 0.0, height, 1, 0, 0, 0]
        dist = hand_object_distances(model, data, info, distmax=0.1).of("palm_collision")
        assert dist == pytest.approx(height - half_z, abs=5e-4)  # the 0.5 mm criterion
        assert dist == pytest.approx(height - half_z, abs=1e-6)  # what is measured
        palm_contacts = [
            c for c in hand_object_contacts(model, data, info) if c.hand_geom == "palm_collision"
        ]
        assert bool(palm_contacts) == (height < half_z)
        for c in palm_contacts:  # the object's outward normal at the palm is -z
            assert c.dist == pytest.approx(height - half_z, abs=1e-6)
            np.testing.assert_allclose(c.normal, [0, 0, -1], atol=1e-9)


def test_fingertip_distance_matches_trimesh(cache: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.02)
    model, info = build_scene(sphere, object_pos=(0.0, 0.0, 0.15), cache_dir=cache)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    worst, dists = 0.0, []
    tip_radius = 0.009
    for _ in range(10):
        center = np.array([0.04, 0.024, 0.151]) + rng.uniform(-0.03, 0.03, size=3)
        data.qpos[:9] = keyframe(model, "open")
        data.qpos[9:16] = [*center, 1, 0, 0, 0]
        dist = hand_object_distances(model, data, info, distmax=0.2).of("f1_tip_collision")
        mujoco.mj_kinematics(model, data)
        tip_centre = data.geom_xpos[model.geom("f1_tip_collision").id]
        world = sphere.copy()
        world.apply_translation(center)
        oracle = -trimesh.proximity.signed_distance(world, tip_centre[None])[0] - tip_radius
        worst = max(worst, abs(dist - oracle))
        dists.append(dist)
    print(
        f"fingertip distances {min(dists) * 1e3:.1f}..{max(dists) * 1e3:.1f} mm, worst "
        f"|MuJoCo - trimesh| {worst * 1e6:.3f} um"
    )
    assert min(dists) < 0.005 and max(dists) > 0.02  # near and far cases
    assert worst < 5e-4


def test_power_wrap_touches_the_cylinder_at_palm_and_outer_links(wrap_scene) -> None:
    model, info = wrap_scene
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("power_wrap").id)
    dist = hand_object_distances(model, data, info)
    touching = ["palm_collision"] + [
        f"{f}_{k}_collision" for f in FINGERS for k in ("middle", "distal")
    ]
    for name in touching:
        assert abs(dist.of(name)) < 5e-4, (name, dist.of(name))
    for name in [f"{f}_{k}_collision" for f in FINGERS for k in ("proximal", "tip")]:
        assert dist.of(name) > 5e-4, name
    # Each touching face is tangent to the cylinder at a point inside the face's slide
    # range (CONTACT_SURFACES), where the object's normal is the face's -z (analytic).
    mujoco.mj_kinematics(model, data)
    frames = contact_site_frames(model, data)
    for i, surface in enumerate(CONTACT_SURFACES):
        if not surface.axes:
            continue  # fingertips do not touch in this grasp
        p, n = frames.positions[i], frames.normals[i]
        axis_point = np.array([0.0, p[1], 0.025])  # nearest point of the cylinder axis
        tangency = axis_point - 0.025 * n  # where the object normal is -n
        assert abs((tangency - p) @ n) < 5e-4, surface.site
        rot = data.xmat[model.body(surface.body).id].reshape(3, 3)
        for axis, half in zip(surface.axes, surface.half_lengths, strict=True):
            assert abs((tangency - p) @ (rot @ axis)) <= half, surface.site


def test_pinch_tips_touch_the_sphere(cache: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.018)
    model, info = build_scene(sphere, object_pos=(0, 0, 0.1), cache_dir=cache)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("pinch").id)
    mujoco.mj_kinematics(model, data)
    frames = contact_site_frames(model, data, tuple(f"{f}_tip_contact" for f in FINGERS))
    radial = np.linalg.norm(frames.positions - [0, 0, 0.1], axis=1)
    np.testing.assert_allclose(radial, 0.018, atol=5e-4)
    outward = (frames.positions - [0, 0, 0.1]) / radial[:, None]
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", outward, frames.object_normals), 1.0, atol=1e-6
    )
    dist = hand_object_distances(model, data, info)
    for f in FINGERS:
        assert abs(dist.of(f"{f}_tip_collision")) < 5e-4


def test_squeezed_power_wrap_simulates_and_holds(wrap_scene) -> None:
    model, info = wrap_scene
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("power_wrap").id)
    data.ctrl[:] = keyframe(model, "power_wrap") + np.tile([0.0, 0.1, 0.1], 3)  # squeeze
    start = data.qpos[info.object_qpos_adr : info.object_qpos_adr + 3].copy()
    for _ in range(round(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.all(data.warning.number == 0)
    moved = np.linalg.norm(data.qpos[info.object_qpos_adr : info.object_qpos_adr + 3] - start)
    assert moved < 0.005
    assert any(c.dist < 0 for c in hand_object_contacts(model, data, info))


def test_penetration_is_negative(box_scene) -> None:
    model, info = box_scene
    data = mujoco.MjData(model)
    data.qpos[:9] = keyframe(model, "open")
    data.qpos[9:16] = [0.0, 0.0, 0.007, 1, 0, 0, 0]  # 3 mm into the palm
    assert hand_object_distances(model, data, info).of("palm_collision") == pytest.approx(
        -0.003, abs=1e-6
    )


def test_bad_scene_input(cache: Path) -> None:
    box = trimesh.creation.box(extents=BOX)
    for kwargs in (
        {"base": "mocap"},
        {"contact": "sticky"},
        {"mu": -1.0},
        {"density": 0.0},
        {"object_wxyz": (0, 0, 0, 0)},
        {"palm_pos": (0, 0)},
    ):
        with pytest.raises(InvalidInputError):
            build_scene(box, cache_dir=cache, **kwargs)
    flat = (np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]]), np.array([[0, 1, 2]]))
    with pytest.raises(MeshError, match="no volume"):
        build_scene(flat, cache_dir=cache)
    with pytest.raises(InvalidInputError):
        build_scene("mug.obj", cache_dir=cache)  # type: ignore[arg-type]


def test_render_png(tmp_path: Path) -> None:
    model = load_hand_model(scene=True)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("power_wrap").id)
    out = tmp_path / "hand.png"
    backend = render_png(model, data, out, width=160, height=120, camera=Camera(distance=0.3))
    assert backend in ("egl", "osmesa")
    image = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert image.shape == (120, 160, 3)
    assert image.std() > 10  # not a blank frame
    assert len(JOINT_NAMES) == 9
