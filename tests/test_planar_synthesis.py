"""Runtime synthesis (paper section 10): bounds, the prototype self-test, stability.

Oracles: the exact hull quality (core ``grasp_quality``) of contacts recomputed here
from the reported points, normals and orientation, and the core ``lower_bound``.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import InvalidInputError, contact_wrenches, grasp_quality
from planner.planar.grasp_prototype import load_prototype
from planner.planar.polygon import load_polygon, make_polygon
from planner.planar.synthesis import DEFAULT_RESOLUTION, rotation, synthesize

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"
PROTO = load_prototype(OBJECTS / "prototype_pentagon.json")
MIDEDGE = load_prototype(OBJECTS / "prototype_pentagon_midedge.json")
TARGETS = sorted(p.stem for p in OBJECTS.glob("*.json") if not p.stem.startswith("prototype"))
CLOSE = [t for t in TARGETS if t.startswith("near_") and t != "near_circle"]


@cache
def _target(name):
    return load_polygon(OBJECTS / f"{name}.json")


def _recomputed(grasp):
    r = rotation(grasp.theta)
    w = contact_wrenches(grasp.points @ r.T, grasp.normals @ r.T, torque_scale=PROTO.torque_scale)
    return w, grasp_quality(w), PROTO.ggp.lower_bound(w)


def test_the_test_set_has_close_and_far_polygons():
    assert len(TARGETS) >= 8 and len(CLOSE) >= 4
    for name in ("triangle", "thin_rectangle", "l_shape", "star", "near_circle"):
        assert name in TARGETS


@pytest.mark.parametrize("name", TARGETS)
@pytest.mark.parametrize("objective", ["region_size", "contact_quality"])
def test_exact_quality_is_at_least_the_bound(name, objective):
    g = synthesize(PROTO, _target(name), objective=objective, resolution=1440)
    w, q, bound = _recomputed(g)
    np.testing.assert_allclose(g.wrenches, w[:, 0], atol=1e-14)
    assert g.quality == pytest.approx(q, abs=1e-12)
    assert g.lower_bound == pytest.approx(bound, abs=1e-12)
    assert q >= bound - 1e-12
    assert g.lower_bound == pytest.approx(float(np.min(g.contact_qualities)), abs=1e-12)
    core = [PROTO.ggp.contact_quality(i, w[i])[0] for i in range(PROTO.ggp.n_contacts)]
    np.testing.assert_allclose(g.contact_qualities, core, rtol=0, atol=1e-12)
    if objective == "contact_quality":
        # contacts at the maxima: the bound is the objective itself
        assert g.lower_bound == pytest.approx(g.objective_value, abs=1e-9)
        assert g.lower_bound > 0
    elif g.status == "ok":
        # every contact inside its region: the bound is at least the threshold (eq. 5)
        assert g.lower_bound >= g.threshold - 1e-9
        assert g.objective_value == pytest.approx(float(np.min(g.region_sizes)), abs=1e-12)
    # the points are on the target's boundary with outward normals
    poly = _target(name)
    for p, n, kind, f in zip(g.points, g.normals, g.kinds, g.features, strict=True):
        if kind == "edge":
            assert np.dot(p - poly.vertices[f], poly.edge_normals[f]) == pytest.approx(0, abs=1e-14)
            np.testing.assert_allclose(n, poly.edge_normals[f], atol=1e-14)
        else:
            np.testing.assert_allclose(p, poly.vertices[f], atol=1e-14)
            a, b = poly.edge_normals[f - 1], poly.edge_normals[f]
            assert a[0] * n[1] - a[1] * n[0] >= -1e-12
            assert n[0] * b[1] - n[1] * b[0] >= -1e-12


@pytest.mark.parametrize("angle", [0.0, 1.0, 4.0])
def test_prototype_self_test_recovers_orientation_and_quality(angle):
    """On its own object (rotated by ``angle``) the search returns the prototype grasp."""
    target = make_polygon(PROTO.polygon.vertices @ rotation(angle).T, "rotated prototype")
    n = DEFAULT_RESOLUTION["contact_quality"]
    g = synthesize(PROTO, target, objective="contact_quality", vertex_contacts=False)
    step = 2 * np.pi / n
    err = np.angle(np.exp(1j * (g.theta + angle)))  # the target must be turned back by -angle
    assert abs(err) <= step + 1e-12
    assert g.quality == pytest.approx(PROTO.quality, abs=1e-6)
    assert g.lower_bound <= g.quality + 1e-12


def test_prototype_like_polygons_reach_three_quarters_of_q_proto():
    """Threshold 25% of Q_proto, region-size objective (paper Fig. 5: 0.27 / 0.35 = 0.77)."""
    ratios = [
        synthesize(PROTO, _target(t), fraction=0.25, placement="best").quality / PROTO.quality
        for t in CLOSE
    ]
    assert np.mean(ratios) >= 0.75
    assert min(ratios) > 0.5


def test_paper_like_prototype_centres_reach_three_quarters_of_q_proto():
    """Mid-edge prototype (like the paper's): contacts at region centres, 25% threshold."""
    ratios = [synthesize(MIDEDGE, _target(t)).quality / MIDEDGE.quality for t in CLOSE]
    assert np.mean(ratios) >= 0.75


@pytest.mark.parametrize("proto", [PROTO, MIDEDGE], ids=["optimal", "midedge"])
def test_synthesis_on_the_prototype_object_is_at_least_q_proto(proto):
    """Property 2: the prototype itself is in GGP(TS, Q_proto), and theta = 0 is sampled,
    so the max-min contact quality is >= Q_proto and, by property 1, so is Q."""
    g = synthesize(proto, proto.polygon, objective="contact_quality")
    assert g.objective_value >= proto.quality - 1e-12
    assert g.quality >= g.lower_bound - 1e-12 >= proto.quality - 2e-12


@pytest.mark.parametrize("name", ["near_perturbed", "star"])
def test_default_resolution_is_stable_to_1e3(name):
    fine = synthesize(
        PROTO,
        _target(name),
        objective="contact_quality",
        resolution=2 * DEFAULT_RESOLUTION["contact_quality"],
    )
    base = synthesize(PROTO, _target(name), objective="contact_quality")
    assert base.optimality_gap is not None and base.optimality_gap < 1e-3
    assert abs(fine.objective_value - base.objective_value) <= base.optimality_gap + 1e-12
    assert abs(fine.quality - base.quality) < 1e-3


@pytest.mark.parametrize("name", ["triangle", "star", "near_chamfered"])
def test_default_region_size_grid_is_stable_to_1e3(name):
    base = synthesize(PROTO, _target(name))
    fine = synthesize(PROTO, _target(name), resolution=4 * DEFAULT_RESOLUTION["region_size"])
    assert base.resolution == DEFAULT_RESOLUTION["region_size"]
    assert abs(fine.quality - base.quality) < 1e-3


def test_certificate_bounds_the_objective_between_samples():
    coarse = synthesize(PROTO, _target("l_shape"), objective="contact_quality", resolution=90)
    fine = synthesize(PROTO, _target("l_shape"), objective="contact_quality", resolution=90 * 64)
    assert coarse.optimality_gap is not None
    assert fine.objective_value <= coarse.objective_value + coarse.optimality_gap + 1e-12
    # and the sampled profile of the fine grid never exceeds the coarse samples' bound
    assert np.all(fine.profile <= coarse.objective_value + coarse.optimality_gap + 1e-12)


def test_unreachable_threshold_falls_back_to_contact_quality():
    g = synthesize(PROTO, _target("near_circle"), fraction=3.0, resolution=360)
    assert g.status == "no_region_at_threshold"
    assert g.placement == "best"
    assert g.lower_bound == pytest.approx(g.objective_value, abs=1e-9)
    assert g.quality >= g.lower_bound - 1e-12


def test_bad_arguments():
    t = _target("triangle")
    with pytest.raises(InvalidInputError, match="objective"):
        synthesize(PROTO, t, objective="area")
    with pytest.raises(InvalidInputError, match="placement"):
        synthesize(PROTO, t, placement="middle")
    with pytest.raises(InvalidInputError, match="fraction"):
        synthesize(PROTO, t, fraction=0.0)
    with pytest.raises(InvalidInputError, match="resolution"):
        synthesize(PROTO, t, resolution=2)


@pytest.mark.parametrize("name", ["triangle", "near_rotated"])
def test_branch_and_bound_matches_the_full_grid(name):
    """Pruned search (128 * 4**3 cells) against every one of 7200 orientations."""
    bnb = synthesize(PROTO, _target(name), objective="contact_quality", refine=False)
    full = synthesize(
        PROTO, _target(name), objective="contact_quality", search="grid", refine=False
    )
    assert full.profile.size == 7200 and bnb.profile.size == 128
    assert bnb.optimality_gap is not None
    assert bnb.objective_value >= full.objective_value - bnb.optimality_gap - 1e-12
    assert full.objective_value >= bnb.objective_value - full.optimality_gap - 1e-12


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    radii=st.lists(st.floats(0.3, 1.0), min_size=3, max_size=9),
    scale=st.floats(0.02, 0.2),
    objective=st.sampled_from(["region_size", "contact_quality"]),
    fraction=st.sampled_from([0.1, 0.25, 0.5]),
)
def test_property_quality_at_least_bound_on_random_star_shaped_polygons(
    radii, scale, objective, fraction
):
    """Theorem (paper property 1) through the whole planar pipeline, random polygons."""
    n = len(radii)
    angles = 2 * np.pi * (np.arange(n) + 0.3 * np.sin(np.arange(n))) / n
    vertices = scale * np.array(radii)[:, None] * np.stack([np.cos(angles), np.sin(angles)], 1)
    target = make_polygon(vertices, "random")
    g = synthesize(PROTO, target, objective=objective, fraction=fraction, resolution=256)
    _, q, bound = _recomputed(g)
    assert bound == pytest.approx(g.lower_bound, abs=1e-12)
    assert q >= bound - 1e-12
    if g.status == "ok" and objective == "region_size":
        assert bound >= g.threshold - 1e-9


@pytest.mark.parametrize("proto", [PROTO, MIDEDGE], ids=["optimal", "midedge"])
@pytest.mark.parametrize("name", ["triangle", "l_shape", "star", "near_scaled_125"])
@pytest.mark.parametrize("placement", ["centre", "best"])
def test_pruned_region_size_grid_is_the_full_grid(proto, name, placement):
    """The pruned grid returns the full N-grid's maximizer, bit for bit (no refinement)."""
    kw = {"objective": "region_size", "placement": placement, "refine": False}
    pruned = synthesize(proto, _target(name), **kw)
    full = synthesize(proto, _target(name), search="grid", **kw)
    assert full.profile.size == DEFAULT_RESOLUTION["region_size"]
    assert pruned.profile.size < full.profile.size
    assert pruned.theta == full.theta
    assert pruned.objective_value == pytest.approx(full.objective_value, abs=1e-15)
    assert pruned.quality == full.quality
    assert pruned.objective_value == pytest.approx(float(np.max(full.profile)), abs=1e-15)
    np.testing.assert_allclose(pruned.params, full.params, atol=0)
