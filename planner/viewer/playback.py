"""Squeeze validation for the viewer: the official result plus frames to play back.

:func:`run_squeeze` runs :func:`planner.hand.squeeze.squeeze_test` once (the numbers
the plan reports) and records frames of that very run through its ``on_frame``
callback: the same model (``protocol_model``), the same servo targets (the balanced
squeeze pose or its fallback), the same steps. The playback shows the squeeze, then
each of the six pushes ``m g`` along +-x, +-y, +-z from the settled state (the torque
runs are not shown). A :class:`Frame` holds the object's pose and the hand's joint
angles at one instant (object frame of the plan: the palm is fixed there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.hand.model import hand_qpos_indices, load_hand_model
from planner.hand.squeeze import squeeze_test
from planner.mesh import ObjectMesh
from planner.viewer.session import HandPose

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


def run_squeeze(mesh: ObjectMesh, hand: HandPose, mode: str) -> tuple[dict[str, Any], list[Frame]]:
    """The squeeze result (``SqueezeResult.to_dict()``) and its playback frames, from one
    run of ``squeeze_test`` (default ``SqueezeConfig``). The app plays the frames back.
    """
    recorder = Recorder()
    result = squeeze_test(
        (mesh.vertices, mesh.faces),
        hand.joints,
        hand.palm_pos,
        hand.palm_wxyz,
        mode="frictionless" if mode == "frictionless" else "frictional",
        on_frame=recorder,
        frame_every=frame_stride(),
    )
    return result.to_dict(), recorder.frames


def frame_stride() -> int:
    """Simulation steps between two frames (``FRAMES_PER_SIM_SECOND`` at the hand
    model's timestep, which the squeeze scenes keep)."""
    dt = float(load_hand_model().opt.timestep)
    return max(1, round(1.0 / (FRAMES_PER_SIM_SECOND * dt)))


class Recorder:
    """An ``on_frame`` callback of :func:`planner.hand.squeeze.squeeze_scene` that keeps
    a :class:`Frame` of the squeeze and of every force push (``frames``)."""

    def __init__(self) -> None:
        self.frames: list[Frame] = []
        self._adr: tuple[int, NDArray[np.int_]] | None = None

    def __call__(
        self, phase: str, time_s: float, model: mujoco.MjModel, data: mujoco.MjData
    ) -> None:
        if not (phase == "squeeze" or phase.startswith("push ")):
            return
        if self._adr is None:
            obj = model.jnt_qposadr[model.joint("object_freejoint").id]
            self._adr = (int(obj), hand_qpos_indices(model))
        adr, hand = self._adr
        self.frames.append(
            Frame(
                phase,
                time_s,
                data.qpos[adr : adr + 3].copy(),
                data.qpos[adr + 3 : adr + 7].copy(),
                data.qpos[hand].copy(),
            )
        )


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
