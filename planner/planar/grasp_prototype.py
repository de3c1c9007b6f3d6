"""A planar grasp prototype: an example polygon and a grasp of it (paper section 4).

The prototype file is the polygon file with the contacts added::

    {"name": "pentagon", "vertices": [[x, y], ...],
     "contacts": [{"edge": 0, "t": 0.4}, ...]}

``t`` is the fraction of the way along edge ``edge`` (0 at its first vertex), with
edges numbered in the file's vertex order. Frictionless point-edge contacts, as in the
paper; ``lam = 1 / L`` from this polygon (design section 2).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.planar.boundary import BoundaryCurve, boundary_curve
from planner.planar.polygon import Polygon, make_polygon
from planner.task import Task
from planner.wrench import contact_wrenches


@dataclass(frozen=True, eq=False)
class PlanarPrototype:
    """A generalized planar prototype.

    Attributes:
        polygon: The prototype object (centre-of-mass frame, counter-clockwise).
        edges: Edge of every contact ``(c,)`` (indices of ``polygon``).
        s: Arc length of every contact along its edge ``(c,)`` [m].
        points: Contact points ``(c, 2)`` [m].
        normals: Outward contact normals ``(c, 2)``.
        torque_scale: ``lam = 1 / L`` [1/m].
        curve: The prototype's own boundary curve.
        ggp: The generalized prototype built from the contact wrenches.
    """

    polygon: Polygon
    edges: NDArray[np.intp]
    s: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    torque_scale: float
    curve: BoundaryCurve
    ggp: GeneralizedPrototype

    @property
    def quality(self) -> float:
        """``Q_proto``."""
        return self.ggp.quality

    @property
    def wrenches(self) -> NDArray[np.float64]:
        """Prototype contact wrenches ``(c, 3)``."""
        return self.ggp.wrenches[:, 0, :]

    def curve_of(self, polygon: Polygon) -> BoundaryCurve:
        """Boundary curve of a target polygon in this prototype's wrench space."""
        return boundary_curve(polygon, self.torque_scale)


def make_prototype(
    polygon: Polygon, edges: list[int], t: list[float], task: Task | None = None
) -> PlanarPrototype:
    """Prototype from a polygon and contacts at fractions ``t`` along ``edges``.

    ``edges`` index the polygon's counter-clockwise edges.
    """
    e = np.asarray(edges, dtype=np.intp)
    frac = np.asarray(t, dtype=np.float64)
    if e.ndim != 1 or e.shape != frac.shape or e.size < 4:
        raise InvalidInputError(
            f"a planar prototype needs at least 4 contacts (edge, t); got {e.size}"
        )
    if np.any((e < 0) | (e >= polygon.n)):
        raise InvalidInputError(f"contact edges must be in 0..{polygon.n - 1}, got {e.tolist()}")
    if np.any((frac < 0) | (frac > 1)) or not np.all(np.isfinite(frac)):
        raise InvalidInputError(f"contact fractions t must be in [0, 1], got {frac.tolist()}")
    lam = polygon.torque_scale
    curve = boundary_curve(polygon, lam)
    s = frac * curve.edge_length[e]
    points = curve.edge_points(e, s)
    normals = curve.edge_normal[e]
    wrenches = contact_wrenches(points, normals, torque_scale=lam)
    ggp = GeneralizedPrototype.from_wrenches(wrenches, task)
    for arr in (e, s, points):
        arr.setflags(write=False)
    return PlanarPrototype(polygon, e, s, points, normals, lam, curve, ggp)


def load_prototype(path: str | Path, task: Task | None = None) -> PlanarPrototype:
    """Load a prototype file (see the module docstring)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
        contacts = data["contacts"]
        edges = [int(c["edge"]) for c in contacts]
        t = [float(c["t"]) for c in contacts]
        vertices = np.asarray(data["vertices"], dtype=np.float64)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"cannot read prototype file {p}: {exc!r}; expected keys 'vertices' and "
            "'contacts' [{'edge': int, 't': float}]"
        ) from None
    polygon = make_polygon(vertices, str(data.get("name", p.stem)))
    if polygon.area > 0 and _reversed(vertices):
        # make_polygon reversed a clockwise file: map the file's edge e to the CCW edge.
        n = polygon.n
        edges = [(n - 2 - e) % n for e in edges]
        t = [1.0 - x for x in t]
    return make_prototype(polygon, edges, t, task)


def _reversed(vertices: NDArray[np.float64]) -> bool:
    x, y = vertices[:, 0], vertices[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) < 0
