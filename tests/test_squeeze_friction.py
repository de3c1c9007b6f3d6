"""The squeeze test's contact solver obeys Coulomb's law, and grasps the planner places hold.

A box pinched between two jaws, each pressing with a known normal force `N`, can take a
tangential force up to `2 mu N`. With the protocol's solver (`protocol_model`: impratio
10, two no-slip iterations, stiff jaw contacts) it holds below that limit and slides
out above it; with MuJoCo's defaults (impratio 1, no no-slip pass) friction is a
viscous damper: the box creeps under any load and slips out well below the limit,
which is why precision grasps of good quality failed the frictional squeeze.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from planner.exceptions import InvalidInputError
from planner.hand import build_scene, keyframe, load_hand_model
from planner.hand.squeeze import SqueezeConfig, protocol_model, squeeze_scene, squeeze_test
from planner.mesh import load_mesh

ROOT = Path(__file__).resolve().parents[1]
GRIP_N = 1.0  # normal force of each jaw [N]
BOX_HALF = 0.02  # half size of the pinched box [m]
DT = 0.002
MUJOCO_DEFAULTS = SqueezeConfig(  # MuJoCo's own solver and contact parameters
    impratio=1.0, noslip_iterations=0, hand_solref=(0.02, 1.0), hand_solimp=(0.9, 0.95, 0.001)
)

PINCH_XML = """
<mujoco>
  <option gravity="0 0 0" timestep="{dt}" integrator="implicitfast" cone="elliptic"/>
  <worldbody>
    <body pos="-0.03 0 0">
      <joint name="left" type="slide" axis="1 0 0" damping="1"/>
      <geom name="left" type="sphere" size="0.009" mass="0.05" condim="3"
        friction="{mu} 0.005 0.0001"/>
    </body>
    <body pos="0.03 0 0">
      <joint name="right" type="slide" axis="-1 0 0" damping="1"/>
      <geom name="right" type="sphere" size="0.009" mass="0.05" condim="3"
        friction="{mu} 0.005 0.0001"/>
    </body>
    <body name="box">
      <freejoint/>
      <geom type="box" size="{half} {half} {half}" mass="0.03" condim="3"
        friction="{mu} 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="left"/>
    <motor joint="right"/>
  </actuator>
</mujoco>
"""


def pinch_slide(mu: float, load: float, config: SqueezeConfig, push_s: float = 2.0) -> float:
    """Distance [m] the pinched box moves in `push_s` under a tangential force
    `load * 2 mu N` (after 0.5 s for the jaws to close)."""
    xml = PINCH_XML.format(dt=DT, mu=mu, half=BOX_HALF)
    scene = mujoco.MjModel.from_xml_string(xml)
    jaws = [scene.geom("left").id, scene.geom("right").id]
    model = protocol_model(scene, jaws, config)
    data = mujoco.MjData(model)
    data.ctrl[:] = GRIP_N
    for _ in range(round(0.5 / DT)):
        mujoco.mj_step(model, data)
    normal = [
        np.linalg.norm(_contact_force(model, data, i)[:1]) for i in range(data.ncon)
    ]  # each jaw presses with the motor's force, as the statics say
    np.testing.assert_allclose(normal, GRIP_N, rtol=1e-3)
    box = model.body("box").id
    start = data.xpos[box].copy()
    data.xfrc_applied[box, 2] = load * 2 * mu * GRIP_N
    for _ in range(round(push_s / DT)):
        mujoco.mj_step(model, data)
    return float(np.linalg.norm(data.xpos[box] - start))


def _contact_force(model: mujoco.MjModel, data: mujoco.MjData, i: int) -> np.ndarray:
    force = np.zeros(6)
    mujoco.mj_contactForce(model, data, i, force)
    return force


@pytest.mark.parametrize("mu", [0.3, 0.6, 1.0])
def test_pinch_holds_below_and_slips_above_the_coulomb_limit(mu: float) -> None:
    config = SqueezeConfig(mu=mu)
    for load in (0.5, 0.9):  # sticks: no creep worth the name in 2 s
        assert pinch_slide(mu, load, config) < 1e-4, load
    for load in (1.1, 1.5):  # slides off the jaws (2 cm) and flies on
        assert pinch_slide(mu, load, config) > 0.05, load


def test_mujoco_default_friction_creeps_below_the_limit() -> None:
    """The solver the squeeze test used to run with: at half the Coulomb limit the box
    creeps about 8 mm/s, and at 0.9 of it the jaws let it go."""
    assert pinch_slide(0.6, 0.5, MUJOCO_DEFAULTS) > 0.005
    assert pinch_slide(0.6, 0.9, MUJOCO_DEFAULTS) > 0.05


def test_protocol_model_leaves_the_scene_alone() -> None:
    scene = mujoco.MjModel.from_xml_string(PINCH_XML.format(dt=DT, mu=0.6, half=BOX_HALF))
    jaws = [scene.geom("left").id, scene.geom("right").id]
    model = protocol_model(scene, jaws)
    assert model.opt.impratio == 10.0 and model.opt.noslip_iterations == 2
    np.testing.assert_allclose(model.geom_solref[jaws], [[0.005, 1.0]] * 2)
    np.testing.assert_allclose(model.geom_solimp[jaws, :3], [[0.5, 0.99, 0.0001]] * 2)
    box = scene.geom_bodyid == scene.body("box").id
    np.testing.assert_array_equal(model.geom_solref[box], scene.geom_solref[box])
    assert scene.opt.impratio == 1.0 and scene.opt.noslip_iterations == 0
    np.testing.assert_allclose(scene.geom_solref[jaws], [[0.02, 1.0]] * 2)  # untouched
    with pytest.raises(InvalidInputError):
        protocol_model(scene, [scene.ngeom])
    with pytest.raises(InvalidInputError):
        SqueezeConfig(noslip_iterations=-1)
    with pytest.raises(InvalidInputError):
        SqueezeConfig(hand_solimp=(0.99, 0.5, 0.001))


def test_squeeze_counts_the_motion_of_the_squeeze(tmp_path: Path) -> None:
    """A cylinder 12 mm above the palm in the power wrap: the squeeze pulls it down
    onto the palm (12 mm) and holds it there. Measured from the settled state every
    push moves it under 1 mm, but it is 12 mm from where the grasp put it: it passes
    at 5 cm and fails the strict 1 cm."""
    radius, lift = 0.025, 0.012
    cylinder = trimesh.creation.cylinder(radius=radius, height=0.11, sections=48)
    about_x = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])
    model, info = build_scene(
        cylinder,
        object_pos=(0, 0, radius + lift),
        object_wxyz=about_x,
        contact="frictional",
        gravity=False,
        cache_dir=tmp_path,
    )
    wrap = keyframe(load_hand_model(), "power_wrap")
    result = squeeze_scene(model, info, wrap, config=SqueezeConfig(torques=False))
    assert result.settle_translation_m == pytest.approx(lift, abs=0.001)
    assert result.passed and not result.strict_passed
    for d in result.forces:
        assert d.max_translation_m < 0.001 and d.max_rotation_deg < 1.0
        assert d.start_translation_m == pytest.approx(lift, abs=0.001)
        assert d.passed and not d.strict_passed


# Plans of `grasp plan objects/<name>.stl --prototype precision3` (hand qpos, palm pose
# in the object's centre-of-mass frame) whose contacts are good (realized Q about 0.1,
# 0.3 mm penetration) and which failed the frictional squeeze under MuJoCo's default
# solver: the L-bracket was squeezed out of the hand before any push, the barrel
# slipped out under -x.
PLANS = {
    "l_bracket": (
        [0.17180094239697372, -0.4545327577784018, 1.9204273453327778,
         -0.6404250411335308, -0.5217065441332147, 1.4403837508920287,
         -0.12240456381662626, -0.4508591459195077, 1.7760936734413255],
        [-0.03271973135999913, 0.0012207304742846432, -0.07796293032205569],
        [0.7671438861170123, 0.1458880821017175, 0.14762134553907452, 0.6069718805967903],
    ),
    "prototype_barrel": (
        [0.07760914813198906, -0.5220499194427213, 1.5996407207489014,
         -0.670000651134928, -0.5236, 0.9833721089470492,
         -0.1388994714103366, -0.5236, 1.53763189435624],
        [0.08030221928532856, -0.006021239755117087, -0.043917672426567196],
        [0.6495928432386153, -0.3706874237937629, -0.4298524593779677, 0.5058130435457628],
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(PLANS))
def test_planned_precision_grasps_hold_with_friction(name: str, tmp_path: Path) -> None:
    joints, palm_pos, palm_wxyz = PLANS[name]
    mesh = load_mesh(ROOT / "objects" / f"{name}.stl")
    result = squeeze_test(
        (mesh.vertices, mesh.faces),
        joints,
        palm_pos,
        palm_wxyz,
        config=SqueezeConfig(torques=False),
        cache_dir=tmp_path,
    )
    assert result.settle_contacts >= 3  # the three fingertips still hold it
    assert result.settle_translation_m < 0.01 and result.settle_rotation_deg < 10
    assert result.passed and result.strict_passed, [d.to_dict() for d in result.forces]
