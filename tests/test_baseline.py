"""The 3-D direct-search baseline, and a smoke test of the search benchmark."""

from __future__ import annotations

import dataclasses
import json
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from planner.baseline import direct_search
from planner.bench import BENCHMARKS
from planner.bench import search as bench
from planner.boundary import boundary_surface
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.quality import grasp_quality
from planner.synthesis import synthesize_contacts
from planner.task import EllipsoidTask
from planner.wrench import contact_wrenches

OBJECTS = Path(__file__).resolve().parents[1] / "objects"
PROTO = load_prototype("barrel7")
BOX = load_mesh(OBJECTS / "box.stl")
#: Candidates of a non-convex object (faces, sharp edges, sharp vertices).
SURFACE = boundary_surface(load_mesh(OBJECTS / "l_bracket.stl"), torque_scale=PROTO.torque_scale)
#: An anisotropic task: Q then depends on the orientation, which the search moves.
TASK = EllipsoidTask(np.diag([1.0, 0.5, 0.25, 0.8, 0.6, 0.3]))


@pytest.mark.parametrize("task", [None, TASK], ids=["ball", "ellipsoid"])
def test_quality_is_the_hull_quality_of_the_returned_contacts(task):
    res = direct_search(SURFACE, 7, np.random.default_rng(1), task=task, max_evaluations=300)
    assert res.quality > 0  # it found a force-closure grasp (seeded: deterministic)
    assert res.evaluations == 300 and res.time_to_target_s is None
    # Recomputed from the points and normals, rotated (independently of the stored rows).
    r = res.rotation
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    if task is None:
        np.testing.assert_array_equal(r, np.eye(3))  # Q(TS_ball) ignores the orientation
    else:
        assert not np.allclose(r, np.eye(3))
    w = contact_wrenches(res.points @ r.T, res.normals @ r.T, torque_scale=PROTO.torque_scale)
    assert grasp_quality(w, task) == pytest.approx(res.quality, rel=1e-9, abs=1e-12)
    assert grasp_quality(res.wrenches, task) == pytest.approx(res.quality, rel=1e-9, abs=1e-12)
    np.testing.assert_array_equal(res.points, SURFACE.points[res.rows])
    assert len(set(res.rows.tolist())) == 7


def test_improves_monotonically_and_a_longer_run_extends_a_shorter_one():
    short = direct_search(SURFACE, 7, np.random.default_rng(5), max_evaluations=300)
    long = direct_search(SURFACE, 7, np.random.default_rng(5), max_evaluations=1200)
    for res in (short, long):
        times, evals, qs = (np.array(x) for x in zip(*res.history, strict=True))
        assert np.all(np.diff(qs) > 0) and np.all(np.diff(evals) > 0)
        assert np.all(np.diff(times) >= 0) and times[-1] <= res.time_s
        assert qs[-1] == res.quality and evals[-1] <= res.evaluations
        assert res.time_to(qs[0]) == times[0] and res.time_to(qs[-1] + 1e-9) is None
    n = len(short.history)
    assert [h[1:] for h in long.history[:n]] == [h[1:] for h in short.history]
    assert long.quality >= short.quality


def test_deterministic_with_a_seeded_generator():
    a = direct_search(SURFACE, 7, np.random.default_rng(11), task=TASK, max_evaluations=400)
    b = direct_search(SURFACE, 7, np.random.default_rng(11), task=TASK, max_evaluations=400)
    c = direct_search(SURFACE, 7, np.random.default_rng(12), task=TASK, max_evaluations=400)
    np.testing.assert_array_equal(a.rows, b.rows)
    np.testing.assert_array_equal(a.rotation, b.rotation)
    assert a.quality == b.quality and a.restarts == b.restarts
    assert [h[1:] for h in a.history] == [h[1:] for h in b.history]
    assert [h[1:] for h in a.history] != [h[1:] for h in c.history]


def test_local_search_beats_random_sampling_at_equal_evaluations():
    budget = 800
    res = direct_search(SURFACE, 7, np.random.default_rng(0), max_evaluations=budget)
    rng = np.random.default_rng(0)
    best = max(
        grasp_quality(SURFACE.wrenches[rng.choice(len(SURFACE), 7, replace=False)])
        for _ in range(budget)
    )
    assert res.quality > best


def test_respects_its_time_cap_and_stops_at_the_target():
    res = direct_search(SURFACE, 7, np.random.default_rng(0), target=10.0, time_cap_s=0.3)
    assert res.time_to_target_s is None and res.time_to(10.0) is None
    assert 0.3 <= res.time_s < 0.6 and res.evaluations > 20 and res.restarts >= 1
    goal = 0.5 * res.quality
    hit = direct_search(SURFACE, 7, np.random.default_rng(0), target=goal, time_cap_s=5.0)
    assert hit.time_to_target_s is not None and hit.quality >= goal
    assert hit.time_to(goal) == hit.time_to_target_s <= hit.time_s < 5.0


def test_bad_arguments_raise():
    rng = np.random.default_rng(0)
    for kwargs in (
        {"n_contacts": 0},
        {"n_contacts": len(SURFACE) + 1},
        {"n_contacts": 7, "time_cap_s": 0.0},
        {"n_contacts": 7, "max_evaluations": 0},
        {"n_contacts": 7, "local_fraction": 1.5},
        {"n_contacts": 7, "patience": 0},
    ):
        with pytest.raises(InvalidInputError):
            direct_search(SURFACE, rng=rng, **kwargs)


def test_benchmark_functions_on_a_small_object():
    assert BENCHMARKS["search"] == "planner.bench.search"
    head = bench.bench_headline(BOX, PROTO, covering_deg=40.0, repeats=1, warm_up=False)
    t = head["timings_s"]
    assert set(t) == {"surface", "grid", "bnb", "refine", "contacts", "total"}
    assert sum(v for k, v in t.items() if k != "total") == pytest.approx(t["total"], rel=0.05)
    assert head["search_time_s"] == t["total"] > 0
    assert head["meets_target_2s"] == (t["total"] <= 2.0)
    assert 0 < head["quality"] and head["lower_bound"] <= head["quality"]
    cert = head["certificate"]
    assert cert["gap"] >= 0 and cert["upper_bound"] >= cert["best"]
    assert head["covering_radius_deg"] <= 40.0 and cert["cells_evaluated"] >= 256
    mem = head["memory"]
    assert 0 < mem["tracemalloc_peak_mb"] < 2048 and mem["maxrss_delta_mb"] >= 0

    ratio = bench.bench_ratio("box", BOX, PROTO, covering_deg=40.0, cap_s=0.2, seeds=1)
    # Our Q, recomputed: the same (deterministic) search, its contacts through the hull.
    ours = synthesize_contacts(BOX, PROTO, covering_deg=40.0).best
    r = ours.orientation.rotation
    w = contact_wrenches(ours.points @ r.T, ours.normals @ r.T,
                         torque_scale=PROTO.torque_scale, friction=PROTO.friction)  # fmt: skip
    q = grasp_quality(w, PROTO.generalize().task)
    assert q > 0 and ratio["ours_quality"] == pytest.approx(q, rel=1e-9)
    assert ratio["ours_force_closure"] and ratio["ours_time_s"] > 0
    # The baseline stops at our Q or at its cap: a reported time goes with a Q of at
    # least ours, no time with less (the lower-bound case), whichever happened.
    (reached,), (best,) = ratio["baseline_time_to_our_q_s"], ratio["baseline_best_q_per_seed"]
    assert ratio["ratio_is_lower_bound"] == (reached is None)
    if reached is None:
        assert best < ratio["ours_quality"] and ratio["ratio"] == pytest.approx(
            0.2 / ratio["ours_time_s"]
        )
    else:
        assert reached > 0 and best >= ratio["ours_quality"]

    table = bench.bench_scaling(
        (600,),
        (40.0, 30.0),
        estimate_over_s=0.0,
        estimate_subset=32,
        trace_under_s=0.0,
        isolate=False,
    )
    measured, estimated = table["rows"]
    assert not measured["estimated"] and estimated["estimated"]
    assert measured["faces"] == estimated["faces"] == 1080  # toy_plane(segments=8), k = 1
    assert measured["cells"] == 256 and estimated["cells"] == 2048
    assert estimated["timings_s"]["grid_subset_measured"] < estimated["timings_s"]["grid"]
    assert measured["tracemalloc_peak_mb"] is None is estimated["tracemalloc_peak_mb"]
    assert 0 <= measured["maxrss_delta_mb"] < measured["maxrss_process_peak_mb"] < 2048
    assert table["memory_under_2gb_at_largest"] and table["largest_faces"] == 1080
    json.dumps({"headline": head, "ratio": ratio, "scaling": table})  # plain JSON values


def test_small_surface_reaches_the_brute_force_optimum():
    """Ten candidates, seven contacts: all 120 choices by brute force (the core's hull Q
    of each), against the search with enough evaluations to get there."""
    seed = direct_search(SURFACE, 7, np.random.default_rng(1), max_evaluations=300)
    rows = np.concatenate([seed.rows, np.random.default_rng(2).choice(len(SURFACE), 3)])
    small = dataclasses.replace(
        SURFACE,
        **{
            f: getattr(SURFACE, f)[rows]
            for f in ("points", "normals", "kind", "feature", "wrenches", "slack")
        },
    )
    brute = max(grasp_quality(small.wrenches[list(c)]) for c in combinations(range(10), 7))
    assert brute >= seed.quality > 0
    res = direct_search(small, 7, np.random.default_rng(3), max_evaluations=2000, neighbours=4)
    assert res.quality == pytest.approx(brute, rel=1e-12)
