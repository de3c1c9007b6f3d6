"""Two cores for the search and the placement: independent work in forked processes.

The orientation search's hot loops are many small numpy calls: Python-bound, so threads
do not help and the second core of a small machine sits idle. :func:`fork_map` splits a
list of jobs between this process and forked children (``os.fork``: they inherit every
array and cache by copy-on-write, nothing is pickled on the way in), and returns the
results in order. Each job must be a pure function of the inherited state and its item
(the search's values do not depend on the evaluator's caches), so the answers do not
depend on the number of workers; the tests check that.

It falls back to running everything here, in order, when forking is not safe or not
useful: one worker asked for (``PLANNER_WORKERS=1`` or ``workers=1``), a single core,
not Linux (unless ``PLANNER_WORKERS`` asks: macOS's BLAS is not fork-safe),
other threads running (a forked child gets only the calling thread, and locks other
threads hold would stay locked in it: the viewer plans in a background thread), or a
platform without ``fork``. A child that fails re-raises its exception here.
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: Environment variable with the largest number of processes (``1``: never fork).
ENV = "PLANNER_WORKERS"


def available_workers(requested: int | None = None) -> int:
    """Processes :func:`fork_map` may use: ``requested`` (``None``: ``PLANNER_WORKERS``,
    else the CPUs this process may run on, at most 2), and 1 whenever forking is unsafe."""
    if requested is None:
        env = os.environ.get(ENV, "").strip()
        if env:
            try:
                requested = int(env)
            except ValueError:
                requested = 1
        elif not sys.platform.startswith("linux"):
            requested = 1  # macOS: Accelerate (numpy's BLAS there) is not fork-safe
        else:
            try:
                cpus = len(os.sched_getaffinity(0))
            except (AttributeError, OSError):
                cpus = os.cpu_count() or 1
            requested = min(2, cpus)
    if requested <= 1 or not hasattr(os, "fork") or threading.active_count() > 1:
        return 1
    return int(requested)


class ChildError(RuntimeError):
    """A job failed in a forked child (its traceback is the message)."""


def _read_all(fd: int) -> bytes:
    chunks: list[bytes] = []
    while True:
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def shares(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous ``(lo, hi)`` shares of ``range(n)``, none empty (the split
    :func:`fork_map` makes)."""
    parts = max(1, min(parts, n))
    bounds = [round(k * n / parts) for k in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:], strict=True))


def fork_map(fn: Callable[[T], R], items: Sequence[T], workers: int | None = None) -> list[R]:
    """``[fn(x) for x in items]``, the items split into contiguous shares over up to
    ``workers`` processes (this one takes the first share)."""
    n = len(items)
    w = min(available_workers(workers), n)
    if w <= 1:
        return [fn(x) for x in items]
    split = shares(n, w)
    children: list[tuple[int, int]] = []  # (pid, read end)
    for lo, hi in split[1:]:
        r, wfd = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: its share, pickled down the pipe, then gone
            os.close(r)
            code = 0
            try:
                try:
                    out: Any = ("ok", [fn(x) for x in items[lo:hi]])
                except BaseException:  # noqa: BLE001 - reported to the parent
                    out = ("error", traceback.format_exc())
                data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
                view = memoryview(data)
                while view:
                    view = view[os.write(wfd, view) :]
            except BaseException:  # noqa: BLE001
                code = 1
            finally:
                os._exit(code)
        os.close(wfd)
        children.append((pid, r))
    try:
        results = [fn(x) for x in items[split[0][0] : split[0][1]]]
    finally:
        received = []
        for pid, r in children:
            try:
                received.append(_read_all(r))
            finally:
                os.close(r)
                os.waitpid(pid, 0)
    for data in received:
        if not data:
            raise ChildError("a forked search worker exited without a result")
        status, payload = pickle.loads(data)
        if status != "ok":
            raise ChildError(f"a forked search worker failed:\n{payload}")
        results.extend(payload)
    return results
