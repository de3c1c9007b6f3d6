"""Offscreen rendering of a MuJoCo scene to PNG, for docs and debugging.

MuJoCo picks its OpenGL backend from `MUJOCO_GL` when `mujoco` is first imported.
If this process already runs with `MUJOCO_GL=egl` or `osmesa`, rendering happens
in-process. Otherwise (unset, i.e. GLFW, which needs a display) the model and state
are saved to a temporary folder and rendered by a child Python with `MUJOCO_GL=egl`,
then `MUJOCO_GL=osmesa`; the first that works is used.

Measured on the project machine (Debian 12, no GPU, no display, mujoco 4.0.1): EGL
works through Mesa's software driver (Debian packages libegl1, libegl-mesa0,
libgl1-mesa-dri); OSMesa works once libosmesa6 is installed; GLFW fails (no display).
A frame takes 1.5-4 s here (software rendering, plus the child process start).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from planner.exceptions import InvalidInputError, PlannerError

BACKENDS: tuple[str, ...] = ("egl", "osmesa")


@dataclass(frozen=True)
class Camera:
    """A free camera looking at a point.

    Attributes:
        lookat: (3,) point looked at [m].
        distance: Distance from the point [m].
        azimuth: Azimuth [deg].
        elevation: Elevation [deg] (negative looks down).
    """

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.05)
    distance: float = 0.3
    azimuth: float = 140.0
    elevation: float = -25.0


_CHILD = r"""
import sys, numpy as np, mujoco
from planner.hand.render import _render_in_process, Camera
folder = sys.argv[1]
model = mujoco.MjModel.from_binary_path(folder + "/model.mjb")
state = np.load(folder + "/state.npz")
data = mujoco.MjData(model)
data.qpos[:] = state["qpos"]
cam = Camera(tuple(state["lookat"]), *map(float, state["cam"]))
_render_in_process(model, data, sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), cam,
                   tuple(int(g) for g in state["groups"]))
"""


def _render_in_process(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    path: str,
    width: int,
    height: int,
    camera: Camera,
    groups: tuple[int, ...],
) -> None:
    from PIL import Image  # matplotlib depends on Pillow

    mujoco.mj_forward(model, data)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = camera.lookat
    cam.distance, cam.azimuth, cam.elevation = camera.distance, camera.azimuth, camera.elevation
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.sitegroup[:] = 0
    for g in groups:
        option.geomgroup[g] = 1
        option.sitegroup[g] = 1
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera=cam, scene_option=option)
        pixels = renderer.render()
    Image.fromarray(pixels).save(path)


def render_png(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    path: str | Path,
    *,
    width: int = 640,
    height: int = 480,
    camera: Camera | None = None,
    groups: tuple[int, ...] = (0, 1, 2),
    backends: tuple[str, ...] = BACKENDS,
) -> str:
    """Render the state in `data` (its qpos) to a PNG file; return the backend used.

    Args:
        model, data: The scene and its state.
        path: Output PNG file.
        width, height: Image size [pixels].
        camera: Free camera (default: `Camera()`).
        groups: Geom and site groups to show (2 is visual geoms, 3 collision, 4 sites).
        backends: Backends to try in a child process, in order, when this process's
            `MUJOCO_GL` is not one of them.

    The model's offscreen buffer size (`vis.global_.offwidth/offheight`) is raised to
    the image size if smaller.

    Raises:
        PlannerError: No offscreen OpenGL backend works; the message lists each error.
    """
    cam = camera or Camera()
    out = str(Path(path))
    current = os.environ.get("MUJOCO_GL", "").lower()
    if not backends or any(b not in BACKENDS for b in backends):
        raise InvalidInputError(f"backends must be taken from {BACKENDS}, got {backends}")
    if current in backends:
        _render_in_process(model, data, out, width, height, cam, groups)
        return current
    errors = []
    with tempfile.TemporaryDirectory() as folder:
        mujoco.mj_saveModel(model, f"{folder}/model.mjb", None)
        np.savez(
            f"{folder}/state.npz",
            qpos=data.qpos,
            lookat=np.array(cam.lookat),
            cam=np.array([cam.distance, cam.azimuth, cam.elevation]),
            groups=np.array(groups, dtype=int),
        )
        for backend in backends:
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            proc = subprocess.run(
                [sys.executable, "-c", _CHILD, folder, out, str(width), str(height)],
                env=env,
                capture_output=True,
                text=True,
                timeout=120,
                check=False,
            )
            if proc.returncode == 0:
                return backend
            errors.append(f"{backend}: {proc.stderr.strip().splitlines()[-1:]}")
    raise PlannerError("no offscreen OpenGL backend works: " + "; ".join(errors))
