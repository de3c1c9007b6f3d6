"""The viewer in a real browser: headless Debian Chromium driven by Playwright.

Needs ``/usr/bin/chromium`` (Debian package ``chromium``; ``playwright install`` is
never used). Without it the tests fail and say how to install it. One server and one
browser page serve the whole module; the tests run in file order (load, controls,
plan, render, a GUI event during a plan, squeeze).
"""

from __future__ import annotations

import os
import re
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
import viser

from planner.grasp_prototype import GraspPrototype
from planner.mesh import ObjectMesh, load_mesh
from planner.viewer import ViewerApp, ViewerOptions
from planner.viewer.browser import CHROMIUM, open_page
from planner.viewer.session import PlanState, Progress

BOX = Path(__file__).resolve().parents[1] / "objects" / "box.stl"
#: Chromium's resolver sends evil.example to 127.0.0.1, as a DNS rebinding attack would.
REBIND = "--host-resolver-rules=MAP evil.example 127.0.0.1"
TREE = "() => window.__viserSceneTree ? Object.keys(window.__viserSceneTree.getState()) : []"


def _require_chromium() -> None:
    if not Path(CHROMIUM).is_file():
        pytest.fail(
            f"Chromium not found at {CHROMIUM}: install the Debian package with "
            "`sudo apt-get install -y chromium` (or set PLANNER_CHROMIUM to its path); "
            "never `playwright install`",
            pytrace=False,
        )


@pytest.fixture(scope="module")
def app() -> Iterator[ViewerApp]:
    viewer = ViewerApp(
        load_mesh(BOX),
        ViewerOptions(
            port=0, prototype="power7", covering_deg=20.0, top_k=3, lite=True, playback_speed=8.0
        ),
    )
    yield viewer
    viewer.stop()


@pytest.fixture(scope="module")
def page(app: ViewerApp):  # type: ignore[no-untyped-def]
    _require_chromium()
    with open_page(app.url, width=720, height=540, extra_args=(REBIND,)) as pg:
        yield pg


def _tree(page) -> set[str]:  # type: ignore[no-untyped-def]
    return set(page.evaluate(TREE))


def _wait(cond, timeout: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("timed out waiting")
        time.sleep(0.05)


def test_page_loads_with_object_region_and_hand_nodes(page) -> None:  # type: ignore[no-untyped-def]
    nodes = _tree(page)
    assert {"/object", "/object/mesh", "/regions", "/contacts", "/hand"} <= nodes
    assert {"/hand/palm", "/hand/f1_distal", "/hand/f2_middle", "/hand/th_tip"} <= nodes


def test_controls_exist(page) -> None:  # type: ignore[no-untyped-def]
    buttons = page.evaluate(
        "() => [...document.querySelectorAll('button')].map(b => b.innerText.trim())"
    )
    assert buttons.count("Plan") == 1 and buttons.count("Squeeze") == 1, buttons
    body = page.evaluate("() => document.body.innerText")
    for text in ("Prototype", "Orientation", "Contact", "Threshold", "Numbers", "Heat map"):
        assert text in body
    assert page.locator("input.mantine-NumberInput-input").count() == 1  # the slider's box


def test_plan_updates_scene_and_numbers(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    assert app.state is None
    page.get_by_role("button", name="Plan", exact=True).click()
    _wait(lambda: app.state is not None and not app.plan_running.is_set(), 120)
    assert app.state is not None
    page.wait_for_function(
        f"() => ({TREE})().includes('/regions/contact_6')"
        f" && ({TREE})().includes('/contacts/points')",
        timeout=45_000,
    )
    assert {"/contacts/normals", "/contacts/forces", "/prototype/object"} <= _tree(page)
    q_proto = f"{app.state.prototype_quality:.4f}"
    bound = f"{app.state.grasps[0].lower_bound:.4f}"
    page.wait_for_function(
        f"() => document.body.innerText.includes('{q_proto}')"
        f" && document.body.innerText.includes('{bound}')",
        timeout=45_000,
    )
    assert re.search(r"done in [0-9.]+ s", page.inner_text("body"))


def test_render_is_not_blank(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    client = next(iter(app.server.get_clients().values()))
    s = app.size
    client.camera.position = (1.2 * s, -1.5 * s, 1.0 * s)
    client.camera.look_at = (0.0, 0.0, 0.0)
    time.sleep(0.5)
    image = client.get_render(240, 320, timeout=30)
    assert image.shape == (240, 320, 3)
    gray = image.astype(float).mean(axis=2)
    if os.environ.get("PLANNER_VIEWER_DEBUG"):
        from PIL import Image as _Image

        _Image.fromarray(image).save("/tmp/viewer_render.png")
    assert gray.std() > 10.0, f"render looks blank (std {gray.std():.2f})"
    assert (gray < 235).mean() > 0.05  # something darker than the background is drawn
    shot = page.screenshot(type="png")
    from io import BytesIO

    from PIL import Image

    pixels = np.asarray(Image.open(BytesIO(shot)).convert("L"), dtype=float)
    assert pixels.std() > 10.0


REGIONS = (
    "() => { const s = window.__viserSceneTree.getState();"
    " return [0, 1, 2, 3, 4, 5, 6].map(i => { const n = s['/regions/contact_' + i];"
    " return [n.message.type, n.visibility]; }); }"
)


def test_one_contact_heat_map_reaches_the_page(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """Selecting contact 0 (here from Python) sends its heat map and hides the other
    regions; "all contacts" shows every region again and drops the heat map."""
    app.gui.contact.value = app.gui.contact.options[1]  # contact 0
    page.wait_for_function(f"() => ({TREE})().includes('/object/heatmap')", timeout=30_000)
    regions = page.evaluate(REGIONS)
    meshes = [i for i, (kind, _) in enumerate(regions) if kind == "MeshMessage"]
    assert meshes, regions
    assert [vis for _, vis in regions] == [i == 0 and 0 in meshes for i in range(7)]
    app.gui.contact.value = app.gui.contact.options[0]
    page.wait_for_function(f"() => !({TREE})().includes('/object/heatmap')", timeout=30_000)
    regions = page.evaluate(REGIONS)
    assert all(vis for kind, vis in regions if kind == "MeshMessage")


def test_gui_event_answered_while_planning(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """A plan that cannot finish until released; the threshold slider still works."""
    gate = threading.Event()
    previous = app.state
    assert previous is not None

    def slow(mesh: ObjectMesh, proto: GraspPrototype, progress: Progress) -> PlanState:
        progress("slow test plan", 0.1)
        if not gate.wait(30):
            raise TimeoutError("slow test plan was never released")
        return previous

    app.planner = slow
    before = len(app.gui_events)
    page.get_by_role("button", name="Plan", exact=True).click()
    _wait(app.plan_running.is_set, 10)
    page.wait_for_function(
        "() => document.body.innerText.includes('slow test plan')", timeout=30_000
    )
    box = page.locator("input.mantine-NumberInput-input").first
    box.fill("0.4")
    box.press("Enter")
    try:
        _wait(lambda: len(app.gui_events) > before, 10)
        what, _, running = app.gui_events[before]
        assert what == "threshold" and running, "the slider callback ran only after the plan"
        assert app.plan_running.is_set()
        assert app.gui.fraction() == pytest.approx(0.4)
        page.wait_for_function(
            "() => document.body.innerText.includes('0.400 Q_proto')", timeout=30_000
        )
    finally:
        gate.set()
    _wait(lambda: not app.plan_running.is_set(), 20)


def test_squeeze_button_answers(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """Without a hand pose for the shown orientation, the click reaches the app, which
    answers that there is none and starts nothing."""
    _wait(lambda: not app.plan_running.is_set() and not app.squeeze_running.is_set(), 60)
    assert app.state is not None
    app.state.hands.pop(app.grasp_index(), None)
    app.gui.squeeze_text.content = ""
    page.get_by_role("button", name="Squeeze", exact=True).click()
    _wait(lambda: "no hand pose" in app.gui.squeeze_text.content, 60)
    assert not app.squeeze_running.is_set()


def test_squeeze_plays_back_in_the_page(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """With a hand pose (here far from the box, so the box is free and flies off under
    every push), Squeeze shows the per-direction table and the page sees the playback
    go through the phases."""
    from planner.viewer.session import HandPose

    _wait(lambda: not app.squeeze_running.is_set(), 60)
    assert app.state is not None
    app.state.hands[app.grasp_index()] = HandPose(
        np.zeros(9), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0])
    )
    page.get_by_role("button", name="Squeeze", exact=True).click()
    seen: set[str] = set()
    end = time.monotonic() + 60
    while time.monotonic() < end:
        text = page.evaluate("() => document.body.innerText")
        seen |= set(re.findall(r"(squeeze|push [+-][xyz])\s+t = ", text))
        if "push -z" in seen and not app.squeeze_running.is_set():
            break
        time.sleep(0.1)
    assert len(seen) >= 3, f"playback phases seen in the page: {seen}"
    text = page.evaluate("() => document.body.innerText")
    assert "FAILED" in text and "+x" in text  # the free box fails every direction
    np.testing.assert_allclose(app.frames_by_name["/object"].position, 0.0)  # restored


WS_OPEN = (
    "([url, proto]) => new Promise(done => {"
    " const ws = new WebSocket(url, [proto]);"
    " ws.onopen = () => { ws.close(); done('open'); };"
    " ws.onerror = () => done('refused');"
    " setTimeout(() => done('no answer'), 20000); })"
)


@contextmanager
def _foreign_site() -> Iterator[int]:
    """A plain page served on another local port (another origin), its port."""

    class Page(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = b"<!doctype html><title>foreign</title><p>a page the user visits"
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    site = ThreadingHTTPServer(("127.0.0.1", 0), Page)
    threading.Thread(target=site.serve_forever, daemon=True).start()
    try:
        yield site.server_address[1]
    finally:
        site.shutdown()
        site.server_close()


def test_own_page_opens_the_websocket(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """The control of the next test: the same script from the viewer's own page."""
    ws = app.url.replace("http://", "ws://")
    assert page.evaluate(WS_OPEN, [ws, f"viser-v{viser.__version__}"]) == "open"


def test_foreign_page_cannot_drive_the_viewer(app: ViewerApp, page) -> None:  # type: ignore[no-untyped-def]
    """A page of another site (served locally, so Chromium's own local-network rules do
    not apply) cannot open the viewer's WebSocket, and a site whose name is rebound to
    127.0.0.1 (see ``REBIND``) gets 403, not the viewer."""
    port = app.server.get_port()
    with _foreign_site() as site_port:
        pg = page.context.new_page()
        rebound = pg.goto(f"http://evil.example:{port}/")
        assert rebound is not None and rebound.status == 403
        foreign = pg.goto(f"http://evil.example:{site_port}/")
        assert foreign is not None and foreign.status == 200
        proto = f"viser-v{viser.__version__}"
        assert pg.evaluate(WS_OPEN, [f"ws://127.0.0.1:{port}", proto]) == "refused"
        assert pg.evaluate(WS_OPEN, [f"ws://localhost:{port}", proto]) == "refused"
        pg.close()
