"""Planar objects in the viewer: a polygon drawn as a thin prism, its planar grasp, and
the unrolled constraint-set plot (paper Fig. 3/5) rendered with matplotlib as an image.

A planar grasp is shown in 3-D with ``z = 0`` as the polygon's plane: contact points
``(x, y, 0)``, normals ``(nx, ny, 0)``, the orientation a rotation about ``z``.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from planner.mesh import ObjectMesh, mesh_from_arrays
from planner.viewer.session import GraspView, PlanState, Progress

ROOT = Path(__file__).resolve().parents[2]
PLANAR_PROTOTYPE = ROOT / "objects" / "planar" / "prototype_pentagon.json"


def is_planar_file(path: Path) -> bool:
    """A JSON polygon (``{"vertices": [[x, y], ...]}``, objects/planar/)?"""
    if path.suffix.lower() != ".json":
        return False
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return isinstance(data, dict) and "vertices" in data and "contacts" not in data


def prism(vertices: NDArray[np.float64], thickness: float) -> ObjectMesh:
    """The polygon ``(n, 2)`` extruded to ``z in [-thickness/2, thickness/2]``."""
    import shapely

    poly = shapely.Polygon(np.asarray(vertices, dtype=np.float64))
    tm = trimesh.creation.extrude_polygon(poly, thickness)
    tm.apply_translation((0.0, 0.0, -thickness / 2))
    return mesh_from_arrays(tm.vertices, tm.faces, name="polygon")


def rotation_z(theta: float) -> NDArray[np.float64]:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class PlanarContext:
    """What the planar regions need: the prototype, the target and its orientation."""

    prototype: Any
    target: Any
    theta: float
    thickness: float


def region_quads(
    ctx: PlanarContext, fraction: float
) -> dict[int, tuple[NDArray[np.float64], NDArray[np.int64]]]:
    """Edge regions at ``fraction * Q_proto`` as strips on the prism's side faces:
    contact -> (vertices ``(4n, 3)``, faces ``(2n, 3)``), lifted 1% of the thickness
    outward. Vertex regions (an edge of the hand on a polygon vertex) are not drawn."""
    from planner.planar import contact_regions

    curve = ctx.prototype.curve_of(ctx.target)
    q = max(fraction, 0.0) * ctx.prototype.quality
    h, lift = ctx.thickness / 2, 0.01 * ctx.thickness
    out: dict[int, tuple[list[NDArray[np.float64]], list[list[int]]]] = {}
    for r in contact_regions(ctx.prototype.ggp, curve, q, ctx.theta):
        if r.kind != "edge" or r.hi <= r.lo:
            continue
        a, b = curve.edge_points(r.feature, np.array([r.lo, r.hi]))
        n = np.r_[curve.edge_normal[r.feature], 0.0] * lift
        quad = np.array([[*a, -h], [*b, -h], [*b, h], [*a, h]]) + n
        verts, faces = out.setdefault(r.contact, ([], []))
        k = 4 * len(verts)
        verts.append(quad)
        faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return {i: (np.concatenate(v), np.asarray(f, dtype=np.int64)) for i, (v, f) in out.items()}


def run_planar(
    polygon_path: Path, progress: Progress, thickness: float
) -> tuple[PlanState, NDArray[np.uint8], PlanarContext]:
    """Planar synthesis on a polygon file (region-size objective at 25% of Q_proto), the
    unrolled constraint-set plot as an RGB image ``(H, W, 3)`` and the region context."""
    from planner.planar import load_polygon, load_prototype, synthesize

    progress("planar orientation search", 0.1)
    proto = load_prototype(PLANAR_PROTOTYPE)
    target = load_polygon(polygon_path)
    g = synthesize(proto, target)
    progress("plot", 0.8)
    c = g.points.shape[0]
    theta = float(g.theta)
    rot = rotation_z(theta)
    w = g.wrenches  # (c, 3): fx, fy, lam * torque_z in the prototype frame
    wrenches = np.zeros((c, 1, 6))
    wrenches[:, 0, :2] = w[:, :2]
    wrenches[:, 0, 5] = w[:, 2]
    grasp = GraspView(
        rotation=rot,
        quaternion=np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)]),
        points=np.c_[g.points, np.zeros(c)],
        normals=np.c_[g.normals, np.zeros(c)],
        wrenches=wrenches,
        contact_quality=np.asarray(g.contact_qualities),
        lower_bound=float(g.lower_bound),
        quality=float(g.quality),
    )
    state = PlanState((grasp,), float(proto.quality), timings_s={"search": float(g.time_s)})
    state.notes.append(
        f"planar: prototype {PLANAR_PROTOTYPE.name}, objective {g.objective}, "
        f"status {g.status}, theta = {theta:.3f} rad"
    )
    ctx = PlanarContext(proto, target, theta, thickness)
    return state, constraint_plot(proto, target, g), ctx


def constraint_plot(proto: Any, target: Any, g: Any) -> NDArray[np.uint8]:
    """The unrolled plot: constraint sets at the grasp's threshold, the target's
    boundary curve at its orientation, and the contact wrenches (paper Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.planar import plots

    fig, ax = plt.subplots(figsize=(7, 4))
    q = g.threshold if g.threshold is not None else 0.25 * proto.quality
    plots.draw_constraint_sets(ax, proto.ggp, q)
    plots.draw_boundary_curve(ax, proto.curve_of(target), g.theta, label="target boundary curve")
    plots.draw_wrench_points(ax, g.wrenches, marker="s")
    plots.style_unrolled(ax)
    ax.legend(loc="lower right", fontsize=7)
    ax.set_title(f"constraint sets at Q >= {q:.4f}; Q = {g.quality:.3f}", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    buf.seek(0)
    from PIL import Image

    return np.asarray(Image.open(buf).convert("RGB"), dtype=np.uint8)
