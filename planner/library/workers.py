"""Crash-proof local workers for batches: a worker's death costs one object, not the run.

A batch's local workers are child processes (spawned, one core each) that take one
task at a time over a pipe. The driver knows which task each worker holds, so when a
worker dies (a SIGSEGV in native code, the OOM killer, ``os._exit``) or overruns the
task's time limit (it is then killed), exactly that task becomes an "error" plan with
the reason, e.g. "worker died: signal SIGSEGV", and a fresh worker takes the next
task. Workers die with the driver (``PR_SET_PDEATHSIG``), so a killed batch leaves no
orphan planning on, and ignore Ctrl-C, which the driver handles by stopping them. A
Python exception in the planner never kills a worker: :func:`plan_task` turns it into
an "error" plan. A new worker's task clock starts when it has started (its imports,
up to :data:`STARTUP_S`, are not the task's time).
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import signal
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing import get_context
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError

Result = tuple[dict[str, Any], float]
"""A task's plan and its planning time [s]."""

STARTUP_S = 120.0
"""Seconds a new worker may take to start (imports) before its task's clock starts."""


@dataclass(frozen=True)
class BatchTask:
    """One object planned with one prototype.

    The task carries the prototype's JSON, and (for Ray) the mesh file's bytes, so a
    worker on another machine needs no shared file system.

    Attributes:
        path: The mesh file (as the driver sees it; stored in the library).
        object_hash: SHA-256 of its bytes.
        prototype: Prototype name (the library's key), or the planner's own choice
            (``planner.plan.AUTO``), which the planner resolves itself.
        prototype_json: The prototype, as a :class:`GraspPrototype` JSON document;
            ``None`` passes ``prototype`` to the planner as it is.
        data: The mesh file's bytes, or ``None`` to read ``path`` in the worker.
    """

    path: str
    object_hash: str
    prototype: str
    prototype_json: str | None
    data: bytes | None = None


def resolve(spec: str) -> Callable[..., dict[str, Any]]:
    """The planner function of a ``"module:function"`` spec.

    Raises:
        InvalidInputError: the module or the function does not exist.
    """
    module, _, name = spec.partition(":")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise InvalidInputError(f"no planner {spec!r} ({type(exc).__name__}: {exc})") from None
    if not callable(fn):
        raise InvalidInputError(f"planner {spec!r} is not a function")
    return fn  # type: ignore[no-any-return]


def error_plan(task: BatchTask, reason: str, **extra: Any) -> dict[str, Any]:
    """The "error" plan stored for a task that could not be planned."""
    return {"status": "error", "reasons": [reason], "object": {"path": task.path}, **extra}


def plan_task(task: BatchTask, planner: str, options: dict[str, Any]) -> Result:
    """Plan one task in a worker: never raises; an exception becomes an "error" plan."""
    start = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            proto = task.prototype
            if task.prototype_json is not None:
                proto = str(Path(tmp) / f"{task.prototype}.json")
                Path(proto).write_text(task.prototype_json)
            mesh = task.path
            if task.data is not None:
                mesh = str(Path(tmp) / Path(task.path).name)
                Path(mesh).write_bytes(task.data)
            plan = resolve(planner)(mesh, prototype=proto, **options)
            if task.data is not None and isinstance(plan.get("object"), dict):
                plan["object"]["path"] = task.path
    except Exception as exc:  # the batch records it and goes on
        plan = error_plan(
            task, f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(limit=5)
        )
    return plan, time.perf_counter() - start


def death_reason(exitcode: int | None) -> str:
    """Why a worker stopped, from its exit code (negative: the signal that killed it)."""
    if exitcode is not None and exitcode < 0:
        try:
            return f"worker died: signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"worker died: signal {-exitcode}"
    return f"worker died: exit code {exitcode}"


def _die_with_parent() -> None:
    """Linux: the kernel sends this process SIGKILL when its parent dies."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG


def _worker(conn: Connection, planner: str, options: dict[str, Any]) -> None:
    from planner.parallel import ENV

    _die_with_parent()
    # Ctrl-C is the driver's: it stops the workers (no traceback from each of them).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Each worker plans on one core (the search would otherwise fork a second process
    # per worker: twice as many processes as cores).
    os.environ[ENV] = "1"
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(("started",))
        conn.send(("done", *plan_task(task, planner, options)))


class _Slot:
    """A worker process, its pipe, and the task it holds (if any)."""

    def __init__(self, planner: str, options: dict[str, Any]) -> None:
        ctx = get_context("spawn")
        self.conn, child = ctx.Pipe()
        # Not a daemon: the planner may start processes of its own (an isolated native
        # step), which daemons may not. It dies with the driver all the same.
        self.proc: BaseProcess = ctx.Process(target=_worker, args=(child, planner, options))
        self.proc.start()
        child.close()
        self.task: BatchTask | None = None
        self.started = 0.0

    def give(self, task: BatchTask) -> None:
        """Send a task; its clock starts when the worker says it started it."""
        self.task, self.started = task, time.monotonic() + STARTUP_S
        self.conn.send(task)

    def stop(self, *, kill: bool) -> None:
        if kill:
            self.proc.kill()
        else:
            with contextlib.suppress(OSError):
                self.conn.send(None)
        self.proc.join(timeout=None if kill else 5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def run_local(
    next_task: Callable[[], BatchTask | None],
    planner: str,
    options: dict[str, Any],
    workers: int,
    time_limit_s: float,
) -> Iterator[tuple[BatchTask, dict[str, Any], float]]:
    """Plan tasks on ``workers`` child processes; yields each task with its plan and time.

    ``next_task`` is called whenever a worker is free (it may claim the task in the
    library first) and returns ``None`` when there are no more. A worker that dies or
    exceeds ``time_limit_s`` [s] yields an "error" plan with the reason and is replaced.
    """
    idle: list[_Slot] = []
    busy: list[_Slot] = []
    more = True
    try:
        while True:
            while more and len(busy) < workers:
                task = next_task()
                if task is None:
                    more = False
                    break
                slot = idle.pop() if idle else _Slot(planner, options)
                slot.give(task)
                busy.append(slot)
            if not busy:
                return
            deadline = min(s.started for s in busy) + time_limit_s
            waits: list[Any] = [s.conn for s in busy] + [s.proc.sentinel for s in busy]
            ready = wait(waits, timeout=max(0.0, deadline - time.monotonic()))
            for slot in list(busy):
                result = _collect(slot, ready, time_limit_s)
                if result is None:
                    continue
                busy.remove(slot)
                task, slot.task = slot.task, None
                assert task is not None
                if result[1] is None:
                    if slot.proc.is_alive():
                        idle.append(slot)
                    else:
                        slot.stop(kill=True)
                yield task, result[0], result[2]
    finally:
        for slot in idle:
            slot.stop(kill=False)
        for slot in busy:
            slot.stop(kill=True)


def _collect(
    slot: _Slot, ready: list[Any], time_limit_s: float
) -> tuple[dict[str, Any], str | None, float] | None:
    """A busy worker's outcome: (plan, death reason or None, seconds), or None if it is
    still working within its time limit."""
    assert slot.task is not None
    if slot.conn in ready or slot.proc.sentinel in ready:
        try:
            while slot.conn.poll():
                message = slot.conn.recv()
                if message[0] == "done":
                    return message[1], None, message[2]
                slot.started = time.monotonic()  # "started": the task's clock starts
            if slot.proc.is_alive():
                return None
        except (EOFError, OSError):
            pass
        slot.proc.join(timeout=5.0)
        reason = death_reason(slot.proc.exitcode)
        slot.stop(kill=True)
        return error_plan(slot.task, reason), reason, max(0.0, time.monotonic() - slot.started)
    elapsed = time.monotonic() - slot.started
    if elapsed >= time_limit_s:
        slot.stop(kill=True)
        reason = f"timed out after {time_limit_s:g} s (worker killed)"
        return error_plan(slot.task, reason), reason, elapsed
    return None
