"""04: plan a validated grasp of a mesh file, as ``grasp plan`` does.

Plans the bundled box (objects/box.stl) with the default prototype portfolio, writes the plan
JSON to a temporary folder (or the folder given), and prints what a user reads first:
the status, the prototype, the realized contacts and the squeeze result. The plan's
``reasons`` say why when there is no grasp.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from planner.plan import plan_grasp

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    mesh = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "objects" / "box.stl"
    out = Path(tempfile.mkdtemp(prefix="plan-")) / "plan.json"
    plan = plan_grasp(mesh, out=out)
    realized = plan["realized"]
    friction = plan["squeeze"]["friction"]
    print(f"{mesh.name}: {plan['status']} with {plan['prototype']} -> {out}")
    print(f"realized contacts: {[c['link'] for c in realized['contacts']]}")
    print(f"realized Q {realized['quality']}, bound {realized['lower_bound']}")
    print(f"frictional squeeze passed: {friction['passed']} (strict {friction['strict_passed']})")
    if plan["status"] != "ok":
        print("reasons:", *plan["reasons"], sep="\n  ")


if __name__ == "__main__":
    main()
