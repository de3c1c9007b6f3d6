"""Batch planning into a grasp library: local worker processes by default, Ray on request.

``grasp batch DIR_OR_GLOB --library lib.sqlite [--workers N] [--ray ADDRESS]`` plans
every mesh with every selected prototype (default: ``grasp plan``'s choice,
``planner.pipeline.constants.DEFAULT_PROTOTYPE``) and stores each plan in the library as it arrives.

- **Resumable.** An (object, prototype) pair whose object file has the same content
  hash as one already stored is skipped, so a batch killed half-way loses at most the
  plans that were still running, and never stores one twice.
- **Failures are plans.** A bad mesh, an exception in the planner, a worker that dies
  (a SIGSEGV in native code: "worker died: signal SIGSEGV") or overruns
  ``--time-limit`` is stored as a plan with status "error" and its reason; the batch
  goes on (:mod:`.workers`). A rerun skips stored errors too, unless
  ``--retry-failed``: then the errors stored before the run are planned again and
  replaced.
- **Exit code.** 0 when every selected object has a plan without error, 1 when some
  has an "error" plan (from this run or an earlier one: the summary lists them), 2 for
  bad input. The summary is printed either way.
- **Concurrent batches** on one library claim each pair before planning it
  (:mod:`.claims`), so none is planned twice.

Every argument is checked, and the planner spec resolved, before the library file is
opened or created: bad input leaves no file behind. Only the drivers write to the
library; the workers only plan.
"""

from __future__ import annotations

import glob
import json
import math
import os
import sqlite3
import sys
import time
import uuid
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError, PlannerError
from planner.grasp_prototype import GraspPrototype
from planner.library.claims import Claims, Owner
from planner.library.schema import EmptyLibraryError
from planner.library.store import GraspLibrary, file_hash
from planner.library.workers import BatchTask, error_plan, plan_task, resolve, run_local
from planner.mesh import SUPPORTED_FORMATS
from planner.pipeline.constants import AUTO, DEFAULT_PROTOTYPE

__all__ = ["BatchSummary", "BatchTask", "find_meshes", "main", "plan_task", "run_batch"]

DEFAULT_PLANNER = "planner.pipeline:plan_grasp"
DEFAULT_TIME_LIMIT_S = 600.0
"""A task's time limit [s] in a local worker; the worker is killed when it is reached."""

_resolve = resolve  # the planner spec's function (tests inject planners through it)


@dataclass(frozen=True)
class BatchSummary:
    """What a batch did.

    Attributes:
        run_id: Identifier stored with this run's plans.
        planned: Tasks planned in this run.
        skipped: Tasks already in the library (or stored by another batch meanwhile).
        by_status: Plans of this run per status ("ok", "no_grasp", "error").
        seconds: Wall time [s].
        objects_per_minute: Planned tasks per minute of wall time.
        completed_s: Seconds from the start at which each plan arrived.
        busy: Tasks left to another live batch that had claimed them.
        failed: ``(object path, prototype, reason)`` of every selected pair whose stored
            plan has status "error" at the end (this run's and earlier runs').
    """

    run_id: str
    planned: int
    skipped: int
    by_status: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    objects_per_minute: float = 0.0
    completed_s: tuple[float, ...] = ()
    busy: int = 0
    failed: tuple[tuple[str, str, str], ...] = ()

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


def _check_prototypes(names: list[str], library: Path) -> dict[str, GraspPrototype | None]:
    """The selected prototypes by library key (``None``: the planner's own choice).

    A name already in the library means its stored prototype; otherwise a built-in
    name or a ``.json`` file. Checked before the library is created.
    """
    from planner.grasp_prototype import load_prototype

    stored: list[str] = []
    chosen: dict[str, GraspPrototype] = {}
    if library.is_file() and library.stat().st_size > 0:  # an empty file: a new library
        try:
            with GraspLibrary(library, "read") as lib:
                stored = lib.prototype_names()
                chosen = {n: lib.prototype(n) for n in names if n in stored and n != AUTO}
        except EmptyLibraryError:  # a concurrent batch is creating it: nothing stored yet
            pass
    out: dict[str, GraspPrototype | None] = {}
    for name in names:
        if name == AUTO:
            out[AUTO] = None
            continue
        proto = chosen[name] if name in chosen else load_prototype(name)
        out[proto.name] = proto
    return out


def _hashes(meshes: Iterable[str]) -> dict[str, str]:
    try:
        return {m: file_hash(m) for m in meshes}
    except OSError as exc:
        raise InvalidInputError(f"cannot read mesh {exc.filename}: {exc.strerror}") from None


def _tasks(
    claims: Claims,
    hashes: dict[str, str],
    docs: dict[str, str | None],
    ship_data: bool,
) -> tuple[list[BatchTask], int]:
    """The pairs to plan, and the number already stored (or queued: two files with the
    same bytes are one object, planned once)."""
    todo, skipped = [], 0
    queued: set[tuple[str, str]] = set()
    for mesh, digest in hashes.items():
        for name, doc in docs.items():
            state = claims.lib.plan_state(digest, name)
            if (digest, name) in queued or (
                state is not None and not claims.retrying(digest, name)
            ):
                skipped += 1
            else:
                queued.add((digest, name))
                data = Path(mesh).read_bytes() if ship_data else None
                todo.append(BatchTask(mesh, digest, name, doc, data))
    return todo, skipped


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InvalidInputError("--ray needs the 'ray' extra: pip install 'planner[ray]'") from None
    return ray


def _ray(
    tasks: list[BatchTask], planner: str, options: dict[str, Any], address: str, workers: int
) -> Iterator[tuple[BatchTask, dict[str, Any], float]]:
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(max_retries=0)(plan_task)
        refs = {remote.remote(t, planner, options): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                task = refs.pop(ref)
                try:
                    plan, seconds = ray.get(ref)
                except Exception as exc:  # a worker crash (ray.exceptions.WorkerCrashedError)
                    plan, seconds = error_plan(task, f"worker died: {type(exc).__name__}"), 0.0
                yield task, plan, seconds
    finally:
        if started:
            ray.shutdown()


def _claimed(
    todo: list[BatchTask], claims: Claims, progress: _Progress, counts: dict[str, int]
) -> Iterator[BatchTask]:
    """The tasks this batch claims, in order; the others are counted ("done", "busy")."""
    for task in todo:
        state = claims.claim(task.object_hash, task.prototype)
        if state == "claimed":
            yield task
            continue
        counts[state] += 1
        by = "stored" if state == "done" else "claimed"
        progress.step(f"{Path(task.path).name} [{task.prototype}]: {by} by another batch")


def _failures(
    lib: GraspLibrary, hashes: dict[str, str], names: Iterable[str]
) -> tuple[tuple[str, str, str], ...]:
    out, seen = [], set()
    for mesh, digest in hashes.items():
        for name in names:
            state = lib.plan_state(digest, name)
            if state is not None and state[1] == "error" and (digest, name) not in seen:
                seen.add((digest, name))
                reasons = lib.plan(digest, name).get("reasons") or ["(no reason stored)"]
                out.append((mesh, name, str(reasons[0])))
    return tuple(out)


def _store(
    lib: GraspLibrary,
    results: Iterable[tuple[BatchTask, dict[str, Any], float]],
    run_id: str,
    replace_error: bool,
    progress: _Progress,
    start: float,
) -> tuple[dict[str, int], list[float]]:
    """Store each plan as it arrives; returns the plans per status and arrival times [s]."""
    by_status: dict[str, int] = {}
    arrivals: list[float] = []
    for task, plan, seconds in results:
        arrivals.append(time.perf_counter() - start)
        status = str(plan.get("status", "error"))
        lib.add_plan(
            task.object_hash, task.path, task.prototype, plan,
            seconds=seconds, run_id=run_id, replace_error=replace_error,
        )  # fmt: skip
        by_status[status] = by_status.get(status, 0) + 1
        progress.step(f"{Path(task.path).name} [{task.prototype}]: {status}")
    return by_status, arrivals


def _check_options(workers: int, time_limit_s: float) -> None:
    if workers < 1:
        raise InvalidInputError(f"workers must be at least 1, got {workers}")
    if not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidInputError(
            f"time limit must be a positive number of seconds, got {time_limit_s}"
        )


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
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
    retry_failed: bool = False,
) -> BatchSummary:
    """Plan ``meshes`` with ``prototypes`` into ``library``; see the module docstring.

    Args:
        meshes: Mesh files.
        library: The library file (created if missing, once every argument is checked).
        prototypes: Prototype names (library or built-in) or ``.json`` files; built-in
            ones not yet in the library are added. ``None``: ``grasp plan``'s default
            (``planner.pipeline.constants.DEFAULT_PROTOTYPE``), which the planner resolves.
        workers: Local worker processes (at least 1; each plans on one core).
        ray_address: Run the tasks on Ray: "local" starts a local instance with
            ``workers`` CPUs, "auto" or "ray://host:port" joins a cluster.
        planner: ``"module:function"`` called as ``f(mesh, prototype=..., **options)``.
        options: Keyword arguments for the planner.
        stream: Where progress goes (stderr).
        time_limit_s: A task's time limit in a local worker [s].
        retry_failed: Plan again the pairs whose stored plan has status "error".

    Raises:
        InvalidInputError: a bad argument (nothing is created).
        LibraryError: the library cannot be used (nothing is planned).
    """
    _check_options(workers, time_limit_s)
    library = Path(library)
    chosen = _check_prototypes(list(prototypes or [DEFAULT_PROTOTYPE]), library)
    resolve(planner)
    if ray_address:
        _import_ray()
    hashes = _hashes(meshes)
    run_id = uuid.uuid4().hex[:12]
    start = time.perf_counter()
    with GraspLibrary(library, "create") as lib:
        docs = {
            name: None
            if proto is None
            else json.dumps(lib.prototype(lib.add_prototype(proto).content_hash).to_dict())
            for name, proto in chosen.items()
        }
        retry_below = lib.max_plan_id() if retry_failed else None
        claims = Claims(lib, Owner.this_process(run_id), time_limit_s, retry_below)
        todo, skipped = _tasks(claims, hashes, docs, ship_data=ray_address is not None)
        progress = _Progress(len(todo), stream)
        counts = {"done": 0, "busy": 0}
        opts = dict(options or {})
        results: Iterator[tuple[BatchTask, dict[str, Any], float]] = iter(())
        try:
            if ray_address:
                claims.lease_s = time_limit_s * max(1, len(todo))  # all claimed up front
                mine = list(_claimed(todo, claims, progress, counts))
                results = _ray(mine, planner, opts, ray_address, workers)
            else:
                pending = _claimed(todo, claims, progress, counts)
                results = run_local(
                    lambda: next(pending, None), planner, opts, workers, time_limit_s
                )
            by_status, arrivals = _store(lib, results, run_id, retry_failed, progress, start)
        finally:
            if isinstance(results, Generator):
                results.close()  # stops the workers if storing failed
            claims.release_all()
        failed = _failures(lib, hashes, docs)
    seconds = time.perf_counter() - start
    planned = sum(by_status.values())
    return BatchSummary(
        run_id, planned, skipped + counts["done"], by_status, seconds,
        60.0 * planned / max(seconds, 1e-9), tuple(arrivals), counts["busy"], failed,
    )  # fmt: skip


def _positive_int(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _parser() -> Any:
    import argparse

    parser = argparse.ArgumentParser(
        prog="grasp batch",
        description=__doc__.split("\n\n")[0],
        epilog="exit codes: 0 every object planned without error, 1 some object has an "
        "'error' plan (this run's or an earlier one's; listed in the summary), 2 bad input",
    )
    parser.add_argument("meshes", help="a directory (searched recursively) or a glob")
    parser.add_argument("--library", required=True, help="SQLite library file")
    parser.add_argument(
        "--prototype",
        action="append",
        help=f"prototype name or .json file (repeatable); default {DEFAULT_PROTOTYPE!r}, "
        "grasp plan's default prototype choice",
    )
    parser.add_argument(
        "--workers", type=_positive_int, default=os.cpu_count() or 1,
        help="local worker processes, one core each (default: the CPUs)",
    )  # fmt: skip
    parser.add_argument(
        "--time-limit", type=_positive_float, default=DEFAULT_TIME_LIMIT_S, metavar="SECONDS",
        help=f"an object's time limit in a worker (default {DEFAULT_TIME_LIMIT_S:g} s); "
        "past it the worker is killed and the object stored as an error",
    )  # fmt: skip
    parser.add_argument(
        "--retry-failed", action="store_true",
        help="plan again the objects stored with status 'error' (default: skip them)",
    )  # fmt: skip
    parser.add_argument(
        "--grasps", type=_positive_int, default=1, metavar="N",
        help="up to N distinct validated grasps per object (grasp plan --grasps N); the "
        "library stores them all in the plan's 'grasps' list",
    )  # fmt: skip
    parser.add_argument("--ray", metavar="ADDRESS", help='"local", "auto" or "ray://host:port"')
    parser.add_argument("--planner", default=DEFAULT_PLANNER, help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        summary = run_batch(
            find_meshes(args.meshes),
            args.library,
            prototypes=args.prototype,
            workers=args.workers,
            ray_address=args.ray,
            planner=args.planner,
            time_limit_s=args.time_limit,
            retry_failed=args.retry_failed,
            options={"grasps": args.grasps} if args.grasps > 1 else None,
        )
    except PlannerError as exc:
        print(f"grasp batch: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except sqlite3.Error as exc:
        print(f"grasp batch: library {args.library}: {exc}", file=sys.stderr)
        return 2
    busy = f", {summary.busy} claimed by another batch" if summary.busy else ""
    print(
        f"batch {summary.run_id}: planned {summary.planned}, skipped {summary.skipped} "
        f"(already in the library){busy}, {summary.by_status}, {summary.seconds:.1f} s, "
        f"{summary.objects_per_minute:.1f} objects/min"
    )
    if summary.failed:
        print(f"{len(summary.failed)} with errors (--retry-failed plans them again):")
        for path, proto, reason in summary.failed:
            print(f"  {path} [{proto}]: {reason}")
    return 1 if summary.failed else 0


def plan_contacts(
    mesh_path: str, *, prototype: str = "barrel7", covering_deg: float = 20.0, **_: Any
) -> dict[str, Any]:
    """A contact-level planner for batches (``grasp bench batch``'s default): the
    orientation search and contacts only, no hand, for building contact datasets fast.

    A :class:`planner.pipeline.Plan` with ``grasp plan``'s own search fields
    (:func:`planner.pipeline.sections.search_fields`); the status is "ok" when the
    guaranteed bound is positive. There is no hand, so no "realized" section: the
    library stores no realized quality for these plans.
    """
    from planner.grasp_prototype import load_prototype
    from planner.mesh import load_mesh
    from planner.pipeline.check import checked
    from planner.pipeline.model import ObjectInfo, Plan
    from planner.pipeline.sections import search_fields
    from planner.synthesis import synthesize_contacts

    start = time.perf_counter()
    proto = load_prototype(prototype)
    mesh = load_mesh(mesh_path)
    result = synthesize_contacts(mesh, proto, covering_deg=covering_deg, top_k=1)
    ok = result.best.lower_bound > 0
    plan = Plan(
        status="ok" if ok else "no_grasp",
        reasons=() if ok else ("no orientation has a positive bound",),
        object=ObjectInfo(path=str(mesh_path), faces=mesh.n_faces, sha256=mesh.sha256),
        prototype=proto.name,
        **search_fields(proto, result, 0),
        timings_s={**result.timings_s, "total": time.perf_counter() - start},
    )
    return checked(plan.to_json())
