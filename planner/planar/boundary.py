"""The object boundary curve (paper section 9; design section 5).

The boundary curve of a polygon is the set of unit wrenches its frictionless contacts
can apply, in the prototype's wrench space ``w = [fx, fy, lam (px fy - py fx)]``:

- **Point-edge contacts.** On edge ``e`` (from vertex ``e`` to ``e+1``, unit direction
  ``u_e``, outward normal ``n_e``) the point is ``p(s) = v_e + s u_e``, ``0 <= s <= L_e``
  [m], and the force ``f_e = -n_e`` is fixed, so ``w(s) = w0_e + s [0, 0, lam]``: affine
  in ``s`` (``u_e x f_e = 1``). In the unrolled plot an edge is a vertical segment.
- **Line-vertex contacts** at convex vertices. The point is the vertex ``v`` and the
  outward normal ``n(phi) = (cos phi, sin phi)`` sweeps the vertex's normal arc
  ``phi0 <= phi <= phi0 + sweep`` (from the incoming to the outgoing edge normal), so
  ``w(phi) = cos(phi) c1 + sin(phi) c2`` with ``c1 = [-1, 0, lam vy]``,
  ``c2 = [0, -1, -lam vx]``: a curve in the unrolled plot.

Rotating the object by ``theta`` maps ``w`` to ``B w`` (design section 5); the code
rotates the prototype's facet normals instead and keeps these wrenches fixed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError
from planner.planar.polygon import Polygon


@dataclass(frozen=True, eq=False)
class BoundaryCurve:
    """The candidate contacts of a polygon in a prototype's wrench space.

    Attributes:
        polygon: The target polygon (object frame, origin at its centre of mass).
        torque_scale: ``lam`` [1/m], the prototype's torque-to-force factor.
        edge_start: Start point ``v_e`` of every edge ``(E, 2)`` [m].
        edge_dir: Unit edge directions ``u_e`` ``(E, 2)``.
        edge_length: Edge lengths ``L_e`` ``(E,)`` [m].
        edge_normal: Outward unit normals ``n_e`` ``(E, 2)``.
        edge_w0: Wrench at ``s = 0`` of every edge ``(E, 3)``.
        vertex_index: Polygon index of every convex vertex ``(V,)``.
        vertex_point: Convex vertex positions ``(V, 2)`` [m].
        vertex_phi0: Angle of the incoming edge's outward normal ``(V,)`` [rad].
        vertex_sweep: Angular width of the normal arc ``(V,)`` [rad], in ``(0, pi)``.
        vertex_c1: ``c1`` of every convex vertex ``(V, 3)``.
        vertex_c2: ``c2`` of every convex vertex ``(V, 3)``.
    """

    polygon: Polygon
    torque_scale: float
    edge_start: NDArray[np.float64]
    edge_dir: NDArray[np.float64]
    edge_length: NDArray[np.float64]
    edge_normal: NDArray[np.float64]
    edge_w0: NDArray[np.float64]
    vertex_index: NDArray[np.intp]
    vertex_point: NDArray[np.float64]
    vertex_phi0: NDArray[np.float64]
    vertex_sweep: NDArray[np.float64]
    vertex_c1: NDArray[np.float64]
    vertex_c2: NDArray[np.float64]

    @property
    def edge_slope(self) -> NDArray[np.float64]:
        """``dw/ds = [0, 0, lam]`` ``(3,)`` [1/m], the same for every edge."""
        return np.array([0.0, 0.0, self.torque_scale])

    @property
    def n_edges(self) -> int:
        return int(self.edge_length.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.vertex_index.shape[0])

    def edge_points(self, edge: ArrayLike, s: ArrayLike) -> NDArray[np.float64]:
        """Points ``(..., 2)`` [m] at arc length ``s`` [m] along edges ``edge``."""
        e = np.asarray(edge, dtype=np.intp)
        t = np.asarray(s, dtype=np.float64)
        return self.edge_start[e] + t[..., None] * self.edge_dir[e]

    def edge_wrenches(self, edge: ArrayLike, s: ArrayLike) -> NDArray[np.float64]:
        """Wrenches ``(..., 3)`` of point contacts at ``s`` [m] on edges ``edge``."""
        e = np.asarray(edge, dtype=np.intp)
        t = np.asarray(s, dtype=np.float64)
        return self.edge_w0[e] + t[..., None] * self.edge_slope

    def vertex_normals(self, phi: ArrayLike) -> NDArray[np.float64]:
        """Unit outward normals ``(..., 2)`` at normal angles ``phi`` [rad]."""
        a = np.asarray(phi, dtype=np.float64)
        return np.stack([np.cos(a), np.sin(a)], axis=-1)

    def vertex_wrenches(self, vertex: ArrayLike, phi: ArrayLike) -> NDArray[np.float64]:
        """Wrenches ``(..., 3)`` of line contacts at convex vertices with normal angle ``phi``."""
        v = np.asarray(vertex, dtype=np.intp)
        a = np.asarray(phi, dtype=np.float64)[..., None]
        return np.cos(a) * self.vertex_c1[v] + np.sin(a) * self.vertex_c2[v]


def boundary_curve(polygon: Polygon, torque_scale: float) -> BoundaryCurve:
    """The boundary curve of ``polygon`` for a prototype with factor ``lam`` [1/m]."""
    lam = float(torque_scale)
    if not np.isfinite(lam) or lam <= 0:
        raise InvalidInputError(f"torque_scale must be finite and > 0, got {torque_scale}")
    v = polygon.vertices
    lengths = polygon.edge_lengths
    u = polygon.edge_vectors / lengths[:, None]
    normals = polygon.edge_normals
    f = -normals
    torque = lam * (v[:, 0] * f[:, 1] - v[:, 1] * f[:, 0])
    w0 = np.column_stack([f, torque])
    convex = np.flatnonzero(polygon.convex_vertices)
    incoming = normals[(convex - 1) % polygon.n]
    phi0 = np.arctan2(incoming[:, 1], incoming[:, 0])
    sweep = polygon.turn_angles[convex]
    p = v[convex]
    ones = np.ones(convex.size)
    c1 = np.column_stack([-ones, 0 * ones, lam * p[:, 1]])
    c2 = np.column_stack([0 * ones, -ones, -lam * p[:, 0]])
    arrays = (v, u, lengths, normals, w0, convex, p, phi0, sweep, c1, c2)
    for arr in arrays:
        arr.setflags(write=False)
    return BoundaryCurve(
        polygon=polygon,
        torque_scale=lam,
        edge_start=v,
        edge_dir=u,
        edge_length=lengths,
        edge_normal=normals,
        edge_w0=w0,
        vertex_index=convex,
        vertex_point=p,
        vertex_phi0=phi0,
        vertex_sweep=sweep,
        vertex_c1=c1,
        vertex_c2=c2,
    )
