"""Render the Salisbury hand's keyframes to the pictures of its model README.

Writes `models/salisbury_hand/salisbury_hand.png`: the open hand, the power wrap
around a 25 mm radius cylinder and the three-fingertip pinch of an 18 mm radius
sphere (the objects the keyframes were computed for), contact sites shown in red.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from PIL import Image, ImageDraw

from planner.hand import MODEL_DIR, SCENE_XML, Camera, build_scene, load_hand_model, render_png

WIDTH, HEIGHT = 420, 360
CAMERA = Camera(lookat=(0.0, 0.0, 0.05), distance=0.30, azimuth=145.0, elevation=-22.0)


def main() -> None:
    cylinder = trimesh.creation.cylinder(radius=0.025, height=0.11, sections=64)
    about_x = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # cylinder axis along y
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.018)
    scenes = [("open", load_hand_model(scene=True), "open")]
    for key, mesh, pos, quat in (
        ("power_wrap", cylinder, (0, 0, 0.025), about_x),
        ("pinch", sphere, (0, 0, 0.1), (1, 0, 0, 0)),
    ):
        model, _ = build_scene(mesh, object_pos=pos, object_wxyz=quat, hand_xml=SCENE_XML)
        scenes.append((key, model, key))
    tiles = []
    with tempfile.TemporaryDirectory() as folder:
        for title, model, key in scenes:
            data = mujoco.MjData(model)
            mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
            path = Path(folder) / f"{key}.png"
            backend = render_png(
                model, data, path, width=WIDTH, height=HEIGHT, camera=CAMERA, groups=(0, 1, 2, 4)
            )
            tile = Image.open(path).convert("RGB")
            ImageDraw.Draw(tile).text((10, 10), title, fill=(255, 255, 255))
            tiles.append(tile)
    sheet = Image.new("RGB", (WIDTH * len(tiles), HEIGHT))
    for i, tile in enumerate(tiles):
        sheet.paste(tile, (i * WIDTH, 0))
    out = MODEL_DIR / "salisbury_hand.png"
    sheet.save(out)
    print(f"wrote {out} ({backend})")


if __name__ == "__main__":
    main()
