"""The direct-search baseline: its reported Q is the hull Q of its reported contacts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner import InvalidInputError, contact_wrenches, grasp_quality
from planner.planar.baseline import PerimeterGrasp, direct_search
from planner.planar.grasp_prototype import load_prototype
from planner.planar.polygon import load_polygon
from planner.planar.synthesis import rotation

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"
PROTO = load_prototype(OBJECTS / "prototype_pentagon.json")


def test_perimeter_coordinates_map_onto_edges():
    grasp = PerimeterGrasp(PROTO.curve)
    lengths = PROTO.curve.edge_length
    u = np.array(
        [0.0, lengths[0] * 0.5, lengths[0] + 1e-9, grasp.perimeter - 1e-9, grasp.perimeter]
    )
    e, s = grasp.locate(u)
    np.testing.assert_array_equal(e, [0, 0, 1, PROTO.polygon.n - 1, 0])
    np.testing.assert_allclose(s, [0, lengths[0] * 0.5, 1e-9, lengths[-1] - 1e-9, 0], atol=1e-15)


def test_direct_search_reaches_a_target_and_reports_its_true_quality():
    target = load_polygon(OBJECTS / "near_perturbed.json")
    curve = PROTO.curve_of(target)
    goal = 0.8 * PROTO.quality
    res = direct_search(curve, 5, np.random.default_rng(1), target=goal, time_cap_s=20.0)
    assert res.time_to_target_s is not None and res.quality >= goal
    assert res.time_to(goal) == res.time_to_target_s
    assert [q for _, q in res.history] == sorted(q for _, q in res.history)
    r = rotation(res.theta)
    e, _ = PerimeterGrasp(curve).locate(res.positions)
    w = contact_wrenches(
        res.points @ r.T, curve.edge_normal[e] @ r.T, torque_scale=curve.torque_scale
    )
    assert grasp_quality(w) == pytest.approx(res.quality, abs=1e-12)


def test_direct_search_respects_its_time_cap():
    curve = PROTO.curve_of(load_polygon(OBJECTS / "star.json"))
    res = direct_search(curve, 5, np.random.default_rng(0), target=2.0, time_cap_s=0.3)
    assert res.time_to_target_s is None and res.time_to(2.0) is None
    assert res.time_s < 1.5 and res.evaluations > 10
    with pytest.raises(InvalidInputError):
        direct_search(curve, 2, np.random.default_rng(0))
