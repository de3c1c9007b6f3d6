"""The viewer's Plan button plans as ``grasp plan`` does: the same pipeline, the same
defaults, so the same plan of a mesh (field by field, clocks aside)."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np

from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.pipeline import constants, plan_grasp
from planner.pipeline.compare import diff
from planner.viewer.app import ViewerOptions
from planner.viewer.session import run_plan

TOY_PLANE = Path(__file__).resolve().parents[1] / "objects" / "toy_plane.stl"


def test_run_plan_defaults_are_grasp_plans() -> None:
    defaults = {k: p.default for k, p in inspect.signature(run_plan).parameters.items()}
    assert defaults["covering_deg"] == constants.DEFAULT_COVERING_DEG
    assert defaults["top_k"] == constants.DEFAULT_TOP_K
    assert defaults["friction"] is None and defaults["seed"] == 0
    options = ViewerOptions()  # what the Plan button passes to run_plan
    assert options.covering_deg == constants.DEFAULT_COVERING_DEG
    assert options.top_k == constants.DEFAULT_TOP_K and options.friction is None


def test_viewer_plan_of_the_toy_plane_equals_grasp_plans() -> None:
    """precision3 (``--prototype auto``'s first) on the toy plane: the viewer's plan is
    ``grasp plan --prototype precision3``'s in every field but the clocks, and what the
    viewer shows (contacts, hand, realized Q) is that plan's."""
    messages: list[tuple[str, float]] = []
    state = run_plan(
        load_mesh(TOY_PLANE), load_prototype("precision3"), lambda m, f: messages.append((m, f))
    )
    cli = plan_grasp(TOY_PLANE, prototype="precision3", budget_s=float("inf"))
    assert state.plan is not None
    assert list(diff(cli, state.plan)) == []
    assert cli["squeeze"]["friction"]["passed"] is not None  # the squeeze ran in both
    fractions = [f for _, f in messages]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert [m for m, _ in messages][1:3] == ["orientation search", "hand placement"]
    k = cli["orientation_index"]
    np.testing.assert_allclose(state.grasps[k].points, [c["point"] for c in cli["contacts"]])
    if cli["realized"]["quality"] is not None:
        assert state.realized_quality == cli["realized"]["quality"]
        np.testing.assert_allclose(state.hands[k].joints, cli["hand"]["qpos"])
    assert state.placement_success == (cli["status"] == "ok")
