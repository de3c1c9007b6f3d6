"""``grasp view``: a web viewer (viser) for objects, regions, contacts, the hand and
the squeeze validation.

``grasp view [MESH | plan.json | polygon.json] [--port N] [--host H]`` serves on
127.0.0.1 (other interfaces only with an explicit ``--host``, with a warning) and prints
the URL; it answers only requests whose Host and Origin headers name the addresses it
serves (:mod:`.guard`, against DNS rebinding and foreign pages). A bad port or host, a
port in use or an address not of this machine is exit 2 with one line (:mod:`.server`).
Modules: :mod:`.app` (server and jobs), :mod:`.gui` (controls, numbers panel),
:mod:`.scene` (scene nodes), :mod:`.hand` (hand geoms from the MuJoCo model),
:mod:`.session` (plain data and the plan stages), :mod:`.planfile` (plan JSON files),
:mod:`.inset` (the prototype inset), :mod:`.playback` (squeeze frames),
:mod:`.planar` (planar objects), :mod:`.colors` (heat map and contact colours),
:mod:`.server` (binding, starting viser), :mod:`.guard` (Host and Origin checks).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from planner.exceptions import PlannerError
from planner.pipeline.constants import DEFAULT_COVERING_DEG
from planner.viewer.app import ViewerApp, ViewerOptions
from planner.viewer.hand import HandGeoms
from planner.viewer.planfile import open_plan

__all__ = ["HandGeoms", "ViewerApp", "ViewerOptions", "main", "open_viewer"]

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OBJECT = ROOT / "objects" / "toy_plane.stl"


def open_viewer(path: str | Path, options: ViewerOptions, *, verbose: bool = False) -> ViewerApp:
    """A :class:`ViewerApp` for a mesh, a plan JSON or a planar polygon file.

    Raises:
        planner.exceptions.PlannerError subclasses: bad input (unreadable mesh, ...).
        ValueError: a JSON file that is neither a plan nor a polygon.
    """
    from planner.mesh import load_mesh
    from planner.viewer.planar import is_planar_file, prism

    p = Path(path)
    if is_planar_file(p):
        from planner.planar import load_polygon

        poly = load_polygon(p)
        span = float(abs(poly.vertices).max())
        return ViewerApp(prism(poly.vertices, 0.3 * span), options, planar=p, verbose=verbose)
    if p.suffix.lower() == ".json":
        return open_plan(p, options, verbose=verbose)
    return ViewerApp(load_mesh(p), options, verbose=verbose)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="grasp view",
        description="Web viewer (viser): regions, contacts, the hand, squeeze playback. "
        "Serves on 127.0.0.1 unless --host says otherwise and prints the URL.",
    )
    parser.add_argument(
        "path",
        nargs="?",
        default=str(DEFAULT_OBJECT),
        help="mesh file, plan JSON or planar polygon JSON (default objects/toy_plane.stl)",
    )
    parser.add_argument(
        "--port", type=int, default=8080, help="TCP port, 0..65535 (default 8080; 0: any free)"
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address of this machine to listen on (default 127.0.0.1; another one, "
        "reachable from the network, only when asked, with a warning)",
    )
    parser.add_argument(
        "--prototype",
        default="precision3",
        help="prototype name or JSON file (default precision3, a hand prototype; "
        "power7f: palm and links; barrel7: contacts only)",
    )
    parser.add_argument(
        "--friction", type=float, default=None, help="mu of the search (default: the prototype's)"
    )
    parser.add_argument(
        "--covering-deg", type=float, default=DEFAULT_COVERING_DEG,
        help=f"search grid [deg] (default {DEFAULT_COVERING_DEG:g}, grasp plan's)",
    )  # fmt: skip
    parser.add_argument("--top-k", type=int, default=5, help="orientations to keep")
    parser.add_argument("--fraction", type=float, default=0.25, help="initial threshold")
    parser.add_argument("--plan", action="store_true", help="start planning at once")
    parser.add_argument(
        "--lite",
        action="store_true",
        help="no environment map or shadows (fast with software WebGL, e.g. headless)",
    )
    args = parser.parse_args(argv)
    try:
        options = ViewerOptions(
            host=args.host,
            port=args.port,
            prototype=args.prototype,
            covering_deg=args.covering_deg,
            top_k=args.top_k,
            fraction=args.fraction,
            friction=None if args.friction is None else (args.friction, 8),
            lite=args.lite,
        )
        app = open_viewer(args.path, options)
    except (PlannerError, ValueError, OSError) as exc:
        print(f"grasp view: {exc}", file=sys.stderr)
        return 2
    if not app.listener.loopback:
        print(
            f"grasp view: warning: --host {args.host} is not a loopback address: "
            "other machines on its network can open this viewer",
            file=sys.stderr,
        )
    print(f"grasp view: serving {args.path} at {app.url}  (Ctrl-C stops)", flush=True)
    if args.plan:
        app.start_plan()
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        app.stop()
    return 0
