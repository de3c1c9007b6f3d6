"""Write docs/plan.schema.json from the Plan dataclass (run it when a plan section
changes; tests/test_plan_schema.py checks the file is up to date).

    .venv/bin/python scripts/make_plan_schema.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.pipeline.model import plan_schema  # noqa: E402

if __name__ == "__main__":
    out = ROOT / "docs" / "plan.schema.json"
    out.write_text(json.dumps(plan_schema(), indent=2) + "\n")
    print(out)
