"""Pictures of the hand prototypes (docs/prototypes/NAME.png): the Salisbury hand in the
recorded pose on its prototype object, two views, the palm standing face up on the
floor (as scripts/figure_plan.py draws a plan).

    MUJOCO_GL=egl python scripts/render_hand_prototypes.py [NAME ...]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from planner.grasp_prototype import DATA_DIR, load_prototype
from planner.hand import SCENE_XML, Camera, build_scene, render_png
from planner.hand.placement.approach.placer import mat_of, quat_of
from planner.hand.realized import set_hand_pose
from planner.mesh import load_mesh

OUT = Path(__file__).resolve().parents[1] / "docs" / "prototypes"
WIDTH, HEIGHT = 480, 400
#: Palm origin above the floor [m] (the palm box is 2 cm thick below its face).
PALM_HEIGHT = 0.021
VIEWS = (("thumb side", 200.0, -30.0), ("finger side", 20.0, -30.0), ("above", 90.0, -75.0))


def hand_prototypes() -> list[str]:
    """Built-in prototypes with a hand pose."""
    return [p for p in sorted(q.stem for q in DATA_DIR.glob("*.json")) if _has_hand(p)]


def _has_hand(name: str) -> bool:
    return "hand" in load_prototype(name).extra


def render(name: str, out: Path = OUT) -> Path:
    """Render prototype `name` to `out/name.png`; returns the path."""
    proto = load_prototype(name)
    mesh = load_mesh(proto.object_path)
    hand = proto.extra["hand"]
    palm_rot = mat_of(np.asarray(hand["palm_wxyz"], dtype=float))
    palm_pos = np.asarray(hand["palm_pos"], dtype=float)
    obj_rot = palm_rot.T  # the palm at the world origin (raised), identity
    obj_pos = -palm_rot.T @ palm_pos + np.array([0.0, 0.0, PALM_HEIGHT])
    model, info = build_scene(
        (mesh.vertices, mesh.faces),
        base="floating",
        object_pos=obj_pos,
        object_wxyz=quat_of(obj_rot),
        gravity=False,
        hand_xml=SCENE_XML,
    )
    data = mujoco.MjData(model)
    set_hand_pose(
        model, data, info, np.asarray(hand["joints"]), np.zeros(3), np.array([1.0, 0, 0, 0])
    )
    a, o = info.palm_qpos_adr, info.object_qpos_adr
    data.qpos[a : a + 3] = (0.0, 0.0, PALM_HEIGHT)
    data.qpos[o : o + 3] = obj_pos
    data.qpos[o + 3 : o + 7] = quat_of(obj_rot)
    mujoco.mj_kinematics(model, data)
    size = float(np.max(mesh.extents))
    tiles = []
    with tempfile.TemporaryDirectory() as folder:
        for view, azimuth, elevation in VIEWS:
            distance = max(1.6 * size + 0.16, 0.28)
            cam = Camera(tuple(float(v) for v in obj_pos), distance, azimuth, elevation)
            path = Path(folder) / f"{len(tiles)}.png"
            render_png(model, data, path, width=WIDTH, height=HEIGHT, camera=cam)
            tile = Image.open(path).convert("RGB")
            ImageDraw.Draw(tile).text((8, HEIGHT - 18), view, fill=(255, 255, 255))
            tiles.append(tile)
    sheet = Image.new("RGB", (WIDTH * len(tiles), HEIGHT + 26), (255, 255, 255))
    for i, tile in enumerate(tiles):
        sheet.paste(tile, (i * WIDTH, 26))
    fr = "frictionless" if proto.friction is None else f"mu = {proto.friction.mu:g}"
    title = (
        f"{name}: {proto.object_path.name}, {proto.n_contacts} contacts, {fr}, "
        f"Q_proto = {proto.quality:.4f}"
    )
    ImageDraw.Draw(sheet).text((8, 7), title, fill=(0, 0, 0))
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{name}.png"
    sheet.save(target)
    return target


def table(names: list[str]) -> str:
    """The README's markdown table of hand prototypes `names` (from their files)."""
    rows = [
        "| name | object (extents) | contacts | contact model | Q_proto | "
        "same pose: Q frictionless / mu 0.5 | GGP facets | for objects | picture |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        p = load_prototype(name)
        ext = np.sort(np.ptp(load_mesh(p.object_path).vertices, axis=0))[::-1] * 100
        links = _links_text(p.links)
        fr = "frictionless" if p.friction is None else f"mu {p.friction.mu:g}, 6 edges"
        q0, q1 = p.extra.get("frictionless_quality"), p.extra.get("frictional_quality")
        both = "" if q0 is None else f"{q0:.4f} / {q1:.4f}"
        rows.append(
            f"| `{name}` | `{p.object_path.name}` ({ext[0]:.1f} x {ext[1]:.1f} x "
            f"{ext[2]:.1f} cm) | {p.n_contacts}: {links} | {fr} | {p.quality:.4f} | {both} | "
            f"{p.generalize().n_facets} | {p.extra.get('for_objects', '')} | "
            f"[png](../../../docs/prototypes/{name}.png) |"
        )
    return "\n".join(rows)


def _links_text(links: tuple[str, ...]) -> str:
    power = ("palm_contact",) + tuple(
        f"{f}_{s}_contact" for f in ("f1", "f2", "th") for s in ("middle", "distal")
    )
    if links == power:
        return "palm + middle and distal links of f1, f2, th"
    if links == tuple(f"{f}_tip_contact" for f in ("f1", "f2", "th")):
        return "fingertips of f1, f2, th"
    return ", ".join(link.removesuffix("_contact") for link in links)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="prototypes (default: every hand prototype)")
    parser.add_argument("--table", action="store_true", help="print the README table only")
    args = parser.parse_args()
    names = args.names or hand_prototypes()
    if args.table:
        print(table(names))
        return
    for name in names:
        print(f"wrote {render(name)}", flush=True)


if __name__ == "__main__":
    main()
