"""Whole-hand placement (planner.hand.placement.linkwise): the prototype's own hand shape closes
into the regions on its own object, and a placement fails fast (CPU cap) with its
reason instead of running on."""

from __future__ import annotations

import numpy as np
import pytest
from test_linkwise import check_valid, synthesis_at

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.hand.model import FINGERS, JOINT_NAMES
from planner.hand.placement.linkwise import place_hand
from planner.hand.placement.linkwise.context import Context
from planner.hand.placement.linkwise.fingers import ROLL_FAN, prototype_starts
from planner.mesh import load_mesh

PROTO = load_prototype("power7f")
MESH = load_mesh(PROTO.object_path)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("coacd")


@pytest.fixture(scope="module")
def synthesis():
    return synthesis_at(MESH, PROTO, [np.eye(3)])


def test_prototype_starts_are_the_prototypes_joints_then_rolls(synthesis, cache_dir) -> None:
    ctx = Context(MESH, PROTO, synthesis, None, 1e-3, cache_dir)
    joints = np.asarray(PROTO.extra["hand"]["joints"], dtype=float)
    for f in FINGERS:
        k = [JOINT_NAMES.index(f"{f}_j{j}") for j in (1, 2, 3)]
        starts = prototype_starts(ctx, f, ctx.proto_palm_pos, ctx.proto_palm_rot, np.eye(3), 0.1)
        assert len(starts) == len(ROLL_FAN)
        np.testing.assert_allclose(starts[0], joints[k])  # the prototype's own first
        for s, d in zip(starts, ROLL_FAN, strict=True):  # then its flexion at other rolls
            np.testing.assert_allclose(s[1:], joints[k][1:])
            assert s[0] == pytest.approx(
                np.clip(joints[k][0] + d, ctx.lower[k[0]], ctx.upper[k[0]])
            )


def test_the_wrap_is_placed_whole_hand_on_its_own_barrel(synthesis, cache_dir) -> None:
    """power7f at the identity on its barrel: palm plus six link contacts, every one
    inside its region (the theorem recomputed independently by `check_valid`)."""
    pl = place_hand(MESH, PROTO, synthesis, friction=PROTO.friction, cache_dir=cache_dir)
    check_valid(pl, PROTO)
    links = [c.link for c in pl.contacts]
    assert "palm_contact" in links and len(links) == 7


def test_a_placement_stops_at_its_cpu_cap_with_the_reason(synthesis, cache_dir) -> None:
    pl = place_hand(MESH, PROTO, synthesis, time_cap_s=1e-9, cache_dir=cache_dir)
    assert not pl.success and not pl.in_regions
    assert any("(time_cap_s)" in r for r in pl.reasons)


@pytest.mark.parametrize(
    "option", [{"max_orientations": 0}, {"time_cap_s": 0.0}, {"time_cap_s": float("nan")}]
)
def test_bad_caps_are_misuse(synthesis, option) -> None:
    with pytest.raises(InvalidInputError, match="time_cap_s"):
        place_hand(MESH, PROTO, synthesis, **option)


def test_lazy_regions_equal_the_full_regions(synthesis) -> None:
    """Oracle: the regions from every candidate's cq at once (`regions_at` on
    `contact_values64`) and from the search's bound, contact by contact."""
    from planner.hand.placement.linkwise.region_rows import lazy_regions, regions_at
    from planner.search import contact_values64

    ggp = PROTO.generalize()
    rot = synthesis.grasps[0].orientation.rotation
    values = contact_values64(ggp, synthesis.surface, rot).T
    full = regions_at(values, 0.3)
    lazy = lazy_regions(ggp, synthesis.surface, rot, synthesis.grasps[0].lower_bound, 0.3)
    assert not isinstance(full, str) and not isinstance(lazy, str)
    assert lazy.bound == pytest.approx(full.bound, abs=1e-12)
    assert lazy.threshold == pytest.approx(full.threshold, abs=1e-12) and lazy.threshold > 0
    for i in range(len(PROTO.links)):
        np.testing.assert_array_equal(lazy.members[i], full.members[i])
    np.testing.assert_array_equal(lazy.sizes(), full.sizes())
    why = lazy_regions(ggp, synthesis.surface, rot, -0.01, 0.3)
    assert isinstance(why, str) and "<= 0" in why


def test_palm_grid_starts_at_the_prototype_and_covers_the_face(synthesis, cache_dir) -> None:
    """The palm poses tried: the prototype's contact offset at its yaw first, then the
    face's edges and corners at every yaw of the circle, each (offset, yaw, row) once."""
    from planner.hand.placement.linkwise.palm import FACE_GRID, YAW_CIRCLE, YAW_FAN, _palm_grid

    ctx = Context(MESH, PROTO, synthesis, None, 1e-3, cache_dir)
    grid = list(_palm_grid(ctx, [3, 7]))
    where, yaw, row = grid[0]
    np.testing.assert_allclose(where, ctx.proto_palm_offset)
    assert yaw == 0.0 and row == 3
    keys = [(round(w[0], 4), round(w[1], 4), round(y, 4), r) for w, y, r in grid]
    assert len(keys) == len(set(keys))
    yaws = {round(y, 4) for y in YAW_FAN + YAW_CIRCLE}
    assert len(yaws) >= 24  # the whole circle, 15 degrees apart
    for corner in ((-0.045, -0.035), (0.045, 0.035)):
        assert corner in FACE_GRID
        got = {k[2] for k in keys if (k[0], k[1]) == corner and k[3] == 7}
        assert got == yaws
