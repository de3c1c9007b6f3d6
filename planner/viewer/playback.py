"""Squeeze validation for the viewer: the official result plus frames to play back.

:func:`run_squeeze` calls :func:`planner.hand.squeeze.squeeze_test` (the numbers the
plan reports) and re-runs the same protocol once more on the same scene to record the
motion: the squeeze, then each of the six pushes ``m g`` along +-x, +-y, +-z from the
settled state. A :class:`Frame` holds the object's pose and the hand's joint angles
at one instant (object frame of the plan: the palm is fixed there).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.hand.model import ACTUATOR_NAMES
from planner.mesh import ObjectMesh
from planner.viewer.session import HandPose

if TYPE_CHECKING:
    from planner.viewer.app import ViewerApp

FRAMES_PER_SIM_SECOND = 20


@dataclass(frozen=True, eq=False)
class Frame:
    """One instant of the playback.

    Attributes:
        phase: "squeeze" or "push +x" etc.
        time_s: Simulated time within the phase [s].
        object_pos: ``(3,)`` object frame origin [m].
        object_wxyz: ``(4,)`` object orientation.
        joints: ``(9,)`` hand joint angles [rad].
    """

    phase: str
    time_s: float
    object_pos: NDArray[np.float64]
    object_wxyz: NDArray[np.float64]
    joints: NDArray[np.float64]


def squeeze_module() -> Any | None:
    """``planner.hand.squeeze`` if it is there, else ``None``."""
    try:
        return importlib.import_module("planner.hand.squeeze")
    except ImportError:
        return None


def run_squeeze(mesh: ObjectMesh, hand: HandPose, mode: str) -> tuple[dict[str, Any], list[Frame]]:
    """The squeeze result (``SqueezeResult.to_dict()``) and its playback frames.

    Raises:
        ImportError: ``planner.hand.squeeze`` is not available.
    """
    sq = squeeze_module()
    if sq is None:
        raise ImportError("planner.hand.squeeze is not available yet")
    arrays = (mesh.vertices, mesh.faces)
    cfg = sq.SqueezeConfig()
    result = sq.squeeze_test(arrays, hand.joints, hand.palm_pos, hand.palm_wxyz, mode=mode)
    from planner.hand.scene import build_scene

    model, info = build_scene(
        arrays,
        base="fixed",
        contact="frictionless" if mode == "frictionless" else "frictional",
        mu=cfg.mu,
        density=cfg.density,
        object_pos=(0.0, 0.0, 0.0),
        palm_pos=hand.palm_pos,
        palm_wxyz=hand.palm_wxyz,
        gravity=False,
    )
    frames = record(model, info, hand.joints, cfg, sq)
    return result.to_dict(), frames


def record(
    model: mujoco.MjModel, info: Any, joints: NDArray[np.float64], cfg: Any, sq: Any
) -> list[Frame]:
    """Frames of the squeeze protocol (see :mod:`planner.hand.squeeze`) on a built scene."""
    body, adr = info.object_body_id, info.object_qpos_adr
    hand_adr = np.asarray(info.hand_qpos_adr)
    dt = float(model.opt.timestep)
    stride = max(1, round(1.0 / (FRAMES_PER_SIM_SECOND * dt)))
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATOR_NAMES]
    lo, hi = model.actuator_ctrlrange[ids].T
    data = mujoco.MjData(model)
    data.qpos[hand_adr] = joints
    data.ctrl[ids] = np.clip(joints + cfg.margin_rad * sq.CLOSING_DIRECTION, lo, hi)
    mujoco.mj_forward(model, data)
    frames: list[Frame] = []

    def run(d: mujoco.MjData, phase: str, steps: int) -> None:
        for n in range(steps + 1):
            if n % stride == 0 or n == steps:
                frames.append(
                    Frame(
                        phase,
                        n * dt,
                        d.qpos[adr : adr + 3].copy(),
                        d.qpos[adr + 3 : adr + 7].copy(),
                        d.qpos[hand_adr].copy(),
                    )
                )
            if n < steps:
                mujoco.mj_step(model, d)

    run(data, "squeeze", round(cfg.settle_s / dt))
    force = float(model.body_subtreemass[body]) * sq.GRAVITY
    work = mujoco.MjData(model)
    for name, axis in sq.AXES:
        mujoco.mj_copyData(work, model, data)
        work.xfrc_applied[:] = 0.0
        work.xfrc_applied[body, :3] = force * np.asarray(axis)
        run(work, f"push {name}", round(cfg.push_s / dt))
    return frames


def results_markdown(result: dict[str, Any]) -> str:
    """A markdown table of the per-direction results of one squeeze mode."""
    lines = [
        f"**{result.get('mode', '?')}**: {'passed' if result.get('passed') else 'FAILED'} "
        f"(strict {'passed' if result.get('strict_passed') else 'failed'}), "
        f"mass {result.get('mass_kg', float('nan')):.3f} kg",
        "",
        "| dir | move [mm] | turn [deg] | ok |",
        "|---|---|---|---|",
    ]
    for d in result.get("directions", []):
        lines.append(
            f"| {d['kind'][0]} {d['direction']} | {1000 * d['translation_m']:.1f} "
            f"| {d['rotation_deg']:.1f} | {'yes' if d['passed'] else 'no'} |"
        )
    return "\n".join(lines)


def squeeze_and_play(app: ViewerApp, hand: HandPose, mode: str) -> None:
    """Squeeze in ``mode``, show the results, play the frames, restore the grasp pose
    (the body of the viewer's squeeze thread)."""
    try:
        result, frames = run_squeeze(app.mesh, hand, mode)
        app.squeeze, app.frames = result, frames
        app.gui.set_squeeze(results_markdown(result))
        play(app, frames, hand)
        app.set_object_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        app.set_hand(hand.joints, hand.palm_pos, hand.palm_wxyz)
        app.redraw_regions()
    except Exception as exc:  # shown in the GUI; the server keeps running
        app.gui.set_squeeze(f"squeeze failed: {type(exc).__name__}: {exc}")
    finally:
        app.squeeze_running.clear()


def play(app: ViewerApp, frames: list[Frame], hand: HandPose) -> None:
    """Animate ``frames`` at ``app.options.playback_speed`` simulated seconds per second."""
    dt = 1.0 / (FRAMES_PER_SIM_SECOND * app.options.playback_speed)
    for f in frames:
        app.set_object_pose(f.object_pos, f.object_wxyz)
        app.set_hand(f.joints, hand.palm_pos, hand.palm_wxyz)
        app.gui.set_phase(f"{f.phase}  t = {f.time_s:.2f} s")
        time.sleep(dt)
