"""The default plan's guarantee on fingertip grasps (planner.hand.placement.tips).

- On a box made here, the default plan is validated with every realized contact
  inside its region: realized bound >= threshold > 0, in_regions true; recomputed
  independently from the plan's realized contacts (wrenches rotated by the plan's
  orientation; Q as the origin's distance to the nearest facet of scipy's hull of the
  wrenches; the bound from the prototype's own hull facets, eq. 6, with scipy alone),
  Q >= bound > 0.
- A pose with a fingertip moved out of its region is rejected with that reason.
- Without a guaranteed pose, the plan falls back to the approach placement and says
  in_regions false.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from guarantee_oracle import recompute

from planner.grasp_prototype import load_prototype
from planner.pipeline import PlanOptions
from planner.pipeline.portfolio import plan_grasp
from planner.pipeline.run import run_pipeline


@pytest.fixture(scope="module")
def box_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 7 x 5 x 4 cm box, its centre off the origin (the plan's frame is its COM)."""
    box = trimesh.creation.box(extents=(0.07, 0.05, 0.04))
    box.apply_translation((0.01, -0.02, 0.03))
    path = tmp_path_factory.mktemp("guarantee") / "box.stl"
    box.export(path)
    return path


@pytest.fixture(scope="module")
def box_plan(box_path: Path) -> dict:
    return plan_grasp(box_path)


def test_default_plan_on_a_box_is_inside_its_regions(box_plan: dict) -> None:
    plan = box_plan
    assert plan["status"] == "ok", plan["reasons"]
    assert plan["prototype"] == "precision3"
    place = plan["placement"]
    assert place["method"] == "tips" and place["in_regions"] is True
    t = place["threshold"]
    assert t is not None and t > 0
    realized = plan["realized"]
    assert realized["lower_bound"] >= t
    assert plan["squeeze"]["friction"]["passed"]
    assert plan["collision"]["max_penetration_m"] <= 1e-3
    for c in realized["contacts"]:
        assert c["margin"] == pytest.approx(c["contact_quality"] - t, abs=1e-12)
        assert c["margin"] >= 0

    q, cq = recompute(plan)  # scipy's hulls alone, at the plan's orientation
    bound = float(cq.min())
    assert cq == pytest.approx([c["contact_quality"] for c in realized["contacts"]], abs=1e-7)
    assert bound == pytest.approx(realized["lower_bound"], abs=1e-7)
    assert q == pytest.approx(realized["quality"], abs=1e-7)
    assert q >= bound - 1e-12 and bound >= t > 0


def test_a_tip_outside_its_region_is_rejected(box_path: Path) -> None:
    """The accepted pose, with one fingertip moved onto a point of the surface whose cq
    is below t (the same finger's joints solved for it): the check says it is outside
    its region, naming the contact."""
    from planner.hand.model import finger_joints
    from planner.hand.placement.tips.check import check_pose
    from planner.hand.placement.tips.driver import Scene
    from planner.hand.placement.tips.reach import TIP_RADIUS
    from planner.hand.placement.tips.targets import DEPTH, tip_regions
    from planner.rotations import mat_of

    result = run_pipeline(box_path, "precision3", PlanOptions())
    placed = result.placed.placement
    assert placed is not None and placed.method == "tips" and placed.in_regions
    loaded, syn = result.loaded, result.synthesized.synthesis
    sc = Scene(loaded.mesh, loaded.prototype, syn, loaded.friction, 1e-3, None)
    rot = placed.rotation
    regions = tip_regions(sc, rot, placed.threshold / tip_regions(sc, rot, 0.5).bound)
    assert not isinstance(regions, str)
    assert regions.threshold == pytest.approx(placed.threshold, rel=1e-9)
    pos, prot = placed.palm_pos, mat_of(placed.palm_wxyz)
    # Finger 0's contact slid along its face to the nearest point with cq_0 < t that
    # the finger reaches from the same palm pose.
    i, c = 0, placed.contacts[0]
    reach = sc.reaches[i]
    tip = None
    tangents = np.linalg.svd(c.normal[None])[2][1:]
    for d in np.linspace(0.002, 0.03, 29):
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
            p = c.point + d * (np.cos(a) * tangents[0] + np.sin(a) * tangents[1])
            if sc.contact_quality(i, p, c.normal, rot) >= placed.threshold - 0.01:
                continue
            local = (p + (TIP_RADIUS - DEPTH) * c.normal - pos) @ prot
            _, g = reach.nearest(local[None])
            trial = reach.solve(local, int(g[0]))
            if trial.error < 1e-4:
                tip = trial
                break
        if tip is not None:
            break
    assert tip is not None
    joints = placed.joints.copy()
    joints[finger_joints(reach.finger)] = tip.joints
    verdict = check_pose(sc, regions, placed.orientation_index, joints, pos, prot)
    assert isinstance(verdict, str)
    assert verdict.startswith("contact outside its region: f1_tip_contact cq ")
    # The accepted pose itself passes the same check, with the plan's figures.
    ok = check_pose(sc, regions, placed.orientation_index, placed.joints, pos, prot)
    assert not isinstance(ok, str) and ok.lower_bound == pytest.approx(placed.lower_bound)


def test_without_a_guaranteed_pose_the_approach_placement_holds(
    box_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No fingertip can be put on its region (the reach tolerance made impossible): the
    plan is still validated by the approach placement, says in_regions false with no
    threshold, and its reasons say why the guaranteed placement found nothing."""
    from planner.hand.placement.tips import driver

    monkeypatch.setattr(driver, "REACH_TOL", -1.0)
    plan = plan_grasp(box_path)
    assert plan["status"] == "ok", plan["reasons"]
    place = plan["placement"]
    assert place["method"] in ("approach", "ik")
    assert place["in_regions"] is False and place["threshold"] is None
    assert plan["squeeze"]["friction"]["passed"]
    assert any(r.startswith("inside the regions: ") for r in place["reasons"])


def test_an_object_without_regions_is_said_so(tmp_path: Path) -> None:
    """A frictionless prototype whose bound is <= 0 everywhere has no regions at t > 0:
    the tips placement refuses every orientation with that reason (a value, no error)."""
    from planner.hand.placement.tips import place_hand
    from planner.synthesis import synthesize_contacts

    mesh_path = tmp_path / "cyl.stl"
    trimesh.creation.cylinder(radius=0.02, height=0.08, sections=48).export(mesh_path)
    from planner.mesh import load_solid

    mesh = load_solid(mesh_path)
    proto = load_prototype("precision3")
    syn = synthesize_contacts(mesh, proto, friction=None, covering_deg=30.0, top_k=2)
    assert all(g.lower_bound <= 0 for g in syn.grasps)  # three frictionless tips: no closure
    placed = place_hand(mesh, proto, syn, friction=None)
    assert not placed.success and not placed.in_regions
    assert placed.reasons and all("no region at a threshold t > 0" in r for r in placed.reasons)


def test_a_mesh_of_few_faces_gets_more_face_candidates(tmp_path: Path) -> None:
    """face_spacing_for: a 12-triangle box gets about MIN_FACE_SAMPLES face candidates
    (sub-triangle centroids, every one on the box), a finely meshed sphere keeps one
    per face (None)."""
    from planner.boundary import FACE, boundary_surface
    from planner.mesh import load_solid
    from planner.pipeline import constants
    from planner.synthesis import face_spacing_for

    box = trimesh.creation.box(extents=(0.08, 0.05, 0.03))
    box.export(tmp_path / "box.stl")
    mesh = load_solid(tmp_path / "box.stl")
    assert mesh.n_faces == 12
    spacing = face_spacing_for(mesh, constants.MIN_FACE_SAMPLES)
    assert spacing is not None and 0 < spacing < 0.02
    surf = boundary_surface(mesh, torque_scale=20.0, face_spacing=spacing)
    faces = surf.points[surf.kind == FACE]
    assert 0.5 * constants.MIN_FACE_SAMPLES <= len(faces) <= 2 * constants.MIN_FACE_SAMPLES
    half = np.array([0.04, 0.025, 0.015])  # the COM frame: the box's centre at 0
    assert (np.abs(np.abs(faces) - half).min(axis=1) < 1e-9).all()
    trimesh.creation.icosphere(subdivisions=4, radius=0.03).export(tmp_path / "sphere.stl")
    fine = load_solid(tmp_path / "sphere.stl")
    assert fine.n_faces >= constants.MIN_FACE_SAMPLES
    assert face_spacing_for(fine, constants.MIN_FACE_SAMPLES) is None


def test_no_triangles_give_no_face_samples() -> None:
    """A region whose near rows are all sharp-edge rows resamples no face: no points,
    not an error (a 12-face book crashed the plan before, with 2000 face candidates)."""
    from planner.hand.placement.tips.targets import face_samples

    points, owner = face_samples(np.zeros((0, 3, 3)), 1.5e-3)
    assert points.shape == (0, 3) and owner.shape == (0,)
    tri = np.array([[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]]])
    points, owner = face_samples(tri, 1.5e-3)
    assert len(points) > 1 and (owner == 0).all()
    assert (points[:, 0] > 0).all() and (points.sum(axis=1) < 0.01).all()  # inside it
