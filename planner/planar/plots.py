"""Matplotlib drawings in the style of the paper's Figs. 2-5.

Each function draws into a given ``Axes``; :mod:`planner.planar.figures` lays them out.
The unrolled plane of Fig. 3 has x = force angle ``atan2(fy, fx)`` [rad] and
y = scaled torque ``lam tau``; edges are vertical segments, convex vertices curves.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon as PolygonPatch
from numpy.typing import NDArray

from planner.generalized_prototype import GeneralizedPrototype
from planner.planar.boundary import BoundaryCurve
from planner.planar.grasp_prototype import PlanarPrototype
from planner.planar.polygon import Polygon
from planner.planar.regions import constraint_set, contact_regions
from planner.planar.synthesis import PlanarGrasp, rotation

COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2")
TORQUE_LIMIT = 1.3


def colour(i: int) -> str:
    return COLOURS[i % len(COLOURS)]


def _wrap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.mod(x + np.pi, 2 * np.pi) - np.pi


def _split_line(ax: Axes, x: NDArray[np.float64], y: NDArray[np.float64], **kw: object) -> None:
    """Plot a curve in wrapped angle, breaking it where it jumps across +-pi."""
    breaks = np.flatnonzero(np.abs(np.diff(x)) > np.pi) + 1
    for xs, ys in zip(np.split(x, breaks), np.split(y, breaks), strict=True):
        ax.plot(xs, ys, **kw)  # type: ignore[arg-type]
        kw.pop("label", None)


def draw_constraint_sets(ax: Axes, ggp: GeneralizedPrototype, q: float) -> None:
    """Shaded contact constraint sets (sec. 7) of every contact at threshold ``q``."""
    x = np.linspace(-np.pi, np.pi, 2001)
    for i in range(ggp.n_contacts):
        lo, hi = constraint_set(ggp, i, q, x)
        lo_c, hi_c = (
            np.clip(lo, -TORQUE_LIMIT, TORQUE_LIMIT),
            np.clip(hi, -TORQUE_LIMIT, TORQUE_LIMIT),
        )
        ok = hi > lo
        ax.fill_between(x, lo_c, hi_c, where=ok, color=colour(i), alpha=0.22, lw=0)
        for edge in (lo, hi):
            shown = np.where(ok & (np.abs(edge) < TORQUE_LIMIT), edge, np.nan)
            ax.plot(x, shown, color=colour(i), lw=0.8, alpha=0.8)


def draw_boundary_curve(ax: Axes, curve: BoundaryCurve, theta: float = 0.0, **kw: object) -> None:
    """The object boundary curve (sec. 9) of a target turned by ``theta``."""
    style = {"color": "black", "lw": 1.4} | kw
    w_lo = curve.edge_wrenches(np.arange(curve.n_edges), np.zeros(curve.n_edges))
    w_hi = curve.edge_wrenches(np.arange(curve.n_edges), curve.edge_length)
    x = _wrap(np.arctan2(w_lo[:, 1], w_lo[:, 0]) + theta)
    for k in range(curve.n_edges):
        ax.plot([x[k], x[k]], [w_lo[k, 2], w_hi[k, 2]], **style)  # type: ignore[arg-type]
        style.pop("label", None)
    for k in range(curve.n_vertices):
        phi = curve.vertex_phi0[k] + np.linspace(0, curve.vertex_sweep[k], 80)
        w = curve.vertex_wrenches(np.full(phi.size, k), phi)
        _split_line(ax, _wrap(np.arctan2(w[:, 1], w[:, 0]) + theta), w[:, 2], **style)


def draw_wrench_points(ax: Axes, wrenches: NDArray[np.float64], marker: str = "o") -> None:
    """Numbered contact wrenches ``(c, 3)`` (already in the prototype frame)."""
    for i, w in enumerate(wrenches):
        x = float(np.arctan2(w[1], w[0]))
        ax.plot(x, w[2], marker, ms=7, mfc=colour(i), mec="black", zorder=5)
        ax.annotate(
            str(i),
            (x, w[2]),
            xytext=(5, 5),
            textcoords="offset points",
            fontsize=10,
            weight="bold",
            zorder=6,
        )


def style_unrolled(ax: Axes) -> None:
    ax.set_xlim(-np.pi, np.pi)
    ax.set_ylim(-TORQUE_LIMIT, TORQUE_LIMIT)
    ax.set_xticks(np.linspace(-np.pi, np.pi, 5), ["-π", "-π/2", "0", "π/2", "π"])
    ax.set_xlabel("force angle [rad]")
    ax.set_ylabel("scaled torque λτ")
    ax.axhline(0, color="0.8", lw=0.6, zorder=0)


def draw_polygon(
    ax: Axes, vertices: NDArray[np.float64], theta: float = 0.0, face: str = "0.93"
) -> None:
    """The polygon, turned by ``theta``, with its centre of mass."""
    v = vertices @ rotation(theta).T
    ax.add_patch(PolygonPatch(v, closed=True, fc=face, ec="black", lw=1.2))
    ax.plot(0, 0, "+", color="black", ms=8)
    ax.set_aspect("equal")
    pad = 0.4 * float(np.max(np.ptp(v, axis=0)))
    ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
    ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
    ax.set_xticks([])
    ax.set_yticks([])


def draw_regions(
    ax: Axes,
    ggp: GeneralizedPrototype,
    curve: BoundaryCurve,
    q: float,
    theta: float = 0.0,
    vertices: bool = True,
) -> None:
    """Independent contact regions (Fig. 4) on the polygon turned by ``theta``."""
    r = rotation(theta)
    size = float(np.max(np.ptp(curve.polygon.vertices, axis=0)))
    regions = contact_regions(ggp, curve, q, theta)
    offsets: dict[tuple[str, int], int] = {}
    for reg in regions:
        key = (reg.kind, reg.feature)
        lane = offsets.get(key, 0)
        offsets[key] = lane + 1
        if reg.kind == "edge":
            n = curve.edge_normal[reg.feature]
            pts = curve.edge_points(np.array([reg.feature] * 2), np.array([reg.lo, reg.hi]))
            pts = pts + (0.015 + 0.03 * lane) * size * n
            ax.plot(*(pts @ r.T).T, color=colour(reg.contact), lw=4, solid_capstyle="butt")
        elif vertices:
            phi = np.linspace(reg.lo, reg.hi, 30)
            rad = (0.04 + 0.03 * lane) * size
            arc = curve.polygon.vertices[reg.feature] + rad * np.stack(
                [np.cos(phi), np.sin(phi)], 1
            )
            ax.plot(*(arc @ r.T).T, color=colour(reg.contact), lw=3)


def draw_contacts(
    ax: Axes, points: NDArray[np.float64], normals: NDArray[np.float64], theta: float = 0.0
) -> None:
    """Numbered contacts with their applied force ``-n`` as arrows."""
    r = rotation(theta)
    p, n = points @ r.T, normals @ r.T
    span = float(np.ptp(ax.get_xlim()))
    length = 0.13 * span
    for i in range(p.shape[0]):
        # the arrow starts beyond the region bars, so both stay visible
        tip = p[i] + 0.08 * span * n[i]
        tail = tip + length * n[i]
        ax.annotate(
            "",
            xy=p[i],
            xytext=tail,
            arrowprops={"arrowstyle": "-|>", "color": colour(i), "lw": 1.8},
        )
        ax.plot(*p[i], "o", ms=5, color=colour(i), mec="black", zorder=5)
        ax.annotate(
            str(i), tail, xytext=(3, 3), textcoords="offset points", fontsize=10, weight="bold"
        )


def draw_prototype_wrench_space(
    ax_left: Axes, ax_right: Axes, wrenches: NDArray[np.float64], fraction: float
) -> None:
    """Fig. 2: a 2-D wrench space, its hull (left) and the regions ``w'_i`` (right)."""
    ggp = GeneralizedPrototype.from_wrenches(wrenches)
    q = fraction * ggp.quality
    hull = _order_ccw(wrenches)
    lim = 1.6
    for ax in (ax_left, ax_right):
        ax.fill(*hull.T, fc="0.9", ec="black", lw=1.2)
        ax.plot(0, 0, "k+", ms=9)
        ax.annotate("O", (0, 0), xytext=(4, -12), textcoords="offset points")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    for i, w in enumerate(wrenches):
        ax_left.plot(*w, "o", color=colour(i), mec="black", zorder=5)
        ax_left.annotate(f"$w_{i}$", w, xytext=(6, 6), textcoords="offset points", fontsize=12)
    box = np.array([[-lim, -lim], [lim, -lim], [lim, lim], [-lim, lim]]) * 1.01
    circle = np.linspace(0, 2 * np.pi, 200)
    ax_right.plot(q * np.cos(circle), q * np.sin(circle), "k--", lw=0.8)
    for i in range(ggp.n_contacts):
        (members,) = ggp.facet_sets(i)
        region = box
        for j in members:
            region = _clip(region, -ggp.normals[j], -ggp.gamma[j] * q)
        if region.shape[0] >= 3:
            ax_right.fill(*region.T, color=colour(i), alpha=0.35, lw=0)
        ax_right.plot(*wrenches[i], "o", color=colour(i), mec="black", zorder=5)
        if region.shape[0] >= 3:
            ax_right.annotate(f"$w'_{i}$", region.mean(axis=0), fontsize=13, ha="center")
    ax_right.annotate(
        "$Q\\,TS_{ball}$",
        (0.0, -q),
        xytext=(0, -14),
        textcoords="offset points",
        ha="center",
        fontsize=9,
    )


def _order_ccw(points: NDArray[np.float64]) -> NDArray[np.float64]:
    c = points.mean(axis=0)
    return points[np.argsort(np.arctan2(points[:, 1] - c[1], points[:, 0] - c[0]))]


def _clip(poly: NDArray[np.float64], n: NDArray[np.float64], b: float) -> NDArray[np.float64]:
    """Sutherland-Hodgman: keep ``{x : n.x <= b}`` of a convex polygon ``(k, 2)``."""
    out = []
    k = poly.shape[0]
    for a in range(k):
        p, q = poly[a], poly[(a + 1) % k]
        fp, fq = float(n @ p - b), float(n @ q - b)
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + (q - p) * fp / (fp - fq))
    return np.asarray(out).reshape(-1, 2)


def draw_grasp(ax: Axes, prototype: PlanarPrototype, grasp: PlanarGrasp, target: Polygon) -> None:
    """A synthesized grasp with its regions on its polygon, turned into the prototype frame."""
    draw_polygon(ax, target.vertices, grasp.theta)
    if grasp.threshold is not None:
        draw_regions(ax, prototype.ggp, prototype.curve_of(target), grasp.threshold, grasp.theta)
    draw_contacts(ax, grasp.points, grasp.normals, grasp.theta)
