"""A fast, deterministic stand-in planner for the batch robustness tests.

Behaviour by file name (``BATCH_PLANNER_LENIENT=1`` turns every failure off):

- ``segv`` in the name: the worker kills itself with SIGSEGV (a native crash);
- ``hang`` in the name: it sleeps for an hour (a hung native call);
- ``child`` in the name: it runs a step in a child process of its own (as an isolated
  native step does) and reports the child's exit code;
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
    extra: dict[str, Any] = {}
    if "child" in name:
        import multiprocessing

        proc = multiprocessing.get_context("fork").Process(target=time.sleep, args=(0.01,))
        proc.start()
        proc.join()
        extra["child_exitcode"] = proc.exitcode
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
        **extra,
    }
