"""Planar target objects: simple polygons (paper sections 3 and 9).

A polygon is read from a plain JSON file ``{"name": ..., "vertices": [[x, y], ...]}``
(metres), validated, put in counter-clockwise order and expressed in its own object
frame, whose origin is the area centroid (the centre of mass of a uniform lamina, the
grasp origin of paper section 3). The torque-to-force factor of a *prototype* object
is ``lam = 1 / L`` with ``L`` the largest distance from the centre of mass to the
boundary (design section 2); target objects reuse the prototype's ``lam``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError

#: Relative tolerance (times the polygon's size) for degenerate lengths and areas.
GEOM_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Polygon:
    """A simple polygon in its object frame (origin at the centre of mass).

    Attributes:
        name: A label (the file stem by default).
        vertices: Counter-clockwise vertices ``(n, 2)`` [m], centroid at the origin.
        centroid: The area centroid in the input's frame ``(2,)`` [m]; the input
            vertices are ``vertices + centroid``.
    """

    name: str
    vertices: NDArray[np.float64]
    centroid: NDArray[np.float64]

    @property
    def n(self) -> int:
        """Number of vertices (= number of edges)."""
        return int(self.vertices.shape[0])

    @property
    def edge_vectors(self) -> NDArray[np.float64]:
        """``v[e+1] - v[e]`` ``(n, 2)`` [m]; edge ``e`` runs from vertex ``e`` to ``e+1``."""
        return np.roll(self.vertices, -1, axis=0) - self.vertices

    @property
    def edge_lengths(self) -> NDArray[np.float64]:
        """Edge lengths ``(n,)`` [m]."""
        return np.linalg.norm(self.edge_vectors, axis=1)

    @property
    def edge_normals(self) -> NDArray[np.float64]:
        """Outward unit edge normals ``(n, 2)`` (the edge direction turned clockwise)."""
        u = self.edge_vectors / self.edge_lengths[:, None]
        return np.stack([u[:, 1], -u[:, 0]], axis=1)

    @property
    def area(self) -> float:
        """Area [m^2] (> 0)."""
        return 0.5 * float(np.sum(_cross(self.vertices, np.roll(self.vertices, -1, axis=0))))

    @property
    def turn_angles(self) -> NDArray[np.float64]:
        """Exterior angle at every vertex ``(n,)`` [rad]: > 0 convex, < 0 reflex.

        Vertex ``k`` joins edge ``k-1`` (incoming) and edge ``k`` (outgoing); its outward
        normal arc runs counter-clockwise from ``normal[k-1]`` to ``normal[k]``.
        """
        u = self.edge_vectors
        prev = np.roll(u, 1, axis=0)
        return np.arctan2(_cross(prev, u), np.sum(prev * u, axis=1))

    @property
    def convex_vertices(self) -> NDArray[np.bool_]:
        """Vertices with a non-degenerate outward normal arc ``(n,)`` bool."""
        return self.turn_angles > 1e-9

    @property
    def max_radius(self) -> float:
        """``L``: largest distance from the centre of mass to the boundary [m]."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    @property
    def torque_scale(self) -> float:
        """``lam = 1 / L`` [1/m] when this polygon is the prototype object."""
        return 1.0 / self.max_radius

    def to_dict(self) -> dict[str, object]:
        """JSON form in the input's frame (loadable by :func:`polygon_from_dict`)."""
        return {"name": self.name, "vertices": (self.vertices + self.centroid).tolist()}


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _segments_cross(
    p: NDArray[np.float64], q: NDArray[np.float64], tol: float, tol_area: float
) -> bool:
    """Whether closed segments ``p0p1`` and ``q0q1`` touch (within ``tol`` [m])."""
    d1, d2 = p[1] - p[0], q[1] - q[0]
    o1 = _cross(d1, q[0] - p[0])
    o2 = _cross(d1, q[1] - p[0])
    o3 = _cross(d2, p[0] - q[0])
    o4 = _cross(d2, p[1] - q[0])
    t = tol_area
    if ((o1 > t and o2 < -t) or (o1 < -t and o2 > t)) and (
        (o3 > t and o4 < -t) or (o3 < -t and o4 > t)
    ):
        return True

    def on_segment(a: NDArray[np.float64], b: NDArray[np.float64], x: NDArray[np.float64]) -> bool:
        d = b - a
        t = float(np.dot(x - a, d) / np.dot(d, d))
        return -1e-12 <= t <= 1 + 1e-12 and float(np.linalg.norm(a + t * d - x)) <= tol

    return (
        on_segment(p[0], p[1], q[0])
        or on_segment(p[0], p[1], q[1])
        or on_segment(q[0], q[1], p[0])
        or on_segment(q[0], q[1], p[1])
    )


def make_polygon(vertices: ArrayLike, name: str = "polygon") -> Polygon:
    """Validate vertices and return the polygon in its centre-of-mass frame.

    Args:
        vertices: ``(n, 2)`` vertex coordinates [m], either orientation (clockwise input
            is reversed), without repeating the first vertex at the end.
        name: A label.

    Raises:
        InvalidInputError: Fewer than 3 vertices, NaN/inf, repeated consecutive vertices,
            zero area or a self-intersecting boundary; the message says which edges.
    """
    v = finite_array(vertices, f"polygon {name!r} vertices", ndim=2)
    if v.shape[1] != 2:
        raise InvalidInputError(f"polygon {name!r}: vertices must be (n, 2), got {v.shape}")
    if v.shape[0] < 3:
        raise InvalidInputError(
            f"polygon {name!r} has {v.shape[0]} vertices; a polygon needs at least 3"
        )
    size = float(np.max(np.ptp(v, axis=0)))
    tol = GEOM_TOL * max(size, 1e-300)
    lengths = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
    short = np.flatnonzero(lengths <= tol)
    if size == 0 or short.size:
        raise InvalidInputError(
            f"polygon {name!r} has zero-length edges at {short.tolist()} (repeated vertices; "
            "do not close the loop by repeating the first vertex)"
        )
    n = v.shape[0]
    for a in range(n):
        for b in range(a + 2, n):
            if a == 0 and b == n - 1:
                continue  # adjacent through the closing edge
            seg_a = v[[a, (a + 1) % n]]
            seg_b = v[[b, (b + 1) % n]]
            if _segments_cross(seg_a, seg_b, tol, tol * size):
                raise InvalidInputError(
                    f"polygon {name!r} is self-intersecting: edge {a} ({a}->{(a + 1) % n}) "
                    f"meets edge {b} ({b}->{(b + 1) % n})"
                )
    signed = 0.5 * float(np.sum(_cross(v, np.roll(v, -1, axis=0))))
    if abs(signed) <= GEOM_TOL * size * size:
        raise InvalidInputError(f"polygon {name!r} has zero area (collinear vertices)")
    u = np.roll(v, -1, axis=0) - v
    prev = np.roll(u, 1, axis=0)
    folds = np.flatnonzero((np.abs(_cross(prev, u)) <= tol * size) & (np.sum(prev * u, axis=1) < 0))
    if folds.size:
        raise InvalidInputError(
            f"polygon {name!r} folds back on itself at vertices {folds.tolist()}"
        )
    if signed < 0:
        v = v[::-1].copy()
        signed = -signed
    nxt = np.roll(v, -1, axis=0)
    cr = _cross(v, nxt)
    centroid = np.sum((v + nxt) * cr[:, None], axis=0) / (6.0 * signed)
    local = v - centroid
    local.setflags(write=False)
    centroid.setflags(write=False)
    return Polygon(name=name, vertices=local, centroid=centroid)


def polygon_from_dict(data: dict[str, object], name: str = "polygon") -> Polygon:
    """Polygon from ``{"name": ..., "vertices": [[x, y], ...]}``."""
    if "vertices" not in data:
        raise InvalidInputError(f"polygon {name!r}: missing key 'vertices' (keys: {sorted(data)})")
    label = str(data.get("name", name))
    return make_polygon(data["vertices"], label)  # type: ignore[arg-type]


def load_polygon(path: str | Path) -> Polygon:
    """Load and validate a polygon JSON file (vertices in metres)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"cannot read polygon file {p}: {exc}") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"polygon file {p} must hold a JSON object with 'vertices'")
    return polygon_from_dict(data, p.stem)
