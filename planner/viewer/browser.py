"""Headless Chromium settings for driving the viewer (tests and screenshots).

Debian's ``chromium`` is used through Playwright (never ``playwright install``: it
cannot download here). Without the background-networking flags Chromium keeps trying
to reach the network, which this machine refuses.
"""

from __future__ import annotations

import os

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
