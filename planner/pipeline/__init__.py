"""``grasp plan``: one mesh in, one validated whole-hand grasp out (design sections 1, 8).

The pipeline, one function per arrow, typed values between them
(:mod:`planner.pipeline.stages`):

    load (options, prototype, task, closed solid)      -> Loaded
      -> synthesize (orientation search, contacts)      -> Synthesized
      -> place (palm, fingers; IK, collisions, realized) -> Placed   (asks the Validator)
      -> validate (squeeze in MuJoCo, both modes)        -> Validation
      -> the plan                                        -> Plan     (docs/plan.schema.json)

Modules: :mod:`.constants` (every default), :mod:`.inputs` (task, friction, size
limits, loading, output file), :mod:`.stages`, :mod:`.validate` (the squeeze validator),
:mod:`.sections` and :mod:`.model` (the plan), :mod:`.run` (:func:`run_pipeline`, one
prototype), :mod:`.portfolio` (the prototype choice and the budget: :func:`make_plan`,
:func:`plan_grasp`), :mod:`.cli` (``grasp plan``), :mod:`.check` (the schema check).

The mesh is loaded as a closed solid (:func:`planner.mesh.load_solid`): open,
non-manifold or mis-wound meshes are repaired, meshes over ``FACE_BUDGET`` faces
simplified, and the plan's ``object.repair`` records what was done, the face counts and
the Hausdorff distance; the mass and centre of mass are the solid's.

Validated means: the hand was placed (IK converged, no collision, as the placement
decides) and the squeeze test passed in the required mode(s) (:mod:`.validate`).
"""

from planner.pipeline.constants import (
    AUTO,
    AUTO_PROTOTYPES,
    DEFAULT_COVERING_DEG,
    DEFAULT_PROTOTYPE,
    LIBRARY,
    MAX_PLANNED,
    REGION_FRACTIONS,
)
from planner.pipeline.model import Plan, plan_schema
from planner.pipeline.portfolio import make_plan, plan_grasp, plan_with_prototype
from planner.pipeline.run import PipelineResult, run_pipeline
from planner.pipeline.stages import PlanOptions, Validator

__all__ = [
    "AUTO", "AUTO_PROTOTYPES", "DEFAULT_COVERING_DEG", "DEFAULT_PROTOTYPE", "LIBRARY",
    "MAX_PLANNED", "REGION_FRACTIONS", "PipelineResult", "Plan", "PlanOptions", "Validator",
    "make_plan", "plan_grasp", "plan_schema", "plan_with_prototype", "run_pipeline",
]  # fmt: skip
