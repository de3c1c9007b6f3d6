"""Viewer screenshots for the README: regions on an object, and the toy plane grasp.

Runs the viewer in-process, drives headless Debian Chromium with Playwright
(``/usr/bin/chromium``; never ``playwright install``) and writes
``docs/viewer_regions.png`` (barrel7's regions at 50% of Q_proto on its own barrel),
``docs/viewer_heatmap.png`` (one contact's region and contact-quality heat map) and
``docs/viewer_hand.png`` (the toy plane planned by `grasp plan` with its defaults,
loaded from the plan file: the validated hand, with the prototype's own hand pose in
the inset) and
``docs/viewer_hand_prototype.png`` (power7's authored pose on its barrel, from a plan
file: the hand built from the MuJoCo geoms, in a real grasp).

    .venv/bin/python scripts/viewer_screenshots.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from planner.mesh import load_mesh
from planner.plan import plan_grasp
from planner.viewer import ViewerApp, ViewerOptions
from planner.viewer.browser import open_page

ROOT = Path(__file__).resolve().parents[1]


def shoot(app: ViewerApp, out: Path, camera: tuple[float, float, float], setup=None) -> None:  # type: ignore[no-untyped-def]
    with open_page(app.url, width=1280, height=800) as page:
        if app.start_plan() and app.plan_thread is not None:
            app.plan_thread.join(300)
        if setup is not None:
            setup(app)
        client = next(iter(app.server.get_clients().values()))
        client.camera.position = camera
        client.camera.look_at = (0.0, 0.5 * app.size, 0.0)
        time.sleep(3.0)
        close = page.locator("button.mantine-Notification-closeButton")
        for k in range(close.count()):
            close.nth(k).click()
        time.sleep(1.0)
        page.screenshot(path=str(out))
    print(f"wrote {out}")


def _regions(app: ViewerApp) -> None:
    """Paper Fig. 4 in 3-D: the prototype's own regions at 50% of Q_proto."""
    app.gui.wrenches.value = False
    app.gui.set_fraction(0.5)


def _heatmap(app: ViewerApp) -> None:
    """One contact: its region and the heat map of its contact quality cq_1 / Q_proto."""
    _regions(app)
    app.gui.contact.value = "contact 1"


def prototype_plan(path: Path) -> Path:
    """A plan file holding power7's own grasp of its barrel (its authored hand pose):
    the hand in a real grasp, while the placement stage cannot place it yet."""
    import json

    from planner.grasp_prototype import load_prototype

    p = load_prototype("power7")
    h = p.extra["hand"]
    plan = {
        "status": "ok",
        "reasons": ["power7's authored pose on its own prototype object (not planned)"],
        "object": {"path": str(p.object_path)},
        "prototype": "power7",
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
        "prototype_quality": p.quality,
        "contacts": [
            {"link": k, "point": list(x), "normal": list(n)}
            for k, x, n in zip(p.links, p.points, p.normals, strict=True)
        ],
        "hand": {"qpos": h["joints"], "palm_pos": h["palm_pos"], "palm_wxyz": h["palm_wxyz"]},
    }
    path.write_text(json.dumps(plan, indent=1))
    return path


def shoot_plan(plan: Path, out: Path) -> None:
    from planner.viewer import open_viewer

    app = open_viewer(plan, ViewerOptions(port=0))
    app.gui.wrenches.value = False
    app.start_plan = lambda: True  # type: ignore[method-assign]  # show the file only
    s = app.size
    try:
        shoot(app, out, (3.0 * s, -3.4 * s, 1.5 * s))
    finally:
        app.stop()


def main() -> int:
    docs = ROOT / "docs"
    docs.mkdir(exist_ok=True)
    barrel = ViewerApp(
        load_mesh(ROOT / "objects" / "prototype_barrel.stl"),
        ViewerOptions(port=0, prototype="barrel7", fraction=0.5),
    )
    try:
        s = barrel.size
        shoot(barrel, docs / "viewer_regions.png", (2.0 * s, -2.9 * s, 1.4 * s), _regions)
        shoot(barrel, docs / "viewer_heatmap.png", (2.0 * s, -2.9 * s, 1.4 * s), _heatmap)
    finally:
        barrel.stop()
    with tempfile.TemporaryDirectory() as tmp:
        # The README's main job: `grasp plan objects/toy_plane.stl` with the defaults.
        plane_plan = Path(tmp) / "toy_plane_plan.json"
        plan = plan_grasp(ROOT / "objects" / "toy_plane.stl", out=plane_plan)
        print(f"toy plane: {plan['status']} ({plan['prototype']})", file=sys.stderr)
        shoot_plan(plane_plan, docs / "viewer_hand.png")
        plan = prototype_plan(Path(tmp) / "power7_on_barrel.json")
        shoot_plan(plan, docs / "viewer_hand_prototype.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
