"""Host and Origin checks of the viewer's requests (DNS rebinding, foreign pages).

A web page the user visits can make the browser open ``ws://127.0.0.1:8080`` (its
``Origin`` header then names the page's site) or, by DNS rebinding, make its own name
resolve to 127.0.0.1 (its ``Host`` header then names the attacker's domain). Either
way it could drive the viewer. Every HTTP request and WebSocket handshake must
therefore name, in ``Host``, an address the viewer serves, and a present ``Origin``
must be an ``http``/``https`` origin of one of those same addresses; anything else is
refused with 403.

:func:`allowed` is the pure decision; :func:`served_hosts` lists the authorities
(``host:port``) a listening address serves; :func:`process_request` wraps a
``websockets`` ``process_request`` callback (viser's file server) with the check.
"""

from __future__ import annotations

import http
import ipaddress
import re
from collections.abc import Callable, Iterable
from typing import Any

#: The names of the loopback interface a browser may use for a loopback server.
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")

#: Default ports of the schemes (a ``Host`` header omits the scheme's default port).
DEFAULT_PORTS = {"http": 80, "https": 443}

_LABEL = r"[a-z0-9_][a-z0-9_-]{0,62}"
_DNS_NAME = re.compile(rf"^(?=.{{1,253}}$){_LABEL}(\.{_LABEL})*$")

Authority = tuple[str, int]  # (normalised host, port)


def _host(text: str) -> str | None:
    """A normalised host: an IP literal in its canonical form, or a lower-case DNS name
    (``None`` for anything else, such as an unbracketed IPv6 address)."""
    if text.startswith("[") and text.endswith("]"):
        try:
            return ipaddress.IPv6Address(text[1:-1]).compressed
        except ValueError:
            return None
    try:
        return str(ipaddress.IPv4Address(text))
    except ValueError:
        pass
    return text if _DNS_NAME.match(text) else None


def parse_authority(text: str, default_port: int = 80) -> Authority | None:
    """``host[:port]`` (a ``Host`` header, or an origin without its scheme) as a
    normalised ``(host, port)``; ``None`` when malformed (a path, user info, an
    unbracketed IPv6 address, a port outside 1..65535, an empty port)."""
    text = text.strip().lower()
    if not text or any(c in text for c in "/\\@?#% \t"):
        return None
    if text.startswith("["):
        end = text.find("]")
        host_text, rest = text[: end + 1], text[end + 1 :]
    else:
        if text.count(":") > 1:
            return None
        host_text, colon, port_text = text.partition(":")
        rest = colon + port_text
    host = _host(host_text) if host_text else None
    if host is None:
        return None
    if not rest:
        return host, default_port
    digits = rest[1:]
    if rest[0] != ":" or not digits.isascii() or not digits.isdigit() or len(digits) > 5:
        return None
    port = int(digits)
    return (host, port) if 1 <= port <= 65535 else None


def parse_origin(text: str) -> Authority | None:
    """An ``Origin`` header (``scheme://host[:port]``) as ``(host, port)``; ``None`` for
    ``null``, a scheme other than http/https, or anything malformed."""
    scheme, sep, rest = text.strip().lower().partition("://")
    if not sep or scheme not in DEFAULT_PORTS:
        return None
    return parse_authority(rest, DEFAULT_PORTS[scheme])


def allowed(host_header: str | None, origin_header: str | None, served: Iterable[str]) -> bool:
    """Whether a request may reach the viewer.

    Args:
        host_header: The request's ``Host`` header (``None``: missing).
        origin_header: Its ``Origin`` header (``None``: missing, as from a non-browser
            client; browsers always send it on a WebSocket handshake).
        served: The authorities the viewer serves, ``host:port`` strings as from
            :func:`served_hosts` (IPv6 literals in brackets).

    Returns:
        True when ``Host`` names a served authority and ``Origin`` is missing or an
        http(s) origin of a served authority (host and port compared after
        normalisation: case, IP literal forms, default ports).
    """
    ok = {a for a in (parse_authority(s) for s in served) if a is not None}
    if host_header is None or parse_authority(host_header) not in ok:
        return False
    return origin_header is None or parse_origin(origin_header) in ok


def authority(host: str, port: int) -> str:
    """``host:port`` with an IPv6 literal in brackets."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def plain_address(address: str) -> str:
    """An IP address without an IPv4-mapped IPv6 prefix or a scope (``::ffff:1.2.3.4``
    is ``1.2.3.4``); other text unchanged."""
    try:
        ip = ipaddress.ip_address(address.split("%", 1)[0])
    except ValueError:
        return address
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        return str(ip.ipv4_mapped)
    return str(ip)


def is_loopback(address: str) -> bool:
    """Whether an IP address (or ``localhost``) is a loopback address."""
    if address.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(plain_address(address)).is_loopback
    except ValueError:
        return False


def served_hosts(names: Iterable[str], port: int) -> frozenset[str]:
    """The authorities served on ``port`` under the host ``names`` (names or IP
    addresses); a loopback address adds 127.0.0.1, localhost and [::1]."""
    hosts = {plain_address(n).lower() for n in names if n}
    if any(is_loopback(h) for h in hosts):
        hosts.update(LOOPBACK_NAMES)
    return frozenset(authority(h, port) for h in hosts)


Handler = Callable[[Any, Any], Any]


def process_request(names: frozenset[str], inner: Handler | None) -> Handler:
    """A ``websockets`` ``process_request`` callback that refuses (403) requests that
    :func:`allowed` refuses and hands the others to ``inner`` (viser's file server).

    The served authorities are ``names`` plus the local address the connection came in
    on, with the port it came in on (so ``0.0.0.0`` serves each interface's address).
    """

    def check(connection: Any, request: Any) -> Any:
        local_ip, local_port = connection.local_address[:2]
        served = served_hosts(names | {local_ip}, int(local_port))
        hosts = request.headers.get_all("Host")
        origins = request.headers.get_all("Origin")
        if len(hosts) != 1 or len(origins) > 1:
            ok = False
        else:
            ok = allowed(hosts[0], origins[0] if origins else None, served)
        if not ok:
            return connection.respond(
                http.HTTPStatus.FORBIDDEN, "Forbidden: foreign Host or Origin header\n"
            )
        return None if inner is None else inner(connection, request)

    return check
