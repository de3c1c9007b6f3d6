"""Plan files (``grasp plan MESH --out plan.json``, design section 8) in the viewer.

:func:`state_from_plan` turns the JSON into a :class:`~planner.viewer.session.PlanState`
(one orientation, its contacts, the hand pose, the numbers); :func:`open_plan` opens a
viewer on it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype, load_prototype
from planner.mesh import load_mesh
from planner.rotations import unit_quaternion_to_matrix
from planner.viewer.app import ViewerApp, ViewerOptions
from planner.viewer.session import GraspView, PlanState, hand_pose_from

ROOT = Path(__file__).resolve().parents[2]


def state_from_plan(plan: dict[str, Any], prototype: GraspPrototype | None) -> PlanState:
    """A :class:`PlanState` from a plan JSON object (design section 8).

    Wrenches are rebuilt from the contacts with the prototype's ``lam`` when the
    prototype is known (frictionless primitives), else left empty; a bound, quality or
    contact quality the file lacks is then recomputed (eqs. 3-6).
    """
    from planner.quality import grasp_quality
    from planner.wrench import contact_wrenches

    contacts = plan.get("contacts") or []
    pts = np.array([c["point"] for c in contacts], dtype=np.float64).reshape(-1, 3)
    nrm = np.array([c["normal"] for c in contacts], dtype=np.float64).reshape(-1, 3)
    cq = np.array([c.get("contact_quality", np.nan) for c in contacts], dtype=np.float64)
    quat = np.asarray(plan.get("orientation_wxyz") or (1.0, 0.0, 0.0, 0.0), dtype=np.float64)
    rot = unit_quaternion_to_matrix(quat)
    wrenches = np.zeros((pts.shape[0], 0, 6))
    lower, quality = _number(plan.get("lower_bound")), _number(plan.get("quality"))
    if prototype is not None and pts.shape[0]:
        wrenches = contact_wrenches(
            pts @ rot.T, nrm @ rot.T, torque_scale=prototype.torque_scale, friction=None
        )
        if pts.shape[0] == prototype.n_contacts:  # numbers the file lacks, recomputed
            ggp = prototype.generalize()
            if np.isnan(lower):
                lower = float(ggp.lower_bound(wrenches))
            if np.isnan(quality):
                quality = float(grasp_quality(wrenches, ggp.task))
            missing = np.isnan(cq)
            for i in np.flatnonzero(missing):
                cq[i] = float(ggp.contact_quality(int(i), wrenches[i : i + 1])[0])
    grasp = GraspView(
        rotation=rot,
        quaternion=quat,
        points=pts,
        normals=nrm,
        wrenches=wrenches,
        contact_quality=cq,
        lower_bound=lower,
        quality=quality,
        links=tuple(str(c.get("link", "")) for c in contacts),
    )
    q_proto = plan.get("prototype_quality")
    if q_proto is None and prototype is not None:
        q_proto = prototype.generalize().quality
    state = PlanState((grasp,), float(q_proto or np.nan), plan=plan)
    timings = (plan.get("timings_s") or {}).items()  # nested: portfolio_stages
    state.timings_s = {k: float(v) for k, v in timings if isinstance(v, (int, float))}
    hand = hand_pose_from(plan.get("hand") or {}, "plan file")
    if hand is not None:
        state.hands[0] = hand
    realized = (plan.get("realized") or {}).get("quality")
    state.realized_quality = None if realized is None else float(realized)
    reasons = "; ".join(str(r) for r in plan.get("reasons") or [])
    state.notes.append(
        f"plan file: status {plan.get('status', '?')}" + (f": {reasons}" if reasons else "")
    )
    return state


def _as_plan(data: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The file read through the `Plan` (``Plan.from_json``, then ``to_json``), and a
    note when it is not a current plan (an older or hand-made file: shown as far as its
    fields go, missing numbers recomputed by `state_from_plan`)."""
    from planner.pipeline.model import Plan

    try:
        return Plan.from_json(data).to_json(), ""
    except InvalidInputError as exc:
        return data, f"plan file: not a current plan ({exc}); shown as far as it goes"


def _number(value: Any) -> float:
    """``float(value)``, NaN for ``None`` (0.0 stays 0.0)."""
    return float("nan") if value is None else float(value)


def open_plan(p: Path, options: ViewerOptions, *, verbose: bool = False) -> ViewerApp:
    """A viewer showing a plan file: its object, contacts, hand and (with its
    prototype) the regions at its orientation.

    Raises:
        ValueError: not a plan JSON with ``object.path`` and ``contacts``.
    """

    try:
        plan = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read plan file {p}: {exc}") from None
    obj = plan.get("object") or {}
    mesh_path = Path(obj.get("path", "")) if isinstance(obj, dict) else Path(str(obj))
    if not mesh_path.is_absolute() and not mesh_path.exists():
        mesh_path = (p.parent / mesh_path) if (p.parent / mesh_path).exists() else ROOT / mesh_path
    if "contacts" not in plan or not mesh_path.is_file():
        raise ValueError(f"{p} is not a plan JSON with object.path and contacts")
    plan, note = _as_plan(plan)
    proto_field = plan.get("prototype")
    name = proto_field.get("name") if isinstance(proto_field, dict) else proto_field
    opts = options
    prototype = None
    if isinstance(name, str) and name:
        try:
            prototype = load_prototype(name)
            opts = ViewerOptions(**{**options.__dict__, "prototype": name})
        except InvalidInputError:  # unknown prototype: no regions, the rest is shown
            prototype = None
    state = state_from_plan(plan, prototype)
    if note:
        state.notes.append(note)
    return ViewerApp(load_mesh(mesh_path), opts, state=state, verbose=verbose)
