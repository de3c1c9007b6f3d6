"""Checking a plan against its JSON Schema (``docs/plan.schema.json``).

:func:`check_plan` validates a plan JSON object with ``jsonschema`` (draft 2020-12) and
checks that it reads back exactly (``Plan.from_json(doc).to_json() == doc``).
:func:`checked` does so only when the environment variable ``PLANNER_CHECK_PLANS`` is
"1" (the test suite sets it, so every plan the suite makes is checked where it is
made: ``grasp plan``, the viewer, ``grasp batch``); otherwise it costs nothing.
"""

from __future__ import annotations

import functools
import os
from typing import Any

from planner.pipeline.model import Plan, plan_schema

ENV = "PLANNER_CHECK_PLANS"


class PlanSchemaError(ValueError):
    """A plan the planner made does not follow its schema (a bug, not bad input)."""


@functools.cache
def _validator() -> Any:
    import jsonschema

    schema = plan_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def schema_errors(doc: Any) -> list[str]:
    """Every way ``doc`` breaks the plan schema, one line each (empty: valid)."""
    errors = sorted(_validator().iter_errors(doc), key=lambda e: list(e.absolute_path))
    return [f"{'/'.join(map(str, e.absolute_path)) or '<root>'}: {e.message}" for e in errors]


def check_plan(doc: Any) -> None:
    """Raise :class:`PlanSchemaError` unless ``doc`` is a valid plan that reads back
    exactly."""
    errors = schema_errors(doc)
    if not errors and Plan.from_json(doc).to_json() != doc:
        errors = ["Plan.from_json(doc).to_json() != doc"]
    if errors:
        raise PlanSchemaError("plan breaks its schema: " + "; ".join(errors[:5]))


def checked(doc: dict[str, Any]) -> dict[str, Any]:
    """``doc``, checked first when ``PLANNER_CHECK_PLANS=1``."""
    if os.environ.get(ENV) == "1":
        check_plan(doc)
    return doc
