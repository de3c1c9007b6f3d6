"""A slow stand-in planner for batch tests: logs each call, sleeps, fails on demand."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any


def plan(mesh_path: str, *, prototype: str, **_: Any) -> dict[str, Any]:
    log = os.environ.get("FAKE_PLANNER_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(f"{Path(mesh_path).name}\n")
    time.sleep(float(os.environ.get("FAKE_PLANNER_SLEEP", "0.2")))
    if "bad" in Path(mesh_path).name:
        raise RuntimeError("this object cannot be planned")
    q = (sum(Path(mesh_path).name.encode()) % 97) / 1000.0
    return {"status": "ok", "realized": {"quality": q, "lower_bound": q / 2}, "squeeze": {}}
