"""The viewer's Host/Origin guard (DNS rebinding, foreign pages) and its start-up checks
(bad --port/--host, a port in use, a foreign address, a dying server thread)."""

from __future__ import annotations

import http.client
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from planner.mesh import load_mesh
from planner.viewer import ViewerApp, ViewerOptions, guard
from planner.viewer.guard import allowed, is_loopback, served_hosts
from planner.viewer.server import bind

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "objects" / "box.stl"

LOOP = served_hosts(["127.0.0.1"], 8080)
LOOP6 = served_hosts(["::1"], 8080)
LAN = served_hosts(["myhost.lan", "192.168.1.5"], 8080)
PORT80 = served_hosts(["127.0.0.1"], 80)

# (served, Host, Origin, allowed?)
TABLE = [
    (LOOP, "127.0.0.1:8080", None, True),
    (LOOP, "localhost:8080", None, True),
    (LOOP, "LOCALHOST:8080", None, True),  # case
    (LOOP, " localhost:8080 ", None, True),  # header whitespace
    (LOOP, "[::1]:8080", None, True),
    (LOOP, "[0:0:0:0:0:0:0:1]:8080", None, True),  # IPv6 literal normalised
    (LOOP, "::1:8080", None, False),  # IPv6 without brackets
    (LOOP, "[::1:8080", None, False),
    (LOOP, "127.0.0.1", None, False),  # port 80 implied, 8080 served
    (LOOP, "127.0.0.1:8081", None, False),
    (LOOP, "127.0.0.1:", None, False),
    (LOOP, "127.0.0.1:0", None, False),
    (LOOP, "127.0.0.1:99999", None, False),
    (LOOP, "127.0.0.1:80a", None, False),
    (LOOP, "127.0.0.1:8080/x", None, False),
    (LOOP, "user@127.0.0.1:8080", None, False),
    (LOOP, None, None, False),  # missing Host
    (LOOP, "", None, False),
    (LOOP, "evil.example:8080", None, False),  # DNS rebinding
    (LOOP, "evil.example", None, False),
    (LOOP, "localhost.evil.example:8080", None, False),
    (LOOP, "127.0.0.1.evil.example:8080", None, False),
    (LOOP, "localhost.:8080", None, False),
    (LOOP, "127.0.0.1:8080", "http://127.0.0.1:8080", True),
    (LOOP, "127.0.0.1:8080", "http://localhost:8080", True),
    (LOOP, "127.0.0.1:8080", "HTTP://LocalHost:8080", True),
    (LOOP, "127.0.0.1:8080", "https://localhost:8080", True),
    (LOOP, "127.0.0.1:8080", "http://[::1]:8080", True),
    (LOOP, "127.0.0.1:8080", "null", False),  # sandboxed frame, file:// page
    (LOOP, "127.0.0.1:8080", "", False),
    (LOOP, "127.0.0.1:8080", "http://evil.example", False),  # a foreign page
    (LOOP, "127.0.0.1:8080", "http://evil.example:8080", False),
    (LOOP, "127.0.0.1:8080", "http://localhost.evil.example:8080", False),
    (LOOP, "127.0.0.1:8080", "http://127.0.0.1.evil.example:8080", False),
    (LOOP, "127.0.0.1:8080", "http://127.0.0.1", False),  # another port
    (LOOP, "127.0.0.1:8080", "http://127.0.0.1:8081", False),
    (LOOP, "127.0.0.1:8080", "https://127.0.0.1", False),
    (LOOP, "127.0.0.1:8080", "ws://127.0.0.1:8080", False),
    (LOOP, "127.0.0.1:8080", "file://", False),
    (LOOP, "127.0.0.1:8080", "http://127.0.0.1:8080/", False),  # an origin has no path
    (LOOP, "127.0.0.1:8080", "http://user@127.0.0.1:8080", False),
    (LOOP, "127.0.0.1:8080", "127.0.0.1:8080", False),  # no scheme
    (LOOP6, "[::1]:8080", "http://[::1]:8080", True),
    (LOOP6, "localhost:8080", "http://127.0.0.1:8080", True),
    (LOOP6, "[::2]:8080", None, False),
    (LAN, "myhost.lan:8080", "http://myhost.lan:8080", True),  # a DNS name of the host
    (LAN, "MyHost.LAN:8080", None, True),
    (LAN, "192.168.1.5:8080", "http://myhost.lan:8080", True),
    (LAN, "localhost:8080", None, False),  # a LAN address does not serve loopback
    (LAN, "127.0.0.1:8080", None, False),
    (LAN, "myhost.lan.evil.example:8080", None, False),
    (LAN, "192.168.1.5:8080", "http://192.168.1.6:8080", False),
    (PORT80, "localhost", "http://localhost", True),  # default ports
    (PORT80, "localhost:80", "http://localhost:80", True),
    (PORT80, "localhost", "https://localhost", False),  # 443
]


@pytest.mark.parametrize(("served", "host", "origin", "expected"), TABLE)
def test_allowed_table(served: frozenset[str], host: str, origin: str, expected: bool) -> None:
    assert allowed(host, origin, served) is expected


def test_served_hosts_and_loopback() -> None:
    assert LOOP == {"127.0.0.1:8080", "localhost:8080", "[::1]:8080"}
    assert served_hosts(["::ffff:127.0.0.1"], 9) == {"127.0.0.1:9", "localhost:9", "[::1]:9"}
    assert LAN == {"myhost.lan:8080", "192.168.1.5:8080"}
    assert [is_loopback(a) for a in ("127.0.0.1", "127.8.9.1", "::1", "localhost")] == [True] * 4
    assert not any(is_loopback(a) for a in ("0.0.0.0", "::", "192.168.1.5", "evil.example"))


# -- against the running viewer ------------------------------------------------------


@pytest.fixture(scope="module")
def app() -> Iterator[ViewerApp]:
    viewer = ViewerApp(load_mesh(BOX), ViewerOptions(port=0, prototype="barrel7"))
    yield viewer
    viewer.stop()


def _handshake(port: int, origin: str | None) -> int:
    """The HTTP status of a WebSocket handshake with ``origin`` (101: accepted)."""
    try:
        with connect(
            f"ws://127.0.0.1:{port}",
            origin=origin,  # type: ignore[arg-type]
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            open_timeout=10,
        ) as ws:
            assert ws.response is not None
            return ws.response.status_code
    except InvalidStatus as exc:
        return exc.response.status_code


def test_websocket_refuses_foreign_origin(app: ViewerApp) -> None:
    port = app.server.get_port()
    assert _handshake(port, "http://evil.example") == 403
    assert _handshake(port, f"http://localhost.evil.example:{port}") == 403
    assert _handshake(port, "null") == 403
    assert _handshake(port, app.url) == 101  # the viewer's own page
    assert _handshake(port, f"http://localhost:{port}") == 101
    assert _handshake(port, None) == 101  # a non-browser client sends no Origin


def _get(port: int, headers: dict[str, str]) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request("GET", "/", headers=headers)
        return conn.getresponse().status
    finally:
        conn.close()


def test_http_refuses_foreign_host(app: ViewerApp) -> None:
    port = app.server.get_port()
    assert _get(port, {"Host": "evil.example"}) == 403
    assert _get(port, {"Host": f"evil.example:{port}"}) == 403
    assert _get(port, {"Host": f"127.0.0.1.evil.example:{port}"}) == 403
    assert _get(port, {"Host": f"127.0.0.1:{port}", "Origin": "http://evil.example"}) == 403
    assert _get(port, {"Host": f"127.0.0.1:{port}"}) == 200
    assert _get(port, {"Host": f"localhost:{port}", "Origin": app.url}) == 200


def test_websocket_with_a_rebound_host_is_refused(app: ViewerApp) -> None:
    port = app.server.get_port()
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: evil.example:{port}\r\nUpgrade: websocket\r\n"
                "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                f"Sec-WebSocket-Version: 13\r\nOrigin: http://evil.example:{port}\r\n\r\n"
            ).encode()
        )
        assert s.recv(64).startswith(b"HTTP/1.1 403 ")


# -- start-up ------------------------------------------------------------------------


def _view(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "planner.cli", "view", str(BOX), *args],
        check=False,
        capture_output=True,
        text=True,
        timeout=30,
        cwd=ROOT,
    )


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("--port", "99999"), "--port must be an integer from 0 to 65535"),
        (("--port", "-5"), "--port must be an integer from 0 to 65535"),
        (("--host", "203.0.113.7", "--port", "0"), "is not an address of this machine"),
        (("--host", "nosuch.invalid", "--port", "0"), "cannot resolve"),
    ],
)
def test_cli_bad_port_or_host_exits_2_at_once(args: tuple[str, ...], says: str) -> None:
    run = _view(*args)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("grasp view: "), run.stderr
    assert says in run.stderr and "Traceback" not in run.stderr + run.stdout


def test_cli_port_in_use_exits_2() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = _view("--port", str(port))
    assert run.returncode == 2, run.stderr
    assert run.stderr == f"grasp view: port {port} on 127.0.0.1 is in use " + (
        "(Address already in use); choose another --port (0: any)\n"
    )
    assert "Traceback" not in run.stdout


def test_warning_only_for_a_non_loopback_host(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import planner.viewer as view

    def fake(loopback: bool) -> SimpleNamespace:
        listener = SimpleNamespace(loopback=loopback)
        return SimpleNamespace(url="http://x:1", listener=listener, stop=lambda: None)

    def interrupt(_: float) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(view.time, "sleep", interrupt)
    for loopback, warned in ((True, False), (False, True)):
        monkeypatch.setattr(view, "open_viewer", lambda *a, lb=loopback, **k: fake(lb))
        assert view.main([str(BOX), "--host", "192.168.1.5"]) == 0
        err = capsys.readouterr().err
        assert ("warning: --host 192.168.1.5 is not a loopback address" in err) is warned
        assert err.count("\n") == int(warned)


#: Starts the viewer's server in a thread of a fresh interpreter and prints whether that
#: thread still runs after 60 s (a liveness guard, not a timing) and the error. A failed
#: start leaves viser's constructor blocked for good in its helper thread: in a child
#: process it cannot leave a thread behind in the test process (which would stop
#: `planner.parallel.fork_map` from forking in later tests).
START_IN_CHILD = """
import json, os, sys, threading
import websockets.asyncio.server
from planner.exceptions import InvalidInputError
from planner.viewer.server import bind, start_viser
if sys.argv[1] == "broken":
    def broken(*args, **kwargs):
        raise RuntimeError("simulated failure in viser's server thread")
    websockets.asyncio.server.serve = broken
    threading.excepthook = lambda args: None  # its expected traceback
out = {}
def run():
    try:
        start_viser(bind("127.0.0.1", 0))
    except InvalidInputError as exc:
        out["error"] = str(exc)
worker = threading.Thread(target=run, daemon=True)
worker.start()
worker.join(60)
print(json.dumps({"alive": worker.is_alive(), "error": out.get("error")}), flush=True)
os._exit(0)
"""


def _start_in_child(scenario: str, env: dict[str, str] | None = None) -> dict[str, object]:
    import json
    import os

    done = subprocess.run(
        [sys.executable, "-c", START_IN_CHILD, scenario],
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_dying_server_thread_is_an_error_not_a_hang() -> None:
    out = _start_in_child("broken")
    assert out["alive"] is False, "start_viser hung"
    assert out["error"] == "viser's server thread stopped before serving"


def test_viser_bypassing_the_guard_is_refused() -> None:
    """viser binding another port than asked (here through its own environment
    override) would serve unguarded: the start fails instead."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        other = probe.getsockname()[1]
    out = _start_in_child("bypass", {"_VISER_PORT_OVERRIDE": str(other)})
    assert out["alive"] is False, "start_viser hung"
    assert "not serving unguarded" in str(out["error"]), out


def _hook_status(local: tuple[str, int], names: set[str], headers: list[tuple[str, str]]) -> int:
    """The status :func:`guard.process_request` gives (200: handed to viser's handler)."""
    from websockets.datastructures import Headers

    def respond(status: int, text: str) -> SimpleNamespace:
        return SimpleNamespace(status=int(status))

    conn = SimpleNamespace(local_address=local, respond=respond)
    hook = guard.process_request(frozenset(names), lambda c, r: SimpleNamespace(status=200))
    return hook(conn, SimpleNamespace(headers=Headers(headers))).status


def test_hook_serves_the_local_address_on_all_interfaces() -> None:
    """Bound to 0.0.0.0, the served hosts are the address each connection came in on
    (and the wildcard and host names), with its port: loopback names only for a
    loopback connection (also seen as IPv4-mapped IPv6 on a dual-stack socket)."""
    names = {"0.0.0.0", "myhost"}
    lan, lo, mapped = ("192.168.1.5", 8080), ("127.0.0.1", 8080), ("::ffff:127.0.0.1", 8080)
    assert _hook_status(lan, names, [("Host", "192.168.1.5:8080")]) == 200
    assert _hook_status(lan, names, [("Host", "myhost:8080")]) == 200
    assert _hook_status(lan, names, [("Host", "0.0.0.0:8080")]) == 200
    assert _hook_status(lan, names, [("Host", "localhost:8080")]) == 403
    assert _hook_status(lan, names, [("Host", "192.168.1.5:8081")]) == 403
    assert _hook_status(lo, names, [("Host", "localhost:8080")]) == 200
    assert _hook_status(mapped, names, [("Host", "[::1]:8080")]) == 200
    origin = ("Origin", "http://evil.example")
    assert _hook_status(lo, names, [("Host", "localhost:8080"), origin]) == 403


def test_hook_refuses_repeated_headers() -> None:
    lo, host, mine = ("127.0.0.1", 8080), ("Host", "127.0.0.1:8080"), "http://localhost:8080"
    assert _hook_status(lo, set(), [host, ("Host", "evil.example:8080")]) == 403
    assert _hook_status(lo, set(), [host, ("Origin", mine), ("Origin", mine)]) == 403
    assert _hook_status(lo, set(), [host, ("Origin", mine)]) == 200


def test_listener_names() -> None:
    for host in ("127.0.0.1", "localhost"):
        listener = bind(host, 0)
        try:
            assert listener.address in ("127.0.0.1", "::1") and listener.loopback
            assert listener.names == {host, listener.address} and listener.bound_port > 0
        finally:
            listener.sock.close()
