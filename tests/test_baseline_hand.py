"""The sampling hand planner (planner.baseline_hand) and ``grasp bench baseline``.

Analytic objects made here (a box, a cylinder), results checked independently: contacts
against the box's signed distance, force closure with the box's own face normals, the
squeeze verdict re-derived from its per-direction figures, collisions re-measured.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import trimesh

from planner.baseline_hand import (
    BaselineConfig,
    close_hand,
    draw_sample,
    hand_scene,
    plan_baseline,
)
from planner.baseline_hand.hands import open_hand, palm_rotation
from planner.bench import BENCHMARKS
from planner.bench import baseline as bench
from planner.exceptions import InvalidInputError
from planner.hand.contacts import hand_object_distances
from planner.hand.realized import set_hand_pose
from planner.mesh import mesh_from_arrays
from planner.quality import grasp_quality
from planner.wrench import contact_wrenches

HALF = np.array([0.03, 0.02, 0.025])  # half extents of the test box [m]


def _box():
    box = trimesh.creation.box(extents=2 * HALF)
    return mesh_from_arrays(box.vertices, box.faces, solid=True)


@pytest.fixture(scope="module")
def box():
    return _box()


@pytest.fixture(scope="module")
def box_scene(box):
    return hand_scene(box)


def box_sdf(p: np.ndarray) -> np.ndarray:
    """Signed distance [m] of points (n, 3) to the box (centred: its COM is 0)."""
    q = np.abs(p) - HALF
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0.0)


def box_normal_cone(p: np.ndarray, n: np.ndarray, tol: float = 1.5e-3) -> np.ndarray:
    """The box's outward normals (k, 3) nearest to `n` in its normal cone at points
    (k, 3) near its surface, and whether `n` lies in that cone (the faces within `tol`
    of each point: one face, an edge's two, a corner's three)."""
    active = np.abs(np.abs(p) - HALF) <= tol
    sign = np.sign(p)
    inside = np.where(active, np.maximum(n * sign, 0.0) * sign, 0.0)
    ok = np.all(np.where(active, n * sign >= -0.05, np.abs(n) <= 0.05), axis=1)
    return inside / np.linalg.norm(inside, axis=1, keepdims=True), ok


@pytest.fixture(scope="module")
def first_grasp(box):
    result = plan_baseline(box, budget_s=120.0, seed=0, max_grasps=1)
    assert result.grasps, result.reasons
    return result


def test_a_validated_grasp_of_a_box_checked_independently(box, first_grasp):
    grasp = first_grasp.grasps[0]
    hand = grasp.hand
    assert 0 < grasp.time_s <= first_grasp.budget_s
    pts = np.array([c.point for c in hand.contacts])
    nrm = np.array([c.normal for c in hand.contacts])
    # Every contact touches the box: on its surface (MuJoCo's point is midway in the
    # overlap, the settle depth is 0.3 mm, the report margin 0.5 mm).
    assert np.all(np.abs(box_sdf(pts)) <= 1.5e-3), box_sdf(pts)
    # MuJoCo's normals lie in the box's normal cones there (a face's normal, or between
    # an edge's two faces); force closure again with the box's own cone normals.
    analytic, in_cone = box_normal_cone(pts, nrm)
    assert np.all(in_cone), nrm
    assert np.all(np.einsum("ij,ij->i", analytic, nrm) > 0.99)
    w = contact_wrenches(pts, analytic, torque_scale=1.0 / np.linalg.norm(HALF), friction=(0.6, 8))
    assert grasp_quality(w) > 0
    # Collisions re-measured on a fresh scene: no hand geom deeper than the limit.
    scene = hand_scene(box)
    set_hand_pose(scene.model, scene.data, scene.info, hand.joints, hand.palm_pos, hand.palm_wxyz)
    dist = hand_object_distances(scene.model, scene.data, scene.info)
    assert dist.dist.min() >= -1e-3 - 1e-6
    assert dist.dist.min() <= 5e-4  # and it touches
    # The squeeze verdict re-derived from its figures (5 cm, 15 degrees, every force).
    sq = grasp.squeeze
    forces = [d for d in sq.directions if d.kind == "force"]
    assert len(forces) == 6
    for d in forces:
        assert max(d.max_translation_m, d.start_translation_m) < 0.05
        assert max(d.max_rotation_deg, d.start_rotation_deg) < 15.0
    assert sq.passed and sq.mode == "frictional"


def test_the_grasp_is_the_first_of_the_runs_stamps(first_grasp):
    result = first_grasp
    assert result.first_time_s == result.grasps[0].time_s
    assert result.samples >= 1 and result.squeeze_tests >= 1
    assert result.setup_s < result.grasps[0].time_s
    assert result.per_minute() == pytest.approx(60.0 / result.budget_s)


def test_a_budget_of_zero_gives_no_grasp_and_says_why(box):
    result = plan_baseline(box, budget_s=0.0, seed=0)
    assert result.grasps == () and result.samples == 0 and result.squeeze_tests == 0
    assert result.first_time_s is None and result.per_minute() == 0.0
    assert "budget" in result.reasons[0]
    with pytest.raises(InvalidInputError):
        plan_baseline(box, budget_s=-1.0)


def test_the_samples_approach_along_the_normals_within_the_limits(box_scene):
    cfg = BaselineConfig(jitter_deg=10.0, standoff_m=(0.0, 0.01))
    rng = np.random.default_rng(7)
    samples = [draw_sample(box_scene, cfg, rng, i) for i in range(2000)]
    cos = np.array([-(s.approach @ s.normal) for s in samples])
    assert cos.min() >= np.cos(np.radians(10.0)) - 1e-12
    assert np.all(np.abs(box_sdf(np.array([s.point for s in samples]))) < 1e-9)
    assert all(0.0 <= s.standoff <= 0.01 for s in samples)
    q = np.array([s.preshape for s in samples])
    lo, hi = box_scene.ranges[:, 0], box_scene.ranges[:, 1]
    assert np.all(q >= lo) and np.all(q <= hi)
    # Area-weighted: the share of points on the x faces (area 2 * 4 * 0.02 * 0.025)
    # is their share of the area, within 4 standard deviations.
    area = np.array([HALF[1] * HALF[2], HALF[0] * HALF[2], HALF[0] * HALF[1]])
    share = area[0] / area.sum()
    on_x = np.mean([abs(abs(s.point[0]) - HALF[0]) < 1e-9 for s in samples])
    assert abs(on_x - share) < 4 * np.sqrt(share * (1 - share) / len(samples))


def test_the_approach_stops_at_the_standoff_and_the_open_hand_is_clear(box_scene):
    cfg = BaselineConfig()
    rng = np.random.default_rng(3)
    sc = box_scene
    base = [sc.model.geom(g).name for g in sc.base_geoms]
    checked = 0
    for i in range(40):
        s = draw_sample(sc, cfg, rng, i)
        hand = close_hand(sc, s, cfg)
        if hand.reason.startswith("approach"):
            continue
        wxyz = hand.palm_wxyz
        set_hand_pose(sc.model, sc.data, sc.info, open_hand(sc, s.preshape), hand.palm_pos, wxyz)
        d = hand_object_distances(sc.model, sc.data, sc.info)
        assert d.dist.min() >= -1e-6  # the open hand never penetrates where it stopped
        set_hand_pose(sc.model, sc.data, sc.info, s.preshape, hand.palm_pos, wxyz)
        d = hand_object_distances(sc.model, sc.data, sc.info)
        gap = min(d.of(g) for g in base)
        assert gap >= s.standoff - 2e-4  # the palm stops at the standoff or farther out
        # On the approach line through the point, palm +z along the approach.
        off = hand.palm_pos - s.point
        assert np.linalg.norm(np.cross(off, s.approach)) < 1e-9 and off @ s.approach < 0
        assert np.allclose(palm_rotation(s.approach, s.roll)[:, 2], s.approach)
        checked += 1
    assert checked >= 30


def test_the_run_is_determined_by_its_seed(box, box_scene):
    cfg = BaselineConfig()

    def hands(seed: int, workers: int):
        rng = np.random.default_rng(seed)
        samples = [draw_sample(box_scene, cfg, rng, i) for i in range(12)]
        from planner.baseline_hand.planner import _close_all

        return _close_all(box_scene, samples, cfg, workers)

    a, b, c = hands(5, 1), hands(5, 2), hands(6, 1)
    for x, y in zip(a, b, strict=True):
        assert x.reason == y.reason and x.quality == y.quality
        assert np.array_equal(x.joints, y.joints)
        assert np.array_equal(x.palm_pos, y.palm_pos, equal_nan=True)
    assert not np.allclose(a[0].sample.point, c[0].sample.point)
    # The whole run, squeeze tests included (seed 3: two hands pass the checks).
    first = plan_baseline(box, budget_s=600.0, seed=3, max_samples=16)
    again = plan_baseline(box, budget_s=600.0, seed=3, max_samples=16)
    assert first.samples == again.samples == 16 and first.squeeze_tests >= 1
    assert first.rejected == again.rejected and first.squeeze_tests == again.squeeze_tests
    assert len(first.grasps) == len(again.grasps)
    for x, y in zip(first.grasps, again.grasps, strict=True):
        assert x.hand.sample.index == y.hand.sample.index
        assert np.array_equal(x.hand.joints, y.hand.joints)
        assert x.squeeze.directions == y.squeeze.directions


def test_a_cylinder_gets_a_validated_grasp():
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.08, sections=32)
    mesh = mesh_from_arrays(cyl.vertices, cyl.faces, solid=True)
    result = plan_baseline(mesh, budget_s=120.0, seed=1, max_grasps=1)
    assert result.grasps, result.reasons
    pts = np.array([c.point for c in result.grasps[0].hand.contacts])
    radial = np.linalg.norm(pts[:, :2], axis=1)
    # On the mantle (r = 0.025, within the polygon's sag) or on a cap (|z| = 0.04).
    on_mantle = np.abs(radial - 0.025) <= 0.025 * (1 - np.cos(np.pi / 32)) + 1.5e-3
    on_cap = (np.abs(np.abs(pts[:, 2]) - 0.04) <= 1.5e-3) & (radial <= 0.0255)
    assert np.all(on_mantle | on_cap)


def test_bad_config_is_refused():
    with pytest.raises(InvalidInputError):
        BaselineConfig(standoff_m=(0.02, 0.01))
    with pytest.raises(InvalidInputError):
        BaselineConfig(jitter_deg=95.0)
    with pytest.raises(InvalidInputError):
        BaselineConfig(batch=0)


def _entry(name, ggp_first, baseline_firsts, budget=60.0):
    runs = [
        {
            "time_to_first_s": t,
            "validated": 0 if t is None else 2,
            "per_min": 0.0 if t is None else 2.0,
        }
        for t in baseline_firsts
    ]
    firsts = [np.inf if t is None else t for t in baseline_firsts]
    return {
        "object": name,
        "ggp": {
            "status": "ok" if ggp_first is not None else "no_grasp",
            "time_to_first_s": ggp_first,
            "per_min": 60.0 / budget if ggp_first is not None else 0.0,
        },
        "baseline": {
            "runs": runs,
            "median_time_to_first_s": bench._finite(float(np.median(firsts))),
            "median_per_min": float(np.median([r["per_min"] for r in runs])),
            "success_share": float(np.mean([t is not None for t in baseline_firsts])),
        },
    }


def test_the_summary_medians_shares_and_ratio():
    objects = [
        _entry("a", 1.0, [10.0, 20.0, 30.0]),  # baseline median 20
        _entry("b", 2.0, [None, None, 5.0]),  # median: none (inf)
        _entry("c", None, [4.0, 6.0, 8.0]),  # GGP fails: inf
    ]
    s = bench.summarize(objects, 60.0)
    # GGP firsts 1, 2, inf -> 2; baseline medians 20, inf, 6 -> 20.
    assert s["ggp"]["median_time_to_first_s"] == 2.0
    assert s["baseline"]["median_time_to_first_s"] == 20.0
    assert s["ratio_time_to_first"] == pytest.approx(10.0)
    # Censored at 60 s: GGP 1, 2, 60 -> 2; baseline medians 20, 60, 6 -> 20.
    assert s["ratio_censored_at_budget"] == pytest.approx(10.0)
    assert s["ggp"]["success_share"] == pytest.approx(2 / 3)
    assert s["baseline"]["success_share"] == pytest.approx(7 / 9)
    assert s["ggp_sooner_on_objects"] == 2
    t = bench._targets(s)
    assert t["ggp_first_grasp_10x_sooner"] and not t["ggp_success_share_at_least_baselines"]
    assert not t["met"]


def test_bench_baseline_json_on_one_object(tmp_path, capsys):
    assert BENCHMARKS["baseline"] == "planner.bench.baseline"
    box = trimesh.creation.box(extents=2 * HALF)
    path = tmp_path / "tiny_box.stl"
    box.export(path)
    out = tmp_path / "bench.json"
    code = bench.main(
        ["--objects", str(path), "--budget", "2", "--seeds", "2", "--out", str(out), "--quiet"]
    )
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads(out.read_text())
    assert printed["objects"] == written["objects"] and written["complete"] is True
    assert written["budget_s"] == 2.0 and written["seeds"] == [0, 1]
    (entry,) = written["objects"]
    assert entry["object"] == "tiny_box"
    assert [r["seed"] for r in entry["baseline"]["runs"]] == [0, 1]
    for r in entry["baseline"]["runs"]:
        assert r["per_min"] == pytest.approx(60.0 * r["validated"] / 2.0)
        assert (r["time_to_first_s"] is None) == (r["validated"] == 0)
        assert all(0 < t <= 2.0 for t in r["grasp_times_s"])
    assert set(written["summary"]) >= {"ggp", "baseline", "ratio_time_to_first"}
    assert written["summary"] == bench.summarize(written["objects"], 2.0)
    m = written["machine"]
    assert len(m["load_average_at_start"]) == 3 and len(m["load_average_at_end"]) == 3
    assert set(written["targets"]) == {
        "ggp_first_grasp_10x_sooner",
        "ratio",
        "ggp_success_share_at_least_baselines",
        "met",
    }


def test_unknown_object_name_is_refused():
    with pytest.raises(InvalidInputError, match="valid names"):
        bench.object_paths(["no_such_object"])


def test_the_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        BaselineConfig().batch = 3  # type: ignore[misc]
