"""What the viewer shows, as plain data, and the stages that compute it (no viser here).

- :class:`GraspView`: one of the top-k orientations with its contacts (object frame).
- :class:`HandPose`: joints and palm pose of the hand in the object frame.
- :class:`PlanState`: the result of a plan (from the planner or a plan JSON file).
- :func:`run_plan`: ``grasp plan``'s pipeline with its defaults (search, hand placement,
  squeeze), and :func:`plan_state`, what the viewer shows of its result.
- :class:`RegionCache`: exact independent contact regions at any threshold.

Plan files (``grasp plan --out``) are read by :mod:`planner.viewer.planfile`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from planner.grasp_prototype import GraspPrototype
from planner.mesh import ObjectMesh
from planner.pipeline.constants import DEFAULT_COVERING_DEG, DEFAULT_TOP_K
from planner.regions import ContactRegions, RegionSolver
from planner.wrench import Friction, FrictionLike, as_friction

if TYPE_CHECKING:
    from planner.pipeline import PipelineResult

Progress = Callable[[str, float], None]
"""``progress(message, fraction_done)``; fraction in [0, 1]."""


@dataclass(frozen=True, eq=False)
class HandPose:
    """A hand configuration in the object frame.

    Attributes:
        joints: ``(9,)`` joint angles [rad], ``JOINT_NAMES`` order.
        palm_pos: ``(3,)`` palm position [m].
        palm_wxyz: ``(4,)`` palm orientation.
        label: Where it came from (placement, plan file).
    """

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    label: str = ""


@dataclass(frozen=True, eq=False)
class GraspView:
    """Contacts at one orientation, ready to draw.

    Attributes:
        rotation: ``(3, 3)`` object orientation relative to the prototype frame.
        quaternion: ``(4,)`` the same, wxyz.
        points: ``(c, 3)`` contact points [m], object frame.
        normals: ``(c, 3)`` outward normals, object frame.
        wrenches: ``(c, k, 6)`` contact wrenches in the prototype frame (or empty).
        contact_quality: ``(c,)`` ``cq_i`` of each contact (eq. 6).
        lower_bound: Guaranteed ``Q_min`` (eq. 6).
        quality: Exact ``Q`` of the contacts (eqs. 3-4), NaN if unknown.
        links: Hand link of each contact (hand prototypes), else empty.
    """

    rotation: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    contact_quality: NDArray[np.float64]
    lower_bound: float
    quality: float
    links: tuple[str, ...] = ()


@dataclass(eq=False)
class PlanState:
    """A plan as the viewer shows it.

    Attributes:
        grasps: The top-k orientations, best first.
        prototype_quality: ``Q_proto``.
        timings_s: Seconds per stage.
        hands: Hand pose per grasp index (only the placed ones).
        realized_quality: Exact Q of the realized hand contacts, if known.
        notes: Messages for the user (e.g. a stage that is not available).
        plan: The plan JSON (``planner.plan``), if there is one.
        friction: Contact model of the search (and of the regions shown).
        placement_success: Whether the hand placement succeeded (``None``: not run).
    """

    grasps: tuple[GraspView, ...]
    prototype_quality: float
    timings_s: dict[str, float] = field(default_factory=dict)
    hands: dict[int, HandPose] = field(default_factory=dict)
    realized_quality: float | None = None
    notes: list[str] = field(default_factory=list)
    plan: dict[str, Any] | None = None
    friction: Friction | None = None
    placement_success: bool | None = None


#: Where each pipeline stage starts, as a fraction of the viewer's progress bar.
STAGE_FRACTION = {"load": 0.02, "search": 0.05, "placement": 0.6, "squeeze": 0.85, "done": 1.0}
STAGE_MESSAGE = {"search": "orientation search", "placement": "hand placement"}


def run_plan(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    progress: Progress,
    *,
    friction: FrictionLike = None,
    covering_deg: float = DEFAULT_COVERING_DEG,
    top_k: int = DEFAULT_TOP_K,
    seed: int = 0,
) -> PlanState:
    """``grasp plan``'s pipeline (:func:`planner.pipeline.run_pipeline`) with its
    defaults, on the mesh's file (the plan's solid, as ``grasp plan MESH --prototype
    NAME`` loads it), or on ``mesh`` itself when it has no file.

    ``friction``: ``(mu, edges)`` or a :class:`Friction`; only mu is used, with the
    edges of ``grasp plan --friction MU`` (the prototype's, else ``DEFAULT_EDGES``)."""
    from planner.pipeline import PlanOptions, run_pipeline
    from planner.pipeline.inputs import MeshLoader

    fr = as_friction(friction)
    options = PlanOptions(
        friction=None if fr is None else fr.mu,
        scale=None if mesh.scale == 1.0 else mesh.scale,
        covering_deg=covering_deg,
        top_k=top_k,
        seed=seed,
    )
    has_file = mesh.path is not None and Path(mesh.path).is_file()
    loader = MeshLoader() if has_file else MeshLoader.holding(mesh)
    path = mesh.path if has_file else "<in memory>"

    def stage(name: str, _elapsed: float) -> None:
        progress(STAGE_MESSAGE.get(name, name), STAGE_FRACTION.get(name, 0.0))

    result = run_pipeline(path, prototype, options, progress=stage, loader=loader)
    return plan_state(result)


def plan_state(result: PipelineResult) -> PlanState:
    """What the viewer shows of a pipeline's result."""
    from planner.pipeline.check import checked

    syn, plan = result.synthesized.synthesis, result.plan
    links = result.loaded.prototype.links
    grasps = tuple(
        GraspView(
            rotation=g.orientation.rotation,
            quaternion=g.orientation.quaternion,
            points=g.points,
            normals=g.normals,
            wrenches=g.wrenches,
            contact_quality=g.orientation.contact_quality,
            lower_bound=g.lower_bound,
            quality=g.quality,
            links=links,
        )
        for g in syn.grasps
    )
    timings = {**syn.timings_s, **(plan.timings_s or {})}
    doc = checked(plan.to_json())
    state = PlanState(grasps, syn.prototype_quality, timings_s=timings, plan=doc,
                      friction=result.loaded.friction)  # fmt: skip
    state.notes.extend(result.placed.reasons)
    placement = result.placed.placement
    if placement is not None:
        _show_placement(state, placement, plan.status == "ok")
    return state


def _show_placement(state: PlanState, placement: Any, validated: bool) -> None:
    """The placed hand in the state (the best failed attempt's pose when it failed)."""
    success = bool(placement.success)
    reasons = [str(r) for r in placement.reasons]
    label = "placement" if success else "placement (best failed attempt)"
    pose = hand_pose_from(placement, label)
    if not success:
        more = f" (+{len(reasons) - 1} more attempts)" if len(reasons) > 1 else ""
        shown = reasons[0].split(";")[0] if reasons else "no reason given"
        state.notes.append(
            f"hand placement did not succeed; shown: its best attempt. {shown}{more}"
        )
    if pose is None:
        return
    index = int(placement.orientation_index or 0)
    state.hands[min(max(index, 0), len(state.grasps) - 1)] = pose
    state.placement_success = success and validated
    realized = placement.quality
    if realized is not None and np.isfinite(realized):
        state.realized_quality = float(realized)


def hand_pose_from(obj: Any, label: str) -> HandPose | None:
    """A :class:`HandPose` from an object or dict with joints/qpos, palm_pos, palm_wxyz."""
    get = obj.get if isinstance(obj, dict) else lambda k, d=None: getattr(obj, k, d)
    joints = get("joints")
    if joints is None:
        joints = get("qpos")
    pos, quat = get("palm_pos"), get("palm_wxyz")
    if joints is None or pos is None or quat is None:
        return None
    j = np.asarray(joints, dtype=np.float64).ravel()
    p = np.asarray(pos, dtype=np.float64).ravel()
    q = np.asarray(quat, dtype=np.float64).ravel()
    if j.shape != (9,) or p.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(j)):
        return None
    return HandPose(j, p, q, label)


class RegionCache:
    """Independent contact regions of one mesh and prototype, memoized per call.

    Args:
        mesh: Target object.
        prototype: The grasp prototype (its GGP and ``lam`` are used).
        friction: Contact model of the new contacts.
    """

    def __init__(
        self, mesh: ObjectMesh, prototype: GraspPrototype, friction: FrictionLike = None
    ) -> None:
        self.solver = RegionSolver(
            mesh, prototype.generalize(), torque_scale=prototype.torque_scale, friction=friction
        )
        self.prototype_quality = float(self.solver.ggp.quality)
        self._last: tuple[bytes, float, ContactRegions] | None = None

    def regions(self, rotation: NDArray[np.float64], fraction: float) -> ContactRegions:
        """Regions at the threshold ``fraction * Q_proto`` for orientation ``rotation``."""
        key = np.asarray(rotation, dtype=np.float64).tobytes()
        if self._last is not None and self._last[0] == key and self._last[1] == fraction:
            return self._last[2]
        out = self.solver.regions(rotation, max(0.0, fraction) * self.prototype_quality)
        self._last = (key, fraction, out)
        return out
