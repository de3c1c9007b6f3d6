"""Headless Chromium settings for driving the viewer (tests and screenshots).

Debian's ``chromium`` is used through Playwright (never ``playwright install``: it
cannot download here). Without the background-networking flags Chromium keeps trying
to reach the network, which this machine refuses.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: The browser binary (``PLANNER_CHROMIUM`` overrides it).
CHROMIUM = os.environ.get("PLANNER_CHROMIUM", "/usr/bin/chromium")

#: Command-line flags for a headless, offline, sandbox-free run as root.
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


@contextmanager
def browser_context(
    extra_args: tuple[str, ...] = (), *, width: int = 720, height: int = 540
) -> Iterator[Any]:
    """A Playwright browser context of a fresh headless Chromium profile, closed after.

    Args:
        extra_args: Chromium flags added to :data:`CHROMIUM_ARGS` (e.g.
            ``--host-resolver-rules=...``).
        width, height: Viewport [CSS px].
    """
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=[*CHROMIUM_ARGS, *extra_args],
            viewport={"width": width, "height": height},
        )
        try:
            yield ctx
        finally:
            ctx.close()


@contextmanager
def open_page(
    url: str, *, width: int, height: int, extra_args: tuple[str, ...] = ()
) -> Iterator[Any]:
    """A Playwright page on ``url`` in a fresh headless Chromium profile, closed after.

    Waits until the viewer's scene tree holds ``/object/mesh``. ``extra_args``: see
    :func:`browser_context`.
    """
    with browser_context(extra_args, width=width, height=height) as ctx:
        page = ctx.new_page()
        page.goto(url)
        page.wait_for_function(
            "() => window.__viserSceneTree && "
            "Object.keys(window.__viserSceneTree.getState()).includes('/object/mesh')",
            timeout=30_000,
        )
        yield page
