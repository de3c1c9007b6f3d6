"""Selection of the prototype by the bound (planner.selection): the ranking's candidate
subsample, its conservative bound, the library and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from planner.boundary import boundary_surface
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.mesh import mesh_from_arrays
from planner.search import contact_values64
from planner.selection import library, rank_prototypes, spread_rows, subsample


def _capsule():
    c = trimesh.creation.capsule(height=0.06, radius=0.02, count=[16, 16])
    return mesh_from_arrays(c.vertices, c.faces)


def test_subsample_spreads_and_its_bound_never_exceeds_the_full_one() -> None:
    """A max over fewer candidates: at any orientation the subsample's max-min cq is at
    most the full surface's (the ranking is conservative)."""
    mesh = _capsule()
    proto = load_prototype("precision3")
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=proto.friction)
    rows = spread_rows(surface, 120)
    assert 60 <= rows.size <= 144 and np.all(np.diff(rows) > 0)
    # Spread: every candidate is within 2.5 cm of a kept one.
    d = np.linalg.norm(surface.points[:, None] - surface.points[rows][None], axis=2).min(axis=1)
    assert d.max() < 0.025
    sub = subsample(surface, rows)
    for seed in range(5):
        rot = Rotation.random(random_state=seed).as_matrix()
        full = contact_values64(ggp, surface, rot).max(axis=0).min()
        part = contact_values64(ggp, sub, rot).max(axis=0).min()
        assert part <= full + 1e-12


def test_ranking_is_sorted_and_conservative() -> None:
    mesh = _capsule()
    protos = [load_prototype("precision3"), load_prototype("power7")]
    ranked = rank_prototypes(mesh, protos, 60.0)
    assert [r.bound for r in ranked] == sorted((r.bound for r in ranked), reverse=True)
    assert {r.name for r in ranked} == {"precision3", "power7"}
    for r in ranked:
        proto = next(p for p in protos if p.name == r.name)
        surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=proto.friction)
        rot = Rotation.from_quat(r.orientation_wxyz, scalar_first=True).as_matrix()
        full = contact_values64(proto.generalize(), surface, rot).max(axis=0).min()
        assert r.bound <= full + 1e-9


def test_ranking_bounds_are_the_dense_evaluators() -> None:
    """The ranking's fast (screened) searches give the dense evaluator's bounds and
    orientations exactly, for a frictional whole-hand prototype too."""
    mesh = _capsule()
    protos = [load_prototype("precision3"), load_prototype("power7f")]
    fast = rank_prototypes(mesh, protos, 60.0)
    dense = rank_prototypes(mesh, protos, 60.0, method="dense")
    assert [r.name for r in fast] == [r.name for r in dense]
    for a, b in zip(fast, dense, strict=True):
        assert a.bound == b.bound
        assert np.array_equal(a.orientation_wxyz, b.orientation_wxyz)
        assert [c.objective for c in a.result.top] == [c.objective for c in b.result.top]


def test_library_holds_hand_prototypes_and_names_a_bad_file(tmp_path: Path) -> None:
    names = {p.name for _, p in library()}
    assert {"precision3", "power7f"} <= names and "barrel7" not in names  # no links
    good = json.loads(Path(library()[0][0]).read_text())
    (tmp_path / "good.json").write_text(json.dumps(good))
    (tmp_path / "broken.json").write_text("{ not json")
    with pytest.raises(InvalidInputError, match="broken.json"):
        library(tmp_path)
