"""Batch planning into a grasp library: a local process pool by default, Ray on request.

``grasp batch DIR_OR_GLOB --library lib.sqlite [--workers N] [--ray ADDRESS]`` plans
every mesh with every selected prototype and stores each plan in the library as it
arrives. The batch is resumable: an (object, prototype) pair whose object file has the
same content hash as one already stored is skipped, so a batch killed half-way loses
at most the plans that were still running, and never stores one twice. One object's
failure (a bad mesh, an exception in the planner) is stored as a plan with status
"error" and its reason; it never stops the batch. Only the driver process writes to
the library; the workers only plan.
"""

from __future__ import annotations

import glob
import importlib
import json
import os
import sys
import tempfile
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError
from planner.library.store import GraspLibrary, file_hash
from planner.mesh import SUPPORTED_FORMATS

DEFAULT_PLANNER = "planner.plan:plan_grasp"


@dataclass(frozen=True)
class BatchTask:
    """One object planned with one prototype.

    The task carries the prototype's JSON, and (for Ray) the mesh file's bytes, so a
    worker on another machine needs no shared file system.

    Attributes:
        path: The mesh file (as the driver sees it; stored in the library).
        object_hash: SHA-256 of its bytes.
        prototype: Prototype name (the library's key).
        prototype_json: The prototype, as a :class:`GraspPrototype` JSON document.
        data: The mesh file's bytes, or ``None`` to read ``path`` in the worker.
    """

    path: str
    object_hash: str
    prototype: str
    prototype_json: str
    data: bytes | None = None


@dataclass(frozen=True)
class BatchSummary:
    """What a batch did.

    Attributes:
        run_id: Identifier stored with this run's plans.
        planned: Tasks planned in this run.
        skipped: Tasks already in the library.
        by_status: Plans of this run per status ("ok", "no_grasp", "error").
        seconds: Wall time [s].
        objects_per_minute: Planned tasks per minute of wall time.
        completed_s: Seconds from the start at which each plan arrived.
    """

    run_id: str
    planned: int
    skipped: int
    by_status: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    objects_per_minute: float = 0.0
    completed_s: tuple[float, ...] = ()

    @property
    def steady_objects_per_minute(self) -> float:
        """Plans per minute between the first and the last arrival (no start-up cost)."""
        t = self.completed_s
        return 60.0 * (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0


def find_meshes(spec: str) -> list[str]:
    """Mesh files of a directory (recursively) or a glob, sorted."""
    p = Path(spec)
    if p.is_dir():
        files = [str(f) for f in sorted(p.rglob("*")) if f.suffix.lower() in SUPPORTED_FORMATS]
    else:
        files = sorted(f for f in glob.glob(spec, recursive=True) if Path(f).is_file())
    if not files:
        raise InvalidInputError(f"no mesh files in {spec!r} (formats: {sorted(SUPPORTED_FORMATS)})")
    return files


def _resolve(spec: str) -> Callable[..., dict[str, Any]]:
    module, _, name = spec.partition(":")
    fn = getattr(importlib.import_module(module), name)
    return fn


def plan_task(
    task: BatchTask, planner: str, options: dict[str, Any]
) -> tuple[dict[str, Any], float]:
    """Plan one task in a worker: never raises; an exception becomes an "error" plan."""
    start = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            proto = Path(tmp) / f"{task.prototype}.json"
            proto.write_text(task.prototype_json)
            mesh = task.path
            if task.data is not None:
                mesh = str(Path(tmp) / Path(task.path).name)
                Path(mesh).write_bytes(task.data)
            plan = _resolve(planner)(mesh, prototype=str(proto), **options)
            if task.data is not None and isinstance(plan.get("object"), dict):
                plan["object"]["path"] = task.path
    except Exception as exc:  # the batch records it and goes on
        plan = {
            "status": "error",
            "reasons": [f"{type(exc).__name__}: {exc}"],
            "traceback": traceback.format_exc(limit=5),
            "object": {"path": task.path},
        }
    return plan, time.perf_counter() - start


class _Progress:
    """A one-line progress bar with ETA on stderr."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total, self.done, self.start = total, 0, time.perf_counter()
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def step(self, label: str) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        width = 24
        bar = "#" * (width * self.done // max(self.total, 1))
        line = (
            f"[{bar:<{width}}] {self.done}/{self.total}  {elapsed:6.1f} s  "
            f"ETA {eta:6.1f} s  {label}"
        )
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=self.stream)
        if self.tty and self.done == self.total:
            print(file=self.stream)


def _tasks(
    lib: GraspLibrary, meshes: Iterable[str], prototypes: list[str], ship_data: bool
) -> tuple[list[BatchTask], int]:
    docs = {name: json.dumps(lib.prototype(name).to_dict()) for name in prototypes}
    todo, skipped = [], 0
    for mesh in meshes:
        digest = file_hash(mesh)
        for name in prototypes:
            if lib.done(digest, name):
                skipped += 1
            else:
                data = Path(mesh).read_bytes() if ship_data else None
                todo.append(BatchTask(mesh, digest, name, docs[name], data))
    return todo, skipped


def _one_core() -> None:
    from planner.parallel import ENV

    os.environ[ENV] = "1"


def _local(
    tasks: list[BatchTask], planner: str, options: dict[str, Any], workers: int
) -> Iterator[tuple[BatchTask, dict[str, Any], float]]:
    if workers <= 1:
        for t in tasks:
            yield (t, *plan_task(t, planner, options))
        return
    # Each worker plans on one core (the search would otherwise fork a second process
    # per worker: twice as many processes as cores).
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context("spawn"),
        initializer=_one_core,
    ) as pool:
        pending: dict[Future[tuple[dict[str, Any], float]], BatchTask] = {
            pool.submit(plan_task, t, planner, options): t for t in tasks
        }
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield (pending.pop(fut), *fut.result())


def _ray(
    tasks: list[BatchTask], planner: str, options: dict[str, Any], address: str, workers: int
) -> Iterator[tuple[BatchTask, dict[str, Any], float]]:
    try:
        import ray
    except ImportError:
        raise InvalidInputError("--ray needs the 'ray' extra: pip install 'planner[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(plan_task)
        refs = {remote.remote(t, planner, options): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                yield (refs.pop(ref), *ray.get(ref))
    finally:
        if started:
            ray.shutdown()


def run_batch(
    meshes: list[str],
    library: str | Path,
    *,
    prototypes: list[str] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    planner: str = DEFAULT_PLANNER,
    options: dict[str, Any] | None = None,
    stream: Any = None,
) -> BatchSummary:
    """Plan ``meshes`` with ``prototypes`` into ``library``; see the module docstring.

    Args:
        meshes: Mesh files.
        library: The library file (created if missing).
        prototypes: Prototype names; built-in ones not yet in the library are added.
            ``None``: every prototype in the library, or ``power7`` if it has none.
        workers: Local processes (1: plan in this process).
        ray_address: Run the tasks on Ray: "local" starts a local instance with
            ``workers`` CPUs, "auto" or "ray://host:port" joins a cluster.
        planner: ``"module:function"`` called as ``f(mesh, prototype=json_file, **options)``.
        options: Keyword arguments for the planner.
        stream: Where progress goes (stderr).
    """
    from planner.prototypes import load_prototype

    run_id = uuid.uuid4().hex[:12]
    start = time.perf_counter()
    with GraspLibrary(library) as lib:
        names = prototypes or lib.prototype_names() or ["power7"]
        for name in names:
            if name not in lib.prototype_names():
                lib.add_prototype(load_prototype(name))
        todo, skipped = _tasks(lib, meshes, names, ship_data=ray_address is not None)
        progress = _Progress(len(todo), stream)
        opts = dict(options or {})
        results = (
            _ray(todo, planner, opts, ray_address, max(1, workers))
            if ray_address
            else _local(todo, planner, opts, workers)
        )
        by_status: dict[str, int] = {}
        arrivals: list[float] = []
        for task, plan, seconds in results:
            arrivals.append(time.perf_counter() - start)
            status = str(plan.get("status", "error"))
            lib.add_plan(
                task.object_hash, task.path, task.prototype, plan, seconds=seconds, run_id=run_id
            )
            by_status[status] = by_status.get(status, 0) + 1
            progress.step(f"{Path(task.path).name} [{task.prototype}]: {status}")
    seconds = time.perf_counter() - start
    planned = sum(by_status.values())
    return BatchSummary(
        run_id,
        planned,
        skipped,
        by_status,
        seconds,
        60.0 * planned / max(seconds, 1e-9),
        tuple(arrivals),
    )


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="grasp batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("meshes", help="a directory (searched recursively) or a glob")
    parser.add_argument("--library", required=True, help="SQLite library file")
    parser.add_argument("--prototype", action="append", help="prototype name (repeatable)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--ray", metavar="ADDRESS", help='"local", "auto" or "ray://host:port"')
    parser.add_argument("--planner", default=DEFAULT_PLANNER, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        meshes = find_meshes(args.meshes)
        summary = run_batch(
            meshes,
            args.library,
            prototypes=args.prototype,
            workers=args.workers,
            ray_address=args.ray,
            planner=args.planner,
        )
    except InvalidInputError as exc:
        print(f"grasp batch: {exc}", file=sys.stderr)
        return 2
    print(
        f"batch {summary.run_id}: planned {summary.planned}, skipped {summary.skipped} "
        f"(already in the library), {summary.by_status}, {summary.seconds:.1f} s, "
        f"{summary.objects_per_minute:.1f} objects/min"
    )
    return 0


def plan_contacts(
    mesh_path: str, *, prototype: str = "barrel7", covering_deg: float = 20.0, **_: Any
) -> dict[str, Any]:
    """A contact-level planner for batches: the orientation search and contacts only
    (no hand), for building contact datasets fast. Same status rule as a grasp plan's
    contacts: "ok" when the guaranteed bound is positive."""
    from planner.mesh import load_mesh
    from planner.prototypes import load_prototype
    from planner.synthesis import synthesize_contacts

    proto = load_prototype(prototype)
    mesh = load_mesh(mesh_path)
    result = synthesize_contacts(mesh, proto, covering_deg=covering_deg, top_k=1)
    best = result.best
    return {
        "status": "ok" if best.lower_bound > 0 else "no_grasp",
        "reasons": [] if best.lower_bound > 0 else ["no orientation has a positive bound"],
        "object": {"path": str(mesh_path), "faces": mesh.n_faces, "sha256": mesh.sha256},
        "prototype": proto.name,
        "orientation_wxyz": best.orientation.quaternion.tolist(),
        "prototype_quality": result.prototype_quality,
        "lower_bound": best.lower_bound,
        "quality": best.quality,
        "contacts": [
            {"point": p.tolist(), "normal": n.tolist(), "contact_quality": float(c)}
            for p, n, c in zip(
                best.points, best.normals, best.orientation.contact_quality, strict=True
            )
        ],
        "realized": {"quality": best.quality, "lower_bound": best.lower_bound},
        "timings_s": result.timings_s,
    }
