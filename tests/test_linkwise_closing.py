"""Closing fingers onto the object in MuJoCo (planner.hand.closing, the placement's
settle) and the sampler's touching configurations (planner.hand.placement.linkwise.fingers)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_linkwise import check_valid, synthesis_at

from planner.grasp_prototype import load_prototype
from planner.hand.closing import geom_distance
from planner.hand.model import FINGERS, JOINT_NAMES
from planner.hand.placement.linkwise import place_hand
from planner.hand.placement.linkwise.context import FINGER_GEOMS, Context, quat_of
from planner.hand.placement.linkwise.fingers import touching
from planner.hand.placement.linkwise.settle import SELF_GAP, close_clear
from planner.hand.realized import set_hand_pose
from planner.mesh import load_mesh

PROTO = load_prototype("precision3")
MESH = load_mesh(PROTO.object_path)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("coacd")


@pytest.fixture(scope="module")
def ctx(cache_dir) -> Context:
    syn = synthesis_at(MESH, PROTO, [np.eye(3)])
    return Context(MESH, PROTO, syn, None, 1e-3, cache_dir)


def test_touching_configurations_touch_in_mujoco(ctx: Context) -> None:
    """Oracle: MuJoCo's signed distance of the fingertip at the sampler's touching
    configurations (numpy kinematics and the approximate surface distance) is within a
    few millimetres of contact (the j3 samples are 0.1 rad apart, interpolated; near a
    box edge the face planes bound the distance from below), for every finger at the
    prototype's palm pose. The settle then closes onto MuJoCo's own distance."""
    model, data, info = ctx.model, ctx.data, ctx.info
    pos, rot = ctx.proto_palm_pos, ctx.proto_palm_rot
    checked = 0
    for f in FINGERS:
        k = [JOINT_NAMES.index(f"{f}_j{j}") for j in (1, 2, 3)]
        j1 = ctx.proto_joints[k[0]] + np.linspace(-0.3, 0.3, 4)
        j2 = ctx.proto_joints[k[1]] + np.linspace(0.0, 0.4, 4)
        q = touching(ctx, f, pos, rot, j1, j2)
        assert q.shape[0] >= 4
        tip = [model.geom(f"{f}_tip_collision").id]
        for row in q:
            joints = ctx.open_joints()
            joints[k] = row
            set_hand_pose(model, data, info, joints, pos, quat_of(rot))
            mujoco.mj_kinematics(model, data)
            d = geom_distance(model, data, info, tip)
            assert -1.5e-3 < d < 2.5e-3
            checked += 1
    assert checked >= 12


def test_the_prototype_is_placed_on_its_own_object(ctx: Context) -> None:
    """precision3 on its box at the identity: the placement validates inside regions."""
    pl = place_hand(MESH, PROTO, ctx.synthesis, friction=PROTO.friction)
    check_valid(pl, PROTO)
    assert pl.method == "sampled"


def test_close_clear_touches_and_never_overlaps_earlier_fingers(ctx: Context) -> None:
    """Random rolls and flexions: each closed finger touches the object at about the
    settle depth, and never cuts into a finger closed before it."""
    model, data, info = ctx.model, ctx.data, ctx.info
    rng = np.random.default_rng(0)
    rot = np.eye(3)
    start_pos, start_rot = rot.T @ ctx.proto_palm_pos, rot.T @ ctx.proto_palm_rot
    lo = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES], 0]
    closed_any = 0
    for _ in range(12):
        joints = ctx.proto_joints.copy()
        joints[[0, 3, 6]] += rng.uniform(-0.4, 0.4, 3)
        joints[[1, 4, 7]] += rng.uniform(0.0, 0.6, 3)
        joints[[2, 5, 8]] = lo[[2, 5, 8]]
        set_hand_pose(model, data, info, joints, start_pos, quat_of(start_rot))
        done: list[int] = []
        for f in FINGERS:
            mine = [model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS[1:]]
            q = close_clear(ctx, f, "tip", done)
            mujoco.mj_kinematics(model, data)
            if q is not None:
                closed_any += 1
                d = geom_distance(model, data, info, mine)
                assert -2e-3 < d <= 0.0
            if done:
                fromto = np.zeros(6)
                gap = min(mujoco.mj_geomDistance(model, data, g, h, 0.05, fromto)
                          for g in mine for h in done)  # fmt: skip
                assert gap >= -SELF_GAP - 1e-6
            done += mine
    assert closed_any >= 12
