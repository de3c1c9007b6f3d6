"""The pipeline's stages and its validator protocol: the validator is an object passed
in, asked about every pose the placement accepts, and its vetoes are the plan's."""

from __future__ import annotations

from pathlib import Path

from planner.pipeline import PlanOptions, run_pipeline
from planner.pipeline.stages import Loaded, PlacedHand, PoseCheck

BOX = Path(__file__).resolve().parents[1] / "objects" / "box.stl"


class VetoEverything:
    """A validator that rejects every pose (and remembers what it was shown)."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, bool]] = []

    def check(self, loaded: Loaded, placed: PlacedHand) -> PoseCheck:
        assert loaded.required == ("frictional",)
        self.seen.append((placed.orientation_index, placed.collision is not None))
        return PoseCheck({}, f"vetoed pose {len(self.seen)}", 0.0)


def test_a_validator_that_vetoes_everything_makes_no_grasp() -> None:
    judge = VetoEverything()
    result = run_pipeline(BOX, "precision3", PlanOptions(covering_deg=30.0), validator=judge)
    plan = result.plan
    assert judge.seen, "the placement asked the validator about no pose"
    assert len(result.placed.checks) == len(judge.seen) == plan.placement.squeeze_tests
    assert plan.status == "no_grasp" and not result.validation.validated
    assert plan.reasons[0].startswith(f"vetoed pose {len(judge.seen)} (no pose of the")
    assert not plan.placement.success
    for mode in (plan.squeeze.friction, plan.squeeze.frictionless):
        assert mode["passed"] is None and "not run" in mode["skipped"]  # never squeezed
    assert result.loaded.required == ("frictional",)
    assert plan.timings_s["squeeze"] < plan.timings_s["total"]
