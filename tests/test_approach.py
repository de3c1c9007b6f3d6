"""Approach-and-close placement (planner.hand.placement.approach.close) and the validation loop of
planner.hand.placement.place_hand."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_placement import check_valid, synthesis_at

from planner.grasp_prototype import load_prototype
from planner.hand import closing
from planner.hand.closing import geom_distance
from planner.hand.model import FINGERS, JOINT_NAMES
from planner.hand.placement.approach import close as approach
from planner.hand.placement.approach import place_hand
from planner.hand.placement.approach.placer import FINGER_GEOMS, Attempt, Placer, quat_of
from planner.hand.placement.approach.targets import RegionRows
from planner.hand.realized import read_contacts, set_hand_pose
from planner.mesh import load_mesh
from planner.parallel import available_workers

PROTO = load_prototype("precision3")
MESH = load_mesh(PROTO.object_path)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("coacd")


@pytest.fixture(scope="module")
def placer(cache_dir) -> Placer:
    syn = synthesis_at(MESH, PROTO, [np.eye(3)])
    return Placer(MESH, PROTO, syn, None, 0.25, 1e-3, cache_dir)


def test_palm_rows_are_flat_best_first_and_spaced(placer: Placer) -> None:
    """Oracle: a brute-force greedy pass over all rows, sorted by the palm cq."""
    power = load_prototype("power7f")
    syn = synthesis_at(MESH, power, [np.eye(3)])
    pl = Placer(MESH, power, syn, None, 0.25, 1e-3, None)
    rng = np.random.default_rng(3)
    values = rng.normal(size=(len(pl.links), pl.surface.points.shape[0]))
    regions = RegionRows.at(values, 0.0)
    normal = np.array([0.0, 0.0, -1.0])  # palm facing down: rows with normals up
    got = list(approach.palm_rows(pl, regions, normal, 50))
    cos = pl.surface.normals @ -normal
    flat = [int(r) for r in np.flatnonzero(cos >= np.cos(approach.PALM_TILT))]
    flat.sort(key=lambda r: -values[pl.palm_index, r])
    want: list[int] = []
    for r in flat:
        if len(want) == 50:
            break
        pts = pl.surface.points
        if all(np.linalg.norm(pts[r] - pts[w]) >= approach.PALM_SPACING for w in want):
            want.append(r)
    assert got == want and len(got) > 3
    assert np.all(cos[got] >= np.cos(approach.PALM_TILT) - 1e-12)


def test_close_clear_touches_and_never_overlaps_earlier_fingers(placer: Placer) -> None:
    """Random rolls and flexions: each closed finger touches the object at about the
    settle depth, and never cuts into a finger closed before it."""
    model, data, info = placer.model, placer.data, placer.info
    rng = np.random.default_rng(0)
    rot = np.eye(3)
    start_pos, start_rot = rot.T @ placer.proto_palm_pos, rot.T @ placer.proto_palm_rot
    lo = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES], 0]
    closed_any = 0
    for _ in range(12):
        joints = placer.proto_joints.copy()
        joints[[0, 3, 6]] += rng.uniform(-0.4, 0.4, 3)
        joints[[1, 4, 7]] += rng.uniform(0.0, 0.6, 3)
        joints[[2, 5, 8]] = lo[[2, 5, 8]]
        set_hand_pose(model, data, info, joints, start_pos, quat_of(start_rot))
        done: list[int] = []
        for f in FINGERS:
            mine = [model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS[1:]]
            q = approach.close_clear(placer, f, "tip", done)
            mujoco.mj_kinematics(model, data)
            if q is not None:
                closed_any += 1
                d = geom_distance(model, data, info, mine)
                assert -2e-3 < d <= 0.0
            if done:
                fromto = np.zeros(6)
                gap = min(mujoco.mj_geomDistance(model, data, g, h, 0.05, fromto)
                          for g in mine for h in done)  # fmt: skip
                assert gap >= -approach.SELF_GAP - 1e-6
            done += mine
    assert closed_any >= 12


def test_order_in_regions_then_ik_then_outside(cache_dir) -> None:
    """On the prototype's own object the answer is in the regions (IK or approach); with
    IK answers vetoed, an approach pose comes next, and it is a real grasp."""
    syn = synthesis_at(MESH, PROTO, [np.eye(3)])
    pl = place_hand(MESH, PROTO, syn, cache_dir=cache_dir)
    check_valid(pl)
    assert pl.in_regions
    pl = place_hand(
        MESH,
        PROTO,
        syn,
        cache_dir=cache_dir,
        validate=lambda p: "no IK" if p.method == "ik" else None,
    )
    check_valid(pl)
    assert pl.method == "approach"
    assert pl.ik.converged and pl.ik.max_position_error_m == 0.0


def test_a_vetoed_pose_does_not_end_the_search(cache_dir) -> None:
    """The validation callback sees each pose that passed the checks; a veto is a
    reason and the search goes on; always vetoing ends in failure with the last pose."""
    syn = synthesis_at(MESH, PROTO, [np.eye(3)])
    seen = []

    def first_two_fail(placed) -> str | None:  # noqa: ANN001
        seen.append(placed.palm_pos.copy())
        return "vetoed by the test" if len(seen) <= 2 else None

    pl = place_hand(MESH, PROTO, syn, cache_dir=cache_dir, validate=first_two_fail)
    check_valid(pl)
    assert len(seen) == 3
    assert sum("vetoed by the test" in r for r in pl.reasons) == 2
    np.testing.assert_allclose(pl.palm_pos, seen[-1])
    # Distinct poses were offered.
    assert np.linalg.norm(seen[0] - seen[1]) + np.linalg.norm(seen[1] - seen[2]) > 0

    calls = []
    pl = place_hand(
        MESH,
        PROTO,
        syn,
        cache_dir=cache_dir,
        validate=lambda p: calls.append(1) or "never",
        max_validations=4,
        max_attempts=1,
        approach_poses=6,
    )
    assert not pl.success
    assert 1 <= len(calls) <= 4 + 1  # the approach budget, plus the one IK attempt
    assert any("never" in r for r in pl.reasons)
    assert np.isfinite(pl.palm_pos).all()


def test_fingers_close_one_at_a_time_from_open(placer: Placer) -> None:
    """close_fingers leaves a complete report of the pose it sets (the report is of
    the final joints, not of a trial)."""
    rot = np.eye(3)
    start_pos, start_rot = rot.T @ placer.proto_palm_pos, rot.T @ placer.proto_palm_rot
    att = Attempt(placer.proto_joints.copy(), start_pos, start_rot, [0] * 3)
    regions = RegionRows.at(
        placer.evaluator.contact_values(rot[None], exact=True)[0], 0.25 * placer.ggp.quality, 40
    )
    approach.close_fingers(placer, att, rot, regions.thresholds)
    set_hand_pose(
        placer.model, placer.data, placer.info, att.joints, att.palm_pos, quat_of(att.palm_rot)
    )
    again = read_contacts(placer.model, placer.data, placer.info, placer.links)
    assert att.report is not None
    assert again.missing(placer.links) == att.report.missing(placer.links)
    assert again.max_penetration_m == pytest.approx(att.report.max_penetration_m)


def test_geom_distance_culling_matches_brute_force(placer: Placer) -> None:
    """The bounding-sphere culling of geom_distance changes nothing: random hand poses
    around a non-convex object (several convex parts), against every part in turn."""
    mesh = load_mesh("objects/l_bracket.stl")
    syn = synthesis_at(mesh, PROTO, [np.eye(3)])
    pl = Placer(mesh, PROTO, syn, None, 0.25, 1e-3, None)
    model, data, info = pl.model, pl.data, pl.info
    assert len(info.object_geom_ids) > 1
    rng = np.random.default_rng(5)
    geoms = [model.geom(f"{f}_{g}_collision").id for f in FINGERS for g in ("middle", "tip")]
    fromto = np.zeros(6)
    for _ in range(40):
        joints = rng.uniform(-0.3, 1.5, 9)
        pos = rng.normal(scale=0.05, size=3)
        q = rng.normal(size=4)
        set_hand_pose(model, data, info, joints, pos, q / np.linalg.norm(q))
        mujoco.mj_kinematics(model, data)
        brute = min(
            min(
                mujoco.mj_geomDistance(model, data, g, p, 0.05, fromto)
                for p in info.object_geom_ids
            )
            for g in geoms
        )
        assert geom_distance(model, data, info, geoms) == pytest.approx(brute, abs=1e-12)


def test_reaches_and_sweep_match_brute_force() -> None:
    """`reaches` (culled by bounding spheres and boxes) and `Sweep.deep` (culled once
    per hinge interval) answer `min distance <= -depth` exactly as every pair does:
    random hand poses around a non-convex object, against the object and against
    another finger's geoms."""
    mesh = load_mesh("objects/l_bracket.stl")
    syn = synthesis_at(mesh, PROTO, [np.eye(3)])
    pl = Placer(mesh, PROTO, syn, None, 0.25, 1e-3, None)
    model, data, info = pl.model, pl.data, pl.info
    rng = np.random.default_rng(7)
    fromto = np.zeros(6)
    others = [model.geom(f"f2_{g}_collision").id for g in FINGER_GEOMS]
    adr = info.hand_qpos_adr[JOINT_NAMES.index("f1_j3")]

    def brute(geoms: list[int], parts: list[int], depth: float) -> bool:
        mujoco.mj_kinematics(model, data)
        d = min(
            mujoco.mj_geomDistance(model, data, g, p, 0.05, fromto) for g in geoms for p in parts
        )
        return d <= -depth

    answers = set()
    for _ in range(30):
        joints = rng.uniform(-0.3, 1.5, 9)
        pos = rng.normal(scale=0.04, size=3)
        q = rng.normal(size=4)
        set_hand_pose(model, data, info, joints, pos, q / np.linalg.norm(q))
        geoms = [model.geom(f"f1_{g}_collision").id for g in FINGER_GEOMS[1:]]
        for against, depth in ((None, 3e-4), (others, approach.SELF_GAP)):
            parts = list(info.object_geom_ids) if against is None else others
            mujoco.mj_kinematics(model, data)
            want = brute(geoms, parts, depth)
            assert closing.reaches(model, data, info, geoms, depth, against=against) == want
            lo, hi = -0.26, 2.0
            sweep = closing.Sweep(model, data, info, adr, lo, hi, geoms, depth, against)
            for x in np.linspace(lo, hi, 9):
                sweep.narrow(lo, hi)
                got = sweep.deep(float(x))
                assert got == brute(geoms, parts, depth)
                answers.add(got)
                lo = float(x)  # the interval shrinks as in a bisection
    assert answers == {True, False}


def test_approach_attempts_do_not_depend_on_workers(placer: Placer) -> None:
    """The closings of one orientation, forked over two processes, are those of one."""
    assert available_workers(2) == 2  # the fork is really taken here
    rot = np.eye(3)
    regions = RegionRows.at(
        placer.evaluator.contact_values(rot[None], exact=True)[0], 0.25 * placer.ggp.quality, 40
    )
    points = placer.synthesis.grasps[0].points
    one = list(approach.approach_attempts(placer, points, rot, regions, 4, workers=1))
    two = list(approach.approach_attempts(placer, points, rot, regions, 4, workers=2))
    assert len(one) == len(two) > 1
    for a, b in zip(one, two, strict=True):
        assert np.array_equal(a.joints, b.joints)
        assert np.array_equal(a.palm_pos, b.palm_pos)
        assert np.array_equal(a.palm_rot, b.palm_rot)
        assert a.report is not None and b.report is not None
        assert a.report.max_penetration_m == b.report.max_penetration_m
        assert a.report.self_pairs == b.report.self_pairs
        for c, d in zip(a.report.contacts, b.report.contacts, strict=True):
            assert (c is None) == (d is None)
            if c is not None and d is not None:
                assert np.array_equal(c.point, d.point) and np.array_equal(c.normal, d.normal)
