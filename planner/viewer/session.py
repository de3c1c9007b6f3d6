"""What the viewer shows, as plain data, and the stages that compute it (no viser here).

- :class:`GraspView`: one of the top-k orientations with its contacts (object frame).
- :class:`HandPose`: joints and palm pose of the hand in the object frame.
- :class:`PlanState`: the result of a plan (from the planner or a plan JSON file).
- :func:`run_plan`: contact synthesis, then hand placement if that stage exists
  (imported lazily: while it is missing the plan stops after the contacts and says so).
- :class:`RegionCache`: exact independent contact regions at any threshold.

Plan files (``grasp plan --out``) are read by :mod:`planner.viewer.planfile`.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.mesh import ObjectMesh
from planner.prototypes import GraspPrototype
from planner.regions import ContactRegions, RegionSolver
from planner.wrench import Friction, FrictionLike, as_friction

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


def plan_friction(prototype: GraspPrototype, friction: FrictionLike) -> Friction | None:
    """The search's contact model: ``friction`` if given, else the prototype's own
    (as ``grasp plan`` does)."""
    return as_friction(friction) if friction is not None else prototype.friction


def run_plan(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    progress: Progress,
    *,
    friction: FrictionLike = None,
    covering_deg: float = 10.0,
    top_k: int = 5,
    seed: int = 0,
) -> PlanState:
    """Contact synthesis (paper Sec. 10-11), then the hand stage if it is available."""
    from planner.synthesis import synthesize_contacts

    fr = plan_friction(prototype, friction)
    progress("orientation search", 0.05)
    t0 = time.perf_counter()
    syn = synthesize_contacts(mesh, prototype, friction=fr, covering_deg=covering_deg, top_k=top_k)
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
            links=prototype.links,
        )
        for g in syn.grasps
    )
    state = PlanState(grasps, syn.prototype_quality, timings_s=dict(syn.timings_s), friction=fr)
    state.timings_s["search"] = time.perf_counter() - t0
    progress("hand placement", 0.6)
    place_hand_stage(mesh, prototype, syn, state, seed)
    state.timings_s["total"] = time.perf_counter() - t0
    progress("done", 1.0)
    return state


def place_hand_stage(
    mesh: ObjectMesh, prototype: GraspPrototype, syn: Any, state: PlanState, seed: int = 0
) -> None:
    """Run ``planner.hand.placement.place_hand`` if it exists; record the outcome."""
    try:
        placement = importlib.import_module("planner.hand.placement")
    except ImportError:
        state.notes.append("hand stage unavailable: planner.hand.placement is not there yet")
        return
    if not prototype.links:
        state.notes.append(
            f"prototype {prototype.name!r} has no hand links (contacts only): no hand placement"
        )
        return
    t0 = time.perf_counter()
    try:
        result = placement.place_hand(
            mesh, prototype, syn, friction=state.friction, rng=np.random.default_rng(seed)
        )
    except Exception as exc:  # another stage's failure is shown, not raised
        state.notes.append(f"hand placement failed: {type(exc).__name__}: {exc}")
        return
    finally:
        state.timings_s["placement"] = time.perf_counter() - t0
    success = bool(getattr(result, "success", True))
    reasons = [str(r) for r in getattr(result, "reasons", ())]
    pose = hand_pose_from(result, "placement" if success else "placement (best failed attempt)")
    if not success:
        more = f" (+{len(reasons) - 1} more attempts)" if len(reasons) > 1 else ""
        shown = reasons[0].split(";")[0] if reasons else "no reason given"
        state.notes.append(
            f"hand placement did not succeed; shown: its best attempt. {shown}{more}"
        )
    if pose is None:
        return
    index = int(getattr(result, "orientation_index", 0) or 0)
    state.hands[min(max(index, 0), len(state.grasps) - 1)] = pose
    state.placement_success = success
    realized = getattr(result, "quality", None)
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
