"""An independent check of a plan's guarantee, with scipy alone (shared by the tests).

From the plan's realized contacts: their wrenches (the plan's contact model) rotated
into the prototype's frame by the orientation the placement evaluated them at; Q as the
origin's distance to the nearest facet of scipy's hull of the wrenches (unit-ball task);
each contact's cq (eq. 6) from the prototype's own hull facets and which of them each
of its primitives touches. None of planner.quality, planner.generalized_prototype or
planner.contact_quality is used.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from planner.grasp_prototype import load_prototype
from planner.wrench import Friction, contact_wrenches


def hull_facets(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals (J, d) and offsets (J,) of the hull of `points` (n, d)."""
    hull = ConvexHull(points)
    normals, offsets = hull.equations[:, :-1], -hull.equations[:, -1]
    scale = np.linalg.norm(normals, axis=1)
    return normals / scale[:, None], offsets / scale


def independent_bound(proto, wrenches: np.ndarray) -> np.ndarray:
    """cq_i (eq. 6) of new contacts `wrenches` (c, k, 6), prototype frame, unit-ball
    task (gamma_j = 1): from the prototype's hull facets and which of them each of its
    primitives touches, with scipy's hull alone."""
    w_proto = contact_wrenches(proto.points, proto.normals, torque_scale=proto.torque_scale,
                               friction=proto.friction)  # fmt: skip
    normals, offsets = hull_facets(w_proto.reshape(-1, 6))
    cq = np.empty(wrenches.shape[0])
    for i in range(wrenches.shape[0]):
        per_edge = []
        for w_ik in w_proto[i]:
            on = np.abs(normals @ w_ik - offsets) < 1e-9  # G_ik
            assert on.any()
            # max over the new contact's cone edges of min over j in G_ik
            per_edge.append((wrenches[i] @ normals[on].T).min(axis=1).max())
        cq[i] = min(per_edge)
    return cq


def recompute(plan: dict) -> tuple[float, np.ndarray]:
    """(Q, cq per realized contact) of a plan's realized contacts, independently."""
    proto = load_prototype(plan["prototype"])
    realized = plan["realized"]
    points = np.array([c["point"] for c in realized["contacts"]])
    normals = np.array([c["normal"] for c in realized["contacts"]])
    cm = plan["contact_model"]
    assert cm["type"] == "coulomb"
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale,
                         friction=Friction(cm["mu"], cm["edges"]))  # fmt: skip
    wxyz = plan["placement"].get("orientation_wxyz") or plan["orientation_wxyz"]
    rot = Rotation.from_quat(wxyz, scalar_first=True).as_matrix()
    block = np.zeros((6, 6))
    block[:3, :3] = block[3:, 3:] = rot
    w = w @ block.T  # the object at R in the prototype's frame
    _, offsets = hull_facets(w.reshape(-1, 6))
    return float(offsets.min()), independent_bound(proto, w)
