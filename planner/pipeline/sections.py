"""The plan's sections from the stages' results, and the plan of one prototype.

:func:`build_plan` is the last arrow of the pipeline: ``Loaded``, ``Synthesized``,
``Placed`` and ``Validation`` in, one :class:`planner.pipeline.model.Plan` out.
"""

from __future__ import annotations

import platform
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from planner.pipeline import constants
from planner.pipeline.jsonio import from_json, jsonable
from planner.pipeline.model import (
    CollisionInfo,
    ContactModel,
    HandPoseInfo,
    IKInfo,
    ObjectInfo,
    PlacementInfo,
    Plan,
    Realized,
    RealizedContact,
    SearchContact,
    SearchInfo,
    Squeeze,
)

if TYPE_CHECKING:
    from planner.grasp_prototype import GraspPrototype
    from planner.pipeline.stages import Loaded, Placed, PlacedHand, Synthesized, Validation
    from planner.synthesis import ContactSynthesis

FRAME = "target object frame (origin at its centre of mass), metres, wxyz"


def _vec(values: Any) -> tuple[Any, ...]:
    """A tuple of floats (NaN and infinity as None) from an array-like."""
    return tuple(jsonable(np.asarray(values, dtype=float).ravel()))


def hand_section(placed: PlacedHand) -> HandPoseInfo:
    """The plan's ``hand`` of a placement."""
    from planner.hand.model import JOINT_NAMES

    return HandPoseInfo(
        qpos=_vec(placed.joints),
        palm_pos=_vec(placed.palm_pos),
        palm_wxyz=_vec(placed.palm_wxyz),
        joint_names=tuple(JOINT_NAMES),
        frame=FRAME,
    )


def realized_section(placed: PlacedHand) -> Realized:
    """The plan's ``realized``: the contacts MuJoCo reports, their Q and GGP bound."""
    contacts = tuple(
        RealizedContact(
            link=c.link,
            point=_vec(c.point),
            normal=_vec(c.normal),
            contact_quality=jsonable(getattr(c, "contact_quality", None)),
            margin=jsonable(getattr(c, "margin", None)),  # the link-wise placement's
        )
        for c in placed.contacts
        if c is not None  # a prototype contact its link does not realize
    )
    return Realized(
        quality=jsonable(placed.quality),
        lower_bound=jsonable(placed.lower_bound),
        n_contacts=len(contacts),
        contacts=contacts,
        palm_contact=any(c.link == "palm_contact" for c in contacts),
    )


def search_fields(proto: GraspPrototype, synthesis: ContactSynthesis, index: int) -> dict[str, Any]:
    """The plan's search fields (keyword arguments of :class:`Plan`) for orientation
    ``index`` of the synthesis."""
    grasp = synthesis.grasps[index]
    return {
        "orientation_index": index,
        "orientation_wxyz": _vec(grasp.orientation.quaternion),
        "prototype_quality": float(synthesis.prototype_quality),
        "lower_bound": float(grasp.lower_bound),
        "quality": float(grasp.quality),
        "contacts": tuple(
            SearchContact(
                link=proto.links[i] if i < len(proto.links) else f"contact_{i}",
                point=_vec(grasp.points[i]),
                normal=_vec(grasp.normals[i]),
                contact_quality=float(grasp.orientation.contact_quality[i]),
                kind=grasp.kinds[i],
            )
            for i in range(grasp.points.shape[0])
        ),
    }


def object_section(loaded: Loaded, decomposition: dict[str, Any] | None) -> ObjectInfo:
    """The plan's ``object``."""
    mesh, cfg = loaded.mesh, loaded.squeeze_config
    volume = float(mesh.volume or 0.0)
    return ObjectInfo(
        path=loaded.mesh_path,
        faces=mesh.n_faces,
        watertight=mesh.watertight,
        volume_m3=volume,
        density_kg_m3=cfg.density,
        mass_kg=cfg.density * volume,
        com=_vec(mesh.com_in_file),
        com_frame="file coordinates after scaling [m]; the plan's frame has it at 0",
        scale=mesh.scale,
        extents_m=_vec(mesh.extents),
        max_radius_m=mesh.max_radius,
        sha256=mesh.sha256,
        repairs=tuple(mesh.repairs),
        warnings=tuple(mesh.warnings),
        repair=mesh.solid.to_dict() if mesh.solid is not None else None,
        decomposition=jsonable(decomposition),
    )


def _placement_section(placed: Placed) -> PlacementInfo:
    p = placed.placement
    assert p is not None
    held = placed.held_to_regions
    return PlacementInfo(
        success=bool(p.success),
        method=p.method,
        # True only for the verdict of a placement held to one threshold (link-wise or
        # fingertips): every contact MuJoCo reports has cq_i >= t > 0 (the approach
        # placement's regions are not held to one positive threshold, so they
        # guarantee nothing)
        in_regions=bool(held and cast(Any, p).in_regions),
        threshold=jsonable(cast(Any, p).threshold) if held else None,
        threshold_rule=_threshold_rule(placed),
        squeeze_tests=len(placed.checks),
        attempts=int(p.attempts),
        reasons=tuple(str(r) for r in p.reasons),
        timings_s=jsonable(p.timings_s),
        orientation_wxyz=_placement_orientation(placed),
    )


def _placement_orientation(placed: Placed) -> tuple[float, ...] | None:
    """The orientation at which the placement evaluated its realized contacts."""
    rot = getattr(placed.placement, "rotation", None)
    if rot is None:
        return None
    from planner.rotations import quat_of

    return _vec(quat_of(np.asarray(rot, dtype=float)))


def _threshold_rule(placed: Placed) -> str:
    """How the placement's threshold was chosen, in words."""
    if placed.linkwise or placed.tips:
        from planner.hand.placement.tips.driver import FRACTIONS

        fractions = constants.REGION_FRACTIONS if placed.linkwise else FRACTIONS
        where = "link-wise" if placed.linkwise else "each fingertip sphere on a region point"
        return (
            f"t = f x the orientation's search bound, f in {list(fractions)} (first pass "
            f"first; {where}); a contact is in its region when its cq >= t > 0"
        )
    return (
        "none: the approach-and-close placement (no fingertip pose inside the regions "
        "validated, or not a fingertip prototype; --prototype library places link-wise "
        "inside regions at one threshold t > 0)"
    )


def _placement_reasons(placed: Placed, section: PlacementInfo) -> list[str]:
    """The plan's reasons when the placement ran and failed."""
    if section.success:
        return []
    vetoes = [c.veto for c in placed.checks if c.veto is not None]
    if vetoes:
        return [
            f"{vetoes[-1]} (no pose of the {len(vetoes)} that passed the placement checks "
            "held; see placement.reasons)"
        ]
    attempts = section.reasons
    shown = "; ".join(attempts[:2])
    more = f" (+{len(attempts) - 2} more in placement.reasons)" if len(attempts) > 2 else ""
    return [f"hand placement failed: {shown}{more}" if shown else "hand placement failed"]


def _hand_sections(placed: Placed) -> dict[str, Any]:
    """``hand``, ``ik``, ``collision``, ``realized`` (empty when nothing was placed)."""
    p = placed.placement
    if p is None:
        return {
            "hand": HandPoseInfo(qpos=None, palm_pos=None, palm_wxyz=None),
            "ik": IKInfo(False, None, None),
            "collision": CollisionInfo(None, None),
            "realized": Realized(quality=None, lower_bound=None, n_contacts=0, contacts=()),
        }
    return {
        "hand": hand_section(p),
        "ik": from_json(IKInfo, jsonable(p.ik), "ik"),
        "collision": from_json(CollisionInfo, jsonable(p.collision), "collision"),
        "realized": realized_section(p),
    }


def build_plan(
    loaded: Loaded,
    synthesized: Synthesized,
    placed: Placed,
    validation: Validation,
    decomposition: dict[str, Any] | None,
    timings_s: dict[str, float],
) -> Plan:
    """The plan of one prototype from its stages' results."""
    proto, syn, fr = loaded.prototype, synthesized.synthesis, loaded.friction
    index = placed.placement.orientation_index if placed.placement is not None else 0
    reasons = list(placed.reasons)
    placement = None
    if placed.placement is not None:
        placement = _placement_section(placed)
        reasons += _placement_reasons(placed, placement)
    return Plan(
        status="ok" if validation.validated else "no_grasp",
        reasons=tuple(reasons),
        object=object_section(loaded, decomposition),
        prototype=proto.name,
        task=proto.task.to_dict(),
        contact_model=ContactModel(
            type="frictionless" if fr is None else "coulomb",
            mu=0.0 if fr is None else float(fr.mu),
            edges=0 if fr is None else int(fr.edges),
        ),
        **search_fields(proto, syn, index if 0 < index < len(syn.grasps) else 0),
        certificate=jsonable(syn.certificate.summary()),  # the curve: grasp bench search
        search=SearchInfo(
            source="orientation search" if synthesized.searched else "the ranking's coarse search",
            covering_deg=synthesized.covering_deg,
            top_k=len(syn.grasps),
            top_k_quality=tuple(float(g.quality) for g in syn.grasps),
            top_k_lower_bound=tuple(float(g.lower_bound) for g in syn.grasps),
            timings_s=jsonable(dict(syn.timings_s)),
        ),
        **_hand_sections(placed),
        squeeze=Squeeze(**validation.squeeze),
        placement=placement,
        validated_by=tuple(f"squeeze.{constants.SQUEEZE_KEYS[m]}" for m in validation.required),
        timings_s=dict(timings_s),
        versions=versions(),
    )


def versions() -> dict[str, str]:
    """Versions of the planner and its main dependencies."""
    import mujoco

    from planner import __version__

    return {
        "planner": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
