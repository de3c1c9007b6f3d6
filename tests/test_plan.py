"""``grasp plan``: bad input, the JSON contract, no force closure, determinism."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import DATA_DIR as PROTOTYPES_DIR
from planner.grasp_prototype import load_prototype
from planner.hand.model import DISTAL_LENGTH, MIDDLE_LENGTH, joint_ranges, load_hand_model
from planner.plan import (
    AUTO_PROTOTYPES,
    LIBRARY,
    frictionless_quality,
    main,
    parse_task,
    plan_grasp,
    size_limits,
    smallest_width,
    write_json_atomic,
)
from planner.task import BallTask

OBJECTS = Path(__file__).resolve().parents[1] / "objects"
#: design section 8: keys every plan has, and the keys of its sub-objects.
PLAN_KEYS = {
    "status", "reasons", "object", "prototype", "task", "contact_model", "orientation_wxyz",
    "prototype_quality", "lower_bound", "quality", "contacts", "hand", "ik", "collision",
    "realized", "squeeze", "timings_s",
}  # fmt: skip
SUB_KEYS = {
    "object": {"path", "faces", "watertight", "mass_kg", "com"},
    "hand": {"qpos", "palm_pos", "palm_wxyz"},
    "ik": {"converged", "max_position_error_m", "max_normal_error_deg"},
    "collision": {"max_penetration_m", "self_collision"},
    "realized": {"quality", "lower_bound", "n_contacts"},
    "timings_s": {"search", "placement", "squeeze", "total"},
}
#: Search resolution of these tests (the default is 10 degrees; 20 keeps them quick).
COVERING_DEG = 20.0


def box_stl(folder: Path, extents: tuple[float, float, float], name: str) -> Path:
    path = folder / name
    trimesh.creation.box(extents=extents).export(path)
    return path


def assert_nothing_written(folder: Path, before: set[str]) -> None:
    assert {p.name for p in folder.iterdir()} == before  # no plan, no temp file


def assert_realized_theorem(plan: dict[str, Any]) -> None:
    """For a validated plan: recompute, from the plan's realized contacts alone and
    independently of the placement code, the exact Q (hull, ``grasp_quality``) and the
    GGP bound (``GeneralizedPrototype.lower_bound``), and check Q >= bound >= t > 0 with
    every contact in its region."""
    from planner.quality import grasp_quality
    from planner.wrench import Friction, contact_wrenches, rotation_block

    assert plan["status"] == "ok"
    proto = load_prototype(plan["prototype"])
    contacts = plan["realized"]["contacts"]
    assert [c["link"] for c in contacts] == list(proto.links)  # every link realized
    points = np.array([c["point"] for c in contacts])
    normals = np.array([c["normal"] for c in contacts])
    rot = np.array(Rotation.from_quat(plan["orientation_wxyz"], scalar_first=True).as_matrix())
    cm = plan["contact_model"]
    fr = Friction(cm["mu"], cm["edges"]) if cm["type"] == "coulomb" else None
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=fr)
    w = w @ rotation_block(rot).T
    q = grasp_quality(w, proto.task)
    bound = proto.generalize().lower_bound(w)
    t = plan["placement"]["threshold"]
    assert plan["placement"]["in_regions"] is True and t > 0
    assert q == pytest.approx(plan["realized"]["quality"], abs=1e-9)
    assert bound == pytest.approx(plan["realized"]["lower_bound"], abs=1e-9)
    assert q >= bound >= t - 1e-12 > 0
    assert min(c["margin"] for c in contacts) >= 0


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing", "no such file"),
        ("garbage", "garbage.stl"),
        ("prototype", "unknown prototype 'no_such_hand'; available"),
        ("huge", "too large for the hand"),
        ("tiny", "too small for the hand"),
        ("no_folder", "does not exist"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(
    case: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inputs = tmp_path / "in"
    inputs.mkdir()
    mesh = box_stl(inputs, (0.06, 0.05, 0.04), "box.stl")
    garbage = inputs / "garbage.stl"
    garbage.write_bytes(np.random.default_rng(0).bytes(300))
    args = {
        "missing": [str(inputs / "nothere.stl")],
        "garbage": [str(garbage)],
        "prototype": [str(mesh), "--prototype", "no_such_hand"],
        "huge": [str(box_stl(inputs, (2.0, 2.0, 2.0), "huge.stl"))],
        "tiny": [str(box_stl(inputs, (0.005, 0.005, 0.005), "tiny.stl"))],
        "no_folder": [str(mesh)],
    }[case]
    out = tmp_path / ("missing_folder/plan.json" if case == "no_folder" else "plan.json")
    before = {p.name for p in tmp_path.iterdir()}
    assert main([*args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("grasp plan: error: ") and message in err[0]
    assert_nothing_written(tmp_path, before)
    assert not out.exists()


def test_size_limits_follow_the_hand() -> None:
    """Open span: finger bases 8 cm apart in x, middle+distal tilted out by -j2_min."""
    j2_min = -joint_ranges(load_hand_model())[1, 0]
    span = 2 * (0.04 + (MIDDLE_LENGTH + DISTAL_LENGTH) * np.sin(j2_min))
    assert size_limits().max_width_m == pytest.approx(span, abs=1e-6)
    assert size_limits().min_size_m == pytest.approx(0.009)
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.04))
    box.apply_transform(trimesh.transformations.random_rotation_matrix(np.array([0.3, 0.6, 0.9])))
    assert smallest_width(box.vertices) == pytest.approx(0.04, abs=1e-9)  # any orientation
    assert smallest_width(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0], [1, 1, 0]])) == 0.0


def test_parse_task() -> None:
    assert parse_task(None) is None and parse_task("prototype") is None
    assert parse_task("ball") == BallTask() and parse_task("ball:0.5") == BallTask(0.5)
    for bad in ("ball:x", "ball:-1", "cone", "missing.json"):
        with pytest.raises(InvalidInputError):
            parse_task(bad)


def test_atomic_write_leaves_nothing_on_error(tmp_path: Path) -> None:
    with pytest.raises(TypeError):
        write_json_atomic({"bad": object()}, tmp_path / "plan.json")
    assert list(tmp_path.iterdir()) == []
    write_json_atomic({"value": np.float64(0.5), "nan": float("nan")}, tmp_path / "plan.json")
    assert json.loads((tmp_path / "plan.json").read_text()) == {"value": 0.5, "nan": None}
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "plan.json").stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's 0600


def test_surface_of_revolution_without_friction_is_no_grasp(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every normal of a circular cylinder meets its axis: Q = 0 without friction (exit 3).

    Without --out the plan goes to stdout."""
    code = main([str(OBJECTS / "cylinder.stl"), "--prototype", "power7",
                 "--covering-deg", str(COVERING_DEG)])  # fmt: skip
    assert code == 3
    captured = capsys.readouterr()
    plan = json.loads(captured.out)
    assert plan["status"] == "no_grasp" and plan["quality"] == 0.0
    assert any("no force closure" in r for r in plan["reasons"])
    assert plan["contact_model"]["type"] == "frictionless"
    assert PLAN_KEYS <= set(plan)
    assert list(tmp_path.iterdir()) == []
    err = captured.err
    lines = [
        line for line in err.splitlines() if line.startswith("grasp plan: ") and " s  " in line
    ]
    # One line per stage as it starts, in order: the time since the start, the stage.
    stages = [line.split(" s  ", 1)[1] for line in lines]
    assert stages == ["load ...", "search ...", "placement ...", "squeeze ...", "done"]
    times = [float(line.removeprefix("grasp plan: ").split(" s  ")[0]) for line in lines]
    assert times == sorted(times) and times[0] >= 0


def _strip_times(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip_times(v) for k, v in value.items()
                if k not in ("timings_s", "wall_time_s", "total_s")}  # fmt: skip
    if isinstance(value, list):
        return [_strip_times(v) for v in value]
    return value


def _assert_close(a: Any, b: Any, path: str = "plan") -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12), path
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def barrel_plans(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict, Path]:
    """power7 on its own object, twice."""
    folder = tmp_path_factory.mktemp("plans")
    mesh = OBJECTS / "prototype_barrel.stl"
    first = plan_grasp(mesh, prototype="power7", out=folder / "a.json", covering_deg=COVERING_DEG)
    second = plan_grasp(mesh, prototype="power7", covering_deg=COVERING_DEG)
    return first, second, folder


def test_contact_only_prototype_is_no_grasp() -> None:
    """barrel7 on the box has Q > 0 without friction, but no hand links: no_grasp."""
    plan = plan_grasp(OBJECTS / "box.stl", prototype="barrel7", covering_deg=COVERING_DEG)
    again = plan_grasp(OBJECTS / "box.stl", prototype="barrel7", covering_deg=COVERING_DEG)
    assert plan["quality"] >= plan["lower_bound"] > 0
    assert not any("no force closure" in r for r in plan["reasons"])
    assert plan["status"] == "no_grasp"
    assert "has no hand links" in plan["reasons"][0]  # a contact-only prototype
    _assert_close(_strip_times(plan), _strip_times(again))


def test_plan_json_schema(barrel_plans) -> None:
    plan, _, folder = barrel_plans
    assert json.loads((folder / "a.json").read_text()) == plan  # what was written
    assert PLAN_KEYS <= set(plan)
    for key, keys in SUB_KEYS.items():
        assert keys <= set(plan[key]), key
    assert set(plan["squeeze"]) == {"frictionless", "friction"}
    for mode in plan["squeeze"].values():
        assert {"passed", "directions"} <= set(mode)
    assert plan["status"] in ("ok", "no_grasp")
    assert plan["prototype"] == "power7" and plan["task"] == {"type": "ball", "radius": 1.0}
    assert len(plan["contacts"]) == 7
    for c in plan["contacts"]:
        assert {"link", "point", "normal", "contact_quality"} <= set(c)
        assert np.linalg.norm(c["normal"]) == pytest.approx(1.0)
    assert plan["contacts"][0]["link"] == "palm_contact"
    assert np.linalg.norm(plan["orientation_wxyz"]) == pytest.approx(1.0)
    # The bound is a theorem: Q_min > 0 implies Q >= Q_min (design section 4).
    if plan["lower_bound"] > 0:
        assert plan["quality"] >= plan["lower_bound"] - 1e-9
    assert plan["quality"] >= 0 and plan["prototype_quality"] > 0
    if plan["quality"] == 0:
        assert plan["status"] == "no_grasp" and "no force closure" in plan["reasons"][0]
    assert plan["object"]["mass_kg"] == pytest.approx(500.0 * 363.5e-6, rel=2e-3)
    np.testing.assert_allclose(plan["object"]["com"], 0.0, atol=1e-9)
    if plan["status"] == "ok":
        assert plan["squeeze"]["friction"]["passed"] and plan["reasons"] == []
        assert len(plan["squeeze"]["friction"]["directions"]) == 12
        assert len(plan["hand"]["qpos"]) == 9 and plan["ik"]["converged"]
    else:
        assert plan["reasons"]


def test_same_input_same_plan(barrel_plans) -> None:
    first, second, _ = barrel_plans
    _assert_close(_strip_times(first), _strip_times(second))


@dataclasses.dataclass(frozen=True)
class FakePlacement:
    """The interface of ``planner.hand.placement.Placement`` (issue 6, part A)."""

    success: bool
    reasons: tuple[str, ...]
    joints: np.ndarray
    palm_pos: np.ndarray
    palm_wxyz: np.ndarray
    ik: dict[str, Any]
    collision: dict[str, Any]
    contacts: tuple[Any, ...]
    quality: float
    lower_bound: float
    rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    orientation_index: int = 0
    attempts: int = 1
    timings_s: dict[str, float] = dataclasses.field(default_factory=dict)
    method: str = "ik"


def test_plan_with_a_stand_in_placement(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The whole pipeline with ``place_hand`` replaced by the power7 prototype's own hand
    pose: the barrel7 search on the same barrel works in the same object frame, so the
    pose is valid there. With friction it holds (exit 0); without, it is squeezed out."""
    proto = load_prototype("power7")
    hand = proto.extra["hand"]
    calls = []

    def place_hand(mesh, prototype, synthesis, *, friction=None, rng=None, validate=None):  # noqa: ANN001
        calls.append((prototype.name, friction, synthesis.best.quality))
        placed = FakePlacement(
            success=True,
            reasons=(),
            joints=np.asarray(hand["joints"]),
            palm_pos=np.asarray(hand["palm_pos"]),
            palm_wxyz=np.asarray(hand["palm_wxyz"]),
            ik={"converged": True, "max_position_error_m": 0.0, "max_normal_error_deg": 0.0},
            collision={"max_penetration_m": 0.0005, "self_collision": False},
            contacts=(None, types.SimpleNamespace(link="palm_contact", point=np.zeros(3),
                                                  normal=np.array([0.0, 0.0, -1.0]))),
            quality=0.01,
            lower_bound=0.005,
        )  # fmt: skip
        # Like the real one: a pose that passed the checks is validated, vetoes recorded.
        veto = validate(placed)
        return placed if veto is None else dataclasses.replace(
            placed, success=False, reasons=(f"attempt 0: {veto}",))  # fmt: skip

    monkeypatch.setitem(sys.modules, "planner.hand.placement.approach",
                        types.SimpleNamespace(place_hand=place_hand))  # fmt: skip
    # barrel7's contacts (Q_proto 0.086, found again on its own barrel) made by the
    # links of power7, as a prototype file.
    hand_barrel7 = load_prototype("barrel7").to_dict() | {"links": list(proto.links)}
    proto_file = tmp_path / "barrel7_hand.json"
    proto_file.write_text(json.dumps(hand_barrel7))
    out = tmp_path / "plan.json"
    args = [str(OBJECTS / "prototype_barrel.stl"), "--prototype", str(proto_file),
            "--out", str(out), "--covering-deg", str(COVERING_DEG), "--quiet"]  # fmt: skip
    assert main(args) == 0
    plan = json.loads(out.read_text())
    assert calls == [("barrel7", None, plan["quality"])]
    assert plan["status"] == "ok" and plan["reasons"] == []
    assert plan["validated_by"] == ["squeeze.friction"]
    np.testing.assert_allclose(plan["hand"]["qpos"], hand["joints"])
    assert plan["realized"] == {"quality": 0.01, "lower_bound": 0.005, "n_contacts": 1,
                                "palm_contact": True,
                                "contacts": [{"link": "palm_contact", "point": [0.0, 0.0, 0.0],
                                              "normal": [0.0, 0.0, -1.0],
                                              "contact_quality": None,
                                              "margin": None}]}  # fmt: skip
    assert plan["ik"]["converged"] and plan["collision"]["self_collision"] is False
    friction, frictionless = plan["squeeze"]["friction"], plan["squeeze"]["frictionless"]
    assert friction["passed"] and friction["mode"] == "frictional"
    assert len(friction["directions"]) == 12
    for d in friction["directions"][:6]:
        assert d["kind"] == "force" and d["translation_m"] < 0.01
    assert not frictionless["passed"]  # see the plan module's docstring
    assert plan["timings_s"]["squeeze"] > 0
    # The same plan, requiring both modes: the frictionless failure makes it no_grasp.
    assert main([*args, "--require", "both"]) == 3
    plan = json.loads(out.read_text())
    assert plan["status"] == "no_grasp" and "frictionless squeeze failed" in plan["reasons"][0]
    assert "grasp plan: error" not in capsys.readouterr().err


def test_bench_plan_prints_one_json_object(capsys: pytest.CaptureFixture[str]) -> None:
    from planner.bench import main as bench_main

    code = bench_main(["plan", "--objects", str(OBJECTS / "cylinder.stl"), "--prototype", "power7",
                       "--covering-deg", "30"])  # fmt: skip
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result["objects_planned"] == 1 and result["validated"] == 0
    assert result["validated_per_s"] == 0.0 and result["plans_per_s"] > 0
    assert set(result["stage_s"]) == {"load", "search", "placement", "squeeze"}
    assert sum(result["stage_share"].values()) <= 1.0 + 1e-9
    assert result["stage_s"]["search"] > 0 and result["reference_steps_per_s"] > 1000
    assert result["objects"][0]["status"] == "no_grasp"
    assert result["targets"] == {"validated_share": {"value": 0.0, "target": 0.9, "met": False}}


def test_same_input_same_plan_through_the_real_placement() -> None:
    """With friction the search finds closure on the rounded box, so ``place_hand``
    (issue 6 part A) runs; twice the same input gives the same plan."""
    # No wall-clock budget: it could run out in one run and not the other under the
    # suite's other worker (power7 is placed link-wise first, up to 30 CPU s).
    kwargs = {"prototype": "power7", "friction": 0.5, "covering_deg": COVERING_DEG,
              "budget_s": float("inf")}  # fmt: skip
    first = plan_grasp(OBJECTS / "rounded_box.stl", **kwargs)
    second = plan_grasp(OBJECTS / "rounded_box.stl", **kwargs)
    assert first["contact_model"] == {"type": "coulomb", "mu": 0.5, "edges": 8}  # DEFAULT_EDGES
    assert first["quality"] > 0 and first["placement"]["attempts"] >= 1
    if first["status"] == "ok":
        assert first["squeeze"]["friction"]["passed"] and first["ik"]["converged"]
    else:
        assert first["reasons"]
    _assert_close(_strip_times(first), _strip_times(second))


def test_default_portfolio_validates_and_is_deterministic(tmp_path: Path) -> None:
    """The default (--prototype auto) on the precision box: precision3 first, a grasp
    that holds in the frictional squeeze, the portfolio recorded; the same input gives
    the same plan; the file written is the plan returned, and an existing file it
    replaces keeps its mode (0o640 stays 0o640, issue 16)."""
    mesh = PROTOTYPES_DIR / "precision_box.stl"
    out = tmp_path / "plan.json"
    out.write_text("an older plan\n")
    out.chmod(0o640)
    first = plan_grasp(mesh, out=out, covering_deg=COVERING_DEG)
    second = plan_grasp(mesh, covering_deg=COVERING_DEG)
    assert json.loads(out.read_text()) == first
    assert out.stat().st_mode & 0o7777 == 0o640 and os.listdir(tmp_path) == ["plan.json"]
    assert first["status"] == "ok" and first["prototype"] == AUTO_PROTOTYPES[0]
    assert [t["prototype"] for t in first["portfolio"]] == [AUTO_PROTOTYPES[0]]
    assert first["squeeze"]["friction"]["passed"]
    assert first["collision"]["max_penetration_m"] <= 1e-3
    assert first["realized"]["quality"] >= first["realized"]["lower_bound"] - 1e-9
    _assert_close(_strip_times(first), _strip_times(second))


def test_frictionless_quality_of_realized_contacts() -> None:
    """Oracles: power7's own contacts at the identity give its recorded Q_proto; three
    frictionless contacts in a 6-D wrench space can never reach force closure."""
    for name, expected in (("power7", None), ("precision3", 0.0)):
        proto = load_prototype(name)
        contacts = [types.SimpleNamespace(point=p, normal=n)
                    for p, n in zip(proto.points, proto.normals, strict=True)]  # fmt: skip
        placed = types.SimpleNamespace(contacts=contacts, rotation=np.eye(3))
        q = frictionless_quality(placed, proto)
        if expected is None:
            assert q == pytest.approx(proto.quality, rel=1e-9) and q > 0
        else:
            assert q == expected


def test_toy_plane_default_plan() -> None:
    """The README's main job, headless: the toy plane with every default is validated by
    the frictional squeeze, penetrates at most 1 mm, its realized Q (recomputed here from
    the realized contacts) is at least their GGP bound, and the frictionless squeeze is
    run exactly when the realized contacts have frictionless closure."""
    from planner.quality import grasp_quality
    from planner.wrench import Friction, contact_wrenches, rotation_block

    plan = plan_grasp(OBJECTS / "toy_plane.stl")
    assert plan["status"] == "ok", plan["reasons"]
    assert plan["collision"]["max_penetration_m"] <= 1e-3
    assert not plan["collision"]["self_collision"]
    assert plan["squeeze"]["friction"]["passed"]
    proto = load_prototype(plan["prototype"])
    contacts = plan["realized"]["contacts"]
    points = np.array([c["point"] for c in contacts])
    normals = np.array([c["normal"] for c in contacts])
    rot = np.array(Rotation.from_quat(plan["orientation_wxyz"], scalar_first=True).as_matrix())
    cm = plan["contact_model"]
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale,
                         friction=Friction(cm["mu"], cm["edges"]))  # fmt: skip
    q = grasp_quality(w @ rotation_block(rot).T, proto.task)
    assert q == pytest.approx(plan["realized"]["quality"], abs=1e-9)
    assert q >= plan["realized"]["lower_bound"] - 1e-9  # the GGP theorem
    w0 = contact_wrenches(points, normals, torque_scale=proto.torque_scale)
    q0 = grasp_quality(w0 @ rotation_block(rot).T, proto.task)
    frictionless = plan["squeeze"]["frictionless"]
    if q0 > 0:
        assert frictionless["passed"], "frictionless closure, yet the grasp did not hold"
    else:
        assert frictionless["passed"] is None and "frictionless Q = 0" in frictionless["skipped"]


def test_bench_plan_toy_plane_runs_against_one_core(monkeypatch: pytest.MonkeyPatch) -> None:
    """The toy plane's repeated runs: the median is what the target reads, the one-core
    runs (the same run's baseline) give the same grasp, and the environment is restored."""
    from planner.bench import plan as bench_plan
    from planner.parallel import ENV

    monkeypatch.setenv(ENV, "2")
    path = OBJECTS / "toy_plane.stl"
    kw = {"prototype": "power7", "covering_deg": 30.0, "friction": None}
    first = bench_plan._summary("toy_plane", plan_grasp(path, **kw))
    toy = bench_plan.toy_plane_runs(path, kw["prototype"], 30.0, None, first, repeats=1)
    assert os.environ[ENV] == "2"
    assert len(toy["runs_s"]) == 2 and len(toy["one_core_runs_s"]) == 1
    assert toy["median_s"] == pytest.approx(float(np.median(toy["runs_s"])))
    assert toy["speedup_vs_one_core"] == pytest.approx(toy["one_core_runs_s"][0] / toy["median_s"])
    assert toy["workers"] == 2 and toy["same_grasp_on_one_core"]
    assert toy["all_ok"] == (first["status"] == "ok")


def test_library_selection_ranks_and_keeps_the_guarantee(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--prototype library on the precision box: every hand prototype of the
    library ranked by its bound (best first), each with why it was or was not used; the
    grasp comes from the best-ranked prototype that validated, never from one with a
    bound <= 0, and keeps the guarantee; the file written is the plan returned.

    The library is cut to four of its prototypes (the ranking of the whole library takes
    about two minutes, most of it the whole-hand frictional ones): tripod3f and
    precision3 (bounds about 0.04 and 0.035 here: planned best first until one
    validates), and the frictionless wraps wrap35 and power7 (bounds below 0 here:
    never planned)."""
    import planner.selection as selection

    whole = selection.library
    keep = {"tripod3f", "precision3", "wrap35", "power7"}
    monkeypatch.setattr(
        selection, "library", lambda *a, **k: [e for e in whole(*a, **k) if e[1].name in keep]
    )
    library = selection.library
    assert {p.name for _, p in library()} == keep
    mesh = PROTOTYPES_DIR / "precision_box.stl"
    out = tmp_path / "plan.json"
    plan = plan_grasp(mesh, prototype=LIBRARY, out=out, budget_s=float("inf"))
    assert json.loads(out.read_text()) == plan
    ranking = plan["selection"]["ranking"]
    assert sorted(e["prototype"] for e in ranking) == sorted(p.name for _, p in library())
    bounds = [e["best_bound"] for e in ranking]
    assert bounds == sorted(bounds, reverse=True)
    assert all(e["why"] for e in ranking)
    assert any(not e["best_bound"] > 0 for e in ranking)  # the rule below is exercised
    assert not any(e["used"] for e in ranking if not e["best_bound"] > 0)
    used = [e for e in ranking if e["used"]]
    assert [t["prototype"] for t in plan["portfolio"]] == [e["prototype"] for e in used]
    assert plan["status"] == "ok", plan["reasons"]
    assert plan["prototype"] == plan["selection"]["chosen"] == used[-1]["prototype"]
    assert used[-1]["why"] == "planned: validated grasp"
    assert_realized_theorem(plan)
