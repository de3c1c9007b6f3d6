"""Render a plan's grasp: two views of the Salisbury hand holding the object (like the
paper's Fig. 6), from a plan JSON of `grasp plan`.

The plan gives the palm pose in the object's frame; the picture stands the palm on
the floor (palm face up) and puts the object where the plan says, relative to it.
The hand is in the planned joint angles (the pose before the squeeze).

    .venv/bin/python scripts/figure_plan.py plan.json docs/toy_plane_grasp.png
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from planner.hand import SCENE_XML, Camera, build_scene, render_png
from planner.hand.placement.approach.placer import mat_of, quat_of
from planner.hand.realized import set_hand_pose
from planner.mesh import load_mesh

WIDTH, HEIGHT = 560, 440
#: Palm origin above the floor [m] (the palm box is 2 cm thick below its face).
PALM_HEIGHT = 0.021


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan", help="plan JSON written by `grasp plan --out`")
    parser.add_argument("out", help="PNG to write")
    parser.add_argument("--title", default=None, help="caption (default: from the plan)")
    args = parser.parse_args()
    plan = json.loads(Path(args.plan).read_text())
    if plan.get("hand", {}).get("qpos") is None:
        raise SystemExit(f"{args.plan}: the plan has no hand pose (status {plan.get('status')})")
    mesh = load_mesh(plan["object"]["path"], scale=plan["object"].get("scale", 1.0))
    hand = plan["hand"]
    palm_rot = mat_of(np.asarray(hand["palm_wxyz"], dtype=float))
    palm_pos = np.asarray(hand["palm_pos"], dtype=float)
    # World: palm at the origin (raised), identity; object = inverse of the palm's pose.
    obj_rot = palm_rot.T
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
        model, data, info, np.asarray(hand["qpos"]), np.zeros(3), np.array([1.0, 0, 0, 0])
    )
    a = info.palm_qpos_adr
    data.qpos[a : a + 3] = (0.0, 0.0, PALM_HEIGHT)
    o = info.object_qpos_adr
    data.qpos[o : o + 3] = obj_pos
    data.qpos[o + 3 : o + 7] = quat_of(obj_rot)
    mujoco.mj_kinematics(model, data)
    centre = obj_pos
    size = float(np.max(mesh.extents))
    views = (("view 1", 135.0, -25.0), ("view 2", 45.0, -50.0))
    tiles = []
    with tempfile.TemporaryDirectory() as folder:
        for name, azimuth, elevation in views:
            cam = Camera(tuple(float(v) for v in centre), 1.9 * size + 0.12, azimuth, elevation)
            path = Path(folder) / f"{name}.png"
            render_png(model, data, path, width=WIDTH, height=HEIGHT, camera=cam, groups=(0, 1, 2))
            tiles.append(Image.open(path).convert("RGB"))
    sheet = Image.new("RGB", (WIDTH * len(tiles), HEIGHT + 26), (255, 255, 255))
    for i, tile in enumerate(tiles):
        sheet.paste(tile, (i * WIDTH, 26))
    real = plan.get("realized", {})
    squeeze = plan.get("squeeze", {}).get("friction", {})
    title = args.title or (
        f"{Path(plan['object']['path']).stem}: prototype {plan['prototype']}, "
        f"realized Q {real.get('quality', 0):.3f} (bound {real.get('lower_bound') or 0:.3f}), "
        f"frictional squeeze {'pass' if squeeze.get('passed') else 'FAIL'}"
    )
    ImageDraw.Draw(sheet).text((8, 7), title, fill=(0, 0, 0))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
