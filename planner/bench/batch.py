"""Batch benchmark: objects per minute with 1 and 2 local workers, and through Ray.

Plans the objects in ``objects/`` into fresh libraries three times (1 process, 2
processes, a local Ray instance with 2 CPUs) and prints one JSON object with the
rates and the scaling ratio (2 workers / 1 worker; 2 is the ideal on 2 cores), both
over the whole run and in steady state (from the first plan to the last, without the
workers' start-up). The default planner is the contact-level one (orientation search
at 10 degrees and contacts, no hand): ``--planner planner.plan:plan_grasp`` runs
whole-hand plans instead.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from planner.library.batch import find_meshes, run_batch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp bench batch", description=__doc__.split("\n\n")[0])
    root = Path(__file__).resolve().parents[2]
    parser.add_argument("--meshes", default=str(root / "objects" / "*.stl"))
    parser.add_argument("--planner", default="planner.library.batch:plan_contacts")
    parser.add_argument("--prototype", default="barrel7")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    parser.add_argument("--covering-deg", type=float, default=10.0)
    args = parser.parse_args(argv)
    meshes = find_meshes(args.meshes)
    options = {"covering_deg": args.covering_deg} if "plan_contacts" in args.planner else {}
    result: dict[str, Any] = {
        "benchmark": "batch",
        "objects": len(meshes),
        "planner": args.planner,
        "cpus": len(os.sched_getaffinity(0)),
        "load_average_1min": os.getloadavg()[0],
    }
    with tempfile.TemporaryDirectory() as tmp, open(os.devnull, "w") as quiet:
        runs: list[tuple[str, int, str | None]] = [("workers_1", 1, None), ("workers_2", 2, None)]
        if not args.no_ray:
            runs.append(("ray_local_2", 2, "local"))
        for name, workers, ray in runs:
            s = run_batch(
                meshes,
                Path(tmp) / f"{name}.sqlite",
                prototypes=[args.prototype],
                workers=workers,
                ray_address=ray,
                planner=args.planner,
                options=options,
                stream=quiet,
            )
            result[name] = {
                "seconds": s.seconds,
                "objects_per_minute": s.objects_per_minute,
                "steady_objects_per_minute": s.steady_objects_per_minute,
                "by_status": s.by_status,
            }
    for key in ("objects_per_minute", "steady_objects_per_minute"):
        one = result["workers_1"][key]
        result[f"scaling_2_over_1_{key}"] = result["workers_2"][key] / one if one else None
        if "ray_local_2" in result:
            result[f"ray_over_1_{key}"] = result["ray_local_2"][key] / one if one else None
    print(json.dumps(result, indent=2))
    return 0
