"""Starting viser's server on a checked address, with the Host and Origin guard.

viser 1.1 binds in its own thread and, on any ``OSError``, silently tries the next
port (up to 1000 of them); an invalid port or a foreign address leaves its
constructor waiting forever. So the viewer binds the listening socket itself first
(:func:`bind`: a bad port, a name that does not resolve, an address that is not this
machine's or a port in use become one-line :class:`InvalidInputError` messages), then
:func:`start_viser` starts viser on that very socket.

viser builds its server with ``websockets.asyncio.server.serve(handler, host, port,
process_request=<its file server>, ...)`` (``viser/infra/_infra.py``). While the
constructor runs, and only then, :func:`start_viser` replaces that function by one that
passes the bound socket (``sock=``, a documented ``serve`` argument) and wraps
``process_request`` with :func:`planner.viewer.guard.process_request`, so every HTTP
request and WebSocket handshake is checked. Only viser's call for this host and port
is changed; if viser never makes it (another viser version), the start fails rather
than serve unguarded. The constructor runs in a helper thread: if viser's server
thread dies or the start takes longer than ``timeout``, the caller gets an error
within a fraction of a second or ``timeout``, never a hang.
"""

from __future__ import annotations

import errno
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import viser
import websockets.asyncio.server

from planner.exceptions import InvalidInputError
from planner.viewer import guard

#: Longest wait for viser's server to start [s] (it takes well under 1 s).
START_TIMEOUT_S = 20.0

#: ``serve`` is patched for one start at a time.
_START_LOCK = threading.Lock()


@dataclass(frozen=True)
class Listener:
    """A bound (not yet listening) TCP socket of the viewer.

    Attributes:
        host: The ``--host`` text as given (a name or an address).
        port: The requested port (0: any free port).
        sock: The bound socket (viser listens on it).
        address: The bound IP address (``0.0.0.0`` / ``::`` for all interfaces).
        bound_port: The bound port.
        loopback: Whether ``address`` is a loopback address.
    """

    host: str
    port: int
    sock: socket.socket = field(repr=False)
    address: str
    bound_port: int
    loopback: bool

    @property
    def names(self) -> frozenset[str]:
        """Host names the viewer answers to besides each connection's local address:
        the ``--host`` text, the bound address and, on all interfaces, this machine's
        host name."""
        if self.address in ("0.0.0.0", "::"):  # the URL printed names the wildcard
            return frozenset({socket.gethostname(), self.address})
        return frozenset({self.host, self.address})


def check_port(port: object) -> int:
    """``port`` as an int in 0..65535 (0: any free port), else InvalidInputError."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InvalidInputError(
            f"--port must be an integer from 0 to 65535 (0: any free port), not {port!r}"
        )
    return port


def bind(host: str, port: int) -> Listener:
    """Bind a TCP socket to ``(host, port)`` as asyncio's server would (SO_REUSEADDR).

    Raises:
        InvalidInputError: a bad port, an empty host, a name that does not resolve, an
            address that is not this machine's, a port in use or not permitted.
    """
    check_port(port)
    if not isinstance(host, str) or not host.strip():
        raise InvalidInputError("--host must name an address of this machine, e.g. 127.0.0.1")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as exc:
        raise InvalidInputError(f"--host {host}: cannot resolve it ({exc})") from None
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise InvalidInputError(_bind_message(host, port, exc)) from None
    ip, bound_port = sock.getsockname()[:2]
    return Listener(host, port, sock, ip, bound_port, guard.is_loopback(ip))


def _bind_message(host: str, port: int, exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    if exc.errno == errno.EADDRINUSE:
        return f"port {port} on {host} is in use ({reason}); choose another --port (0: any)"
    if exc.errno == errno.EADDRNOTAVAIL:
        return f"--host {host} is not an address of this machine ({reason})"
    return f"cannot listen on {guard.authority(host, port)}: {reason}"


@dataclass
class _Start:
    """What the patched ``serve`` saw (written by viser's thread)."""

    claimed: bool = False
    thread: threading.Thread | None = None
    error: str | None = None


def start_viser(
    listener: Listener, *, verbose: bool = False, timeout: float = START_TIMEOUT_S
) -> viser.ViserServer:
    """A viser server listening on ``listener.sock`` with the Host and Origin guard.

    Raises:
        InvalidInputError: viser's server thread stopped before serving, the start took
            longer than ``timeout`` [s], or viser did not build its server as expected.
            The socket is closed then.
    """
    original = websockets.asyncio.server.serve
    seen = _Start()

    def serve(handler: Any, host: Any = None, port: Any = None, **kwargs: Any) -> Any:
        if host != listener.host or port != listener.port:
            return original(handler, host, port, **kwargs)
        if seen.claimed:  # viser retries a failed bind with the next port
            seen.error = "viser could not listen on the bound socket"
            raise RuntimeError(seen.error)
        seen.claimed, seen.thread = True, threading.current_thread()
        kwargs["process_request"] = guard.process_request(
            listener.names, kwargs.get("process_request")
        )
        return original(handler, sock=listener.sock, **kwargs)

    box: dict[str, Any] = {}

    def construct() -> None:
        try:
            box["server"] = viser.ViserServer(
                host=listener.host, port=listener.port, verbose=verbose
            )
        except Exception as exc:  # reported by the caller
            box["error"] = exc

    with _START_LOCK:
        websockets.asyncio.server.serve = serve  # type: ignore[misc,assignment]
        try:
            problem = _wait_for(construct, seen, timeout)
        finally:
            websockets.asyncio.server.serve = original  # type: ignore[misc]
    if problem is None and "error" in box:
        exc = box["error"]
        problem = f"viser failed to start: {type(exc).__name__}: {exc}"
    if problem is None and not seen.claimed:
        box["server"].stop()
        problem = "viser did not start its server through websockets.serve: not serving unguarded"
    if problem is not None:
        listener.sock.close()
        raise InvalidInputError(problem)
    return box["server"]


def _wait_for(construct: Any, seen: _Start, timeout: float) -> str | None:
    """Run ``construct`` in a helper thread; a problem's description, or None."""
    worker = threading.Thread(target=construct, daemon=True, name="viser-start")
    worker.start()
    deadline = time.monotonic() + timeout
    while worker.is_alive():
        worker.join(0.05)
        if not worker.is_alive():
            break
        if seen.error is not None:
            return seen.error
        if seen.thread is not None and not seen.thread.is_alive():
            return "viser's server thread stopped before serving"
        if time.monotonic() > deadline:
            return f"viser's server did not start within {timeout:g} s"
    return None
