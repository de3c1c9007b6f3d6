"""A fast, deterministic stand-in planner for the batch robustness tests.

Behaviour by file name (``BATCH_PLANNER_LENIENT=1`` turns every failure off):

- ``segv`` in the name: the worker kills itself with SIGSEGV (a native crash);
- ``hang`` in the name: it sleeps for an hour (a hung native call);
- a mesh that is not watertight (trimesh): ``ValueError`` "mesh is open";
- otherwise "ok", with the mesh's number of parts (connected components).

Each call appends the file's name to ``BATCH_PLANNER_LOG`` (if set) first, and sleeps
``BATCH_PLANNER_SLEEP`` seconds (default 0.05).
"""

from __future__ import annotations

import os
import resource
import signal
import time
from pathlib import Path
from typing import Any


def plan(mesh_path: str, *, prototype: str, **_: Any) -> dict[str, Any]:
    import trimesh

    name = Path(mesh_path).name
    log = os.environ.get("BATCH_PLANNER_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(f"{name} {prototype}\n")
    time.sleep(float(os.environ.get("BATCH_PLANNER_SLEEP", "0.05")))
    lenient = os.environ.get("BATCH_PLANNER_LENIENT") == "1"
    if "segv" in name and not lenient:
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # no core file
        os.kill(os.getpid(), signal.SIGSEGV)
    if "hang" in name and not lenient:
        time.sleep(3600)
    mesh = trimesh.load(mesh_path, force="mesh")
    parts = len(mesh.split(only_watertight=False))
    if not mesh.is_watertight and not lenient:
        raise ValueError(f"mesh is open ({parts} parts)")
    return {
        "status": "ok",
        "reasons": [],
        "object": {"path": mesh_path, "parts": parts, "faces": len(mesh.faces)},
        "prototype": prototype,
        "realized": {"quality": 0.01 * parts, "lower_bound": 0.005 * parts},
    }
