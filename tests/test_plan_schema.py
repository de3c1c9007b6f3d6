"""The plan's contract: docs/plan.schema.json is the Plan dataclass's schema, valid plans
round-trip exactly, bad documents are refused by both, and the suite checks every plan
it makes (PLANNER_CHECK_PLANS, set in conftest)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from planner.exceptions import InvalidInputError
from planner.pipeline import Plan, plan_grasp, plan_schema
from planner.pipeline.check import ENV, PlanSchemaError, check_plan, checked, schema_errors
from planner.pipeline.compare import diff

ROOT = Path(__file__).resolve().parents[1]
SCHEMA_FILE = ROOT / "docs" / "plan.schema.json"


def full_plan() -> dict[str, Any]:
    """A hand-made plan with every section (the values need not be a real grasp)."""
    contact = {"link": "palm_contact", "point": [0.0, 0.01, 0.0], "normal": [0.0, 1.0, 0.0]}
    skipped = {"passed": None, "strict_passed": None, "directions": [], "skipped": "why"}
    return {
        "status": "ok",
        "reasons": [],
        "object": {"path": "a.stl", "faces": 12, "watertight": True, "com": [0.0, 0.0, 0.0],
                   "repair": {"faces": 12}, "repairs": [], "warnings": ["w"]},
        "prototype": "power7",
        "task": {"type": "ball", "radius": 1.0},
        "contact_model": {"type": "coulomb", "mu": 0.5, "edges": 8},
        "orientation_index": 0,
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
        "prototype_quality": 0.1, "lower_bound": 0.05, "quality": 0.2,
        "contacts": [{**contact, "contact_quality": 0.05, "kind": "face"}],
        "certificate": {"best": 0.05, "upper_bound": 0.3},
        "search": {"source": "orientation search", "covering_deg": 20.0, "top_k": 1,
                   "top_k_quality": [0.2], "top_k_lower_bound": [0.05], "timings_s": {}},
        "hand": {"qpos": [0.0] * 8 + [None], "palm_pos": [0.0, 0.0, 0.1],
                 "palm_wxyz": [1.0, 0.0, 0.0, 0.0], "joint_names": ["j"] * 9, "frame": "f"},
        "ik": {"converged": True, "max_position_error_m": 0.0, "max_normal_error_deg": None},
        "collision": {"max_penetration_m": 0.0, "self_collision": False},
        "realized": {"quality": 0.1, "lower_bound": None, "n_contacts": 1, "palm_contact": True,
                     "contacts": [{**contact, "contact_quality": None, "margin": 0.01}]},
        "squeeze": {"frictionless": skipped, "friction": {**skipped, "passed": True}},
        "placement": {"success": True, "method": "sampled", "in_regions": True,
                      "threshold": 0.01, "threshold_rule": "t", "squeeze_tests": 1,
                      "attempts": 2, "reasons": ["r"], "timings_s": {"total": 1.0}},
        "validated_by": ["squeeze.friction"],
        "timings_s": {"total": 1.0, "portfolio_stages": {"load": 0.1}},
        "versions": {"planner": "0"},
        "portfolio": [{"prototype": "power7", "status": "ok", "reasons": [], "total_s": 1.0,
                       "timings_s": {"total": 1.0}}],
        "selection": {"method": "m", "covering_deg": 30.0, "chosen": "power7",
                      "ranking": [{"prototype": "power7", "best_bound": 0.1, "search_s": 0.2,
                                   "prototype_quality": 0.1, "used": True, "why": "w"}],
                      "timings_s": {"rank": 0.2}},
    }  # fmt: skip


def test_the_schema_file_is_the_dataclass_schema() -> None:
    """docs/plan.schema.json is generated from Plan (regenerate it when a section
    changes) and is itself a valid draft 2020-12 schema."""
    on_disk = json.loads(SCHEMA_FILE.read_text())
    assert on_disk == plan_schema(), "run scripts/make_plan_schema.py"
    jsonschema.Draft202012Validator.check_schema(on_disk)
    assert on_disk["$schema"] == "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize(
    "doc",
    [
        full_plan(),
        {"status": "error", "reasons": ["worker died: signal SIGSEGV"], "object": {"path": "a"}},
        {
            "status": "no_grasp",
            "reasons": ["time budget ran out"],
            "object": {"path": "a"},
            "budget": {"budget_s": None, "ran_out_in": "search", "elapsed_s": 1.0},
        },
    ],  # fmt: skip
)
def test_valid_plans_round_trip_exactly(doc: dict[str, Any]) -> None:
    assert schema_errors(doc) == []
    plan = Plan.from_json(copy.deepcopy(doc))
    assert plan.to_json() == doc
    assert Plan.from_json(plan.to_json()) == plan
    assert json.loads(json.dumps(plan.to_json(), allow_nan=False)) == doc
    check_plan(doc)


def _broken(change: str) -> dict[str, Any]:
    doc = full_plan()
    if change == "no status":
        del doc["status"]
    elif change == "unknown key":
        doc["bogus"] = 1
    elif change == "unknown nested key":
        doc["realized"]["contacts"][0]["colour"] = "red"
    elif change == "bad status":
        doc["status"] = "fine"
    elif change == "string for a number":
        doc["quality"] = "0.2"
    elif change == "bool for a number":
        doc["lower_bound"] = True
    elif change == "null for an optional section":
        doc["placement"] = None
    elif change == "null for a required field":
        doc["ik"]["converged"] = None
    elif change == "short quaternion":
        doc["orientation_wxyz"] = [1.0, 0.0, 0.0]
    elif change == "squeeze mode without passed":
        del doc["squeeze"]["friction"]["passed"]
    elif change == "object without path":
        del doc["object"]["path"]
    elif change == "array for an object":
        doc["search"] = []
    return doc


@pytest.mark.parametrize(
    "change",
    [
        "no status", "unknown key", "unknown nested key", "bad status", "string for a number",
        "bool for a number", "null for an optional section", "null for a required field",
        "short quaternion", "squeeze mode without passed", "object without path",
        "array for an object",
    ],
)  # fmt: skip
def test_bad_documents_are_refused(change: str) -> None:
    """The schema refuses each; Plan.from_json refuses those its types can see (the
    value rules, enum and lengths, are the schema's)."""
    doc = _broken(change)
    assert schema_errors(doc), change
    with pytest.raises(PlanSchemaError):
        check_plan(doc)
    value_rules = {"bad status", "short quaternion", "squeeze mode without passed"}
    if change not in value_rules:
        with pytest.raises(InvalidInputError):
            Plan.from_json(doc)


def test_checked_only_checks_when_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    bad = _broken("unknown key")
    assert os.environ.get(ENV) == "1"  # the suite checks every plan it makes
    with pytest.raises(PlanSchemaError, match="bogus"):
        checked(bad)
    monkeypatch.delenv(ENV)
    assert checked(bad) is bad


def test_a_plan_that_breaks_the_schema_fails_where_it_is_made(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """plan_grasp checks its plan before writing it: a broken section is an error, and
    nothing is written (a budget that runs out at once keeps this fast)."""
    box = ROOT / "objects" / "box.stl"
    plan = plan_grasp(box, budget_s=1e-9)
    assert plan["status"] == "no_grasp" and plan["budget"]["ran_out_in"]
    original = Plan.to_json
    monkeypatch.setattr(Plan, "to_json", lambda self: {**original(self), "extra": 1})
    with pytest.raises(PlanSchemaError, match="extra"):
        plan_grasp(box, budget_s=1e-9, out=tmp_path / "plan.json")
    assert list(tmp_path.iterdir()) == []


def test_diff_sees_each_kind_of_difference() -> None:
    a = full_plan()
    b = copy.deepcopy(a)
    assert list(diff(a, b)) == []
    b["timings_s"]["total"] = 99.0  # a clock: ignored
    b["versions"] = {}
    b["placement"]["timings_s"] = {}
    assert list(diff(a, b)) == []
    b["quality"] = 0.2 * (1 + 1e-12)  # within the relative tolerance
    assert list(diff(a, b)) == []
    b["quality"] = 0.21
    b["reasons"] = ["new"]
    del b["certificate"]
    b["hand"]["qpos"][8] = 0.0
    b["ik"]["converged"] = 1  # a number is not a bool
    found = {path: (x, y) for path, x, y in diff(a, b)}
    assert found == {
        "quality": (0.2, 0.21),
        "reasons (length)": (0, 1),
        "certificate": (a["certificate"], "<absent>"),
        "hand.qpos[8]": (None, 0.0),
        "ik.converged": (True, 1),
    }


def test_compare_script_exit_codes(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(full_plan()))
    b.write_text(json.dumps({**full_plan(), "quality": 0.5}))
    script = [sys.executable, str(ROOT / "scripts" / "compare_plans.py")]
    same = subprocess.run([*script, str(a), str(a)], check=False, capture_output=True, text=True)
    assert same.returncode == 0 and "same" in same.stdout
    differ = subprocess.run([*script, str(a), str(b)], check=False, capture_output=True, text=True)
    assert differ.returncode == 1 and "quality: 0.2 -> 0.5" in differ.stdout
