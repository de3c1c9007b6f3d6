"""Run a function in a child process with a time limit: a crash or a hang is a value.

Native code (CoACD, qhull, a mesh library) can segfault, abort or loop forever; run
in-process, that kills or freezes the planner and, in a batch, the whole pool.
`run_isolated(fn, *args, timeout_s=...)` runs `fn(*args)` in a child and returns an
`Isolated` value: the result, or a failure with its kind and a one-line reason:

- "error": `fn` raised (the exception's type and message);
- "crash": the child died without a result (a signal such as SIGSEGV, or an exit code);
- "timeout": no result within `timeout_s` seconds; the child is killed (SIGKILL).

Children come from a "forkserver" context: the server is a fresh interpreter (no
threads, no inherited locks) started on the first call, which imports `fn`'s module
once; each call forks a child from it, so a call costs milliseconds, not a new
interpreter's imports. (A process forked from the one that started the server gets
"spawn" children, a new interpreter each.) As with any spawn or forkserver child, the
caller's main module is imported again in the child, so a script needs the usual
`if __name__ == "__main__":` guard. `fn` must be a module-level function (it is
pickled by name) and its arguments and result picklable. A child whose caller dies
(even by SIGKILL) exits by itself: it watches a pipe only the caller writes to. A
child's standard output goes to standard error (a caller may be writing data, such as
a plan's JSON, to its standard output).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import forkserver, resource_tracker
from multiprocessing.connection import Connection, wait
from multiprocessing.context import BaseContext
from typing import Any

from planner.exceptions import InvalidInputError

_server: dict[str, int] = {}  # 'owner': pid of the process that started the fork server


@dataclass(frozen=True)
class Isolated:
    """Outcome of a function run in a child process.

    Attributes:
        ok: True when the function returned; `value` is its result.
        value: The function's result (None unless `ok`).
        kind: "ok", "error" (it raised), "crash" (the child died) or "timeout".
        reason: One line saying what happened ("" when `ok`).
        seconds: Wall time from the child's start to its result or death [s].
        exitcode: The child's exit code (negative: killed by that signal number);
            None when it was still running (it is then killed).
        pid: The child's process id (None if none started); it has exited when
            `run_isolated` returns.
    """

    ok: bool
    value: Any
    kind: str
    reason: str
    seconds: float
    exitcode: int | None
    pid: int | None = None


def _get_context(modules: list[str]) -> BaseContext:
    """The forkserver context, its server started by this process with its `sys.path`
    (Python 3.11's server ignores the caller's, so it could not preload a module found
    through it, and each child would import `fn`'s module again). A process forked
    from the one that started the server (`planner.parallel.fork_map`) cannot use it
    (`multiprocessing` waits on the server as its own child) and gets "spawn" children."""
    if "owner" not in _server:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload([__name__, *modules])
        saved = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
        try:
            forkserver.ensure_running()
        finally:
            if saved is None:
                del os.environ["PYTHONPATH"]
            else:
                os.environ["PYTHONPATH"] = saved
        _server["owner"] = os.getpid()
    if _server["owner"] == os.getpid():
        return multiprocessing.get_context("forkserver")
    return multiprocessing.get_context("spawn")


def stop_server() -> None:
    """Stop the fork server (and `multiprocessing`'s resource tracker) this process
    started, so it has no child process left (a test that counts children); the next
    call starts them again. Uses the `_stop` methods the standard library keeps for
    its own tests."""
    if _server.get("owner") != os.getpid():
        return
    for helper in (forkserver._forkserver, resource_tracker._resource_tracker):
        stop = getattr(helper, "_stop", None)
        if stop is not None:
            stop()
    _server.clear()


def _watch_caller(alive: Connection) -> None:
    """Exit when the caller's end of the `alive` pipe closes: it died (or gave up)."""
    try:
        alive.recv()
    except (EOFError, OSError):
        pass
    os._exit(70)


def _child(
    conn: Connection, alive: Connection, fn: Callable[..., Any], args: tuple[Any, ...]
) -> None:
    threading.Thread(target=_watch_caller, args=(alive,), daemon=True).start()
    sys.stdout.flush()
    os.dup2(2, 1)  # native code's prints go to stderr, never into the caller's stdout data
    try:
        result: tuple[str, Any] = ("ok", fn(*args))
    except BaseException as exc:  # noqa: BLE001 - everything is reported to the caller
        result = ("error", f"{type(exc).__name__}: {_one_line(exc)}")
    try:
        conn.send(result)
    except Exception as exc:  # an unpicklable result
        conn.send(("error", f"the result cannot be sent back: {_one_line(exc)}"))
    conn.close()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the child process was killed by {name}"
    return f"the child process exited with code {exitcode} without a result"


def run_isolated(
    fn: Callable[..., Any],
    *args: Any,
    timeout_s: float | None,
    preload: tuple[str, ...] = (),
) -> Isolated:
    """Run `fn(*args)` in a child process, at most `timeout_s` seconds.

    Args:
        fn: A module-level function (pickled by its module and name).
        *args: Its positional arguments (picklable).
        timeout_s: Time limit [s] from the child's start; None: no limit.
        preload: Modules the fork server imports besides `fn`'s when it starts (the
            first call of this process; later calls' children import what they lack).

    Returns:
        An `Isolated` value; never raises for what happens in the child.

    Raises:
        InvalidInputError: `fn` is not a module-level function or `timeout_s` <= 0.
    """
    if getattr(fn, "__qualname__", "<").count("<") or not hasattr(fn, "__module__"):
        raise InvalidInputError(f"run_isolated needs a module-level function, got {fn!r}")
    if timeout_s is not None and not timeout_s > 0:
        raise InvalidInputError(f"timeout_s must be > 0 or None, got {timeout_s}")
    try:
        ctx = _get_context([fn.__module__, *preload])
        receive, send = ctx.Pipe(duplex=False)
        alive_r, alive_w = ctx.Pipe(duplex=False)  # only this process writes: EOF at its death
    except Exception as exc:  # no fork server, no file descriptors, ...
        return Isolated(False, None, "crash", f"no child process: {_one_line(exc)}", 0.0, None)
    process = ctx.Process(target=_child, args=(send, alive_r, fn, args), daemon=False)
    try:
        try:
            process.start()  # the first call waits for the server to start and import
        except Exception as exc:  # unpicklable arguments, no processes left, ...
            why = f"no child process: {_one_line(exc)}"
            return Isolated(False, None, "crash", why, 0.0, None)
        start = time.perf_counter()
        send.close()  # the child holds its own copies: EOF here once it is gone
        alive_r.close()
        return _collect(process, receive, start, timeout_s)
    finally:
        if process.pid is not None and process.exitcode is None:  # timeout or interrupt
            process.kill()
            process.join()
        for end in (receive, send, alive_r, alive_w):
            end.close()


def _collect(process: Any, receive: Connection, start: float, timeout_s: float | None) -> Isolated:
    deadline = None if timeout_s is None else start + timeout_s

    def failed(kind: str, reason: str) -> Isolated:
        seconds = time.perf_counter() - start
        return Isolated(False, None, kind, reason, seconds, process.exitcode, process.pid)

    while True:
        left = None if deadline is None else max(0.0, deadline - time.perf_counter())
        ready = wait([receive, process.sentinel], timeout=left)
        if receive in ready:
            try:
                kind, value = receive.recv()
            except (EOFError, OSError):  # died before or while sending
                process.join()
                return failed("crash", _death(process.exitcode))
            process.join()
            if kind == "ok":
                seconds = time.perf_counter() - start
                return Isolated(True, value, "ok", "", seconds, process.exitcode, process.pid)
            return failed("error", str(value))
        if process.sentinel in ready:
            process.join()
            if receive.poll():  # the result arrived just before the exit
                continue
            return failed("crash", _death(process.exitcode))
        if deadline is not None and time.perf_counter() >= deadline:
            process.kill()
            process.join()
            why = f"no result within the time limit of {timeout_s:.3g} s (the child was killed)"
            return dataclasses.replace(failed("timeout", why), exitcode=None)
