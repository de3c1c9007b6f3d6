"""The auto portfolio's choice (planner.pipeline.portfolio): which prototypes it plans
with and which plan it keeps, on plans made up here (run_pipeline is replaced, so each
case is exact and takes no search)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from planner.budget import BudgetExceeded
from planner.pipeline import constants, portfolio
from planner.pipeline.model import ObjectInfo, PlacementInfo, Plan, Realized
from planner.pipeline.stages import PlanOptions

NAMES = ("tipA", "tipB", "tipC")
FALLBACK = ("whole",)


@dataclass
class _Result:
    plan: Plan


def _plan(name: str, ok: bool, bound: float | None, in_regions: bool = False) -> Plan:
    realized = None if bound is None else Realized(0.1, bound, 3, ())
    placement = PlacementInfo(ok, "tips" if in_regions else "approach", in_regions,
                              0.01 if in_regions else None, "", 1, 1, (), {})  # fmt: skip
    return Plan(
        status="ok" if ok else "no_grasp",
        reasons=() if ok else (f"{name} failed",),
        object=ObjectInfo(path="mesh.stl"),
        prototype=name,
        realized=realized,
        placement=placement,
        timings_s={"total": 1.0},
    )


def _auto(monkeypatch: pytest.MonkeyPatch, outcomes: dict[str, Plan | str]) -> tuple[Plan, list]:
    """The auto plan when prototype NAME's plan is outcomes[NAME] ("budget": the time
    budget runs out in it); and the prototypes planned with, in order."""
    called: list[str] = []

    def fake(mesh_path, name, options, **kw):
        called.append(name)
        got = outcomes[name]
        if got == "budget":
            raise BudgetExceeded("search", 60.0, 61.0)
        return _Result(got)

    monkeypatch.setattr(constants, "AUTO_PROTOTYPES", NAMES)
    monkeypatch.setattr(constants, "AUTO_FALLBACK", FALLBACK)
    monkeypatch.setattr(portfolio, "run_pipeline", fake)
    plan = portfolio._plan_auto("mesh.stl", None, PlanOptions(), None)
    return plan, called


def test_the_first_guaranteed_grasp_ends_the_portfolio(monkeypatch) -> None:
    plans = {
        "tipA": _plan("tipA", True, -0.2),  # validated, no guarantee
        "tipB": _plan("tipB", True, 0.02),  # validated, realized bound > 0
        "tipC": _plan("tipC", True, 0.09, in_regions=True),
        "whole": _plan("whole", True, 0.5),
    }
    plan, called = _auto(monkeypatch, plans)
    assert called == ["tipA", "tipB"]
    assert plan.prototype == "tipB"
    assert [t.prototype for t in plan.portfolio] == ["tipA", "tipB"]


def test_a_validated_grasp_without_the_guarantee_is_kept_over_none(monkeypatch) -> None:
    plans = {
        "tipA": _plan("tipA", False, None),
        "tipB": _plan("tipB", True, -0.05),
        "tipC": _plan("tipC", True, -0.3),
        "whole": _plan("whole", True, 0.5),
    }
    plan, called = _auto(monkeypatch, plans)
    # Every fingertip prototype is tried for a guarantee; the whole-hand fallback is not
    # (a validated grasp exists), and the best realized bound of the validated is kept.
    assert called == ["tipA", "tipB", "tipC"]
    assert plan.prototype == "tipB" and plan.ok


def test_inside_the_regions_wins_among_guaranteed_and_equals_keep_the_first(monkeypatch) -> None:
    assert portfolio._preference(_plan("a", True, 0.01, in_regions=True)) > (
        portfolio._preference(_plan("b", True, 0.2))
    )
    assert portfolio._preference(_plan("a", True, 0.01)) > portfolio._preference(
        _plan("b", True, -0.01, in_regions=False)
    )
    assert portfolio._preference(_plan("a", True, -0.5)) > portfolio._preference(
        _plan("b", False, 0.3)
    )
    plans = {n: _plan(n, True, -0.1) for n in NAMES} | {"whole": _plan("whole", True, 0.5)}
    plan, _ = _auto(monkeypatch, plans)
    assert plan.prototype == "tipA"


def test_the_fallback_runs_only_when_nothing_validated(monkeypatch) -> None:
    plans = {n: _plan(n, False, None) for n in NAMES} | {"whole": _plan("whole", True, -0.4)}
    plan, called = _auto(monkeypatch, plans)
    assert called == [*NAMES, "whole"]
    assert plan.prototype == "whole" and plan.ok
    plans["whole"] = _plan("whole", False, None)
    plan, _ = _auto(monkeypatch, plans)
    assert not plan.ok and plan.prototype == "whole"
    # every prototype's reasons are the failed plan's reasons
    assert [r.split(":")[0] for r in plan.reasons] == [*NAMES, "whole"]


def test_a_budget_that_runs_out_keeps_the_validated_plan(monkeypatch) -> None:
    plans = {"tipA": _plan("tipA", True, -0.2), "tipB": "budget", "tipC": _plan("tipC", True, 1.0),
             "whole": _plan("whole", True, 1.0)}  # fmt: skip
    plan, called = _auto(monkeypatch, plans)
    assert called == ["tipA", "tipB"]
    assert plan.prototype == "tipA" and plan.ok
    assert [t.prototype for t in plan.portfolio] == ["tipA", "tipB"]
    assert "time budget" in plan.portfolio[1].reasons[0]
    # with nothing validated yet the budget's end is the plan's (exit 3, budget named)
    plans["tipA"] = _plan("tipA", False, None)
    with pytest.raises(BudgetExceeded):
        _auto(monkeypatch, plans)
