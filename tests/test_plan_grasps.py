"""``--grasps N``: distinct validated grasps, ranked, the first at the top level, stored
in the library by ``grasp batch``."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.grasp_prototype import load_prototype
from planner.library import GraspLibrary, run_batch
from planner.library.store import file_hash
from planner.pipeline.cli import build_parser
from planner.pipeline.model import GRASP_FIELDS
from planner.quality import grasp_quality
from planner.wrench import Friction, contact_wrenches, rotation_block

BOX = Path(__file__).resolve().parents[1] / "objects" / "box.stl"


def realized_q(entry) -> float:  # noqa: ANN001
    """Exact Q of the realized contacts, recomputed from the entry alone."""
    proto = load_prototype(entry.prototype)
    points = np.array([c.point for c in entry.realized.contacts])
    normals = np.array([c.normal for c in entry.realized.contacts])
    rot = Rotation.from_quat(entry.orientation_wxyz, scalar_first=True).as_matrix()
    cm = entry.contact_model
    fr = Friction(cm.mu, cm.edges) if cm.type == "coulomb" else None
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=fr)
    return float(grasp_quality(w @ rotation_block(rot).T, proto.task))


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """``grasp batch`` of the box with --grasps 3 (precision3, one worker)."""
    folder = tmp_path_factory.mktemp("grasps")
    library = folder / "lib.sqlite"
    summary = run_batch(
        [str(BOX)], library, prototypes=["precision3"], workers=1, stream=io.StringIO(),
        options={"grasps": 3, "budget_s": float("inf")},
    )  # fmt: skip
    assert summary.by_status == {"ok": 1}
    with GraspLibrary(library, "read") as lib:
        return lib.typed_plan(file_hash(BOX)), lib.grasps(file_hash(BOX))


def test_grasps_are_distinct_validated_and_ranked(stored) -> None:  # noqa: ANN001
    plan, grasps = stored
    assert plan.grasps == grasps and len(grasps) == 3
    keys = [(g.prototype, g.orientation_index) for g in grasps]
    assert len(set(keys)) == len(keys)  # another orientation (or prototype) each
    quaternions = np.array([g.orientation_wxyz for g in grasps])
    for i in range(len(grasps)):
        for j in range(i):  # distinct rotations (q and -q are the same one)
            assert abs(float(quaternions[i] @ quaternions[j])) < 1 - 1e-9
    for g in grasps:
        assert g.squeeze.friction["passed"] is True and g.placement.success
        assert g.validated_by == ("squeeze.friction",)
        assert g.realized.quality == pytest.approx(realized_q(g), abs=1e-9)
        # the search's Q at that orientation, as the plan's search section lists it
        assert g.quality == pytest.approx(plan.search.top_k_quality[g.orientation_index])
    order = [(g.realized.lower_bound, g.realized.quality) for g in grasps]
    assert order == sorted(order, reverse=True)


def test_top_level_is_the_first_grasp(stored) -> None:  # noqa: ANN001
    plan, grasps = stored
    assert plan.status == "ok"
    for name in GRASP_FIELDS:
        assert getattr(plan, name) == getattr(grasps[0], name), name


def test_grasps_option_must_be_positive() -> None:
    assert build_parser().parse_args(["m.stl", "--grasps", "4"]).grasps == 4
    for bad in ("0", "-1", "x"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["m.stl", "--grasps", bad])


def test_a_budget_that_runs_out_keeps_the_grasps_found(monkeypatch: pytest.MonkeyPatch) -> None:
    """The extra placements of --grasps N stop when the time budget runs out; the plan
    keeps the grasps already validated (here the first: the next placement times out)."""
    import dataclasses

    from test_plan_schema import full_plan

    from planner.budget import BudgetExceeded
    from planner.pipeline import grasps as module
    from planner.pipeline.model import Plan
    from planner.pipeline.stages import Synthesized

    @dataclasses.dataclass(frozen=True)
    class FakeSynthesis:
        grasps: tuple[int, ...]

    calls = []

    def out_of_time(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        calls.append(args)
        raise BudgetExceeded("placement", 1.0, 1.5)

    monkeypatch.setattr(module, "place_stage", out_of_time)
    first = Plan.from_json(full_plan())
    synthesized = Synthesized(FakeSynthesis((0, 1, 2)), True, 20.0)  # type: ignore[arg-type]
    plan = module.more_grasps(None, synthesized, first, None, want=3)  # type: ignore[arg-type]
    assert len(calls) == 1  # orientation 1 (0 is the first grasp's), then it stopped
    assert plan.grasps == (first.grasp(),) and plan.with_grasp(first.grasp()) == plan
    assert plan.timings_s["grasps"] >= 0


def test_each_other_orientation_once_until_n_then_ranked(monkeypatch: pytest.MonkeyPatch) -> None:
    """--grasps N places every other orientation once, in the search's order, skipping
    the first grasp's, and stops at N; the grasps are ranked by realized bound whatever
    order they were found in."""
    import dataclasses

    from test_plan_schema import full_plan

    from planner.pipeline import grasps as module
    from planner.pipeline.model import Plan
    from planner.pipeline.stages import Synthesized

    @dataclasses.dataclass(frozen=True)
    class FakeSynthesis:
        grasps: tuple[int, ...]

    made = Plan.from_json(full_plan())
    realized = dataclasses.replace(made.realized, lower_bound=0.5)
    first = dataclasses.replace(made, orientation_index=2, realized=realized)
    base = first.grasp()
    calls: list[int] = []
    validates = {0: False, 1: True, 3: False, 4: True, 5: True, 6: True}

    def place_one(loaded, synthesized, k, validator, linkwise, seed):  # noqa: ANN001, ANN202
        calls.append(k)
        if not validates[k]:
            return None
        realized = dataclasses.replace(base.realized, lower_bound=0.01 * k)
        return dataclasses.replace(base, orientation_index=k, realized=realized)

    monkeypatch.setattr(module, "_place_one", place_one)
    synthesized = Synthesized(FakeSynthesis(tuple(range(7))), True, 20.0)  # type: ignore[arg-type]
    plan = module.more_grasps(None, synthesized, first, None, want=4)  # type: ignore[arg-type]
    assert calls == [0, 1, 3, 4, 5]  # not 2 (the first grasp's), none after the 4th grasp
    assert [g.orientation_index for g in plan.grasps] == [2, 5, 4, 1]  # by realized bound
    assert [g.realized.lower_bound for g in plan.grasps] == [0.5, 0.05, 0.04, 0.01]
    assert plan.with_grasp(plan.grasps[0]) == plan


def test_grasps_auto_tries_the_fingertip_prototypes_before_power7f() -> None:
    """--grasps N > 1 with auto plans the cheap fingertip prototypes before power7f; one
    grasp keeps the auto portfolio as it was."""
    from planner.grasp_prototype import load_prototype
    from planner.pipeline import constants

    names = constants.GRASPS_PROTOTYPES
    assert set(constants.AUTO_PROTOTYPES) <= set(names) and names[-1] == "power7f"
    assert len(set(names)) == len(names)
    for name in names:  # each is a hand prototype of the library
        assert load_prototype(name).links


def test_bench_counts_only_distinct_squeeze_passed_grasps() -> None:
    """grasp bench plan --grasps counts a grasp once per (prototype, orientation) and
    only when every squeeze entry it was validated by passed."""
    import copy
    import dataclasses

    from test_plan_schema import full_plan

    from planner.bench.plan import _validated_grasps
    from planner.pipeline.model import Plan

    plan = Plan.from_json(full_plan())
    one = plan.grasp()
    other = dataclasses.replace(one, orientation_index=3)
    data = dataclasses.replace(plan, grasps=(one, other, other)).to_json()
    assert _validated_grasps(data) == 2
    failed = copy.deepcopy(data)
    failed["grasps"][1]["squeeze"]["friction"]["passed"] = False
    failed["grasps"][2]["squeeze"]["friction"]["passed"] = None
    assert _validated_grasps(failed) == 1
    assert _validated_grasps(plan.to_json()) == 1  # one grasp: the plan's status
    assert _validated_grasps({**plan.to_json(), "status": "no_grasp"}) == 0


def test_bench_plan_grasps_prints_both_passes(capsys: pytest.CaptureFixture[str]) -> None:
    """grasp bench plan --grasps 3 on the box: the single-grasp and the 3-grasp passes
    of one run, their rates and ratio consistent, the machine's load recorded."""
    import json

    from planner.bench import main as bench_main

    code = bench_main(["plan", "--objects", str(BOX), "--prototype", "precision3",
                       "--grasps", "3"])  # fmt: skip
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    single, many = result["single"], result["many"]
    assert single["grasps"] == 1 and many["grasps"] == 3
    assert single["validated_grasps"] <= 1 <= many["validated_grasps"] <= 3
    assert many["validated_grasps"] >= single["validated_grasps"]
    for run in (single, many):
        assert run["validated_grasps"] == sum(r["validated_grasps"] for r in run["objects"])
        assert run["validated_grasps_per_s"] == pytest.approx(
            run["validated_grasps"] / run["total_s"]
        )
    if single["validated_grasps_per_s"] > 0:
        assert result["ratio_grasps_per_s_many_vs_single"] == pytest.approx(
            many["validated_grasps_per_s"] / single["validated_grasps_per_s"]
        )
    assert set(result["machine_load_1min"]) == {"before", "after"}
