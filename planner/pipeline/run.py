"""The pipeline of one prototype: load -> synthesize -> place -> validate -> plan.

:func:`run_pipeline` is the one function every entry point plans through (``grasp
plan``, the viewer's Plan button, ``grasp batch``, the library ranking), with the same
defaults (:mod:`planner.pipeline.constants`), so they give the same plan of a mesh.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from planner import budget
from planner.pipeline.grasps import more_grasps
from planner.pipeline.inputs import MeshLoader
from planner.pipeline.model import Plan
from planner.pipeline.sections import build_plan
from planner.pipeline.stages import (
    Loaded,
    Placed,
    PlanOptions,
    Synthesized,
    Validation,
    Validator,
    load_stage,
    place_stage,
    synthesize_stage,
    validate_stage,
)
from planner.pipeline.validate import SqueezeValidator

if TYPE_CHECKING:
    from planner.grasp_prototype import GraspPrototype
    from planner.synthesis import ContactSynthesis

Progress = Callable[[str, float], None]
"""``progress(stage, elapsed_s)``: called when a stage starts (and with "done")."""


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """One prototype's plan and the stage results it was made from.

    Attributes:
        plan: The plan.
        loaded: The load stage's result.
        synthesized: The synthesis stage's result.
        placed: The placement stage's result.
        validation: The validation stage's result.
    """

    plan: Plan
    loaded: Loaded
    synthesized: Synthesized
    placed: Placed
    validation: Validation


class _Clock:
    """Seconds per stage, and the progress callback as each stage starts."""

    def __init__(self, progress: Progress | None) -> None:
        self.progress, self.start = progress, time.perf_counter()
        self.timings: dict[str, float] = {}

    def begin(self, stage: str) -> float:
        now = time.perf_counter()
        if self.progress is not None:
            self.progress(stage, now - self.start)
        return now

    def end(self, stage: str, began: float, extra: float = 0.0) -> None:
        self.timings[stage] = time.perf_counter() - began + extra


def run_pipeline(
    mesh_path: str | os.PathLike[str],
    prototype: str | GraspPrototype,
    options: PlanOptions | None = None,
    *,
    validator: Validator | None = None,
    synthesis: ContactSynthesis | None = None,
    linkwise: bool = False,
    progress: Progress | None = None,
    loader: MeshLoader | None = None,
) -> PipelineResult:
    """Plan a grasp of ``mesh_path`` with one prototype.

    Args:
        mesh_path: Mesh file (STL, OBJ, PLY, GLB/glTF, OFF), metres unless ``options.scale``.
        prototype: A hand prototype, its built-in name or a prototype ``.json`` path.
        options: The plan's options (None: the defaults).
        validator: Judges each placed pose (None: :class:`SqueezeValidator`).
        synthesis: A ready synthesis of this mesh and prototype (the library ranking's
            orientations); None searches.
        linkwise: Place the hand link-wise inside the regions (one threshold ``t > 0``;
            :mod:`planner.hand.placement.linkwise`) instead of approach-and-close.
        progress: Called as ``progress(stage, elapsed_s)`` when each stage starts.
        loader: Shares loaded solids between plans (None: a new one).

    Raises:
        InvalidInputError: bad input (missing or broken mesh, unknown prototype or task,
            object far too large or small, bad option).
        BudgetExceeded: the active time budget ran out (:mod:`planner.budget`).
    """
    from planner.hand.decompose import decomposition_record

    opts = options or PlanOptions()
    judge = validator or SqueezeValidator()
    clock = _Clock(progress)
    began = clock.begin("load")
    loaded = load_stage(mesh_path, prototype, opts, loader or MeshLoader())
    clock.end("load", began)
    began = clock.begin("search")
    synthesized = synthesize_stage(loaded, opts, synthesis)
    clock.end("search", began)
    budget.check("search")
    began = clock.begin("placement")
    placed = place_stage(loaded, synthesized, judge, linkwise=linkwise, seed=opts.seed)
    decomposition = decomposition_record(loaded.mesh.vertices, loaded.mesh.faces)
    squeeze_s = sum(c.seconds for c in placed.checks)  # the checks ran inside the placement
    clock.end("placement", began, -squeeze_s)
    began = clock.begin("squeeze")
    validation = validate_stage(loaded, placed)
    clock.end("squeeze", began, squeeze_s)
    clock.timings["total"] = time.perf_counter() - clock.start
    plan = build_plan(loaded, synthesized, placed, validation, decomposition, clock.timings)
    if opts.grasps > 1:
        plan = more_grasps(loaded, synthesized, plan, judge, want=opts.grasps,
                           linkwise=linkwise, seed=opts.seed)  # fmt: skip
    clock.begin("done")
    return PipelineResult(plan, loaded, synthesized, placed, validation)
