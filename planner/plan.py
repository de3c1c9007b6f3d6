"""``grasp plan``'s names where they always were: the pipeline lives in
:mod:`planner.pipeline` (stages, plan, command line); its defaults in
:mod:`planner.pipeline.constants` (patch them there)."""

from planner.pipeline.cli import build_parser, main
from planner.pipeline.constants import (
    AUTO,
    AUTO_PROTOTYPES,
    DEFAULT_COVERING_DEG,
    DEFAULT_EDGES,
    DEFAULT_PROTOTYPE,
    DENSITY,
    LIBRARY,
    MAX_PLANNED,
    RANK_COVERING_DEG,
    REGION_FRACTIONS,
    REQUIRE_CHOICES,
    SQUEEZE_KEYS,
)
from planner.pipeline.inputs import (
    SizeLimits,
    check_size,
    parse_task,
    search_friction,
    size_limits,
    smallest_width,
    write_json_atomic,
)
from planner.pipeline.model import Plan
from planner.pipeline.portfolio import make_plan, plan_grasp, plan_with_prototype
from planner.pipeline.run import Progress, run_pipeline
from planner.pipeline.validate import frictionless_quality

__all__ = [
    "AUTO", "AUTO_PROTOTYPES", "DEFAULT_COVERING_DEG", "DEFAULT_EDGES", "DEFAULT_PROTOTYPE",
    "DENSITY", "LIBRARY", "MAX_PLANNED", "RANK_COVERING_DEG", "REGION_FRACTIONS",
    "REQUIRE_CHOICES", "SQUEEZE_KEYS", "Plan", "Progress", "SizeLimits", "build_parser",
    "check_size", "frictionless_quality", "main", "make_plan", "parse_task", "plan_grasp",
    "plan_with_prototype", "run_pipeline", "search_friction", "size_limits", "smallest_width",
    "write_json_atomic",
]  # fmt: skip
